"""Pytree state: the clouds and the per-material parameter table."""

from __future__ import annotations

from typing import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .materials import EOS

__all__ = ["Clouds", "MaterialTable"]


class Clouds(eqx.Module):
    """A 1D cloud set. Every field has shape ``(N,)``.

    Dynamic (advanced in time): ``x`` position [m], ``v`` velocity [m/s], ``rho`` density
    [kg/m³], ``e`` specific internal energy [J/kg], ``h`` smoothing length [m].
    Fixed: ``m`` mass per unit cross-section [kg/m²], ``material`` index into the
    :class:`MaterialTable`, ``district`` index (0 left, 1 right), ``ghost`` (boundary clouds that
    keep the far-field state and move with it), ``active`` (False for padding clouds, which take
    no part in any sum; used to batch runs of different sizes).
    """

    x: Float[Array, " N"]
    v: Float[Array, " N"]
    rho: Float[Array, " N"]
    e: Float[Array, " N"]
    h: Float[Array, " N"]
    m: Float[Array, " N"]
    material: Int[Array, " N"]
    district: Int[Array, " N"]
    ghost: Bool[Array, " N"]
    active: Bool[Array, " N"]

    @property
    def n(self) -> int:
        return self.x.shape[-1]

    @property
    def b(self):
        """Cloud volume (length in 1D) b = m/ρ."""
        return self.m / self.rho

    @property
    def real(self):
        """Mask of clouds that are neither ghosts nor padding."""
        return self.active & ~self.ghost

    def astype(self, dtype) -> "Clouds":
        f = lambda a: jnp.asarray(a, dtype=dtype)
        return eqx.tree_at(lambda c: (c.x, c.v, c.rho, c.e, c.h, c.m), self,
                           (f(self.x), f(self.v), f(self.rho), f(self.e), f(self.h), f(self.m)))

    def pad_to(self, n: int) -> "Clouds":
        """Append inactive padding clouds (safe values: ρ = m = h = 1, far to the right)."""
        extra = n - self.n
        if extra < 0:
            raise ValueError(f"cannot pad {self.n} clouds down to {n}")
        if extra == 0:
            return self
        dt = self.x.dtype
        xmax = jnp.max(self.x) + 1.0
        pad_f = lambda a, val: jnp.concatenate([a, jnp.full((extra,), val, dtype=a.dtype)])
        return Clouds(
            x=jnp.concatenate([self.x, xmax + jnp.arange(1, extra + 1, dtype=dt)]),
            v=pad_f(self.v, 0.0), rho=pad_f(self.rho, 1.0), e=pad_f(self.e, 0.0),
            h=pad_f(self.h, 1.0), m=pad_f(self.m, 1.0),
            material=pad_f(self.material, 0), district=pad_f(self.district, 0),
            ghost=pad_f(self.ghost, False), active=pad_f(self.active, False))

    def to_numpy(self) -> dict:
        return {k: np.asarray(getattr(self, k)) for k in
                ("x", "v", "rho", "e", "h", "m", "material", "district", "ghost", "active")}


def _leaf_as(a, dtype):
    """Floating leaves to ``dtype``, bools stay bool (the no-tension flags)."""
    if isinstance(a, (bool, np.bool_)) or (hasattr(a, "dtype") and a.dtype == bool):
        return jnp.asarray(a, dtype=bool)
    return jnp.asarray(a, dtype=dtype)


class MaterialTable(eqx.Module):
    """The materials of a run: one :class:`~pecm_jax.materials.EOS` per row, indexed by the
    clouds' ``material`` index.

    A pytree: each row's parameters are array leaves of the run's dtype (its ``no_tension`` flag a
    bool leaf), each row's kind (its EOS class) is static, part of the tree structure. Usable under
    ``jit``/``vmap``/``grad``. The engine calls only the three methods below; they evaluate every
    kind present once on all clouds, with each cloud's own row's parameters gathered by its index,
    and select by kind (with one kind — e.g. the paper's family on both sides — that is exactly
    the former gather-and-evaluate arithmetic).

    - ``pressure_and_sound_speed(rho, e, material) -> (p, c)``
    - ``pressure(rho, e, material) -> p``
    - ``inadmissible(rho, e, material) -> bool mask`` (state outside its EOS's domain)
    """

    rows: tuple

    @classmethod
    def from_materials(cls, materials: Sequence[EOS], dtype=jnp.float64) -> "MaterialTable":
        for i, m in enumerate(materials):
            if not isinstance(m, EOS):
                raise TypeError(f"material row {i}: expected a pecm_jax.materials.EOS, got {m!r}")
        return cls(rows=tuple(jax.tree_util.tree_map(lambda a: _leaf_as(a, dtype), m)
                              for m in materials))

    def astype(self, dtype) -> "MaterialTable":
        return MaterialTable(rows=tuple(jax.tree_util.tree_map(lambda a: _leaf_as(a, dtype), m)
                                        for m in self.rows))

    @property
    def n_materials(self) -> int:
        return len(self.rows)

    @property
    def gamma(self):
        """Legacy accessor, shape (M,): γ of paper-family rows, NaN for other kinds."""
        return jnp.stack([jnp.asarray(getattr(m, "gamma", jnp.nan)) for m in self.rows])

    @property
    def no_tension(self):
        """Shape (M,): each row's no-tension flag."""
        return jnp.stack([jnp.asarray(m.no_tension) for m in self.rows])

    def _groups(self):
        groups = {}        # rows of one kind and equal static fields (name) share one evaluation
        for i, m in enumerate(self.rows):
            groups.setdefault(jax.tree_util.tree_structure(m), []).append(i)
        return list(groups.items())

    def _evaluate(self, fn, material, *arrays):
        """fn(eos_with_per_cloud_parameters, *arrays) for each kind, selected by kind."""
        groups = self._groups()
        out = None
        for cls, rows in groups:
            stacked = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[self.rows[i] for i in rows])
            if rows == list(range(len(self.rows))):
                idx = material
            else:
                lut = np.zeros(len(self.rows), np.int32)
                lut[rows] = np.arange(len(rows), dtype=np.int32)
                idx = jnp.asarray(lut)[material]
            per_cloud = jax.tree_util.tree_map(lambda a: a[idx], stacked)
            val = fn(per_cloud, *arrays)
            if len(groups) == 1:
                return val
            member = jnp.isin(material, jnp.asarray(rows, dtype=material.dtype))
            if out is None:
                out = val
            else:
                out = jax.tree_util.tree_map(lambda v, o: jnp.where(member, v, o), val, out)
        return out

    def pressure_and_sound_speed(self, rho, e, material):
        """(p, c) of every cloud: p floored where its material holds no tension, c from that
        pressure (kept real)."""
        def f(m, rho, e):
            p = m.pressure(rho, e)
            return p, m.sound_speed(rho, e, p)
        return self._evaluate(f, material, rho, e)

    def pressure(self, rho, e, material):
        return self._evaluate(lambda m, rho, e: m.pressure(rho, e), material, rho, e)

    def inadmissible(self, rho, e, material):
        """Mask of clouds whose state lies outside its EOS's domain (ideal gas: e < 0; other
        kinds: c² ≤ 0, or beyond a Hugoniot's singular compression)."""
        return self._evaluate(lambda m, rho, e: m.inadmissible(rho, e), material, rho, e)
