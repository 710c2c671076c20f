"""Fixed-radius neighbour pairs as padded ``(N, K)`` arrays with a mask.

In 1D the neighbours of cloud i within its support 2h_i lie, in order of position, in a window of
``K = 2 k_half + 1`` sorted slots around it (the cloud itself in the middle). :func:`find_pairs`
(jittable; ``k_half`` static capacity chosen outside jit, see :func:`capacity_for`) sorts the
clouds — a cheap check skips the sort while they are still in order, which in a Lagrangian 1D run
is almost always — and works in that *sorted frame*: the partner of slot s in column k is slot
s + k − k_half, so a partner quantity is a shifted slice of the sorted array, not a
random-access gather (see :func:`column`). :attr:`Pairs.idx` gives the same pairs as cloud indices in cloud order.

Overflow: the first slot *outside* the window on each side is checked too; if that cloud is still
inside 2h_i, pairs would be lost, so ``overflow`` is raised (with the first offending cloud) and
the driver reallocates and reruns — pairs are never dropped silently. Padded slots are masked and
hold edge values (safe: finite, positive densities).
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Int

__all__ = ["Pairs", "find_pairs", "capacity_for", "sort_order", "padded", "column", "materialise",
           "cotangent_barrier"]


def padded(a, k: int):
    """``a`` with ``k`` edge values appended at both ends (partner columns are slices of it)."""
    return jnp.pad(a, (k, k), mode="edge")


def column(a_padded, k: int, o, n: int):
    """Partner values ``a[s + o]`` of every sorted slot s, from ``padded(a, k)``. For a Python
    int ``o`` this is a static contiguous slice, which XLA fuses into its consumers (unlike a
    gather or a stacked copy); a traced ``o`` (the vmapped path) gives a dynamic slice."""
    if isinstance(o, int):
        if jnp.issubdtype(a_padded.dtype, jnp.inexact):
            return _static_column(a_padded, k, o, n)
        return a_padded[k + o: k + o + n]
    return jax.lax.dynamic_slice_in_dim(a_padded, k + o, n)


def materialise(t, a):
    """``t``, computed into a buffer of its own; linear in ``t`` (so it transposes to itself),
    with its predicate taken from the primal ``a``. XLA does not fuse across a conditional, so
    the producer of ``t`` is not copied into (and recomputed by) each of its consumers; an
    ``optimization_barrier`` does not do this on the CPU (it is expanded before fusion). The
    predicate is false only where a[0] is NaN, and that branch keeps the NaN."""
    return jax.lax.cond(a[0] == a[0], lambda u: u, lambda u: u * jnp.nan, t)


@jax.custom_jvp
def cotangent_barrier(a):
    """The identity; its tangent, and in reverse mode its cotangent, is :func:`materialise`-d.

    Reverse mode through the pair passes (measured on Model 1, N = 2000, 200 steps, unrolled
    columns): a per-cloud array read by every offset of a pass gets its cotangent as a sum over
    the offsets, and a partner column's cotangent is shifted back and summed the same way;
    XLA's CPU fusion copied those sums, with everything that produces them, into each consumer
    (single fusions of ~400 operations, run once per consumer): 9.2 s for value_and_grad. With
    the cotangents materialised: 2.3 s (N = 200, 1000 steps: 3.5 → 2.2 s). The rates use it on
    the unrolled path only: on the vmapped path that calibration traces, its conditionals cost
    more than they save (N = 256: 1.58 → 2.16 s; N = 2048: 9.5 → 9.1 s). A ``custom_jvp`` (not
    ``custom_vjp``) so that forward mode works too; forward runs are unaffected."""
    return a


@cotangent_barrier.defjvp
def _cotangent_barrier_jvp(primals, tangents):
    (a,), (t,) = primals, tangents
    return a, materialise(t, a)


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2, 3))
def _static_column(a_padded, k, o, n):
    """``a_padded[k + o : k + o + n]`` (a static shift) whose tangent is :func:`materialise`-d
    after the shift, so that in reverse mode the cotangent is materialised before it is shifted
    back (see :func:`cotangent_barrier`)."""
    return a_padded[k + o: k + o + n]


@_static_column.defjvp
def _static_column_jvp(k, o, n, primals, tangents):
    (a,), (t,) = primals, tangents
    return _static_column(a, k, o, n), materialise(t[k + o: k + o + n], a)


def sort_order(x, active):
    """(permutation to ascending position with inactive clouds last, whether it is the
    identity); the sort is skipped while the clouds are already in order."""
    n = x.shape[0]
    big = jnp.asarray(jnp.finfo(x.dtype).max, x.dtype)
    key = jnp.where(active, x, big)
    in_order = jnp.all(key[1:] >= key[:-1])
    order = jax.lax.cond(in_order, lambda k: jnp.arange(n, dtype=jnp.int32),
                         lambda k: jnp.argsort(k, stable=True).astype(jnp.int32), key)
    return order, in_order


class Pairs(eqx.Module):
    """Neighbour pairs in the sorted frame.

    ``order[s]``: the cloud in sorted slot s. ``mask[k, s]``: slots s and s + o_k form a pair
    (o_k = k − k_half; both active, |x_i − x_j| < support·h_i). The mask is stored offset-major,
    ``(K, N)``, so that each offset's column is contiguous; :attr:`idx` and :attr:`cloud_mask`
    give the conventional ``(N, K)`` arrays in cloud order. ``overflow``: some pair fell outside
    the capacity; ``first_overflow``: a cloud (cloud index) where it did.
    """

    order: Int[Array, " N"]
    in_order: Bool[Array, ""]
    mask: Bool[Array, "K N"]
    overflow: Bool[Array, ""]
    first_overflow: Int[Array, ""]
    k_half: int = eqx.field(static=True)

    @property
    def offsets(self) -> range:
        return range(-self.k_half, self.k_half + 1)

    def to_sorted(self, *arrays):
        """Permute cloud arrays into the sorted frame (skipped while the clouds are in order)."""
        return jax.lax.cond(self.in_order, lambda a: a, lambda a: tuple(x[self.order] for x in a),
                            arrays)

    def to_clouds(self, *arrays):
        """Permute sorted-frame arrays back to cloud order."""
        return jax.lax.cond(self.in_order, lambda a: a,
                            lambda a: tuple(jnp.zeros_like(x).at[self.order].set(x) for x in a),
                            arrays)

    @property
    def idx(self):
        """Partner cloud indices ``(N, K)`` in cloud order (masked slots hold the cloud itself)."""
        n = self.order.shape[0]
        slot = jnp.clip(jnp.arange(n, dtype=jnp.int32)[:, None]
                        + jnp.arange(-self.k_half, self.k_half + 1, dtype=jnp.int32)[None, :], 0, n - 1)
        j = jnp.where(self.mask.T, self.order[slot], self.order[:, None])
        return jnp.zeros_like(j).at[self.order].set(j)

    @property
    def cloud_mask(self):
        """``(N, K)`` mask in cloud order (rows indexed by cloud, columns as :attr:`idx`)."""
        return jnp.zeros_like(self.mask.T).at[self.order].set(self.mask.T)


def capacity_for(h_over_dx: float, support: float = 2.0, margin: int = 1) -> int:
    """Window half-width for a lattice with h/ΔX = ``h_over_dx``: the lattice neighbours inside
    the support on one side, plus ``margin`` (overflow beyond it is caught and reallocated)."""
    return int(math.ceil(support * h_over_dx)) + margin


def find_pairs(x, h, active, k_half: int, support: float = 2.0, kernel_h: str = "h_i") -> Pairs:
    """Neighbour window of every cloud (jittable; ``k_half`` static).

    A pair (i, j) is kept where |x_i − x_j| < support · h, with h = h_i (``kernel_h='h_i'``,
    gather) or h = h_ij = (h_i + h_j)/2 (``'h_ij'``, symmetric)."""
    n = x.shape[0]
    order, in_order = sort_order(x, active)
    xs, hs, acts = jax.lax.cond(in_order, lambda a: a, lambda a: tuple(v[order] for v in a),
                                (x, h, active))
    radius = support * hs
    s = jnp.arange(n, dtype=jnp.int32)
    kk = k_half + 1
    xp, ap = padded(xs, kk), padded(acts, kk)
    if kernel_h not in ("h_i", "h_ij"):
        raise ValueError(f"kernel_h must be 'h_i' or 'h_ij', got {kernel_h!r}")
    hp = padded(hs, kk) if kernel_h == "h_ij" else None

    def col(o):
        inb = (s + o >= 0) & (s + o < n)
        rad = radius if hp is None else 0.5 * support * (hs + column(hp, kk, o, n))
        near = jnp.abs(xs - column(xp, kk, o, n)) < rad
        return inb & acts & column(ap, kk, o, n) & near

    mask = jnp.stack([col(o) for o in range(-k_half, k_half + 1)])
    over = col(-kk) | col(kk)
    return Pairs(order=order, in_order=in_order, mask=mask, overflow=jnp.any(over),
                 first_overflow=order[jnp.argmax(over)], k_half=k_half)
