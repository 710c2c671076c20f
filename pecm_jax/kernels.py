"""Smoothing kernels behind a small interface.

The paper does not name its kernel; the project uses the cubic B-spline (M4) with support 2h
(``shared/notes/interpretation.md``). A kernel is a small frozen class with a ``support`` (in units
of h) and two methods, the value W(r, h) and the derivative ∂W(r_ij, h)/∂x_i for r_ij = x_i − x_j,
both 1D. Add a kernel by subclassing :class:`Kernel` and registering it in ``KERNELS``.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from .exceptions import InputError

__all__ = ["Kernel", "CubicSpline", "WendlandC2", "KERNELS", "get_kernel"]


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


KERNELS = {"cubic_spline": CubicSpline(), "wendland_c2": WendlandC2()}


def get_kernel(name: str) -> Kernel:
    try:
        return KERNELS[name]
    except KeyError:
        raise InputError(f"unknown kernel {name!r}; known: {sorted(KERNELS)}") from None
