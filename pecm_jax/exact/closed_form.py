"""The closed-form solver, for the stiffened-gas type (the paper's family, ideal and stiffened gas).

The family p = c0² (ρ − ρ0) + (γ − 1) ρ e is a stiffened gas with

    P = p∞ = c0² ρ0 / γ,     c² = γ (p + P) / ρ,     e_sg = e + c0² / (γ − 1),

so in the variables (ρ, u, p) the classical stiffened-gas Riemann solution applies (Toro, *Riemann
Solvers and Numerical Methods for Fluid Dynamics*, ch. 4, with p → p + P on each side). Only the
specific internal energy reported is the material's own e (``Material.e``), not e_sg.

Star pressure. p* solves G(p) = f_L(p) + f_R(p) + u_R − u_L = 0 with

    shock (p > p_K):        f_K = (p − p_K) sqrt(A_K / (p + P_K + B_K)),
                            A_K = 2 / ((γ_K + 1) ρ_K),  B_K = (γ_K − 1)/(γ_K + 1) (p_K + P_K)
    rarefaction (p ≤ p_K):  f_K = 2 c_K/(γ_K − 1) [((p + P_K)/(p_K + P_K))^((γ_K − 1)/(2γ_K)) − 1]

(the rarefaction branch is evaluated with ``expm1``/``log1p`` so that weak waves keep full relative
accuracy; the shock branch has no 0/0). G is increasing; p* is bracketed and found with
``scipy.optimize.brentq`` at ``rtol = 4 eps``. Exact zeros at p = p_L or p = p_R are detected
first, so equal-pressure, equal-velocity data (the paper's Model 2) give p* = p_L exactly, a pure
contact and two outer waves of kind ``'none'``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..materials import Material
from .solution import RiemannSolution, Wave, bracket_at_the_states, brentq

__all__ = ["solve_closed"]


@dataclasses.dataclass(frozen=True)
class _Side:
    g: float      # gamma
    P: float      # p_inf
    rho: float
    u: float
    p: float
    c: float      # sound speed
    A: float
    B: float


def _side(mat: Material, rho: float, u: float, p: float) -> _Side:
    g, P = mat.gamma, mat.p_inf
    c = math.sqrt(g * (p + P) / rho)
    return _Side(g=g, P=P, rho=rho, u=u, p=p, c=c, A=2.0 / ((g + 1.0) * rho),
                 B=(g - 1.0) / (g + 1.0) * (p + P))


def _f(s: _Side, p: float) -> float:
    """Velocity jump function f_K(p) (Toro's f_L / f_R with the stiffened-gas shift)."""
    if p > s.p:
        return (p - s.p) * math.sqrt(s.A / (p + s.P + s.B))
    if p == s.p:
        return 0.0
    if s.p + s.P <= 0.0:          # cold ideal gas: cannot expand
        return 0.0
    z = (s.g - 1.0) / (2.0 * s.g)
    # ((p+P)/(pK+P))^z - 1 evaluated without cancellation for p close to pK
    ratio_m1 = (p - s.p) / (s.p + s.P)
    if ratio_m1 <= -1.0:
        return -2.0 * s.c / (s.g - 1.0)
    return 2.0 * s.c / (s.g - 1.0) * math.expm1(z * math.log1p(ratio_m1))


def _rho_after(s: _Side, p: float) -> float:
    """Density behind the wave connecting side K to pressure p."""
    if p == s.p:
        return s.rho
    if p > s.p:
        k = (s.g - 1.0) / (s.g + 1.0)
        r = (p + s.P) / (s.p + s.P) if s.p + s.P > 0.0 else math.inf
        if math.isinf(r):
            return s.rho / k
        return s.rho * (r + k) / (k * r + 1.0)
    if s.p + s.P <= 0.0:
        return s.rho
    r = (p + s.P) / (s.p + s.P)
    return s.rho * r ** (1.0 / s.g) if r > 0.0 else 0.0


def _shock_speed(s: _Side, p: float, sign: float) -> float:
    """Shock speed; sign = −1 for the left wave, +1 for the right one (mass flux form)."""
    Q = math.sqrt((p + s.P + s.B) / s.A)
    return s.u + sign * Q / s.rho


def _e_of(mat: Material, rho: float, p: float) -> float:
    """Material e at (ρ, p); the ρ → 0 limit along an ideal-gas isentrope is 0."""
    if rho == 0.0:
        return 0.0 if mat.p_inf == 0.0 else math.nan
    return mat.e(rho, p)


def solve_closed(common: dict, allow_tension: bool | None) -> RiemannSolution:
    """The closed-form solution of the checked states in ``common`` (:func:`pecm_jax.exact.solve`
    prepares them) for two stiffened-gas-type materials; the pressure floor as
    :func:`~pecm_jax.exact.solve` says."""
    mat_L, mat_R = common["mat_L"], common["mat_R"]
    rL, uL, pL = common["rho_L"], common["u_L"], common["p_L"]
    rR, uR, pR = common["rho_R"], common["u_R"], common["p_R"]
    common = dict(common)
    # Pressure floor (common to both sides): per side 0 (no tension) or −P (tension: the
    # stiffened gas reaches −P at ρ = 0); the common floor is the less negative one, so the side
    # with the smaller P reaches ρ = 0 there and the other cavitates at a finite density.
    tension = [(not m.no_tension) if allow_tension is None else allow_tension
               for m in (mat_L, mat_R)]
    pf = [-m.p_inf if t else 0.0 for m, r, t in ((mat_L, rL, tension[0]), (mat_R, rR, tension[1]))
          if r > 0.0]
    p_floor = max(pf)
    p_floor = 0.0 if p_floor == 0.0 else p_floor      # no −0.0
    fl_L = fl_R = p_floor
    common["p_floor"] = p_floor
    if rL == 0.0 or rR == 0.0:
        return _one_sided_vacuum(common, fl_L, fl_R)

    sL, sR = _side(mat_L, rL, uL, pL), _side(mat_R, rR, uR, pR)
    du = uR - uL

    def G(p):
        return _f(sL, p) + _f(sR, p) + du

    p_min = p_floor
    g_min = G(p_min)
    if g_min > 0.0:
        return _two_free_surfaces(common, sL, sR, fl_L, fl_R)
    if g_min == 0.0:
        p_star = p_min
    else:
        p_star = _find_root(G, p_min, sL, sR, du)

    fL, fR = _f(sL, p_star), _f(sR, p_star)
    u_star = 0.5 * (uL + uR) + 0.5 * (fR - fL)
    if fL == 0.0 and fR == 0.0 and uL == uR:
        u_star = uL
    rsL, rsR = _rho_after(sL, p_star), _rho_after(sR, p_star)

    wL, bL = _outer_wave(sL, p_star, u_star, rsL, -1.0, p_star <= fl_L)
    wR, bR = _outer_wave(sR, p_star, u_star, rsR, +1.0, p_star <= fl_R)
    waves = (wL, Wave("contact", "middle", u_star, u_star), wR)
    return RiemannSolution(
        **common, p_star=p_star, u_star=u_star, rho_star_L=rsL, rho_star_R=rsR,
        e_star_L=_e_of(mat_L, rsL, p_star), e_star_R=_e_of(mat_R, rsR, p_star), vacuum=False,
        u_free_L=u_star, u_free_R=u_star, waves=waves,
        xi_bounds=(bL[0], bL[1], u_star, u_star, bR[1], bR[0]), u_star_L=u_star,
        u_star_R=u_star)



def _find_root(G, p_min, sL, sR, du) -> float:
    lo, hi, root = bracket_at_the_states(G, p_min, sL, sR)
    if root is not None:
        return root
    if hi is None:
        scale = max(sL.p + sL.P, sR.p + sR.P, sL.rho * du * du, sR.rho * du * du, 1e-300)
        hi = max(lo, 0.0) + scale
        for _ in range(3000):
            if G(hi) > 0.0:
                break
            lo, hi = hi, 2.0 * hi + scale
        else:  # pragma: no cover
            raise RuntimeError("could not bracket the star pressure")
    if G(hi) == 0.0:
        return hi
    root = brentq(G, lo, hi, xtol=1e-300, rtol=4.0 * np.finfo(float).eps, maxiter=500)
    # final polish: the neighbouring float with the smallest |G|
    best = min((root, np.nextafter(root, -np.inf), np.nextafter(root, np.inf)),
               key=lambda q: abs(G(float(q))) if q >= p_min else math.inf)
    return float(best)


def _outer_wave(s: _Side, p_star, u_star, rho_star, sign, cavitates):
    """Wave on side sign (−1 left, +1 right) and its (head, tail) xi boundaries."""
    side = "left" if sign < 0 else "right"
    if p_star == s.p:
        ch = s.u + sign * s.c
        return Wave("none", side, ch, ch), (ch, ch)
    if p_star > s.p:
        S = _shock_speed(s, p_star, sign)
        return Wave("shock", side, S, S), (S, S)
    head = s.u + sign * s.c
    c_t = math.sqrt(max(s.g * (p_star + s.P), 0.0) / rho_star) if rho_star > 0.0 else 0.0
    tail = u_star + sign * c_t
    return Wave("rarefaction", side, head, tail, bool(cavitates)), (head, tail)


def _cavitated_side(s: _Side, floor: float, sign: float):
    """Rarefaction of side s down to the floor: (rho_cav, c_cav, u_free)."""
    rho_cav = _rho_after(s, floor)
    c_cav = math.sqrt(max(s.g * (floor + s.P), 0.0) / rho_cav) if rho_cav > 0.0 else 0.0
    u_free = s.u + sign * _f(s, floor)
    return rho_cav, c_cav, u_free


def _two_free_surfaces(common, sL, sR, fl_L, fl_R) -> RiemannSolution:
    rcL, ccL, ufL = _cavitated_side(sL, fl_L, -1.0)
    rcR, ccR, ufR = _cavitated_side(sR, fl_R, +1.0)
    wL = Wave("rarefaction", "left", sL.u - sL.c, ufL - ccL, True)
    wR = Wave("rarefaction", "right", sR.u + sR.c, ufR + ccR, True)
    mL, mR = common["mat_L"], common["mat_R"]
    return RiemannSolution(
        **common, p_star=max(fl_L, fl_R), u_star=math.nan, rho_star_L=rcL, rho_star_R=rcR,
        e_star_L=_e_of(mL, rcL, fl_L), e_star_R=_e_of(mR, rcR, fl_R), vacuum=True,
        u_free_L=ufL, u_free_R=ufR, waves=(wL, Wave("vacuum", "middle", ufL, ufR), wR),
        xi_bounds=(wL.speed, wL.tail_speed, ufL, ufR, wR.tail_speed, wR.speed),
        u_star_L=ufL, u_star_R=ufR)


def _one_sided_vacuum(common, fl_L, fl_R) -> RiemannSolution:
    mL, mR = common["mat_L"], common["mat_R"]
    inf = math.inf
    if common["rho_R"] == 0.0:
        sL = _side(mL, common["rho_L"], common["u_L"], common["p_L"])
        rc, cc, uf = _cavitated_side(sL, fl_L, -1.0)
        if common["p_L"] <= fl_L:
            wL = Wave("none", "left", uf, uf, True)
        else:
            wL = Wave("rarefaction", "left", sL.u - sL.c, uf - cc, True)
        wR = Wave("none", "right", inf, inf)
        return RiemannSolution(
            **common, p_star=fl_L, u_star=math.nan, rho_star_L=rc, rho_star_R=0.0,
            e_star_L=_e_of(mL, rc, fl_L), e_star_R=math.nan, vacuum=True, u_free_L=uf,
            u_free_R=inf, waves=(wL, Wave("vacuum", "middle", uf, inf), wR),
            xi_bounds=(wL.speed, wL.tail_speed, uf, inf, inf, inf), u_star_L=uf, u_star_R=inf)
    sR = _side(mR, common["rho_R"], common["u_R"], common["p_R"])
    rc, cc, uf = _cavitated_side(sR, fl_R, +1.0)
    if common["p_R"] <= fl_R:
        wR = Wave("none", "right", uf, uf, True)
    else:
        wR = Wave("rarefaction", "right", sR.u + sR.c, uf + cc, True)
    wL = Wave("none", "left", -inf, -inf)
    return RiemannSolution(
        **common, p_star=fl_R, u_star=math.nan, rho_star_L=0.0, rho_star_R=rc,
        e_star_L=math.nan, e_star_R=_e_of(mR, rc, fl_R), vacuum=True, u_free_L=-inf,
        u_free_R=uf, waves=(wL, Wave("vacuum", "middle", -inf, uf), wR),
        xi_bounds=(-inf, -inf, -inf, uf, wR.tail_speed, wR.speed), u_star_L=-inf, u_star_R=uf)


