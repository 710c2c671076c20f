"""Smoothing kernels behind a small interface.

The paper does not name its kernel; the project uses the cubic B-spline (M4) with support 2h
(``shared/notes/interpretation.md``). A kernel is a small frozen class with a ``support`` (in units
of h) and two methods, the value W(r, h) and the derivative ∂W(r_ij, h)/∂x_i for r_ij = x_i − x_j,
both 1D. Add a kernel by subclassing :class:`Kernel` and registering it in ``KERNELS``.

In d = 1, 2, 3 dimensions a kernel is radial, W(**r**, h) = σ_d / h^d · f_d(q), q = |**r**|/h,
with ∫ W dV = 1 (:meth:`Kernel.w_nd`, :meth:`Kernel.w_dw_nd`: the value and the vector gradient
∇_i W(**r**_ij, h) = σ_d / h^(d+2) · (f_d'(q)/q) **r**_ij, zero at **r** = 0 and smooth there). The d = 1 form equals :meth:`Kernel.w` and :meth:`Kernel.dw`.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp

from .exceptions import InputError


__all__ = ["Kernel", "CubicSpline", "WendlandC2", "KERNELS", "get_kernel"]


def sum_components(a):
    """Σ_k a[..., k] over the trailing vector axis (length d ≤ 3), written out as d − 1 adds:
    XLA's CPU backend fuses these into the pair loop, where a reduction over the short axis
    runs as a separate, slower loop (docs/two_dimensions.md, "Cost in 2D"). The same sum, in
    the same order, as ``jnp.sum(a, axis=-1)``."""
    out = a[..., 0]
    for k in range(1, a.shape[-1]):
        out = out + a[..., k]
    return out


@dataclasses.dataclass(frozen=True)
class Kernel:
    """Abstract 1D kernel: ``support`` is the radius in units of h."""

    support: float = 2.0
    name: str = "abstract"

    def w(self, r, h):  # pragma: no cover - interface
        raise NotImplementedError

    def dw(self, r, h):  # pragma: no cover - interface
        raise NotImplementedError

    def w_dw(self, r, h):
        """(W, ∂W/∂x_i) together; subclasses may share work between the two."""
        return self.w(r, h), self.dw(r, h)

    # ----- d dimensions: a radial profile f_d(q) and its normalisation σ_d -----------------------

    def sigma(self, dim: int) -> float:  # pragma: no cover - interface
        """σ_d such that ∫ σ_d / h^d f_d(|r|/h) dV = 1 in ``dim`` dimensions."""
        raise NotImplementedError

    def profile(self, q, dim: int):  # pragma: no cover - interface
        """(f_d(q), f_d'(q)/q) for q = |r|/h ≥ 0; both zero for q ≥ ``support``. The second is
        smooth at q = 0 for the kernels here, so the gradient needs no division by |r|."""
        raise NotImplementedError

    def w_dw_nd(self, r, h):
        """(W, ∇_i W) for separation vectors ``r`` = x_i − x_j of shape (..., d) and smoothing
        lengths ``h`` of shape (...): W of shape (...), ∇_i W = σ_d / h^(d+2) · (f'(q)/q) r of
        shape (..., d). |r| is taken with the double-``where`` guard, so W, ∇W and their
        derivatives are finite at r = 0 (∇W = 0 there, its Jacobian σ_d f''(0) / h^(d+2) I)."""
        dim = _dim_of(r)
        r2 = sum_components(r * r)
        pos = r2 > 0.0
        dist = jnp.where(pos, jnp.sqrt(jnp.where(pos, r2, 1.0)), 0.0)
        inv_h = 1.0 / h
        f, g = self.profile(dist * inv_h, dim)
        norm = self.sigma(dim) * inv_h ** dim
        return norm * f, (norm * inv_h * inv_h * g)[..., None] * r

    def w_nd(self, r, h):
        """W(r, h) for separation vectors ``r`` of shape (..., d)."""
        return self.w_dw_nd(r, h)[0]


def _dim_of(r) -> int:
    dim = int(r.shape[-1])
    if dim not in (1, 2, 3):
        raise InputError(f"a kernel's separation vectors have d = 1, 2 or 3 components, "
                         f"got shape {tuple(r.shape)}")
    return dim


@dataclasses.dataclass(frozen=True)
class CubicSpline(Kernel):
    """Cubic B-spline (M4) in 1D, normalised to 1, support 2h.

    W(q) = 2/(3h) · {1 − 3/2 q² + 3/4 q³ (q < 1); 1/4 (2 − q)³ (1 ≤ q < 2); 0 (q ≥ 2)}, q = |r|/h.
    """

    support: float = 2.0
    name: str = "cubic_spline"

    def w(self, r, h):
        q = jnp.abs(r) / h
        inner = 1.0 - 1.5 * q**2 + 0.75 * q**3
        t = jnp.clip(2.0 - q, 0.0, None)
        outer = 0.25 * t**3
        return (2.0 / 3.0) / h * jnp.where(q < 1.0, inner, outer)

    def dw(self, r, h):
        """∂W(x_i − x_j, h)/∂x_i = W'(|r|) sign(r); zero at r = 0 and beyond 2h."""
        q = jnp.abs(r) / h
        inner = -3.0 * q + 2.25 * q**2
        t = jnp.clip(2.0 - q, 0.0, None)
        outer = -0.75 * t**2
        return (2.0 / 3.0) / (h * h) * jnp.where(q < 1.0, inner, outer) * jnp.sign(r)

    def w_dw(self, r, h):
        inv_h = 1.0 / h
        q = jnp.abs(r) * inv_h
        t = jnp.clip(2.0 - q, 0.0, None)
        near = q < 1.0
        qq = q * q
        f = jnp.where(near, 1.0 - 1.5 * qq + 0.75 * qq * q, 0.25 * t * t * t)
        df = jnp.where(near, -3.0 * q + 2.25 * qq, -0.75 * t * t)
        norm = (2.0 / 3.0) * inv_h
        return norm * f, norm * inv_h * df * jnp.sign(r)

    def sigma(self, dim: int) -> float:
        """2/3, 10/(7π), 1/π in d = 1, 2, 3 (Monaghan 1992, Price 2012)."""
        return {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]

    def profile(self, q, dim: int):
        """The same M4 profile in every d: f = 1 − 3/2 q² + 3/4 q³ (q < 1), 1/4 (2 − q)³;
        f'/q = −3 + 9/4 q (q < 1), −3/4 (2 − q)²/q."""
        t = jnp.clip(2.0 - q, 0.0, None)
        near = q < 1.0
        qq = q * q
        f = jnp.where(near, 1.0 - 1.5 * qq + 0.75 * qq * q, 0.25 * t * t * t)
        g = jnp.where(near, -3.0 + 2.25 * q, -0.75 * t * t / jnp.where(near, 1.0, q))
        return f, g


@dataclasses.dataclass(frozen=True)
class WendlandC2(Kernel):
    """Wendland C2 kernel in 1D, normalised to 1, support 2h (the same radius as the cubic
    spline, so the pair engine's 2h search serves both).

    W(q) = 5/(8h) · (1 − q/2)³ (1 + 3q/2) for q = |r|/h < 2, else 0; positive definite Fourier
    transform (no pairing instability), C2 at q = 0 and q = 2.
    """

    support: float = 2.0
    name: str = "wendland_c2"

    def w(self, r, h):
        q = jnp.abs(r) / h
        t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
        return 0.625 / h * t ** 3 * (1.0 + 1.5 * q)

    def dw(self, r, h):
        """∂W/∂x_i = W'(|r|) sign(r), W'(q) = 5/(8h²) · (−3q) (1 − q/2)²."""
        q = jnp.abs(r) / h
        t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
        return 0.625 / (h * h) * (-3.0 * q * t * t) * jnp.sign(r)

    def w_dw(self, r, h):
        inv_h = 1.0 / h
        q = jnp.abs(r) * inv_h
        t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
        tt = t * t
        norm = 0.625 * inv_h
        return norm * tt * t * (1.0 + 1.5 * q), norm * inv_h * (-3.0 * q * tt) * jnp.sign(r)

    def sigma(self, dim: int) -> float:
        """5/8, 7/(4π), 21/(16π) in d = 1, 2, 3 (Dehnen & Aly 2012, support 2h)."""
        return {1: 0.625, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]

    def profile(self, q, dim: int):
        """Wendland's C2 function of its dimension (positive definite in that d): in d = 1
        f = (1 − q/2)³ (1 + 3q/2); in d = 2, 3 f = (1 − q/2)⁴ (1 + 2q)."""
        t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
        tt = t * t
        if dim == 1:
            return tt * t * (1.0 + 1.5 * q), -3.0 * tt
        return tt * tt * (1.0 + 2.0 * q), -5.0 * tt * t


KERNELS = {"cubic_spline": CubicSpline(), "wendland_c2": WendlandC2()}


def get_kernel(name: str) -> Kernel:
    try:
        return KERNELS[name]
    except KeyError:
        raise InputError(f"unknown kernel {name!r}; known: {sorted(KERNELS)}") from None
