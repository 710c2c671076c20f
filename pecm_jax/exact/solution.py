"""The exact solution's data (:class:`RiemannSolution`, :class:`Wave`), the solver's error, and
the root-finding helpers the closed-form and the general solver share."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..exceptions import InputError
from ..materials import Material
from .sampling import sample_xi

__all__ = ["Wave", "RiemannSolution", "ExactSolverError", "REGION_NAMES", "brentq",
           "bracket_at_the_states"]


def brentq(f, a, b, **kw):
    """``scipy.optimize.brentq``, imported on first use: a process that needs no exact
    solution does not import scipy (docs/performance.md, "Process phases")."""
    from scipy.optimize import brentq as _brentq
    return _brentq(f, a, b, **kw)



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
        return sample_xi(self, xi, dt, xp)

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



class ExactSolverError(InputError):
    """The exact solver cannot bracket a root; the message names the state and the branch."""


def bracket_at_the_states(G, p_min, sL, sR):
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

