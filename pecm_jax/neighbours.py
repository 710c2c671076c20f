"""Fixed-radius neighbour pairs: a base window over the sorted clouds plus a list of extra pairs.

In 1D the partners of a cloud lie, in order of position, around it. :func:`find_pairs`
(jittable; the capacities are static and chosen outside jit, see :func:`allocate`) sorts the
clouds — a cheap check skips the sort while they are still in order, which in a Lagrangian 1D run
is almost always — and works in that *sorted frame*:

- **The base window**: the pairs (s, s + o) with |o| ≤ ``k_half``. The partner of slot s at
  offset o is slot s + o, so a partner quantity is a shifted slice of the sorted array, not a
  gather (see :func:`column`), and XLA fuses it into the pair terms. ``k_half`` is set from the
  initial lattice (the lattice neighbours inside the kernel support), so every cloud pays for the
  window a typical cloud needs, not for the widest one.
- **The extra pairs**: every pair farther apart than ``k_half`` slots (light clouds next to a
  contact with heavy ones, smoothing lengths that grew), as a padded list of unordered slot
  pairs (s, t), t > s + k_half, of static capacity ``n_extra``. Pair terms are gathered for them
  and summed onto the clouds with a segment sum; they cost what they number.

The search radius is symmetric and takes the kernel's support: a pair (i, j) is a *candidate*
when |x_i − x_j| < support · max(h_i, h_j) (this covers both the gather test support · h_i and
the symmetric one support · (h_i + h_j)/2), and the exact test of ``kernel_h`` then sets its
mask, separately for each direction. Candidates beyond the window are listed by the clouds
whose own reach extends past the window (bisection of the sorted positions from each of them;
:func:`find_pairs`), so no pair is missed however the smoothing lengths vary, and none is
dropped: when the candidates outnumber ``n_extra``, ``overflow`` is raised with the count
needed, and the driver reallocates to that count (with headroom) and reruns.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Int

__all__ = ["Pairs", "Capacity", "MAX_EXTRA", "find_pairs", "capacity_for", "allocate", "sort_order", "uniform", "padded",
           "column", "materialise", "cotangent_barrier", "pair_list"]


# The largest extra-pair capacity a run may allocate: each slot holds two directed pairs, and a
# pair pass keeps a few dozen float64 temporaries per pair (~2 GB at this bound).
MAX_EXTRA = 1 << 22


@dataclasses.dataclass(frozen=True)
class Capacity:
    """Static neighbour capacity: the window half-width ``k_half`` and ``n_extra`` slots for the
    unordered pairs beyond it (0: window only, any pair beyond it is an overflow)."""

    k_half: int
    n_extra: int = 0

    def __post_init__(self):
        for key in ("k_half", "n_extra"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 0:
                raise ValueError(f"neighbour capacity {key} must be an integer >= 0, got {val!r}")
            object.__setattr__(self, key, int(val))

    def grown(self, need: int) -> "Capacity":
        """A capacity holding ``need`` extra pairs with headroom: 1.5 × need and at least twice
        the present capacity (rounded up to 64), so that a run whose pair count keeps growing
        reallocates (and recompiles) a logarithmic number of times."""
        n = max(2 * self.n_extra, int(math.ceil(1.5 * max(int(need), 1) / 64.0)) * 64)
        return Capacity(self.k_half, n)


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


def materialise(t, a, batch_axis: str | None = None):
    """``t`` (an array or a pytree of float arrays), computed into a buffer of its own; linear
    in ``t`` (so it transposes to itself), with its predicate taken from the primal ``a``. XLA
    does not fuse across a conditional, so the producer of ``t`` is not copied into (and
    recomputed by) each of its consumers; an ``optimization_barrier`` does not do this on the
    CPU (it is expanded before fusion). The predicate is false only where a[0] is NaN, and
    that branch keeps the NaN. Under a ``jax.vmap`` over ``batch_axis`` the predicate is made
    the batch's (:func:`uniform`: all members' a[0] finite), so the cond stays a branch; the
    other branch then scales each member by 1 or by NaN after its own a[0], the same values."""
    ok = a[0] == a[0]
    if batch_axis is None:
        nan = lambda u: jax.tree_util.tree_map(lambda q: q * jnp.nan, u)
        return jax.lax.cond(ok, lambda u: u, nan, t)
    own = jnp.where(ok, 1.0, jnp.nan)
    mark = lambda u: jax.tree_util.tree_map(lambda q: q * own.astype(q.dtype), u)
    return jax.lax.cond(uniform(ok, batch_axis, every=True), lambda u: u, mark, t)


@jax.custom_jvp
def cotangent_barrier(a):
    """The identity; its tangent, and in reverse mode its cotangent, is :func:`materialise`-d.

    In reverse mode through the unrolled pair passes, a per-cloud array read by every offset of
    a pass gets its cotangent as a sum over the offsets (and a partner column's cotangent is
    shifted back and summed the same way); XLA's CPU fusion otherwise copies those sums, with
    everything that produces them, into each consumer. A ``custom_jvp`` (not ``custom_vjp``) so
    that forward mode works too; forward runs are unaffected (docs/performance.md)."""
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


def uniform(pred, batch_axis: str | None, every: bool = False):
    """``pred`` made the same for every member of a ``jax.vmap`` over ``batch_axis`` (any
    member's, or with ``every`` all members'), so that a ``lax.cond`` on it stays a branch
    under the vmap instead of becoming a select that runs both sides. ``pred`` as it is when
    ``batch_axis`` is None. Both branches of every such cond give the same values, so only the
    work done changes."""
    if batch_axis is None:
        return pred
    red = jax.lax.pmin if every else jax.lax.pmax
    return red(pred.astype(jnp.int32), batch_axis).astype(bool)


def sort_order(x, active, batch_axis: str | None = None):
    """(permutation to ascending position with inactive clouds last, whether it is the
    identity); the sort is skipped while the clouds are already in order (under a vmap over
    ``batch_axis``: while every member's are, :func:`uniform`)."""
    n = x.shape[0]
    big = jnp.asarray(jnp.finfo(x.dtype).max, x.dtype)
    key = jnp.where(active, x, big)
    in_order = uniform(jnp.all(key[1:] >= key[:-1]), batch_axis, every=True)
    order = jax.lax.cond(in_order, lambda k: jnp.arange(n, dtype=jnp.int32),
                         lambda k: jnp.argsort(k, stable=True).astype(jnp.int32), key)
    return order, in_order


class Pairs(eqx.Module):
    """Neighbour pairs in the sorted frame.

    ``order[s]``: the cloud in sorted slot s. ``mask[k, s]``: slots s and s + o_k form a pair
    (o_k = k − k_half), stored offset-major ``(K, N)`` so that each offset's column is
    contiguous. ``ext_s, ext_t``: the extra (unordered) slot pairs beyond the window, t > s +
    k_half, ``(n_extra,)``; ``ext_mask_st`` (s sees t) and ``ext_mask_ts`` (t sees s) their masks
    in each direction. ``overflow``: more extra candidates than ``n_extra``; ``need``: how many
    there are; ``first_overflow``: a cloud (cloud index) whose pairs did not fit.
    """

    order: Int[Array, " N"]
    in_order: Bool[Array, ""]
    mask: Bool[Array, "K N"]
    ext_s: Int[Array, " P"]
    ext_t: Int[Array, " P"]
    ext_mask_st: Bool[Array, " P"]
    ext_mask_ts: Bool[Array, " P"]
    overflow: Bool[Array, ""]
    need: Int[Array, ""]
    first_overflow: Int[Array, ""]
    k_half: int = eqx.field(static=True)
    n_extra: int = eqx.field(static=True)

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

    def extra_directed(self):
        """The extra pairs as directed slot pairs (i, j) with their masks, ``(2 n_extra,)`` each:
        (s, t) then (t, s)."""
        return (jnp.concatenate([self.ext_s, self.ext_t]),
                jnp.concatenate([self.ext_t, self.ext_s]),
                jnp.concatenate([self.ext_mask_st, self.ext_mask_ts]))


def pair_list(pairs: Pairs):
    """All directed pairs (i, j) as numpy arrays of cloud indices (outside jit; for tests and
    inspection): i sees j under the kernel test, window and extras together."""
    order = np.asarray(pairs.order)
    mask = np.asarray(pairs.mask)
    n = order.shape[0]
    ii, jj = [], []
    for k, o in enumerate(pairs.offsets):
        s = np.nonzero(mask[k])[0]
        ii.append(order[s])
        jj.append(order[s + o])
    if pairs.n_extra:
        i, j, m = (np.asarray(a) for a in pairs.extra_directed())
        ii.append(order[i[m]])
        jj.append(order[j[m]])
    del n
    return np.concatenate(ii), np.concatenate(jj)


def capacity_for(h_over_dx: float, support: float = 2.0, margin: int = 0) -> int:
    """Window half-width for a lattice with h/ΔX = ``h_over_dx``: the lattice neighbours
    strictly inside the support radius s = ``support`` · h/ΔX on one side, and where s falls on
    a lattice point (the paper's 2 × 1.5 ΔX = 3 ΔX) the neighbour at that edge as well, which
    enters at the slightest compression; plus ``margin``. Pairs beyond it go to the extra
    list. E.g. s = 3 → 3 (h0 = 1.5 ΔX), s = 2.4 → 2 (h0 = 1.2 ΔX)."""
    s = support * h_over_dx
    n = int(math.ceil(s - 1e-9))
    if abs(s - round(s)) > 1e-9:         # the support ends between lattice points
        n = int(math.floor(s))
    return max(1, n + margin)


def _pair_radius(h_i, h_j, support, kernel_h):
    return support * h_i if kernel_h == "h_i" else 0.5 * support * (h_i + h_j)


def find_pairs(x, h, active, capacity, support: float = 2.0, kernel_h: str = "h_i",
               batch_axis: str | None = None) -> Pairs:
    """Neighbour pairs of every cloud (jittable; ``capacity`` static: a :class:`Capacity`, or an
    int window half-width with no extra list).

    A pair (i, j) is kept where |x_i − x_j| < support · h, with h = h_i (``kernel_h='h_i'``,
    gather) or h = h_ij = (h_i + h_j)/2 (``'h_ij'``, symmetric); ``support`` is the kernel's
    support radius in units of h. Clouds whose x or h is not finite are left out.
    ``batch_axis``: the axis name of a ``jax.vmap`` this runs under, if any (the branches
    then follow the whole batch, :func:`uniform`)."""
    if kernel_h not in ("h_i", "h_ij"):
        raise ValueError(f"kernel_h must be 'h_i' or 'h_ij', got {kernel_h!r}")
    if not isinstance(capacity, Capacity):
        capacity = Capacity(int(capacity), 0)
    k_half, n_extra = capacity.k_half, capacity.n_extra
    n = x.shape[0]
    # a cloud whose position or smoothing length is not finite takes no part in any pair (the
    # runtime diagnostics name it; without them its NaN stays in its own state)
    active = active & jnp.isfinite(x) & jnp.isfinite(h)
    order, in_order = sort_order(x, active, batch_axis)
    xs, hs, acts = jax.lax.cond(in_order, lambda a: a, lambda a: tuple(v[order] for v in a),
                                (x, h, active))
    s = jnp.arange(n, dtype=jnp.int32)
    kk = k_half
    xp, ap, hp = padded(xs, kk), padded(acts, kk), padded(hs, kk)

    def col(o):
        inb = (s + o >= 0) & (s + o < n)
        rad = _pair_radius(hs, column(hp, kk, o, n), support, kernel_h)
        near = jnp.abs(xs - column(xp, kk, o, n)) < rad
        return inb & acts & column(ap, kk, o, n) & near

    mask = jnp.stack([col(o) for o in range(-k_half, k_half + 1)])

    # Pairs beyond the window. A cloud is a *reacher* when its own reach R_s = support·h_s
    # extends past the window on either side (x_{s+k+1} − x_s < R_s or x_s − x_{s−k−1} < R_s).
    # Every candidate pair (s, t) beyond the window has |r| < max(R_s, R_t), so the one of the
    # two with the larger reach (ties: the lower slot), its *owner*, reaches past its window and
    # is a reacher. So the extra pairs are listed from the reachers alone: each lists every
    # slot in its reach beyond its window (found by bisection of the sorted positions), and a
    # listed pair counts only under its owner (no pair twice). The reach is inflated by a few
    # ulps so that rounding in x + R against |x_i − x_j| < R cannot lose a candidate; the exact
    # test of ``kernel_h`` decides the masks.
    big = jnp.asarray(jnp.finfo(xs.dtype).max, xs.dtype)
    key = jnp.where(acts, xs, big)
    rad = jnp.where(acts, support * hs, 0.0)
    reach = rad * (1.0 + 8.0 * jnp.finfo(xs.dtype).eps)
    kp = padded(key, k_half + 1)
    gap_r = jnp.where(s + k_half + 1 < n, column(kp, k_half + 1, k_half + 1, n) - key, big)
    gap_l = jnp.where(s - k_half - 1 >= 0, key - column(kp, k_half + 1, -(k_half + 1), n), big)
    reacher = acts & ((gap_r < reach) | (gap_l < reach))
    q_cap = max(n_extra, 1)
    # the reachers' slots, compacted into the first n_reach places of a (q_cap,) list
    rank = jnp.cumsum(reacher.astype(jnp.int32))
    n_reach = rank[-1]
    rq = jnp.zeros((q_cap,), jnp.int32).at[jnp.where(reacher, rank - 1, q_cap)].set(
        s, mode="drop")
    in_q = jnp.arange(q_cap, dtype=jnp.int32) < n_reach

    def reach_counts(slots):
        """(right, left): the slots beyond the window in the reach of each slot in ``slots``
        (one bisection for both ends, x + R and x − R side by side: hi is the last key < x + R
        and lo the first key ≥ x − R, which may list one candidate at exactly |r| = R too many;
        the exact test masks it)."""
        ks, rs = key[slots], reach[slots]
        m = slots.shape[0]
        ends = jnp.searchsorted(key, jnp.concatenate([ks + rs, ks - rs]), side="left")
        hi = ends[:m].astype(jnp.int32) - 1
        lo = ends[m:].astype(jnp.int32)
        return jnp.maximum(hi - slots - k_half, 0), jnp.maximum(slots - k_half - lo, 0)

    def counts(_):
        right, left = reach_counts(rq)
        return jnp.where(in_q, right, 0), jnp.where(in_q, left, 0)

    zq = jnp.zeros((q_cap,), jnp.int32)
    right, left = jax.lax.cond(uniform(n_reach > 0, batch_axis), counts, lambda _: (zq, zq), None)
    count = right + left
    csum = jnp.cumsum(count)

    def need_of_all(_):
        # more reachers than list slots (an overflow in any case): count them all, so that
        # the driver can reallocate once to what is needed
        r_all, l_all = reach_counts(s)
        return jnp.sum(jnp.where(reacher, r_all + l_all, 0)).astype(jnp.int32)

    need = jax.lax.cond(uniform(n_reach > q_cap, batch_axis), need_of_all,
                        lambda _: csum[-1].astype(jnp.int32), None)
    overflow = need > n_extra
    first_overflow = order[rq[jnp.clip(jnp.searchsorted(csum, n_extra, side="right"), 0,
                                       q_cap - 1)]]
    first_overflow = jnp.where(n_reach > q_cap, order[rq[-1]], first_overflow)
    if n_extra:
        p = jnp.arange(n_extra, dtype=jnp.int32)
        # the reacher owning slot p: the first with csum > p (for small lists by comparing all
        # n_extra × q_cap pairs in one fused loop, cheaper to compile and run than a bisection;
        # for large ones by bisection)
        small = n_extra * q_cap <= 1 << 16
        q = jnp.clip(jnp.searchsorted(csum, p, side="right",
                                      method="compare_all" if small else "scan")
                     .astype(jnp.int32), 0, q_cap - 1)
        u = p - (csum[q] - count[q])
        es = rq[q]
        et = jnp.where(u < right[q], es + k_half + 1 + u, es - k_half - 1 - (u - right[q]))
        valid = p < jnp.minimum(csum[-1], n_extra)
        et = jnp.where(valid, jnp.clip(et, 0, n - 1), es)
        xi, xj, hi_, hj = xs[es], xs[et], hs[es], hs[et]
        ri, rj = rad[es], rad[et]
        owner = (ri > rj) | ((ri == rj) & (es < et)) | ~reacher[et]
        both = valid & acts[es] & acts[et] & (et != es) & owner
        dist = jnp.abs(xi - xj)
        m_st = both & (dist < _pair_radius(hi_, hj, support, kernel_h))
        m_ts = both & (dist < _pair_radius(hj, hi_, support, kernel_h))
    else:
        es = et = jnp.zeros((0,), jnp.int32)
        m_st = m_ts = jnp.zeros((0,), bool)
    return Pairs(order=order, in_order=in_order, mask=mask, ext_s=es, ext_t=et,
                 ext_mask_st=m_st, ext_mask_ts=m_ts, overflow=overflow, need=need,
                 first_overflow=first_overflow, k_half=k_half, n_extra=n_extra)


@functools.partial(jax.jit, static_argnames=("k_half", "support", "kernel_h"))
def _need(x, h, active, k_half, support, kernel_h):
    return find_pairs(x, h, active, Capacity(k_half, 0), support, kernel_h).need


def allocate(x, h, active, k_half: int, support: float = 2.0, kernel_h: str = "h_i",
             minimum: int = 64) -> Capacity:
    """The capacity for a state (outside jit): window ``k_half`` and room for 1.5 × the extra
    pairs it needs (rounded up to 64), at least ``minimum``."""
    need = int(_need(x, h, active, int(k_half), float(support), kernel_h))
    return Capacity(int(k_half), max(int(minimum), int(math.ceil(1.5 * need / 64.0)) * 64))
