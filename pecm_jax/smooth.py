"""A smooth scene with an exact solution: a weak right-running simple wave in an ideal gas.

Used to measure the order of accuracy on a continuous problem (the paper claims second order
there; see ``docs/order.md``). The scene is built from a uniform single-material setup
(:func:`pecm_jax.scene.build` of two equal districts on a fixed domain), whose real clouds are then
overwritten with the smooth profile.

The wave (ideal gas, γ, isentropic, background ρ0, v = 0, sound speed c0):

    c(x, 0) = c0 (1 + A exp(−(x − xc)²/w²)),   v = 2 (c − c0)/(γ − 1)     (Riemann invariant
    J⁻ = v − 2c/(γ − 1) = −2c0/(γ − 1) constant everywhere),
    ρ = ρ0 (c/c0)^{2/(γ−1)},  p = p0 (ρ/ρ0)^γ,  e = p/((γ − 1)ρ).

J⁺ = v + 2c/(γ − 1) is carried along the C⁺ characteristics dx/dt = v + c, which are straight
lines while they do not cross, so the exact solution at (x, t) is the initial state at the foot
ξ of its characteristic: ξ + λ(ξ) t = x with λ = v + c = c0 + (γ + 1)(c − c0)/(γ − 1)
(solved by Newton's method; F'(ξ) = 1 + λ'(ξ) t > 0 before the gradient catastrophe).
Characteristics first cross (a shock forms) at t_s = 1/max(−λ'(ξ)); :class:`SimpleWave` checks
t_end < t_s and defaults to t_end = t_s/2.

Cloud masses are m_i = ρ(x_i, 0) ΔX (so b_i = ΔX); ghosts keep the background state, which is
exact as long as the pulse stays clear of them (checked at construction).
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from .materials import Material
from .scene import District, Scene, SceneError, Setup, build
import equinox as eqx

__all__ = ["SimpleWave", "SMOOTH_SCENES", "get_smooth", "is_smooth"]


@dataclasses.dataclass(frozen=True)
class SimpleWave:
    """A Gaussian simple-wave pulse (see the module docstring). Units: m, s, kg."""

    name: str = "simple_wave"
    gamma: float = 1.4
    rho0: float = 1.0
    c0: float = 1.0
    amplitude: float = 0.02     # A: relative sound-speed bump
    width: float = 0.05         # w [m]
    centre: float = 0.0         # xc [m]
    domain: tuple = (-0.32, 0.6)
    t_end: float | None = None  # default: half the shock-formation time
    dx: float = 2e-3
    h0_over_dx: float = 1.5     # h0 = h0_over_dx · ΔX, as the scenes (Table III)

    def __post_init__(self):
        if not (self.gamma > 1.0 and self.rho0 > 0 and self.c0 > 0 and self.width > 0):
            raise SceneError(f"{self.name}: need gamma > 1, rho0 > 0, c0 > 0, width > 0")
        if not (0.0 < abs(self.amplitude) < 0.5):
            raise SceneError(f"{self.name}: amplitude must be in (0, 0.5) in magnitude, "
                             f"got {self.amplitude}")
        te = self.end_time
        if not 0.0 < te < self.shock_time:
            raise SceneError(f"{self.name}: t_end = {te:.4g} s must be in (0, t_shock = "
                             f"{self.shock_time:.4g} s): a shock would form")
        lo, hi = self.domain
        w6 = 6.0 * self.width   # exp(-36): the pulse tail is below 1e-15 there
        if self.centre - w6 < lo or self.centre + self.max_speed * te + w6 > hi:
            raise SceneError(f"{self.name}: the pulse must stay 6 widths clear of the ghosts: "
                             f"domain {self.domain} too small for t_end = {te:.4g} s")

    # ----- constants -------------------------------------------------------------------------
    @property
    def p0(self) -> float:
        return self.rho0 * self.c0**2 / self.gamma

    @property
    def k(self) -> float:
        """(γ + 1)/(γ − 1): λ − c0 = k (c − c0)."""
        return (self.gamma + 1.0) / (self.gamma - 1.0)

    @property
    def shock_time(self) -> float:
        """t_s = 1/max(−λ'(ξ)); for the Gaussian max|g'| = √(2/e)/w."""
        slope = self.k * self.c0 * abs(self.amplitude) * math.sqrt(2.0 / math.e) / self.width
        return 1.0 / slope

    @property
    def end_time(self) -> float:
        return self.t_end if self.t_end is not None else 0.5 * self.shock_time

    @property
    def max_speed(self) -> float:
        return self.c0 * (1.0 + self.k * max(self.amplitude, 0.0))

    @property
    def material(self) -> Material:
        return Material(gamma=self.gamma, name="ideal gas")

    # ----- the profile ------------------------------------------------------------------------
    def _c(self, xi, xp):
        return self.c0 * (1.0 + self.amplitude * xp.exp(-((xi - self.centre) / self.width) ** 2))

    def _state(self, c, xp):
        g = self.gamma
        rho = self.rho0 * (c / self.c0) ** (2.0 / (g - 1.0))
        p = self.p0 * (rho / self.rho0) ** g
        return {"rho": rho, "v": 2.0 * (c - self.c0) / (g - 1.0), "p": p,
                "e": p / ((g - 1.0) * rho)}

    def initial(self, x):
        """Fields at t = 0 (NumPy or JAX input)."""
        xp = jnp if not isinstance(x, np.ndarray) else np
        return self._state(self._c(xp.asarray(x), xp), xp)

    def sample(self, x, t, iterations: int = 30):
        """Exact fields ``{'rho','v','p','e'}`` at positions ``x`` and time ``t`` (jittable:
        a fixed number of Newton steps on ξ + λ(ξ) t = x)."""
        xp = np if isinstance(x, np.ndarray) and not hasattr(t, "aval") else jnp
        x = xp.asarray(x)
        t = xp.asarray(t, dtype=x.dtype)
        A, w, xc, c0, k = self.amplitude, self.width, self.centre, self.c0, self.k
        xi = x - c0 * t
        for _ in range(iterations):
            s = (xi - xc) / w
            g = xp.exp(-s * s)
            lam = c0 * (1.0 + k * A * g)
            dlam = c0 * k * A * g * (-2.0 * s / w)
            xi = xi - (xi + lam * t - x) / (1.0 + dlam * t)
        return self._state(self._c(xi, xp), xp)

    # ----- building -----------------------------------------------------------------------------
    def scene(self, dx: float | None = None) -> Scene:
        """The uniform background as a :class:`~pecm_jax.scene.Scene` (two equal districts)."""
        mat = self.material
        d = District.make(mat, self.rho0, 0.0, p=self.p0, name="gas")
        return Scene(name=self.name, left=d, right=d, t_end=self.end_time, dx=dx or self.dx,
                     h0_over_dx=self.h0_over_dx,
                     interface=0.5 * (self.domain[0] + self.domain[1]), domain=tuple(self.domain),
                     description=f"smooth simple wave, A = {self.amplitude}, w = {self.width} m",
                     source="pecm_jax.smooth")

    def build(self, method: str = "pecm", *, dx: float | None = None, n_c: int = 1,
              **kw) -> Setup:
        """:func:`pecm_jax.scene.build` of the background, then the real clouds get the pulse
        (ρ, v, e and m = ρ ΔX; h stays h0). ``n_c`` defaults to 1 (the linearly consistent
        correction, the natural choice for a smooth problem; on the initial uniform lattice it
        equals n_c = 0). ``docs/order.md`` has the measured orders and what limits them. ``kw`` as for :func:`~pecm_jax.scene.build`
        (``t_end`` may not be changed here: construct another :class:`SimpleWave`)."""
        if "t_end" in kw:
            raise SceneError("SimpleWave.build: set t_end on the SimpleWave, not per build")
        setup = build(self.scene(dx).replace(n_c=n_c), method, **kw)
        c = setup.clouds
        real = np.asarray(c.real)
        x = np.asarray(c.x, dtype=np.float64)
        f = self.initial(x)
        dxv = setup.scene.dx
        dtype = c.x.dtype
        sel = lambda new, old: jnp.asarray(np.where(real, new, np.asarray(old)), dtype)
        clouds = eqx.tree_at(lambda cl: (cl.v, cl.rho, cl.e, cl.m), c,
                             (sel(f["v"], c.v), sel(f["rho"], c.rho), sel(f["e"], c.e),
                              sel(f["rho"] * dxv, c.m)))
        # the exact solution rides along, for pecm_jax.order.exact_of
        return dataclasses.replace(setup, clouds=clouds, smooth=self)


SMOOTH_SCENES = {
    "simple_wave": SimpleWave(),
    # a weak (nearly acoustic) pulse: the steepening is 20x weaker, so the O(A²) lattice error
    # of the distorted cloud spacing stays below the discretisation error (docs/order.md)
    "acoustic_pulse": SimpleWave(name="acoustic_pulse", amplitude=1e-3, t_end=0.25),
}


def is_smooth(name) -> bool:
    return str(name) in SMOOTH_SCENES


def get_smooth(name) -> SimpleWave:
    try:
        return SMOOTH_SCENES[str(name)]
    except KeyError:
        raise SceneError(f"unknown smooth scene {name!r}; known: {sorted(SMOOTH_SCENES)}") from None
