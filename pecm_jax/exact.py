"""Exact solution of the 1D Riemann problem for any EOS p = p_ref(ρ) + Γ(ρ)ρ(e − e_ref(ρ)).

Two solvers behind :func:`solve`: the closed form below for the stiffened-gas type (the paper's
family, ideal and stiffened gas), and the general solver (section "The general solver") for any
other :class:`~pecm_jax.materials.EOS` — shock branch from the Rankine–Hugoniot energy relation
solved for ρ at given p, rarefaction branch from the isentrope and the Riemann invariant
integrated numerically (DOP853, rtol = ``ODE_RTOL`` = 1e-13), cavitation and vacuum as below;
``docs/exact.md`` gives the verification. The pressure floor follows each material's
``no_tension`` flag (the solver's convention); ``allow_tension`` overrides it.

The closed form, for the paper's family:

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

Cavitation / vacuum convention (shared with the solver). A material with ``no_tension`` holds
no tension: p ≥ 0 (``p_floor = 0``). A rarefaction that would go below p = 0 ends at p = 0, at the cavitation
density ρ_cav = ρ_K (P_K/(p_K + P_K))^(1/γ_K) (ρ_cav = 0 for an ideal gas). When
G(0) = f_L(0) + f_R(0) + u_R − u_L > 0 the two sides separate: each rarefaction ends at p = 0 and
the material behind its tail is a uniform cavitated layer (ρ_cav, p = 0) moving with the free
surface velocity

    u_free_L = u_L − f_L(0),     u_free_R = u_R + f_R(0);

the fan tail moves at u_free_L − c_cav,L (resp. u_free_R + c_cav,R) and the free surface itself at
u_free; vacuum lies between the two free surfaces. In vacuum, ``sample`` returns ρ = 0, p = 0 and
v = e = NaN (undefined); ``RiemannSolution.u_star`` is NaN, ``p_star`` = 0 and ``rho_star_K`` /
``e_star_K`` are the cavitated-layer values. The keyword ``allow_tension=True`` of :func:`solve`
switches the floor to p = −P (the mathematical stiffened-gas solution, vacuum at ρ = 0); it exists
to compare with solver runs without a pressure floor and is not the default.

An initial vacuum on one side (ρ = 0, p = 0, u ignored) gives a single rarefaction to a free
surface; the far free-surface speed of the vacuum side is ±inf.

Run ``python -m pecm_jax.exact`` for the star states and wave tables of the paper's five models
(``--extra`` adds Sod and planar Noh, ``--markdown`` prints the summary tables of docs/exact.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from .materials import EOS, Material, check_state  # noqa: E402
from .tables import markdown  # noqa: E402


def brentq(f, a, b, **kw):
    """``scipy.optimize.brentq``, imported on first use: a process that needs no exact
    solution does not import scipy (docs/performance.md, "Process phases")."""
    from scipy.optimize import brentq as _brentq
    return _brentq(f, a, b, **kw)


__all__ = ["Wave", "RiemannSolution", "solve", "ExactSolverError", "ODE_RTOL", "paper_model", "paper_models", "sod", "noh",
           "REGION_NAMES", "summary_markdown", "main"]

# Integer region codes returned by ``RiemannSolution.sample(...)['region']``.
REGION_NAMES = {0: "left initial", 1: "left fan", 2: "left star", 3: "vacuum", 4: "right star",
                5: "right fan", 6: "right initial"}


# ---------------------------------------------------------------------------------------------
# Data classes
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Wave:
    """One wave of the Riemann fan.

    - ``kind``: ``'shock'``, ``'rarefaction'``, ``'contact'``, ``'none'`` (outer wave of zero
      strength: p* equals that side's pressure; ``speed`` is then the characteristic speed
      u_K ∓ c_K, where a perturbation would travel) or ``'vacuum'`` (middle only: a vacuum gap,
      ``speed`` = left free surface, ``tail_speed`` = right free surface).
    - ``side``: ``'left'``, ``'right'`` or ``'middle'``.
    - ``speed``: shock / contact speed; head speed for a rarefaction.
    - ``tail_speed``: tail speed of a rarefaction (where p reaches p* or, if it cavitates, 0);
      equal to ``speed`` for shocks, contacts and ``'none'``.
    - ``cavitates``: the rarefaction ends at the pressure floor (free surface).
    """

    kind: str
    side: str
    speed: float
    tail_speed: float
    cavitates: bool = False


@dataclasses.dataclass(frozen=True)
class RiemannSolution:
    """Exact solution; all numbers are Python floats (hashable, usable as static jit data).

    Fields beyond the documented API: ``e_L``, ``e_R`` (initial specific internal energies),
    ``p_floor`` (the pressure floor: 0, or max(−P_L, −P_R) with ``allow_tension``),
    ``xi_bounds`` (region boundaries in ξ = (x − x0)/t used by :meth:`sample`) and
    ``u_star_L`` / ``u_star_R`` (velocity of the left / right star or cavitated layer: u*, or the
    free-surface speeds in vacuum). In vacuum ``p_star`` is the floor (0).
    """

    mat_L: Material
    rho_L: float
    u_L: float
    p_L: float
    mat_R: Material
    rho_R: float
    u_R: float
    p_R: float
    x0: float
    p_star: float
    u_star: float
    rho_star_L: float
    rho_star_R: float
    e_star_L: float
    e_star_R: float
    vacuum: bool
    u_free_L: float
    u_free_R: float
    waves: tuple
    e_L: float = 0.0
    e_R: float = 0.0
    p_floor: float = 0.0
    # region boundaries in xi (left head, left tail, left contact/free surface,
    # right contact/free surface, right tail, right head)
    xi_bounds: tuple = ()
    # velocities in the left/right star (or cavitated) layer
    u_star_L: float = 0.0
    u_star_R: float = 0.0
    # general solver only: (left, right) Hermite tables of rarefaction fans (None elsewhere)
    fans: tuple = ()

    # ----- speeds ------------------------------------------------------------------------
    def _finite_speeds(self):
        vals = [w.speed for w in self.waves] + [w.tail_speed for w in self.waves]
        vals += [self.u_free_L, self.u_free_R]
        return [v for v in vals if math.isfinite(v)]

    def min_speed(self) -> float:
        """Leftmost signal speed (left head, or the characteristic u_L − c_L of a 'none' wave)."""
        return min(self._finite_speeds())

    def max_speed(self) -> float:
        """Rightmost signal speed."""
        return max(self._finite_speeds())

    # ----- sampling ----------------------------------------------------------------------
    def sample(self, x, t) -> dict:
        """Exact fields at positions ``x`` and time ``t > 0``.

        Vectorised and traceable: written with ``jax.numpy`` on the precomputed Python-float
        constants, so it works on NumPy input (returns NumPy arrays) and on JAX arrays, inside
        ``jax.jit`` too (returns JAX arrays). ``t`` may be a Python float or a (traced) scalar;
        ``t > 0`` is checked only when it is concrete. Returns arrays of x's floating dtype
        (float64 for integer input) with keys ``'rho'``, ``'v'``, ``'p'``, ``'e'`` and
        ``'region'`` (int32 codes, see ``REGION_NAMES``). Vacuum: ρ = p = 0, v = e = NaN.
        A point exactly on a boundary belongs to the region on its right.
        """
        use_jax = isinstance(x, jax.Array) or isinstance(t, jax.Array)
        if not use_jax:
            tf = float(t)
            if not (tf > 0.0) or not math.isfinite(tf):
                raise ValueError(f"sample: t must be a finite time > 0, got {t!r}")
        # The same code runs on NumPy (fast eager path) or jax.numpy (traceable).
        xp = jnp if use_jax else np
        xa = xp.asarray(x)
        if not xp.issubdtype(xa.dtype, xp.floating):
            xa = xa.astype(xp.float64)
        dt = xa.dtype
        xi = (xa - xp.asarray(self.x0, dtype=dt)) / xp.asarray(t, dtype=dt)
        return _sample_xi(self, xi, dt, xp)

    # ----- report ------------------------------------------------------------------------
    def table(self) -> str:
        """Human-readable star state and wave table."""
        nl, nr = self.mat_L.name or "left", self.mat_R.name or "right"
        lines = []
        lines.append(f"Riemann problem at x0 = {self.x0:g}")
        lines.append(f"  left  [{nl}] {self.mat_L.describe()}: rho={self.rho_L:.6e} "
                     f"u={self.u_L:.6e} p={self.p_L:.6e} e={self.e_L:.6e}")
        lines.append(f"  right [{nr}] {self.mat_R.describe()}: rho={self.rho_R:.6e} "
                     f"u={self.u_R:.6e} p={self.p_R:.6e} e={self.e_R:.6e}")
        lines.append(f"  pressure floor {self.p_floor:.6e} Pa ("
                     f"{'no tension' if self.p_floor == 0.0 else 'tension allowed'})")
        lines.append("  star state:")
        lines.append(f"    p*     = {self.p_star:.10e} Pa")
        lines.append(f"    u*     = {self.u_star:.10e} m/s")
        lines.append(f"    rho*_L = {self.rho_star_L:.10e}   rho*_R = {self.rho_star_R:.10e}")
        lines.append(f"    e*_L   = {self.e_star_L:.10e}   e*_R   = {self.e_star_R:.10e}")
        if self.vacuum:
            lines.append(f"    VACUUM between free surfaces u_free_L = {self.u_free_L:.10e}, "
                         f"u_free_R = {self.u_free_R:.10e} m/s")
        lines.append("  waves:")
        lines.append(f"    {'side':<7}{'kind':<12}{'speed':>18}{'tail speed':>18}  cavitates")
        for w in self.waves:
            lines.append(f"    {w.side:<7}{w.kind:<12}{w.speed:>18.8e}{w.tail_speed:>18.8e}  "
                         f"{w.cavitates}")
        lines.append(f"  min/max signal speed: {self.min_speed():.8e} / {self.max_speed():.8e}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Pressure functions (Python floats)
# ---------------------------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------------------------
# Solver
# ---------------------------------------------------------------------------------------------

def _check_number(val, what):
    if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
        raise ValueError(f"{what} must be a real number, got {val!r}")
    val = float(val)
    if not math.isfinite(val):
        raise ValueError(f"{what} must be finite, got {val!r}")
    return val


def _prepare(mat, rho, u, p, e, where):
    if not isinstance(mat, EOS):
        raise ValueError(f"{where}: material must be a pecm_jax.materials.EOS (e.g. Material), "
                         f"got {mat!r}")
    rho = _check_number(rho, f"{where}: density")
    if rho < 0.0:
        raise ValueError(f"{where}: density must be >= 0 kg/m^3 (0 = initial vacuum), got {rho}")
    if p is None and e is None:
        raise ValueError(f"{where}: give the pressure p (and optionally e)")
    if p is not None:
        p = _check_number(p, f"{where}: pressure")
        if p < 0.0:
            raise ValueError(f"{where}: pressure must be >= 0 Pa (no tension), got {p}")
    if e is not None:
        e = _check_number(e, f"{where}: specific internal energy")
    if rho == 0.0:
        if p not in (None, 0.0):
            raise ValueError(f"{where}: an initial vacuum (rho = 0) must have p = 0, got {p}")
        return 0.0, 0.0, 0.0, math.nan          # u ignored
    u = _check_number(u, f"{where}: velocity")
    if e is not None:
        e, p = check_state(mat, rho, e, p, where=where)
        if p < 0.0:
            raise ValueError(f"{where}: pressure must be >= 0 Pa (no tension), got {p}")
    else:
        e = mat.e(rho, p)
    return rho, u, p, e


def solve(mat_L: EOS, rho_L: float, u_L: float, p_L: float | None,
          mat_R: EOS, rho_R: float, u_R: float, p_R: float | None, x0: float = 0.0, *,
          e_L: float | None = None, e_R: float | None = None,
          allow_tension: bool | None = None, method: str = "auto") -> RiemannSolution:
    """Solve the Riemann problem (ρ_L, u_L, p_L | ρ_R, u_R, p_R) at x0.

    ``e_L`` / ``e_R`` (optional) are checked against the EOS with ``materials.check_state``
    (``p`` may then be ``None`` and is taken from the EOS). ρ = 0 on one side is an initial
    vacuum (its p must be 0, its u is ignored).

    The pressure floor follows the materials (``allow_tension=None``, the default): a material
    with ``no_tension=True`` ends its rarefaction at p = 0 (cavitation); one without the floor
    may go into tension (down to −P for a stiffened gas). The common floor is the higher of the
    two sides' floors. ``allow_tension=False`` floors both sides at 0, ``True`` lets both go
    into tension, whatever the materials say.

    ``method``: ``'auto'`` (closed form when both materials are of the stiffened-gas type — the
    paper's family, ideal and stiffened gas — else the general solver), ``'closed'`` or
    ``'general'`` (the general solver for any EOS, also for the paper's family: the tests
    compare the two). Raises ``ValueError`` for negative or non-finite inputs, inconsistent
    (ρ, e, p), or vacuum on both sides; :class:`ExactSolverError` (a ``ValueError``) naming the
    state and the branch where a root cannot be bracketed.
    """
    x0 = _check_number(x0, "x0")
    if method not in ("auto", "closed", "general"):
        raise ValueError(f"method must be 'auto', 'closed' or 'general', got {method!r}")
    if allow_tension not in (None, True, False):
        raise ValueError(f"allow_tension must be None, True or False, got {allow_tension!r}")
    rL, uL, pL, eL = _prepare(mat_L, rho_L, u_L, p_L, e_L, "left state")
    rR, uR, pR, eR = _prepare(mat_R, rho_R, u_R, p_R, e_R, "right state")
    if rL == 0.0 and rR == 0.0:
        raise ValueError("both sides are vacuum (rho = 0): nothing to solve")
    closed = mat_L.closed_form and mat_R.closed_form
    if method == "closed" and not closed:
        raise ValueError(f"method='closed' needs stiffened-gas-type materials, got "
                         f"{mat_L.describe()} and {mat_R.describe()}")
    common = dict(mat_L=mat_L, rho_L=rL, u_L=uL, p_L=pL, mat_R=mat_R, rho_R=rR, u_R=uR, p_R=pR,
                  x0=x0, e_L=eL, e_R=eR)
    if method == "general" or not closed:
        return _solve_general(common, mat_L, mat_R, allow_tension)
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


def _bracket_at_the_states(G, p_min, sL, sR):
    """The bracket of G's root that the two initial pressures give: (lo, hi, root), with
    ``hi`` None when both are below the root and ``root`` set when one of them is it."""
    lo, hi = p_min, None
    for cand in sorted({sL.p, sR.p}):
        if cand <= lo:
            continue
        g = G(cand)
        if g == 0.0:
            return lo, hi, cand
        if g < 0.0:
            lo = cand
        else:
            hi = cand
            break
    return lo, hi, None


def _find_root(G, p_min, sL, sR, du) -> float:
    lo, hi, root = _bracket_at_the_states(G, p_min, sL, sR)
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


# ---------------------------------------------------------------------------------------------
# The general solver: any EOS of the form p = p_ref(ρ) + Γ(ρ)ρ(e − e_ref(ρ))
# ---------------------------------------------------------------------------------------------

class ExactSolverError(ValueError):
    """The exact solver cannot bracket a root; the message names the state and the branch."""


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


def _solve_general(common, mat_L, mat_R, allow_tension):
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
    lo, hi, root = _bracket_at_the_states(G, p_min, sL, sR)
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


def _hermite(fan: _GFan, q, xp, dt):
    """(e, J) of ``fan`` at q by cubic Hermite interpolation on the nodes."""
    n = len(fan.e)
    s = (q - fan.q_tail) / fan.dq
    i = xp.clip(xp.floor(s), 0, n - 2).astype(xp.int32)
    t = s - i
    E, dE = xp.asarray(fan.e, dt), xp.asarray(fan.de, dt)
    Jn, dJn = xp.asarray(fan.J, dt), xp.asarray(fan.dJ, dt)
    t2, t3 = t * t, t * t * t
    h00, h10 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t
    h01, h11 = -2 * t3 + 3 * t2, t3 - t2
    h = fan.dq
    e = h00 * E[i] + h10 * h * dE[i] + h01 * E[i + 1] + h11 * h * dE[i + 1]
    J = h00 * Jn[i] + h10 * h * dJn[i] + h01 * Jn[i + 1] + h11 * h * dJn[i + 1]
    return e, J


def _gfan_state(fan: _GFan, q, xp, dt):
    e, J = _hermite(fan, q, xp, dt)
    rho = xp.exp(q)
    p = fan.mat.pressure_raw(rho, e)
    c2 = fan.mat.sound_speed_sq(rho, e, p)
    c = xp.sqrt(xp.maximum(c2, 0.0))
    u = fan.u0 + fan.sign * J
    return rho, u, p, e, c


def _gfan(xi, fan: _GFan, head, tail, dt, xp):
    """A general fan sampled at xi: the q with u + sign·c = xi by 64 bisections (ξ is monotone
    in q), then one Newton step whose slope carries d(state)/dξ for gradients."""
    lo_x, hi_x = (head, tail) if fan.sign < 0 else (tail, head)
    xc = xp.clip(xi, lo_x, hi_x)
    qK = fan.q_tail + fan.dq * (len(fan.e) - 1)
    xi_of = lambda q: (lambda st: st[1] + fan.sign * st[4])(_gfan_state(fan, q, xp, dt))
    lo = xp.full(xc.shape, fan.q_tail, dtype=dt)
    hi = xp.full(xc.shape, qK, dtype=dt)
    target = jax.lax.stop_gradient(xc) if xp is jnp else xc

    def body(_, lh):
        lo, hi = lh
        mid = 0.5 * (lo + hi)
        up = fan.sign * (xi_of(mid) - target) > 0.0
        return xp.where(up, lo, mid), xp.where(up, mid, hi)

    if xp is jnp:
        lo, hi = jax.lax.fori_loop(0, 64, body, (lo, hi))
        qb = jax.lax.stop_gradient(0.5 * (lo + hi))
        dh = 1e-6 * fan.dq
        slope = jax.lax.stop_gradient((xi_of(qb + dh) - xi_of(qb - dh)) / (2 * dh))
        q = qb - (xi_of(qb) - xc) / slope
    else:
        for k in range(64):
            lo, hi = body(k, (lo, hi))
        q = 0.5 * (lo + hi)
    q = xp.clip(q, fan.q_tail, qK)
    rho, u, p, e, _ = _gfan_state(fan, q, xp, dt)
    return (xp.asarray(rho).astype(dt), xp.asarray(u).astype(dt), xp.asarray(p).astype(dt),
            xp.asarray(e).astype(dt))


# ---------------------------------------------------------------------------------------------
# Sampling (jax.numpy, traceable)
# ---------------------------------------------------------------------------------------------

def _fan(xi, mat: Material, rho0, u0, p0, c0, head, tail, sign, dt, xp):
    """Self-similar stiffened-gas fan of side sign (−1 left, +1 right), xi clipped to the fan."""
    g, P = mat.gamma, mat.p_inf
    lo, hi = (head, tail) if sign < 0 else (tail, head)
    xc = xp.clip(xi, lo, hi)
    a = 2.0 / (g + 1.0)
    # left:  u − c = xi, u + 2c/(g−1) = u0 + 2c0/(g−1);  right: u + c = xi, u − 2c/(g−1) = ...
    c = a * (c0 - sign * 0.5 * (g - 1.0) * (u0 - xc))
    c = xp.maximum(c, 0.0)
    u = a * (-sign * c0 + 0.5 * (g - 1.0) * u0 + xc)
    ratio = c / c0
    rho = rho0 * ratio ** (2.0 / (g - 1.0))
    p = (p0 + P) * ratio ** (2.0 * g / (g - 1.0)) - P
    if P > 0.0:
        e = c * c / (g * (g - 1.0)) + P / rho - mat.e_shift
    else:
        e = c * c / (g * (g - 1.0))
    return rho.astype(dt), u.astype(dt), p.astype(dt), e.astype(dt)


def _sample_xi(sol: RiemannSolution, xi, dt, xp):
    b0, b1, b2, b3, b4, b5 = sol.xi_bounds
    region = xp.select(
        [xi < b0, xi < b1, xi < b2, xi < b3, xi < b4, xi < b5],
        [0, 1, 2, 3, 4, 5], 6).astype(xp.int32)
    nan = math.nan

    def const(val):
        return xp.full(xi.shape, val, dtype=dt)

    # region 1 / 5 fans (only evaluated meaningfully when the side has a rarefaction)
    fans = {}
    for sign, key in ((-1.0, "L"), (+1.0, "R")):
        rho0 = sol.rho_L if key == "L" else sol.rho_R
        gfan = sol.fans[0 if key == "L" else 1] if sol.fans else None
        if gfan is not None:
            head, tail = (b0, b1) if key == "L" else (b5, b4)
            fans[key] = _gfan(xi, gfan, head, tail, dt, xp)
            continue
        if rho0 > 0.0 and not sol.fans:
            mat = sol.mat_L if key == "L" else sol.mat_R
            u0 = sol.u_L if key == "L" else sol.u_R
            p0 = sol.p_L if key == "L" else sol.p_R
            c0 = math.sqrt(mat.gamma * (p0 + mat.p_inf) / rho0)
            head, tail = (b0, b1) if key == "L" else (b5, b4)
            if c0 > 0.0 and math.isfinite(head) and math.isfinite(tail):
                fans[key] = _fan(xi, mat, rho0, u0, p0, c0, head, tail, sign, dt, xp)
                continue
        fans[key] = (const(nan),) * 4

    states = {
        0: (sol.rho_L, sol.u_L if sol.rho_L > 0 else nan, sol.p_L, sol.e_L),
        2: (sol.rho_star_L, sol.u_star_L, sol.p_star, sol.e_star_L),
        3: (0.0, nan, sol.p_floor, nan),
        4: (sol.rho_star_R, sol.u_star_R, sol.p_star, sol.e_star_R),
        6: (sol.rho_R, sol.u_R if sol.rho_R > 0 else nan, sol.p_R, sol.e_R),
    }
    out = {}
    for i, name in enumerate(("rho", "v", "p", "e")):
        f = const(states[6][i])
        for code in (4, 3, 2, 0):
            f = xp.where(region == code, xp.asarray(states[code][i], dtype=dt), f)
        f = xp.where(region == 1, fans["L"][i], f)
        f = xp.where(region == 5, fans["R"][i], f)
        out[name] = f
    out["region"] = region
    return out


# ---------------------------------------------------------------------------------------------
# The paper's models, Sod, Noh
# ---------------------------------------------------------------------------------------------

def paper_model(n: int, *, no_tension: bool | None = None) -> dict:
    """Keyword arguments of :func:`solve` for the paper's model n (Tables I–II), x0 = 0.

    The single source of Tables I–II is the scene files ``pecm_jax/scenes/model{n}.toml`` (what
    the solver runs); ``tests/test_exact.py`` checks them against the paper's printed tables.
    Both e and p of Table I are passed, so they are checked against the EOS. ``no_tension``
    overrides the files' floor (``no_tension = true`` for every material: the convention of
    ``docs/exact.md``, the same in runs and exact solutions).
    """
    if n not in (1, 2, 3, 4, 5):
        raise ValueError(f"paper models are 1..5, got {n!r}")
    from .scene import load_scene
    sc = load_scene(f"model{n}")
    args = {}
    for key, d, side in (("L", sc.left, "left"), ("R", sc.right, "right")):
        mat = d.material
        mat = Material(gamma=mat.gamma, c0sq=mat.c0sq, rho0=mat.rho0,
                       no_tension=mat.no_tension if no_tension is None else no_tension,
                       name=f"model{n}-{side}")
        args.update({f"mat_{key}": mat, f"rho_{key}": d.rho, f"u_{key}": d.v, f"p_{key}": d.p,
                     f"e_{key}": d.e})
    args["x0"] = sc.interface
    return args


def paper_models() -> dict:
    """{n: RiemannSolution} for the paper's five models."""
    return {n: solve(**paper_model(n)) for n in range(1, 6)}


def sod() -> RiemannSolution:
    """Sod: (1, 0, 1 | 0.125, 0, 0.1), ideal gas γ = 1.4."""
    g = Material(gamma=1.4, name="ideal-1.4")
    return solve(g, 1.0, 0.0, 1.0, g, 0.125, 0.0, 0.1)


def noh() -> RiemannSolution:
    """Planar Noh: ρ = 1, u = ±1 (colliding), p = 1e-6, γ = 5/3."""
    g = Material(gamma=5.0 / 3.0, name="ideal-5/3")
    return solve(g, 1.0, 1.0, 1e-6, g, 1.0, -1.0, 1e-6)


def summary_markdown(solutions: dict) -> str:
    """Markdown tables (star states; waves) for {label: RiemannSolution}."""
    stars = markdown(
        ([lab, f"{s.p_star:.8g}", f"{s.u_star:.8g}", f"{s.rho_star_L:.8g}", f"{s.rho_star_R:.8g}",
          f"{s.e_star_L:.8g}", f"{s.e_star_R:.8g}",
          f"yes: u_free = {s.u_free_L:.6g} / {s.u_free_R:.6g}" if s.vacuum else "no"]
         for lab, s in solutions.items()),
        ["case", "p* (Pa)", "u* (m/s)", "ρ*L", "ρ*R", "e*L (J/kg)", "e*R (J/kg)", "vacuum"],
        "lrrrrrrl")

    def wtxt(w):
        cav = ", cavitates" if w.cavitates else ""
        if w.kind == "rarefaction":
            return f"rarefaction {w.speed:.6g} / {w.tail_speed:.6g}{cav}"
        if w.kind == "vacuum":
            return f"vacuum {w.speed:.6g} … {w.tail_speed:.6g}"
        if w.kind == "none":
            return f"none (characteristic {w.speed:.6g})"
        return f"{w.kind} {w.speed:.6g}"

    waves = markdown(([lab] + [wtxt(w) for w in s.waves[:3]]
                      + [f"{s.min_speed():.6g} / {s.max_speed():.6g}"]
                      for lab, s in solutions.items()),
                     ["case", "left wave (head / tail speed)", "middle", "right wave (head / tail)",
                      "min / max speed"])
    return stars + "\n\n" + waves


def main(argv=None) -> int:
    """``python -m pecm_jax.exact [MODEL ...] [--extra]``: print star states and wave tables."""
    ap = argparse.ArgumentParser(prog="python -m pecm_jax.exact",
                                 description="Exact Riemann solutions of the paper's models")
    ap.add_argument("models", nargs="*", type=int, default=[1, 2, 3, 4, 5],
                    help="paper model numbers (default: all five)")
    ap.add_argument("--extra", action="store_true", help="also print Sod and planar Noh")
    ap.add_argument("--markdown", action="store_true",
                    help="print the summary tables of docs/exact.md instead")
    args = ap.parse_args(argv)
    if args.markdown:
        sols = {f"Model {n}": solve(**paper_model(n)) for n in args.models}
        if args.extra:
            sols.update({"Sod": sod(), "Noh": noh()})
        print(summary_markdown(sols))
        return 0
    blocks = []
    for n in args.models:
        blocks.append(f"=== Model {n} ===\n" + solve(**paper_model(n)).table())
    if args.extra:
        blocks.append("=== Sod ===\n" + sod().table())
        blocks.append("=== Noh (planar) ===\n" + noh().table())
    print("\n\n".join(blocks))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
