"""The exact solver's entry point: :func:`solve` checks the two states and takes the closed
form (:mod:`~pecm_jax.exact.closed_form`) or the general solver (:mod:`~pecm_jax.exact.general`)."""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InputError
from ..materials import EOS, check_state
from .closed_form import solve_closed
from .general import solve_general
from .solution import RiemannSolution

__all__ = ["solve"]


def _check_number(val, what):
    if isinstance(val, bool) or not isinstance(val, (int, float, np.floating, np.integer)):
        raise InputError(f"{what} must be a real number, got {val!r}")
    val = float(val)
    if not math.isfinite(val):
        raise InputError(f"{what} must be finite, got {val!r}")
    return val


def _prepare(mat, rho, u, p, e, where):
    if not isinstance(mat, EOS):
        raise InputError(f"{where}: material must be a pecm_jax.materials.EOS (e.g. Material), "
                         f"got {mat!r}")
    rho = _check_number(rho, f"{where}: density")
    if rho < 0.0:
        raise InputError(f"{where}: density must be >= 0 kg/m^3 (0 = initial vacuum), got {rho}")
    if p is None and e is None:
        raise InputError(f"{where}: give the pressure p (and optionally e)")
    if p is not None:
        p = _check_number(p, f"{where}: pressure")
        if p < 0.0:
            raise InputError(f"{where}: pressure must be >= 0 Pa (no tension), got {p}")
    if e is not None:
        e = _check_number(e, f"{where}: specific internal energy")
    if rho == 0.0:
        if p not in (None, 0.0):
            raise InputError(f"{where}: an initial vacuum (rho = 0) must have p = 0, got {p}")
        return 0.0, 0.0, 0.0, math.nan          # u ignored
    u = _check_number(u, f"{where}: velocity")
    if e is not None:
        e, p = check_state(mat, rho, e, p, where=where)
        if p < 0.0:
            raise InputError(f"{where}: pressure must be >= 0 Pa (no tension), got {p}")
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
        raise InputError(f"method must be 'auto', 'closed' or 'general', got {method!r}")
    if allow_tension not in (None, True, False):
        raise InputError(f"allow_tension must be None, True or False, got {allow_tension!r}")
    rL, uL, pL, eL = _prepare(mat_L, rho_L, u_L, p_L, e_L, "left state")
    rR, uR, pR, eR = _prepare(mat_R, rho_R, u_R, p_R, e_R, "right state")
    if rL == 0.0 and rR == 0.0:
        raise InputError("both sides are vacuum (rho = 0): nothing to solve")
    closed = mat_L.closed_form and mat_R.closed_form
    if method == "closed" and not closed:
        raise InputError(f"method='closed' needs stiffened-gas-type materials, got "
                         f"{mat_L.describe()} and {mat_R.describe()}")
    common = dict(mat_L=mat_L, rho_L=rL, u_L=uL, p_L=pL, mat_R=mat_R, rho_R=rR, u_R=uR, p_R=pR,
                  x0=x0, e_L=eL, e_R=eR)
    if method == "general" or not closed:
        return solve_general(common, mat_L, mat_R, allow_tension)
    return solve_closed(common, allow_tension)
