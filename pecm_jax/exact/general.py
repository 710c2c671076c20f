"""The general solver: any EOS of the form p = p_ref(ρ) + Γ(ρ)ρ(e − e_ref(ρ)).

Shock branch from the Rankine–Hugoniot energy relation solved for ρ at given p, rarefaction
branch from the isentrope and the Riemann invariant integrated numerically (DOP853,
rtol = :data:`ODE_RTOL` = 1e-13), cavitation and vacuum as in :mod:`pecm_jax.exact`;
``docs/exact.md`` gives the verification.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .solution import (ExactSolverError, RiemannSolution, Wave, bracket_at_the_states,
                       brentq)

__all__ = ["solve_general", "ODE_RTOL", "Q_SPAN", "FAN_NODES"]


ODE_RTOL = 1e-13          # relative tolerance of the isentrope integration (DOP853)
Q_SPAN = 200.0            # a gas isentrope is followed down to ρ = ρ_K e^(−200), then closed
FAN_NODES = 2049          # Hermite table of each general rarefaction fan (sampling)


def _state_text(side: str, mat, rho, u, p, e) -> str:
    return (f"{side} state (rho={rho:.9g} kg/m^3, u={u:.9g} m/s, p={p:.9g} Pa, e={e:.9g} J/kg) "
            f"of {mat.describe()}")


class _Isentrope:
    """The isentrope through (ρ_K, e_K), integrated downwards in q = ln ρ.

    y = (e, J): de/dq = p(ρ, e)/ρ (Gibbs, ds = 0), dJ/dq = c(ρ, e), so that across a centred
    rarefaction u = u_K + sign·J (the Riemann invariant; sign −1 left, +1 right). DOP853 at
    rtol = ``ODE_RTOL`` with absolute tolerances 1e-15 of the e and c scales; pieces restart at
    the EOS's ``kinks``. The integration stops where p reaches ``p_stop`` (the no-tension floor:
    cavitation), where c² reaches 0 (the end of the EOS's domain), or after ``Q_SPAN`` (a gas
    expanding to ρ → 0; the remaining ∫c dq is closed with the local exponential rate of c).
    """

    def __init__(self, mat, rho, e, p_stop, label):
        self.mat, self.label = mat, label
        self.qK = math.log(rho)
        pK = mat.pressure_raw(rho, e)
        cK = math.sqrt(float(mat.sound_speed_sq(rho, e, pK)))
        e_scale = max(abs(e), cK * cK, abs(float(pK)) / rho)
        atol = [1e-15 * e_scale, 1e-15 * cK]

        nfev = [0]

        def rhs(q, y):
            nfev[0] += 1
            if nfev[0] > 400000:
                raise ExactSolverError(f"{label}: rarefaction branch: the isentrope integration "
                                       f"did not finish (stopped near rho = {math.exp(q):.6g} "
                                       "kg/m^3)")
            r = math.exp(q)
            p = float(mat.pressure_raw(r, y[0]))
            c2 = float(mat.sound_speed_sq(r, y[0], p))
            return [p / r, math.sqrt(c2) if c2 > 0.0 else 0.0]

        def ev_floor(q, y):
            return float(mat.pressure_raw(math.exp(q), y[0])) - p_stop
        ev_floor.terminal = True

        def ev_domain(q, y):
            r = math.exp(q)
            p = float(mat.pressure_raw(r, y[0]))
            return float(mat.sound_speed_sq(r, y[0], p)) / (cK * cK) - 1e-16
        ev_domain.terminal = True

        # without a floor, follow the isentrope into tension down to −10 ρ_K c_K² at most
        self.p_tension_limit = -10.0 * rho * cK * cK

        def ev_tension(q, y):
            return float(mat.pressure_raw(math.exp(q), y[0])) - self.p_tension_limit
        ev_tension.terminal = True
        eps = np.finfo(float).eps

        def ev_noise(q, y):
            """c against its rounding noise (p − p_ref cancels deep in expansion): beyond here
            the step control would stall; the rest of ∫c dq is closed as for a gas."""
            r = math.exp(q)
            e_ = y[0]
            p = float(mat.pressure_raw(r, e_))
            dp, de, dG = (float(v) for v in mat.ref_derivatives(r))
            g, er, pr = float(mat.G(r)), float(mat.e_ref(r)), float(mat.p_ref(r))
            S = (abs(dp) + abs(dG * (e_ - er)) + abs(g * de) + abs(g * p) / (r * r)
                 + abs(g) / (r * r) * (abs(pr) + abs(g * (e_ - er))))
            c2 = float(mat.sound_speed_sq(r, e_, p))
            return math.sqrt(max(c2, 0.0)) - eps * S / (2e-12 * cK)
        ev_noise.terminal = True
        events = [ev_domain, ev_noise] + ([ev_floor] if p_stop is not None else [ev_tension])
        q_lo = self.qK - Q_SPAN
        stops = [math.log(k) for k in mat.kinks if 0.0 < k < rho and math.log(k) > q_lo]
        stops = sorted(stops, reverse=True) + [q_lo]
        self.pieces = []          # (q_hi, q_lo, OdeSolution)
        y0, q0 = [e, 0.0], self.qK
        self.reason = "span"
        if p_stop is not None and float(pK) <= p_stop:
            stops = []            # starts on the floor: the isentrope is this one point
            self.reason = "floor"
            self.pieces = [(self.qK, self.qK, lambda q: np.array([e, 0.0]))]
        for q1 in stops:
            from scipy.integrate import solve_ivp  # on first use, as brentq
            sol = solve_ivp(rhs, (q0, q1), y0, method="DOP853", rtol=ODE_RTOL, atol=atol,
                            dense_output=True, events=events)
            if sol.status < 0:    # pragma: no cover
                raise ExactSolverError(f"{label}: rarefaction branch: the isentrope "
                                       f"integration failed ({sol.message})")
            q_end = float(sol.t[-1])
            self.pieces.append((q0, q_end, sol.sol))
            if sol.status == 1:
                self.reason = ("domain" if sol.t_events[0].size else
                               "noise" if sol.t_events[1].size else
                               "floor" if p_stop is not None else "tension")
                break
            y0, q0 = list(sol.y[:, -1]), q1
        self.q_end = self.pieces[-1][1]
        e_end, J_end = self.ej(self.q_end)
        self.p_end = float(mat.pressure_raw(math.exp(self.q_end), e_end))
        self.J_end = J_end
        if self.reason == "noise":
            # deep expansion (rho < 1e-3 rho_K): treated as the rho -> 0 limit; else an end
            self.reason = "span" if self.q_end < self.qK + math.log(1e-3) else "noise"
        if self.reason == "domain" and (abs(self.p_end) <= 1e-12 * max(abs(float(pK)), rho * cK * cK)
                                        or self.q_end < self.qK + math.log(1e-3)):
            # c -> 0 as rho -> 0: a gas (p -> 0), or a stiffened gas in tension (p -> -P);
            # the rest of the fan to rho = 0 is closed with the exponential rate of c
            self.reason = "span"
        if self.reason == "span":
            # close ∫ c dq to q = −inf with the exponential rate of c at the end
            c1 = self.c(self.q_end)
            c2 = self.c(self.q_end + 1.0)
            rate = math.log(c2 / c1) if c1 > 0.0 and c2 > c1 else 0.0
            self.J_inf = J_end - (c1 / rate if rate > 0.0 else 0.0)
        else:
            self.J_inf = J_end

    def ej(self, q):
        """(e, J) at q (a float in [q_end, q_K])."""
        for q_hi, q_lo, s in self.pieces:
            if q_lo <= q <= q_hi or q_hi == q_lo:
                y = s(q)
                return float(y[0]), float(y[1])
        y = self.pieces[-1][2](q)
        return float(y[0]), float(y[1])

    def p(self, q):
        e, _ = self.ej(q)
        return float(self.mat.pressure_raw(math.exp(q), e))

    def c(self, q):
        e, _ = self.ej(q)
        r = math.exp(q)
        c2 = float(self.mat.sound_speed_sq(r, e, float(self.mat.pressure_raw(r, e))))
        return math.sqrt(max(c2, 0.0))

    def q_at(self, p, branch_text):
        """q where the isentrope's pressure is p (p_end ≤ p ≤ p_K)."""
        if p >= self.p(self.qK):
            return self.qK
        if self.reason in ("floor", "span") and p <= self.p_end:
            return self.q_end          # the floor event (located to ~1e-16 of p_K), or a gas
                                       # at rho_K e^-200 with p ~ 0
        if p < self.p_end or (p == self.p_end and self.reason in ("domain", "tension", "noise")):
            why = {"domain": "c^2 reaches 0 (the end of the EOS's domain)",
                   "noise": "c^2 is lost in the rounding of the EOS terms",
                   "tension": f"it reaches the tension limit -10 rho_K c_K^2 = "
                              f"{self.p_tension_limit:.6g} Pa (no_tension = false)",
                   "floor": "it reaches the no-tension floor",
                   "span": "the gas expands to rho -> 0"}[self.reason]
            raise ExactSolverError(
                f"{self.label}: rarefaction branch: cannot bracket p = {p:.9g} Pa on the "
                f"isentrope, whose lowest pressure is {self.p_end:.9g} Pa where {why}"
                f"{branch_text}")
        if p == self.p_end:
            return self.q_end
        return brentq(lambda q: self.p(q) - p, self.q_end, self.qK, xtol=1e-300,
                      rtol=4.0 * np.finfo(float).eps, maxiter=500)


@dataclasses.dataclass(frozen=True)
class _GFan:
    """Hermite table of a general rarefaction fan in q = ln ρ (uniform nodes q_tail … q_K)."""

    mat: object
    sign: float
    u0: float
    q_tail: float
    dq: float
    e: tuple
    de: tuple
    J: tuple
    dJ: tuple


class _GSide:
    """One side of the general solver: the wave curve f_K(p) (shock or rarefaction)."""

    def __init__(self, mat, rho, u, p, e, sign, p_stop):
        self.mat, self.rho, self.u, self.p, self.e, self.sign = mat, rho, u, p, e, sign
        self.label = _state_text("left" if sign < 0 else "right", mat, rho, u, p, e)
        self.c = mat.c(rho, p)
        self.iso = _Isentrope(mat, rho, e, p_stop, self.label)

    def shock_rho(self, p):
        """ρ behind a shock to p: the Rankine–Hugoniot energy relation
        e(ρ, p) − e_K − ½(p + p_K)(1/ρ_K − 1/ρ) = 0, solved for ρ in (ρ_K, ρ_max)."""
        mat, rK, eK, pK = self.mat, self.rho, self.e, self.p

        def H(r):
            return float(mat.energy(r, p)) - eK - 0.5 * (p + pK) * (1.0 / rK - 1.0 / r)
        lo, hi = rK, None
        gap = 0.01 * rK
        r_max = mat.rho_max
        for _ in range(400):
            cand = rK + gap
            if cand >= r_max:                 # approach the end of the domain geometrically
                cand = lo + 0.5 * (r_max - lo)
            h = H(cand)
            if h < 0.0:
                hi = cand
                break
            if h == 0.0:
                return cand
            lo = cand
            if math.isfinite(r_max) and r_max - cand <= 1e-13 * r_max:
                break
            gap *= 2.0
        if hi is None:
            raise ExactSolverError(
                f"{self.label}: shock branch: cannot bracket the post-shock density for "
                f"p = {p:.9g} Pa (the Hugoniot energy residual stays positive up to "
                f"rho = {lo:.9g} kg/m^3; the EOS domain ends at {r_max:.6g} kg/m^3)")
        return brentq(H, lo, hi, xtol=1e-300, rtol=4.0 * np.finfo(float).eps, maxiter=500)

    def f(self, p):
        if p == self.p:
            return 0.0
        if p > self.p:
            r = self.shock_rho(p)
            return math.sqrt((p - self.p) * (1.0 / self.rho - 1.0 / r))
        if self.iso.reason == "span" and p <= self.iso.p_end:
            return self.iso.J_inf
        if p == self.iso.p_end:
            return self.iso.J_end
        return self.iso.ej(self.iso.q_at(p, ""))[1]

    def after(self, p):
        """(ρ, e) behind the wave to p."""
        if p == self.p:
            return self.rho, self.e
        if p > self.p:
            r = self.shock_rho(p)
            return r, float(self.mat.energy(r, p))
        q = self.iso.q_at(p, "")
        return math.exp(q), self.iso.ej(q)[0]

    def shock_speed(self, p, rho_s):
        m = math.sqrt((p - self.p) / (1.0 / self.rho - 1.0 / rho_s))
        return self.u + self.sign * m / self.rho

    def fan(self, q_tail) -> _GFan:
        qK = self.iso.qK
        n = FAN_NODES
        qs = np.linspace(q_tail, qK, n)
        e = np.empty(n)
        J = np.empty(n)
        for i, q in enumerate(qs):
            e[i], J[i] = self.iso.ej(float(q))
        e[-1], J[-1] = self.e, 0.0
        r = np.exp(qs)
        p = np.asarray(self.mat.pressure_raw(r, e), float)
        c2 = np.asarray(self.mat.sound_speed_sq(r, e, p), float)
        de = p / r
        dJ = np.sqrt(np.maximum(c2, 0.0))
        dq = (qK - q_tail) / (n - 1)
        return _GFan(self.mat, self.sign, self.u, float(q_tail), float(dq), tuple(e.tolist()),
                     tuple(de.tolist()), tuple(J.tolist()), tuple(dJ.tolist()))


def solve_general(common, mat_L, mat_R, allow_tension):
    """The general solver (module docstring); returns a RiemannSolution."""
    rL, uL, pL, eL = common["rho_L"], common["u_L"], common["p_L"], common["e_L"]
    rR, uR, pR, eR = common["rho_R"], common["u_R"], common["p_R"], common["e_R"]
    if rL == 0.0 or rR == 0.0:
        raise ExactSolverError("the general solver does not take an initial vacuum; use a "
                               "closed-form (paper-family / stiffened-gas) pair")

    def stop_of(mat):
        if allow_tension is None:
            return 0.0 if mat.no_tension else None
        return None if allow_tension else 0.0

    sL = _GSide(mat_L, rL, uL, pL, eL, -1.0, stop_of(mat_L))
    sR = _GSide(mat_R, rR, uR, pR, eR, +1.0, stop_of(mat_R))
    # common floor: the higher of the two sides' lowest pressures (0 with no tension)
    floor_of = lambda s, stop: (0.0 if stop is not None else
                                min(s.iso.p_end, 0.0) if s.iso.reason == "span" else s.iso.p_end)
    p_floor = max(floor_of(sL, stop_of(mat_L)), floor_of(sR, stop_of(mat_R)))
    common = {**common, "p_floor": p_floor}
    du = uR - uL

    def G(p):
        return sL.f(p) + sR.f(p) + du

    def cav(s):
        """(ρ_cav, e_cav, J at the floor) of side s; None where the isentrope ends there
        without a free surface (the end of the EOS's domain, or the tension limit)."""
        if p_floor <= s.iso.p_end and s.iso.reason == "span":
            return 0.0, 0.0, s.iso.J_inf
        if p_floor <= s.iso.p_end and s.iso.reason in ("domain", "tension", "noise"):
            return None
        q = s.iso.q_at(p_floor, " (cavitation at the common floor)")
        e, J = s.iso.ej(q)
        return math.exp(q), e, J

    cL, cR = cav(sL), cav(sR)
    JL = cL[2] if cL is not None else sL.iso.J_end
    JR = cR[2] if cR is not None else sR.iso.J_end
    g_min = JL + JR + du
    if g_min > 0.0:
        for c_, s_ in ((cL, sL), (cR, sR)):
            if c_ is None:
                s_.iso.q_at(p_floor, " (the sides separate faster than this isentrope can "
                            "expand: no free surface at the common floor)")
        ufL, ufR = uL - cL[2], uR + cR[2]
        ccL = mat_L.c(cL[0], p_floor) if cL[0] > 0.0 else 0.0
        ccR = mat_R.c(cR[0], p_floor) if cR[0] > 0.0 else 0.0
        wL = Wave("rarefaction", "left", uL - sL.c, ufL - ccL, True)
        wR = Wave("rarefaction", "right", uR + sR.c, ufR + ccR, True)
        qtL = math.log(cL[0]) if cL[0] > 0.0 else sL.iso.q_end
        qtR = math.log(cR[0]) if cR[0] > 0.0 else sR.iso.q_end
        return RiemannSolution(
            **common, p_star=p_floor, u_star=math.nan, rho_star_L=cL[0], rho_star_R=cR[0],
            e_star_L=cL[1] if cL[0] > 0.0 else math.nan,
            e_star_R=cR[1] if cR[0] > 0.0 else math.nan, vacuum=True, u_free_L=ufL,
            u_free_R=ufR, waves=(wL, Wave("vacuum", "middle", ufL, ufR), wR),
            xi_bounds=(wL.speed, wL.tail_speed, ufL, ufR, wR.tail_speed, wR.speed),
            u_star_L=ufL, u_star_R=ufR, fans=(sL.fan(qtL), sR.fan(qtR)))
    if g_min == 0.0:
        p_star = p_floor
    else:
        p_star = _find_root_general(G, p_floor, sL, sR, du)
    fL, fR = sL.f(p_star), sR.f(p_star)
    u_star = 0.5 * (uL + uR) + 0.5 * (fR - fL)
    if fL == 0.0 and fR == 0.0 and uL == uR:
        u_star = uL
    waves, bounds, fans, stars = [], [], [], []
    for s in (sL, sR):
        side = "left" if s.sign < 0 else "right"
        rs, es = s.after(p_star)
        stars.append((rs, es))
        if p_star == s.p:
            ch = s.u + s.sign * s.c
            waves.append(Wave("none", side, ch, ch))
            bounds.append((ch, ch))
            fans.append(None)
        elif p_star > s.p:
            S = s.shock_speed(p_star, rs)
            waves.append(Wave("shock", side, S, S))
            bounds.append((S, S))
            fans.append(None)
        else:
            head = s.u + s.sign * s.c
            tail = u_star + s.sign * s.mat.c(rs, p_star)
            waves.append(Wave("rarefaction", side, head, tail, p_star <= p_floor))
            bounds.append((head, tail))
            fans.append(s.fan(math.log(rs)))
    (bL, bR) = bounds
    return RiemannSolution(
        **common, p_star=p_star, u_star=u_star, rho_star_L=stars[0][0], rho_star_R=stars[1][0],
        e_star_L=stars[0][1], e_star_R=stars[1][1], vacuum=False, u_free_L=u_star,
        u_free_R=u_star, waves=(waves[0], Wave("contact", "middle", u_star, u_star), waves[1]),
        xi_bounds=(bL[0], bL[1], u_star, u_star, bR[1], bR[0]), u_star_L=u_star,
        u_star_R=u_star, fans=tuple(fans))


def _find_root_general(G, p_min, sL, sR, du) -> float:
    lo, hi, root = bracket_at_the_states(G, p_min, sL, sR)
    if root is not None:
        return root
    if hi is None:
        scale = max(abs(sL.p), abs(sR.p), sL.rho * sL.c ** 2, sR.rho * sR.c ** 2,
                    sL.rho * du * du, sR.rho * du * du, 1e-300)
        hi = max(lo, 0.0) + scale
        retreats = 0
        for _ in range(400):
            try:
                g_hi = G(hi)
            except ExactSolverError:
                # a trial pressure beyond what a wave curve can reach: come back towards lo;
                # if no pressure above lo can be reached, the wave curve's error stands
                retreats += 1
                if retreats > 60 or hi - lo <= 1e-12 * abs(hi):
                    raise
                hi = lo + 0.5 * (hi - lo)
                continue
            if g_hi > 0.0:
                break
            lo, hi = hi, 2.0 * hi + scale
        else:
            raise ExactSolverError(f"star pressure: cannot bracket p* above {lo:.6g} Pa between "
                                   f"the {sL.label} and the {sR.label}")
    if G(hi) == 0.0:
        return hi
    return float(brentq(G, lo, hi, xtol=1e-300, rtol=4.0 * np.finfo(float).eps, maxiter=500))


