"""Equations of state behind one interface: p = p_ref(ρ) + Γ(ρ) ρ (e − e_ref(ρ)).

Every EOS of the project has that Mie–Grüneisen form: a reference curve (p_ref, e_ref) in density
and a Grüneisen coefficient Γ(ρ). An EOS is a small final :class:`EOS` subclass (an equinox
Module: parameters are pytree leaves, Python floats in a scene and arrays of the run's dtype in a
:class:`~pecm_jax.state.MaterialTable`; the class itself — the kind of material — is static). A
subclass supplies only the reference curve and its derivatives:

- ``p_ref(rho)``, ``e_ref(rho)``, ``G(rho)`` = Γ(ρ)·ρ, and ``ref_derivatives(rho)`` =
  (dp_ref/dρ, de_ref/dρ, dG/dρ);
- the class attribute ``PARAMS`` (name → allowed range and unit, checked on construction);
- optionally ``rho_max`` (the upper end of the density domain), ``kinks`` (densities where the
  reference curve is not smooth; the exact solver integrates across them piece by piece) and
  ``pressure_scale`` (the scale a pressure mismatch is judged on).

The base class then gives p(ρ, e), c²(ρ, e, p), e(ρ, p), the admissible-state mask used by the
runtime diagnostics, the scalar admissibility check of a scene's initial state, and the
no-tension floor. All of it is elementwise and works on Python floats (NumPy, fast, for the exact
solver) and on JAX arrays (inside ``jit``/``vmap``/``grad``).

Sound speed. From p = p_ref + G (e − e_ref), G = Γρ:

    c² = ∂p/∂ρ|_e + (p/ρ²) ∂p/∂e|_ρ = p_ref' + G' (e − e_ref) − G e_ref' + Γ p / ρ,

evaluated with the pressure the solver uses (floored where the material holds no tension), and
kept real (c² below 1e-30 is clipped before the square root).

No-tension floor. ``no_tension`` is an explicit per-material choice: ``True`` floors the pressure
at 0 (p = max(p_EOS, 0)), and the exact solver then ends a rarefaction at p = 0 (cavitation, a free
surface); ``False`` uses the raw EOS pressure in the solver and lets the exact solution go into
tension (:mod:`pecm_jax.exact`). The same flag drives both, so runs and the exact solution they
are compared with follow one convention.

The implementations:

- :class:`Material` — the paper's family p = c0²(ρ − ρ0) + (γ − 1)ρe (Table II); an ideal gas when
  c0² ρ0 = 0 (:func:`ideal_gas`). Its arithmetic is kept exactly as before the interface existed,
  so shipped scenes give the same results bit for bit.
- :class:`StiffenedGas` — p = (γ − 1)ρe − γ p∞.
- :class:`MieGruneisen` — linear Us–up Hugoniot (ρ0, c0, s, Γ0), Γρ = Γ0ρ0; in expansion the
  reference curve is the linear p_ref = ρ0c0²η (η = 1 − ρ0/ρ), e_ref = ½c0²η² (see
  ``docs/materials.md``).
- :class:`JWL` — Jones–Wilkins–Lee detonation products (A, B, R1, R2, ω, ρ0).
- :class:`Tait` — Tait-equation water with a thermal term (the worked example of adding an EOS).

``EOS_KINDS`` maps the scene files' ``eos = "..."`` names to the classes.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .exceptions import InputError

__all__ = ["EOS", "EOSParameterError", "Material", "StiffenedGas", "MieGruneisen", "JWL", "Tait",
           "ideal_gas", "EOS_KINDS", "eos_from_params", "pressure", "sound_speed",
           "energy_from_pressure", "check_state"]

_TINY_C2 = 1e-30


class EOSParameterError(InputError):
    """An EOS parameter out of its allowed range; ``key`` names the parameter."""

    def __init__(self, msg: str, key: str = ""):
        super().__init__(msg)
        self.key = key


def _xp(*args):
    """jax.numpy if any argument is a JAX array (or tracer), else NumPy."""
    return jnp if any(isinstance(a, jax.Array) for a in args) else np


def _unit_text(unit: str) -> str:
    return "dimensionless" if unit == "1" else f"in {unit}"


def _is_scalar(*args) -> bool:
    return all(isinstance(a, (int, float, np.floating, np.integer)) and not isinstance(a, bool)
               for a in args)


class EOS(eqx.Module):
    """Abstract EOS of the form p = p_ref(ρ) + G(ρ)(e − e_ref(ρ)), G = Γρ.

    Subclasses are final, declare their parameters as fields (leaves) with their ranges in
    ``PARAMS`` = {name: (lower bound, strict, unit, meaning)} and implement ``p_ref``, ``e_ref``,
    ``G`` and ``ref_derivatives``. ``no_tension`` (leaf, bool) and ``name`` (static) are common to
    all. Densities in kg/m³, pressures in Pa, specific energies in J/kg.
    """

    PARAMS: ClassVar[dict] = {}
    KIND: ClassVar[str] = "abstract"
    closed_form: ClassVar[bool] = False     # the exact solver has a closed form (stiffened gas)

    # --- construction checks ----------------------------------------------------------------
    def _validate(self):
        label = f"{type(self).__name__} {getattr(self, 'name', '')!r}"
        for key, (lo, strict, unit, meaning) in self.PARAMS.items():
            val = getattr(self, key)
            if isinstance(val, jax.Array) or isinstance(val, np.ndarray):
                continue                       # an array table (already checked as floats)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating,
                                                             np.integer)) \
                    or not math.isfinite(float(val)):
                raise EOSParameterError(f"{label}: {key} must be a finite number ({meaning}, "
                                        f"{_unit_text(unit)}), got {val!r}", key)
            val = float(val)
            object.__setattr__(self, key, val)
            if lo is not None and (val <= lo if strict else val < lo):
                raise EOSParameterError(
                    f"{label}: {key} must be {'>' if strict else '>='} {lo:g} ({meaning}, "
                    f"{_unit_text(unit)}), got {val:g}", key)
        self._validate_extra(label)

    def _validate_extra(self, label):
        pass

    # --- what a subclass supplies -----------------------------------------------------------
    def p_ref(self, rho):  # pragma: no cover - interface
        raise NotImplementedError

    def e_ref(self, rho):  # pragma: no cover - interface
        raise NotImplementedError

    def G(self, rho):  # pragma: no cover - interface
        """Γ(ρ)·ρ (∂p/∂e at constant ρ), > 0."""
        raise NotImplementedError

    def ref_derivatives(self, rho):  # pragma: no cover - interface
        """(dp_ref/dρ, de_ref/dρ, dG/dρ)."""
        raise NotImplementedError

    @property
    def rho_max(self) -> float:
        """Upper end of the density domain (kg/m³); inf if none."""
        return math.inf

    @property
    def kinks(self) -> tuple:
        """Densities where the reference curve is not smooth (piece boundaries)."""
        return ()

    @property
    def pressure_scale(self) -> float:
        """A pressure scale of the material (Pa), for judging mismatches near p = 0."""
        return 0.0

    def describe(self) -> str:
        """'kind(param=value, ...)' for tables."""
        vals = ", ".join(f"{k}={float(getattr(self, k)):g}" for k in self.PARAMS)
        return f"{self.KIND}({vals}, no_tension={bool(self.no_tension)})"

    def to_dict(self) -> dict:
        d = {"eos": self.KIND, **{k: float(getattr(self, k)) for k in self.PARAMS},
             "no_tension": bool(self.no_tension)}
        if self.name:
            d["name"] = self.name
        return d

    # --- the interface (elementwise; floats or arrays) --------------------------------------
    def pressure_raw(self, rho, e):
        """p(ρ, e) without the floor."""
        return self.p_ref(rho) + self.G(rho) * (e - self.e_ref(rho))

    def pressure(self, rho, e):
        """p(ρ, e), floored at 0 where the material holds no tension."""
        return self._floor(self.pressure_raw(rho, e))

    def _floor(self, p):
        if _is_scalar(p) and isinstance(self.no_tension, (bool, np.bool_)):
            p = float(p)
            return max(p, 0.0) if self.no_tension else p
        xp = _xp(p, self.no_tension)
        return xp.where(self.no_tension, xp.maximum(p, 0.0), p)

    def energy(self, rho, p):
        """e(ρ, p): the inverse of the unfloored EOS."""
        return self.e_ref(rho) + (p - self.p_ref(rho)) / self.G(rho)

    def sound_speed_sq(self, rho, e, p):
        """c² = p_ref' + G'(e − e_ref) − G e_ref' + (G/ρ) p/ρ at the pressure ``p`` in use."""
        dp, de, dG = self.ref_derivatives(rho)
        g = self.G(rho)
        return dp + dG * (e - self.e_ref(rho)) - g * de + g * p / (rho * rho)

    def sound_speed(self, rho, e, p):
        """c, kept real: c² below 1e-30 is clipped (a safe sqrt; NaN-free gradients)."""
        c2 = self.sound_speed_sq(rho, e, p)
        xp = _xp(c2)
        tiny = xp.asarray(_TINY_C2, dtype=xp.asarray(c2).dtype)
        return xp.sqrt(xp.where(c2 > tiny, c2, tiny))

    def inadmissible(self, rho, e):
        """Mask of states outside the EOS's domain (the runtime diagnostics' E_NEG code):
        c² ≤ 0 at the pressure in use, or ρ ≥ ``rho_max``. NaNs are the NONFINITE code's job."""
        p = self.pressure(rho, e)
        return ~(self.sound_speed_sq(rho, e, p) > 0.0)

    # --- scalar helpers for scenes and the exact solver ---------------------------------------
    def p(self, rho: float, e: float) -> float:
        """Scalar p(ρ, e) with the floor."""
        return float(self.pressure(float(rho), float(e)))

    def e(self, rho: float, p: float) -> float:
        """Scalar e(ρ, p) (unfloored inverse)."""
        return float(self.energy(float(rho), float(p)))

    def c(self, rho: float, p: float) -> float:
        """Scalar sound speed at (ρ, p)."""
        rho, p = float(rho), float(p)
        return math.sqrt(max(float(self.sound_speed_sq(rho, self.e(rho, p), p)), 0.0))

    def check_state(self, rho, e, p, *, where: str, rtol: float = 1e-6) -> tuple[float, float]:
        """Validate an initial (ρ, e, p) of this material; return (e, p), the missing one filled.

        Raises ``ValueError`` naming ``where`` and the key, the allowed range and the unit, when
        ρ is outside (0, rho_max), a value is not finite, both e and p are missing, a given p
        disagrees with EOS(ρ, e) by more than ``rtol`` (relative to the scale of the EOS terms),
        the EOS pressure is negative (no initial state holds tension — for a no-tension material
        it would be floored silently), or c² < 0.
        """
        if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not math.isfinite(rho):
            raise InputError(f"{where}: density must be a finite number (rho, kg/m^3), got {rho!r}")
        if rho <= 0.0:
            raise InputError(f"{where}: density must be > 0 kg/m^3 (rho), got {rho}")
        if rho >= self.rho_max:
            raise InputError(f"{where}: density rho = {rho:g} kg/m^3 is outside the domain of "
                             f"{self.describe()}: it must be < {self.rho_max:.6g} kg/m^3")
        for key, val, unit in (("e", e, "J/kg"), ("p", p, "Pa")):
            if val is not None and (isinstance(val, bool) or not isinstance(val, (int, float))
                                    or not math.isfinite(val)):
                raise InputError(f"{where}: {key} must be a finite number, got {val!r} ({unit})")
        if e is None and p is None:
            raise InputError(f"{where}: give the specific internal energy e (J/kg) or the "
                             "pressure p (Pa)")
        if e is None:
            if p < 0.0:
                raise InputError(f"{where}: pressure must be >= 0 Pa (p), got {p}")
            e = self.e(rho, p)
        p_eos = float(self.pressure_raw(rho, e))
        if p is None:
            p = p_eos
        scale = self._mismatch_scale(rho, e, p)
        if abs(p - p_eos) > rtol * scale:
            raise InputError(
                f"{where}: pressure p = {p:.6e} Pa disagrees with EOS(rho={rho:.6e}, e={e:.6e}) = "
                f"{p_eos:.6e} Pa (relative difference {abs(p - p_eos) / scale:.2e} > {rtol:.0e}); "
                f"give consistent values, or give only one of e and p")
        if p_eos < 0.0:
            kind = ("a no-tension material cannot start in tension (its pressure would be "
                    "floored at 0)" if self.no_tension else "the initial state must hold no "
                    "tension")
            raise InputError(f"{where}: EOS pressure {p_eos:.6e} Pa is negative; {kind}: "
                             "allowed p >= 0 Pa")
        c2 = float(self.sound_speed_sq(rho, e, float(self.pressure(rho, e))))
        if not c2 >= 0.0:           # c² = 0 is a cold gas at p = 0: allowed, as before
            raise InputError(f"{where}: the state (rho={rho:g} kg/m^3, e={e:g} J/kg) is outside "
                             f"the domain of {self.describe()}: c^2 = {c2:.3e} m^2/s^2, must be "
                             ">= 0")
        return float(e), float(p)

    def _mismatch_scale(self, rho, e, p):
        g = float(self.G(rho))
        return max(abs(p), abs(float(self.p_ref(rho))), abs(g * (e - float(self.e_ref(rho)))),
                   abs(g * e), self.pressure_scale, 1e-300)


# ---------------------------------------------------------------------------------------------
# The paper's family (and the ideal gas)
# ---------------------------------------------------------------------------------------------

class Material(EOS):
    """The paper's family p = c0²(ρ − ρ0) + (γ − 1)ρe (Table II); in the interface's form
    p_ref = c0²(ρ − ρ0), e_ref = 0, G = (γ − 1)ρ.

    **Arguments:**

    - ``gamma``: γ > 1.
    - ``c0sq``: c0² ≥ 0 in m²/s² (0 for an ideal gas).
    - ``rho0``: ρ0 ≥ 0 in kg/m³ (0 for an ideal gas).
    - ``no_tension``: floor the pressure at 0 (cavitation); the exact solution uses the same rule.
    - ``name``: a label for tables and figures.

    It is a stiffened gas with γ p∞ = c0² ρ0 and shifted energy e_sg = e + c0²/(γ − 1), which is
    the closed form the exact solver uses. Its arithmetic (pressure, sound speed) is written
    exactly as the solver had it before the EOS interface, so results are unchanged bit for bit.
    Hashable, so it may sit in static configuration.
    """

    gamma: float
    c0sq: float = 0.0
    rho0: float = 0.0
    no_tension: bool = False
    name: str = eqx.field(static=True, default="")

    PARAMS: ClassVar[dict] = {"gamma": (1.0, True, "1", "ratio of specific heats"),
                              "c0sq": (0.0, False, "m^2/s^2", "c0^2"),
                              "rho0": (0.0, False, "kg/m^3", "reference density")}
    KIND: ClassVar[str] = "paper"
    closed_form: ClassVar[bool] = True

    def __post_init__(self):
        for key in ("gamma", "c0sq", "rho0"):
            val = getattr(self, key)
            if isinstance(val, (jax.Array, np.ndarray)):
                return
            if isinstance(val, bool) or not isinstance(val, (int, float)) \
                    or not math.isfinite(val):
                raise EOSParameterError(f"Material {self.name!r}: {key} must be a finite number, "
                                        f"got {val!r}", key)
        self._validate()

    @property
    def is_ideal(self) -> bool:
        return self.c0sq == 0.0 or self.rho0 == 0.0

    @property
    def p_inf(self) -> float:
        """Stiffened-gas constant p∞ = c0² ρ0 / γ."""
        return self.c0sq * self.rho0 / self.gamma

    @property
    def e_shift(self) -> float:
        """e_sg − e = c0²/(γ − 1): the shift between this EOS's e and the stiffened-gas energy."""
        return self.c0sq / (self.gamma - 1.0)

    @property
    def pressure_scale(self) -> float:
        return self.c0sq * self.rho0

    def describe(self) -> str:
        return f"paper(gamma={self.gamma:g}, c0^2={self.c0sq:g}, rho0={self.rho0:g})"

    def p_ref(self, rho):
        return self.c0sq * (rho - self.rho0)

    def e_ref(self, rho):
        return 0.0 * rho

    def G(self, rho):
        return (self.gamma - 1.0) * rho

    def ref_derivatives(self, rho):
        return self.c0sq + 0.0 * rho, 0.0 * rho, self.gamma - 1.0 + 0.0 * rho

    # the solver's arithmetic, exactly as before the interface (bit for bit)
    def pressure_raw(self, rho, e):
        return self.c0sq * (rho - self.rho0) + (self.gamma - 1.0) * rho * e

    def energy(self, rho, p):
        return (p - self.c0sq * (rho - self.rho0)) / ((self.gamma - 1.0) * rho)

    def sound_speed_sq(self, rho, e, p):
        return self.c0sq + (self.gamma - 1.0) * (e + p / rho)

    def inadmissible(self, rho, e):
        """Exactly the solver's former check: an ideal gas (c0²ρ0 = 0) with e < 0."""
        return (self.c0sq * self.rho0 == 0.0) & (e < 0.0)

    def c(self, rho: float, p: float) -> float:
        return math.sqrt(max((self.gamma * p + self.c0sq * self.rho0) / rho, 0.0))

    def _mismatch_scale(self, rho, e, p):
        return max(abs(p), self.c0sq * self.rho0, abs((self.gamma - 1.0) * rho * e), 1e-300)


def ideal_gas(gamma: float, *, no_tension: bool = False, name: str = "") -> Material:
    """The ideal gas p = (γ − 1)ρe: the paper's family with c0² = ρ0 = 0."""
    return Material(gamma=gamma, no_tension=no_tension, name=name)


class StiffenedGas(EOS):
    """Stiffened gas p = (γ − 1)ρe − γ p∞ (p_ref = −γp∞, e_ref = 0, G = (γ − 1)ρ).

    The paper's family is this with p∞ = c0²ρ0/γ and e shifted by c0²/(γ − 1); the exact solver
    uses the same closed form for both.
    """

    gamma: float
    p_inf: float = 0.0
    no_tension: bool = False
    name: str = eqx.field(static=True, default="")

    PARAMS: ClassVar[dict] = {"gamma": (1.0, True, "1", "ratio of specific heats"),
                              "p_inf": (0.0, False, "Pa", "stiffening pressure")}
    KIND: ClassVar[str] = "stiffened_gas"
    closed_form: ClassVar[bool] = True

    def __post_init__(self):
        self._validate()

    @property
    def e_shift(self) -> float:
        return 0.0

    @property
    def pressure_scale(self) -> float:
        return self.gamma * self.p_inf

    def p_ref(self, rho):
        return -self.gamma * self.p_inf + 0.0 * rho

    def e_ref(self, rho):
        return 0.0 * rho

    def G(self, rho):
        return (self.gamma - 1.0) * rho

    def ref_derivatives(self, rho):
        return 0.0 * rho, 0.0 * rho, self.gamma - 1.0 + 0.0 * rho


# ---------------------------------------------------------------------------------------------
# Mie–Grüneisen with a linear Us–up Hugoniot
# ---------------------------------------------------------------------------------------------

class MieGruneisen(EOS):
    """Mie–Grüneisen EOS referenced to the principal Hugoniot of a linear Us = c0 + s·up fit.

    With η = 1 − ρ0/ρ and Γρ = Γ0ρ0 (constant):

    - compression (η ≥ 0): p_ref = ρ0c0²η/(1 − sη)², e_ref = p_ref η/(2ρ0) (the Hugoniot from
      ρ0, p = e = 0, so a shock from that state has Us = c0 + s·up exactly);
    - expansion (η < 0), the usual treatment: the s-terms are dropped, p_ref = ρ0c0²η (linear in
      η), e_ref = ½c0²η². p_ref, e_ref, de_ref/dρ and c² are continuous at ρ0; dp_ref/dρ too;
      only the second derivative jumps (``kinks`` = (ρ0,)).

    Domain: ρ < ρ_max = ρ0 s/(s − 1) (where the Hugoniot pressure diverges; none if s ≤ 1).

    **Arguments:** ``rho0`` (kg/m³, > 0), ``c0`` (m/s, > 0), ``s`` (> 0), ``gamma0`` (Γ0, > 0),
    ``no_tension``, ``name``.
    """

    rho0: float
    c0: float
    s: float
    gamma0: float
    no_tension: bool = True
    name: str = eqx.field(static=True, default="")

    PARAMS: ClassVar[dict] = {"rho0": (0.0, True, "kg/m^3", "reference density"),
                              "c0": (0.0, True, "m/s", "bulk sound speed (Us intercept)"),
                              "s": (0.0, True, "1", "Us-up slope"),
                              "gamma0": (0.0, True, "1", "Grueneisen coefficient")}
    KIND: ClassVar[str] = "mie_gruneisen"

    def __post_init__(self):
        self._validate()

    @property
    def rho_max(self) -> float:
        return self.rho0 * self.s / (self.s - 1.0) if self.s > 1.0 else math.inf

    def inadmissible(self, rho, e):
        """c² ≤ 0, or ρ at or beyond the Hugoniot's singular compression ρ0 s/(s − 1)."""
        xp = _xp(rho, self.s)
        beyond = (self.s > 1.0) & (rho * (self.s - 1.0) >= self.rho0 * self.s)
        p = self.pressure(rho, e)
        return beyond | ~(self.sound_speed_sq(rho, e, p) > 0.0) | xp.zeros_like(rho, bool)

    @property
    def kinks(self) -> tuple:
        return (float(self.rho0),)

    @property
    def pressure_scale(self) -> float:
        return self.rho0 * self.c0 ** 2

    def _eta(self, rho):
        return 1.0 - self.rho0 / rho

    def p_ref(self, rho):
        xp = _xp(rho, self.rho0)
        eta = self._eta(rho)
        k = self.rho0 * self.c0 * self.c0
        comp = k * eta / (1.0 - self.s * xp.maximum(eta, 0.0)) ** 2
        return xp.where(eta >= 0.0, comp, k * eta)

    def e_ref(self, rho):
        return self.p_ref(rho) * self._eta(rho) / (2.0 * self.rho0)

    def G(self, rho):
        return self.gamma0 * self.rho0 + 0.0 * rho

    def ref_derivatives(self, rho):
        xp = _xp(rho, self.rho0)
        eta = self._eta(rho)
        k = self.rho0 * self.c0 * self.c0
        se = self.s * xp.maximum(eta, 0.0)
        dp_deta = xp.where(eta >= 0.0, k * (1.0 + se) / (1.0 - se) ** 3, k)
        deta = self.rho0 / (rho * rho)
        pr = self.p_ref(rho)
        de_deta = (dp_deta * eta + pr) / (2.0 * self.rho0)
        return dp_deta * deta, de_deta * deta, 0.0 * rho

    def hugoniot(self, up):
        """(ρ, p, Us) on the principal Hugoniot at particle velocity ``up`` (from ρ0, p = 0)."""
        us = self.c0 + self.s * up
        return self.rho0 * us / (us - up), self.rho0 * us * up, us


# ---------------------------------------------------------------------------------------------
# JWL
# ---------------------------------------------------------------------------------------------

class JWL(EOS):
    """Jones–Wilkins–Lee EOS of detonation products, V = ρ0/ρ:

        p = A (1 − ω/(R1 V)) exp(−R1 V) + B (1 − ω/(R2 V)) exp(−R2 V) + ω ρ e,

    i.e. p_ref = the two exponential terms, e_ref = 0, Γ = ω (G = ωρ). (The common form
    ω E/V with E = ρ0 e per unit initial volume is the same last term.) Every isentrope is
    p = A e^(−R1V) + B e^(−R2V) + C V^(−(1+ω)), which the tests use as an independent check.

    **Arguments:** ``A``, ``B`` (Pa, > 0), ``R1`` > ``R2`` > 0, ``omega`` (> 0), ``rho0``
    (kg/m³, > 0, the unreacted explosive's density), ``no_tension``, ``name``.
    """

    A: float
    B: float
    R1: float
    R2: float
    omega: float
    rho0: float
    no_tension: bool = False
    name: str = eqx.field(static=True, default="")

    PARAMS: ClassVar[dict] = {"A": (0.0, True, "Pa", "first exponential coefficient"),
                              "B": (0.0, True, "Pa", "second exponential coefficient"),
                              "R1": (0.0, True, "1", "first decay constant"),
                              "R2": (0.0, True, "1", "second decay constant"),
                              "omega": (0.0, True, "1", "Grueneisen coefficient omega"),
                              "rho0": (0.0, True, "kg/m^3", "density of the unreacted explosive")}
    KIND: ClassVar[str] = "jwl"

    def __post_init__(self):
        self._validate()

    def _validate_extra(self, label):
        if not self.R1 > self.R2:
            raise EOSParameterError(f"{label}: R1 must be > R2 (dimensionless), got R1 = "
                                    f"{self.R1:g}, R2 = {self.R2:g}", "R1")

    @property
    def pressure_scale(self) -> float:
        return self.B

    def p_ref(self, rho):
        xp = _xp(rho, self.A)
        v = self.rho0 / rho
        return (self.A * (1.0 - self.omega / (self.R1 * v)) * xp.exp(-self.R1 * v)
                + self.B * (1.0 - self.omega / (self.R2 * v)) * xp.exp(-self.R2 * v))

    def e_ref(self, rho):
        return 0.0 * rho

    def G(self, rho):
        return self.omega * rho

    def ref_derivatives(self, rho):
        xp = _xp(rho, self.A)
        v = self.rho0 / rho
        w = self.omega
        d1 = self.A * xp.exp(-self.R1 * v) * (w / (self.R1 * v * v) - self.R1 + w / v)
        d2 = self.B * xp.exp(-self.R2 * v) * (w / (self.R2 * v * v) - self.R2 + w / v)
        return (d1 + d2) * (-v / rho), 0.0 * rho, w + 0.0 * rho


# ---------------------------------------------------------------------------------------------
# Tait water (the worked example: a fourth EOS is this one class and its tests)
# ---------------------------------------------------------------------------------------------

class Tait(EOS):
    """Tait-equation liquid with a thermal term: the cold curve is the Tait isentrope

        p_ref = p0 + B ((ρ/ρ0)^n − 1),   e_ref = ∫_ρ0^ρ p_ref/r² dr
              = (p0 − B)(1/ρ0 − 1/ρ) + B/(ρ0 (n − 1)) ((ρ/ρ0)^(n−1) − 1),

    and G = Γ0 ρ. States with e = e_ref(ρ) follow the barotropic Tait law exactly (their sound
    speed is c² = nB(ρ/ρ0)^(n−1)/ρ0); Γ0 > 0 only makes e(ρ, p) invertible and adds a weak
    thermal pressure off that curve.

    **Arguments:** ``rho0`` (kg/m³, > 0), ``B`` (Pa, > 0), ``n`` (> 1), ``gamma0`` (> 0), ``p0``
    (Pa, ≥ 0, the pressure at ρ0 on the cold curve), ``no_tension``, ``name``.
    """

    rho0: float
    B: float
    n: float
    gamma0: float
    p0: float = 0.0
    no_tension: bool = True
    name: str = eqx.field(static=True, default="")

    PARAMS: ClassVar[dict] = {"rho0": (0.0, True, "kg/m^3", "reference density"),
                              "B": (0.0, True, "Pa", "Tait pressure constant"),
                              "n": (1.0, True, "1", "Tait exponent"),
                              "gamma0": (0.0, True, "1", "Grueneisen coefficient"),
                              "p0": (0.0, False, "Pa", "pressure at rho0 on the cold curve")}
    KIND: ClassVar[str] = "tait"

    def __post_init__(self):
        self._validate()

    @property
    def pressure_scale(self) -> float:
        return self.B

    def p_ref(self, rho):
        return self.p0 + self.B * ((rho / self.rho0) ** self.n - 1.0)

    def e_ref(self, rho):
        return ((self.p0 - self.B) * (1.0 / self.rho0 - 1.0 / rho)
                + self.B / (self.rho0 * (self.n - 1.0)) * ((rho / self.rho0) ** (self.n - 1.0)
                                                           - 1.0))

    def G(self, rho):
        return self.gamma0 * rho

    def ref_derivatives(self, rho):
        dp = self.B * self.n * (rho / self.rho0) ** (self.n - 1.0) / self.rho0
        return dp, self.p_ref(rho) / (rho * rho), self.gamma0 + 0.0 * rho


# ---------------------------------------------------------------------------------------------
# Registry and the former module-level functions
# ---------------------------------------------------------------------------------------------

EOS_KINDS = {"paper": Material, "ideal_gas": Material, "stiffened_gas": StiffenedGas,
             "mie_gruneisen": MieGruneisen, "jwl": JWL, "tait": Tait}


def eos_from_params(kind: str, params: dict, *, no_tension: bool, name: str = "") -> EOS:
    """Build the EOS named ``kind`` (a key of ``EOS_KINDS``) from a dict of SI parameters.

    Raises ``EOSParameterError`` (``.key`` = the parameter) for unknown or missing parameters and
    values out of range; ``ValueError`` for an unknown kind.
    """
    if kind not in EOS_KINDS:
        raise InputError(f"unknown eos {kind!r}; known: {sorted(EOS_KINDS)}")
    cls = EOS_KINDS[kind]
    allowed = set(cls.PARAMS) if kind != "ideal_gas" else {"gamma"}
    extra = set(params) - allowed
    if extra:
        raise EOSParameterError(f"eos {kind!r}: unknown parameter(s) {sorted(extra)}; allowed: "
                                f"{sorted(allowed)}", sorted(extra)[0])
    required = [k for k in sorted(allowed) if k not in params
                and cls.__dataclass_fields__[k].default is dataclasses.MISSING]
    if required:
        k = required[0]
        lo, strict, unit, meaning = cls.PARAMS[k]
        raise EOSParameterError(f"eos {kind!r}: parameter {k} ({meaning}, {_unit_text(unit)}) "
                                "missing", k)
    return cls(**params, no_tension=no_tension, name=name)


def pressure(rho, e, c0sq, rho0, gamma, no_tension):
    """The paper family's p(ρ, e) on arrays of parameters, floored where ``no_tension``."""
    p = c0sq * (rho - rho0) + (gamma - 1.0) * rho * e
    return jnp.where(no_tension, jnp.maximum(p, 0.0), p)


def sound_speed(rho, e, p, c0sq, gamma):
    """The paper family's c = sqrt(c0² + (γ − 1)(e + p/ρ)), kept real (safe sqrt)."""
    c2 = c0sq + (gamma - 1.0) * (e + p / rho)
    tiny = jnp.asarray(_TINY_C2, dtype=c2.dtype)
    safe = jnp.where(c2 > tiny, c2, tiny)
    return jnp.sqrt(safe)


def energy_from_pressure(mat: EOS, rho: float, p: float) -> float:
    """Inverse EOS: e such that p(ρ, e) = p (unfloored)."""
    return mat.e(rho, p)


def check_state(mat: EOS, rho: float, e: float | None, p: float | None, *, where: str,
                rtol: float = 1e-6) -> tuple[float, float]:
    """Validate a (ρ, e, p) triple for ``mat``; see :meth:`EOS.check_state`."""
    return mat.check_state(rho, e, p, where=where, rtol=rtol)
