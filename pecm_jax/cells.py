"""Fixed-radius neighbours in d = 1, 2, 3 dimensions: a cell list feeding a padded neighbour table.

:func:`find_neighbours` (jittable; the capacity is static and chosen outside jit, see
:func:`allocate_cells`) finds, for every cloud i, every cloud j with |**r**_ij| < support ·
max(h_i, h_j) — the *candidates*, which cover the gather test (support · h_i) and the
symmetric one (support · (h_i + h_j)/2) in both directions — and writes them to row i of a
padded table ``idx`` of static width ``per_cloud``, with two masks from the exact test of
``kernel_h``: ``sees`` (i's kernel reaches j) and ``seen`` (j's kernel reaches i). The self pair
is in the table (it is a candidate), as in the 1D window.

How. The cells are cubes of side the largest reach, support · max h over the active clouds, so
every candidate of a cloud lies in its own cell or one of the 3^d around it. The cells are not
an array: each cloud's cell coordinates give a linear cell id, the clouds are sorted by it, and
the clouds of a cell are the contiguous run of its id in that order (found by bisection). So
the grid follows the clouds wherever they go — free space needs no box, and a cloud far outside
the initial region costs nothing but a wider id range — and only cells that hold clouds cost
memory. Each cloud scans ``per_cell`` slots of each of its 3^d cells: the cost is N · 3^d ·
``per_cell`` distance tests, done in blocks of clouds (``BLOCK_ENTRIES`` candidates at a time,
so the temporaries stay bounded), and the table N · ``per_cloud``.

Periodic axes (``box``: the period per axis, ``None`` for a free axis) wrap positions into
[lo, lo + L) and take the minimum image; a period shorter than three cells (three reaches) would
let a cell be visited twice, which :func:`find_neighbours` reports rather than double-counts.

Capacity contract, as in 1D (:mod:`pecm_jax.neighbours`): nothing is ever dropped silently.
``overflow`` is raised when a cell holds more than ``per_cell`` clouds (``need_cell``), a cloud
has more candidates than ``per_cloud`` (``need_cloud``), a period is under three cells
(``short_period``) or the cell ids do not fit the integer type (``id_overflow``); the counts say
what a capacity must be, :meth:`CellCapacity.grown` gives one with headroom, and
``first_overflow`` names a cloud whose candidates did not fit.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Int

from .exceptions import InputError
from .kernels import sum_components

__all__ = ["CellCapacity", "NeighbourTable", "find_neighbours", "allocate_cells",
           "brute_force_pairs", "table_pairs", "MAX_TABLE", "GatherCapacity", "find_gather",
           "allocate_gather", "MAX_CANDIDATES", "STENCIL_MAX", "PairCapacity", "PairList",
           "find_pair_list", "allocate_pair_list", "pair_list_pairs", "MAX_PAIRS", "compact",
           "largest_capacity", "gather_needs", "stencil_room", "state_needs", "needs_programs"]

# The candidate scan's temporaries per block of clouds (rows × candidates), a few dozen bytes
# each: the scan goes through the clouds in blocks of about this many entries.
BLOCK_ENTRIES = 1 << 20

# The largest table a run may allocate (N · per_cloud entries): a pair pass keeps a few dozen
# float64 temporaries per entry (~2 GB at this bound).
MAX_TABLE = 1 << 23


@dataclasses.dataclass(frozen=True)
class CellCapacity:
    """Static capacity of :func:`find_neighbours`: ``per_cell`` clouds scanned in each cell and
    ``per_cloud`` table slots per cloud (self pair included)."""

    per_cell: int
    per_cloud: int

    def __post_init__(self):
        for key in ("per_cell", "per_cloud"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
                raise InputError(f"neighbour capacity {key} must be an integer >= 1, got {val!r}")
            object.__setattr__(self, key, int(val))

    def grown(self, need_cell: int, need_cloud: int) -> "CellCapacity":
        """A capacity holding the counts needed with headroom: 1.25 × each need (rounded up to
        a multiple of 4), never below the present capacity, so that a run whose pairs keep
        growing reallocates (and recompiles) a logarithmic number of times."""
        def up(need, have):
            return max(have, int(math.ceil(1.25 * max(int(need), 1) / 4.0)) * 4)
        return CellCapacity(up(need_cell, self.per_cell), up(need_cloud, self.per_cloud))

    def entries(self, n: int) -> int:
        return int(n) * self.per_cloud


class NeighbourTable(eqx.Module):
    """Padded neighbours of every cloud, rows in cloud order.

    ``idx[i, k]``: a candidate partner j of cloud i, or ``N`` (an empty slot). ``sees[i, k]``:
    i's kernel reaches j (|r| < the ``kernel_h`` radius of (h_i, h_j)); ``seen[i, k]``: j's
    reaches i (the same for ``kernel_h='h_ij'``). ``count[i]``: the candidates of i (the filled
    slots). ``overflow`` and the needs: see the module docstring."""

    idx: Int[Array, "N K"]
    sees: Bool[Array, "N K"]
    seen: Bool[Array, "N K"]
    count: Int[Array, " N"]
    overflow: Bool[Array, ""]
    need_cell: Int[Array, ""]
    need_cloud: Int[Array, ""]
    short_period: Bool[Array, ""]
    id_overflow: Bool[Array, ""]
    first_overflow: Int[Array, ""]
    per_cell: int = eqx.field(static=True)
    per_cloud: int = eqx.field(static=True)


def _radius(h_i, h_j, support, kernel_h):
    return support * h_i if kernel_h == "h_i" else 0.5 * support * (h_i + h_j)


def _check_static(x, h, active, box, kernel_h):
    if x.ndim != 2 or x.shape[1] not in (1, 2, 3):
        raise InputError(f"positions must have shape (N, d) with d = 1, 2 or 3, got "
                         f"{tuple(x.shape)}")
    n, d = x.shape
    if h.shape != (n,) or active.shape != (n,):
        raise InputError(f"h and active must have shape ({n},), got {tuple(h.shape)} and "
                         f"{tuple(active.shape)}")
    if kernel_h not in ("h_i", "h_ij"):
        raise InputError(f"kernel_h must be 'h_i' or 'h_ij', got {kernel_h!r}")
    box = (None,) * d if box is None else tuple(box)
    if len(box) != d:
        raise InputError(f"box needs one entry per axis (d = {d}), got {box!r}")
    for b in box:
        if b is not None and not (isinstance(b, (tuple, list)) and len(b) == 2
                                  and float(b[1]) > float(b[0])):
            raise InputError(f"a periodic axis is given as (lo, hi) with hi > lo, got {b!r}")
    return n, d, tuple(None if b is None else (float(b[0]), float(b[1])) for b in box)


def find_neighbours(x, h, active, capacity: CellCapacity, support: float = 2.0,
                    kernel_h: str = "h_i", box=None) -> NeighbourTable:
    """Neighbour table of every cloud (jittable; ``capacity``, ``support``, ``kernel_h`` and
    ``box`` static).

    ``x``: positions (N, d); ``h``: smoothing lengths (N,); ``active``: clouds that take part
    (clouds whose x or h is not finite are left out as well); ``box``: per axis ``None`` (free)
    or ``(lo, hi)`` (periodic with period hi − lo)."""
    n, d, box = _check_static(x, h, active, box, kernel_h)
    per_cell, per_cloud = capacity.per_cell, capacity.per_cloud
    ityp = jnp.int64 if jax.config.jax_enable_x64 else jnp.int32
    imax = jnp.iinfo(ityp).max
    act = active & jnp.all(jnp.isfinite(x), axis=-1) & jnp.isfinite(h)
    reach = jnp.where(act, support * h, 0.0)
    cell = jnp.max(reach) * (1.0 + 8.0 * jnp.finfo(x.dtype).eps)
    cell = jnp.where(cell > 0.0, cell, 1.0)
    big = jnp.asarray(jnp.finfo(x.dtype).max, x.dtype)

    # per axis: the origin, the wrapped coordinate, the cell index and the number of cells
    coords, ncell, xw = [], [], []
    short = jnp.asarray(False)
    for a in range(d):
        xa = jnp.where(act, x[:, a], 0.0)
        if box[a] is None:
            lo = jnp.min(jnp.where(act, x[:, a], big))
            lo = jnp.where(jnp.any(act), lo, 0.0)
            ca = jnp.floor((xa - lo) / cell)
            na = jnp.max(jnp.where(act, ca, 0.0)) + 1.0
            xw.append(xa)
        else:
            lo_b, hi_b = box[a]
            length = hi_b - lo_b
            xa = lo_b + jnp.mod(xa - lo_b, length)
            na = jnp.floor(length / cell)
            short = short | (na < 3.0)
            na = jnp.maximum(na, 1.0)
            ca = jnp.minimum(jnp.floor((xa - lo_b) / (length / na)), na - 1.0)
            xw.append(xa)
        coords.append(ca)
        ncell.append(na)
    # linear ids: Σ c_a stride_a; flag ids that would not fit the integer type
    total = 1.0
    for na in ncell:
        total = total * na
    id_over = total >= 0.5 * float(imax)
    ci = [jnp.where(act, c, 0.0).astype(ityp) for c in coords]
    ni = [jnp.where(id_over, 1, na.astype(ityp)) for na in ncell]
    strides = [jnp.asarray(1, ityp)]
    for a in range(1, d):
        strides.append(strides[-1] * ni[a - 1])
    lin = sum(c * s for c, s in zip(ci, strides))
    key = jnp.where(act, lin, imax)
    order = jnp.argsort(key)
    skey = key[order]

    # the candidates: per_cell slots of each of the 3^d cells around each cloud
    offs = list(itertools.product((-1, 0, 1), repeat=d))
    starts = []
    own_count = None
    for off in offs:
        ok = act
        nb = jnp.zeros_like(lin)
        for a in range(d):
            c = ci[a] + off[a]
            if box[a] is None:
                ok = ok & (c >= 0) & (c < ni[a])
            else:
                c = jnp.mod(c, ni[a])
            nb = nb + c * strides[a]
        lo_s = jnp.searchsorted(skey, nb, side="left").astype(jnp.int32)
        hi_s = jnp.searchsorted(skey, nb, side="right").astype(jnp.int32)
        hi_s = jnp.where(ok, hi_s, lo_s)
        if all(o == 0 for o in off):
            own_count = hi_s - lo_s
        starts.append((lo_s, hi_s))
    need_cell = jnp.max(jnp.where(act, own_count, 0)).astype(jnp.int32)
    xs = jnp.stack(xw, axis=-1)
    lo_all = jnp.stack([lo for lo, _ in starts], axis=1)            # (N, 3^d)
    hi_all = jnp.stack([hi for _, hi in starts], axis=1)
    slot = jnp.arange(per_cell, dtype=jnp.int32)
    n_cand = len(starts) * per_cell
    # the clouds in blocks of ``block`` rows, so that the (rows, candidates) temporaries stay
    # near BLOCK_ENTRIES entries whatever N
    block = max(1, min(n, BLOCK_ENTRIES // n_cand))
    n_blocks = -(-n // block)

    def scan_block(rows):
        ok_row = rows < n
        i = jnp.minimum(rows, n - 1)
        s_ = lo_all[i][:, :, None] + slot[None, None, :]              # (B, 3^d, per_cell)
        cvalid = (s_ < hi_all[i][:, :, None]).reshape(rows.shape[0], n_cand)
        cand = order[jnp.clip(s_, 0, n - 1)].reshape(rows.shape[0], n_cand)
        r = xs[i][:, None, :] - xs[cand]
        for a in range(d):
            if box[a] is not None:
                length = box[a][1] - box[a][0]
                r = r.at[..., a].set(r[..., a] - length * jnp.round(r[..., a] / length))
        dist2 = sum_components(r * r)
        hi_, hj = h[i][:, None], h[cand]
        rmax = support * jnp.maximum(hi_, hj)
        keep = (cvalid & (ok_row & act[i])[:, None] & act[cand] & (dist2 < rmax * rmax))
        count = jnp.sum(keep, axis=1).astype(jnp.int32)
        rank = jnp.cumsum(keep, axis=1) - 1
        dest = jnp.where(keep & (rank < per_cloud), rank, per_cloud)
        rr = jnp.broadcast_to(jnp.arange(rows.shape[0])[:, None], dest.shape)
        shape = (rows.shape[0], per_cloud)
        idx = jnp.full(shape, n, jnp.int32).at[rr, dest].set(cand.astype(jnp.int32),
                                                             mode="drop")
        r_i = _radius(hi_, hj, support, kernel_h)
        r_j = _radius(hj, hi_, support, kernel_h)
        sees = jnp.zeros(shape, bool).at[rr, dest].set(keep & (dist2 < r_i * r_i), mode="drop")
        seen = jnp.zeros(shape, bool).at[rr, dest].set(keep & (dist2 < r_j * r_j), mode="drop")
        return idx, sees, seen, count

    rows = jnp.arange(n_blocks * block, dtype=jnp.int32).reshape(n_blocks, block)
    if n_blocks == 1:
        idx, sees, seen, count = scan_block(rows[0])
    else:
        idx, sees, seen, count = (a.reshape((n_blocks * block,) + a.shape[2:])[:n]
                                  for a in jax.lax.map(scan_block, rows))
    need_cloud = jnp.max(count)

    over_cell = need_cell > per_cell
    over_cloud = need_cloud > per_cloud
    overflow = over_cell | over_cloud | short | id_over
    bad = jnp.where(over_cell, own_count, count)
    first = jnp.argmax(jnp.where(act, bad, -1)).astype(jnp.int32)
    return NeighbourTable(idx=idx, sees=sees, seen=seen, count=count, overflow=overflow,
                          need_cell=need_cell, need_cloud=need_cloud, short_period=short,
                          id_overflow=id_over, first_overflow=first, per_cell=per_cell,
                          per_cloud=per_cloud)


def allocate_cells(x, h, active, support: float = 2.0, kernel_h: str = "h_i", box=None,
                   headroom: float = 1.25) -> CellCapacity:
    """The capacity for a state (outside jit): ``headroom`` × the counts it needs. Raises
    :class:`~pecm_jax.exceptions.InputError` when a period is shorter than three reaches, the
    cell ids overflow, or the table would exceed :data:`MAX_TABLE` entries."""
    x, h, active = jnp.asarray(x), jnp.asarray(h), jnp.asarray(active)
    n = x.shape[0]
    cap = CellCapacity(1, 1)
    for _ in range(2):        # the first pass measures the cell occupancy, the second the table
        t = _find_jit(x, h, active, cap, float(support), kernel_h, _box_key(box))
        if bool(t.short_period):
            raise InputError("a periodic box is shorter than three kernel supports "
                             "(support · max h) along an axis; enlarge the box or refine h")
        if bool(t.id_overflow):
            raise InputError("the clouds spread over more cells than the cell ids can count; "
                             "turn on float64 (x64) or bound the domain")
        cap = CellCapacity(max(cap.per_cell, int(math.ceil(headroom * int(t.need_cell)))),
                           max(cap.per_cloud, int(math.ceil(headroom * int(t.need_cloud)))))
    if cap.entries(n) > MAX_TABLE:
        raise InputError(f"the neighbour table needs {n} x {cap.per_cloud} entries, more than "
                         f"the memory bound {MAX_TABLE}")
    return cap


def _box_key(box):
    return None if box is None else tuple(None if b is None else (float(b[0]), float(b[1]))
                                          for b in box)


_find_jit = jax.jit(find_neighbours, static_argnums=(3, 4, 5, 6))


def table_pairs(t: NeighbourTable, which: str = "sees"):
    """The directed pairs (i, j) of a table as numpy arrays (outside jit; for tests):
    ``'sees'`` (i's kernel reaches j), ``'seen'`` or ``'candidates'``."""
    idx = np.asarray(t.idx)
    n = idx.shape[0]
    m = {"sees": np.asarray(t.sees), "seen": np.asarray(t.seen),
         "candidates": idx < n}[which]
    i = np.broadcast_to(np.arange(n)[:, None], idx.shape)[m]
    return i, idx[m]


def brute_force_pairs(x, h, active, support: float = 2.0, kernel_h: str = "h_i", box=None):
    """Every directed pair (i, j) with |r_ij| below i's ``kernel_h`` radius, by testing all N²
    (numpy; the reference the tests hold :func:`find_neighbours` to)."""
    x, h, active = np.asarray(x, np.float64), np.asarray(h, np.float64), np.asarray(active)
    act = active & np.all(np.isfinite(x), axis=-1) & np.isfinite(h)
    r = x[:, None, :] - x[None, :, :]
    if box is not None:
        for a, b in enumerate(box):
            if b is not None:
                length = b[1] - b[0]
                r[..., a] -= length * np.round(r[..., a] / length)
    with np.errstate(invalid="ignore"):
        dist2 = np.sum(r * r, axis=-1)
        rad = _radius(h[:, None], h[None, :], support, kernel_h)
        m = act[:, None] & act[None, :] & (dist2 < rad * rad)
    return np.nonzero(m)


# ----- the gather search: a stencil per cloud, candidates in one ragged list --------------------

#: the largest candidate list :func:`find_gather` may allocate (entries)
MAX_CANDIDATES = 1 << 25


def _check_stencil_capacity(cap, what: str):
    """Every field of a gather-search capacity an integer ≥ 1 (stored as int), and the stencil
    within :data:`STENCIL_MAX`."""
    for f in dataclasses.fields(cap):
        val = getattr(cap, f.name)
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
            raise InputError(f"{what} capacity {f.name} must be an integer >= 1, got {val!r}")
        object.__setattr__(cap, f.name, int(val))
    if cap.stencil > STENCIL_MAX:
        raise InputError(f"{what} capacity stencil must be <= {STENCIL_MAX}, got {cap.stencil}")


@dataclasses.dataclass(frozen=True)
class GatherCapacity:
    """Static capacity of :func:`find_gather`: ``candidates`` slots of the ragged candidate list
    (all clouds together), ``per_cloud`` table slots per cloud and the largest ``stencil``
    half-width (in cells) a cloud may need."""

    candidates: int
    per_cloud: int
    stencil: int

    def __post_init__(self):
        _check_stencil_capacity(self, "gather")

    def grown(self, need_candidates: int, need_cloud: int, need_stencil: int,
              factor: float = 1.25) -> "GatherCapacity":
        """A capacity holding the needs with headroom (never below the present one)."""
        up = lambda need, have: max(have, int(math.ceil(factor * max(int(need), 1) / 4.0)) * 4)
        return GatherCapacity(up(need_candidates, self.candidates),
                              up(need_cloud, self.per_cloud),
                              min(STENCIL_MAX, max(self.stencil, int(need_stencil))))

    def entries(self, n: int) -> int:
        return max(int(n) * self.per_cloud, self.candidates)


#: the largest stencil half-width of the gather search: the widest spread of reaches it takes
#: is STENCIL_MAX : 1
STENCIL_MAX = 63


def _cell_frame(x, h, active, support: float, scale: float = 1.0):
    """The cells of the gather search (:func:`find_gather`): cubes of the side of the smallest
    reach, each cloud's cell coordinates, the clouds sorted by linear cell id (row-major, x
    fastest) and each cloud's stencil half-width s_i = ⌈reach_i / cell⌉ (not yet bounded by a
    capacity)."""
    n, d, _ = _check_static(x, h, active, None, "h_i")
    ityp = jnp.int64 if jax.config.jax_enable_x64 else jnp.int32
    imax = jnp.iinfo(ityp).max
    act = active & jnp.all(jnp.isfinite(x), axis=-1) & jnp.isfinite(h) & (h > 0.0)
    big = jnp.asarray(jnp.finfo(x.dtype).max, x.dtype)
    reach = (scale * support) * h
    cell = jnp.min(jnp.where(act, reach, big)) * (1.0 + 8.0 * jnp.finfo(x.dtype).eps)
    cell = jnp.where(jnp.any(act), cell, 1.0)
    s_i = jnp.where(act, jnp.ceil(reach / cell), 0).astype(jnp.int32)
    coords, ncell, origin = [], [], []
    for a in range(d):
        lo = jnp.min(jnp.where(act, x[:, a], big))
        lo = jnp.where(jnp.any(act), lo, 0.0)
        origin.append(lo)
        ca = jnp.floor((jnp.where(act, x[:, a], lo) - lo) / cell)
        coords.append(ca)
        ncell.append(jnp.max(jnp.where(act, ca, 0.0)) + 1.0)
    total = 1.0
    for na in ncell:
        total = total * na
    id_over = total >= 0.5 * float(imax)
    ci = [jnp.where(act, c, 0.0).astype(ityp) for c in coords]
    ni = [jnp.where(id_over, 1, na.astype(ityp)) for na in ncell]
    strides = [jnp.asarray(1, ityp)]
    for a in range(1, d):
        strides.append(strides[-1] * ni[a - 1])
    key = jnp.where(act, sum(c * s for c, s in zip(ci, strides)), imax)
    order = jnp.argsort(key)
    return dict(n=n, d=d, ityp=ityp, act=act, reach=reach, cell=cell, s_i=s_i, origin=origin,
                ci=ci, ni=ni, strides=strides, order=order, skey=key[order], id_over=id_over,
                need_stencil=jnp.max(s_i))


def _row_runs(fr, x, rows, s_i):
    """The runs of the sorted clouds that the stencil rows ``rows`` (R offsets along the axes
    after x, shape (R, d − 1): static or traced) give each cloud: (ok, lo, hi) of shape (N, R),
    the run ``lo ≤ position < hi`` of row r of cloud i kept where ``ok`` (the row within the
    cloud's half-width ``s_i`` and its slab within the cloud's reach), and within the row
    only the x cells within the half-chord w = (reach² − (distance to the slab)²)^½ — the
    candidates then cover the disc (ball) of the reach and a cell's margin, not the
    (2s + 1)^d cells of a box. A margin of a few ulp keeps every pair whose cell the rounding
    might move."""
    n, d, ityp, act, reach, cell = (fr[k] for k in ("n", "d", "ityp", "act", "reach", "cell"))
    ci, ni, strides, origin = fr["ci"], fr["ni"], fr["strides"], fr["origin"]
    n_rows = rows.shape[0]
    tiny = 16.0 * jnp.finfo(x.dtype).eps
    ok = jnp.broadcast_to(act[:, None], (n, n_rows))
    base = jnp.zeros((n, n_rows), ityp)
    gap2 = jnp.zeros((n, n_rows), x.dtype)
    for a in range(1, d):
        o = jnp.asarray(rows[:, a - 1], ityp)[None, :]
        c = ci[a][:, None] + o
        ok = ok & (c >= 0) & (c < ni[a]) & (jnp.abs(o) <= s_i[:, None])
        base = base + c * strides[a]
        # the distance from the cloud to the slab of cells c along axis a (0 inside it)
        xa = (jnp.where(act, x[:, a], origin[a]) - origin[a])[:, None]
        slab_lo, slab_hi = c.astype(x.dtype) * cell, (c + 1).astype(x.dtype) * cell
        gap = jnp.maximum(jnp.maximum(slab_lo - xa, xa - slab_hi), 0.0)
        gap = jnp.maximum(gap - tiny * (jnp.abs(xa) + reach[:, None]), 0.0)
        gap2 = gap2 + gap * gap
    r2 = (reach * reach)[:, None]
    ok = ok & (gap2 < r2)
    half = jnp.sqrt(jnp.maximum(r2 - gap2, 0.0))
    x0 = (jnp.where(act, x[:, 0], origin[0]) - origin[0])[:, None]
    half = half + tiny * (jnp.abs(x0) + reach[:, None])
    x_lo = jnp.clip(jnp.floor((x0 - half) / cell), 0, None).astype(ityp)
    x_lo = jnp.maximum(x_lo, ci[0][:, None] - s_i[:, None])
    x_hi = jnp.minimum(jnp.floor((x0 + half) / cell).astype(ityp), ni[0] - 1)
    x_hi = jnp.minimum(x_hi, ci[0][:, None] + s_i[:, None])
    skey = fr["skey"]
    lo_s = jnp.searchsorted(skey, (base + x_lo).reshape(-1), side="left").astype(jnp.int32)
    hi_s = jnp.searchsorted(skey, (base + x_hi).reshape(-1), side="right").astype(jnp.int32)
    return ok, lo_s.reshape(n, n_rows), hi_s.reshape(n, n_rows)


def _gather_candidates(x, h, active, n_candidates: int, stencil: int, support: float,
                       scale: float = 1.0):
    """The ragged candidate list of the gather search (:func:`find_gather`), cloud-major (its
    i non-decreasing), with the exact test |**r**_ij| < scale · support · h_i in ``keep``."""
    fr = _cell_frame(x, h, active, support, scale)
    n, d, ityp, act = fr["n"], fr["d"], fr["ityp"], fr["act"]
    S = stencil
    need_stencil = fr["need_stencil"]
    s_i = jnp.minimum(fr["s_i"], S)
    order = fr["order"]
    rows = np.asarray(list(itertools.product(range(-S, S + 1), repeat=d - 1)),
                      np.int64).reshape(-1, d - 1) if d > 1 else np.zeros((1, 0), np.int64)
    n_rows = rows.shape[0]
    ok, lo_s, hi_s = _row_runs(fr, x, rows, s_i)
    ok, lo_s, hi_s = ok.reshape(-1), lo_s.reshape(-1), hi_s.reshape(-1)
    reach = fr["reach"]
    id_over = fr["id_over"]
    length = jnp.where(ok.reshape(-1), jnp.maximum(hi_s - lo_s, 0), 0)
    cum = jnp.cumsum(length.astype(ityp))
    need_cand = cum[-1]
    cap_c = n_candidates
    # the row (segment) of each candidate slot: one mark where each row's run begins, summed
    # (a bisection per slot costs log2(N R) passes over the whole list)
    begin = (cum - length).astype(jnp.int32)
    mark = jnp.zeros((cap_c,), jnp.int32).at[begin].add(1, mode="drop")
    seg = jnp.clip(jnp.cumsum(mark) - 1, 0, length.shape[0] - 1)
    pos = jnp.arange(cap_c, dtype=jnp.int32)
    valid = pos < need_cand
    # the candidates in the sorted order (js: a position in ``order``): the clouds and their
    # reaches are read there, one gather of (x, reach) per side
    js = jnp.clip((lo_s - begin)[seg] + pos, 0, n - 1)
    i = (seg // n_rows).astype(jnp.int32)
    xr = jnp.concatenate([x, reach[:, None]], axis=1)
    xr_i, x_j = xr[i], x[order][js]
    r = xr_i[:, :d] - x_j
    dist2 = sum_components(r * r)
    # inactive clouds sort last (key imax) and are in no row's run
    keep = valid & (dist2 < xr_i[:, d] * xr_i[:, d])
    return dict(n=n, i=i, js=js, order=order, keep=keep, dist2=dist2, act=act, s_i=s_i,
                need_cand=need_cand, need_stencil=need_stencil, id_over=id_over,
                over_c=need_cand > cap_c, over_s=need_stencil > S)


def stencil_room(need: int, dim: int) -> int:
    """The stencil half-width a run allocates for a state that needs ``need``: a capacity's
    stencil is static, so each growth is a compile of the run's chunk, while a wider stencil
    costs each cloud (2S + 1)^(d − 1) row bisections and nothing for the rows beyond its own
    reach. In d ≤ 2 the rows are cheap and the room is 2 · need + 2 (a Noh run's smoothing
    lengths spread 4:1 as its shock compresses the clouds); in 3D (2S + 1)² rows are not, and
    the room is need + 1. Bounded by :data:`STENCIL_MAX`."""
    need = max(int(need), 1)
    return min(STENCIL_MAX, 2 * need + 2 if dim <= 2 else need + 1)


def gather_needs(x, h, active, support: float = 2.0):
    """What the gather search of a state needs, with no capacity (jittable; ``support``
    static): a dict of the stencil half-width (``stencil``), the candidates of the ragged list
    at that stencil (``candidates``), the pairs (``pairs``), the most pairs of one cloud
    (``cloud``) and the cell-id overflow flag (``id_overflow``) — the counts
    :func:`find_pair_list` and :func:`find_gather` find, so that a capacity sized from them
    holds the state. It goes through the stencil's rows one at a time and each row's run of
    clouds one entry at a time (loops of traced length), so one compiled program serves every
    state of a size: sizing a capacity costs no compile of its own."""
    fr = _cell_frame(x, h, active, support)
    n, d, ityp = fr["n"], fr["d"], fr["ityp"]
    s_i, reach, order = fr["s_i"], fr["reach"], fr["order"]
    span = 2 * fr["need_stencil"] + 1
    n_rows = span ** (d - 1)
    xr = jnp.concatenate([x, reach[:, None]], axis=1)
    x_sorted = x[order]

    def row(q, acc):
        cand, count = acc
        offs, rest = [], q
        for _ in range(d - 1):
            offs.append(rest % span - fr["need_stencil"])
            rest = rest // span
        rows = jnp.stack(offs).reshape(1, d - 1) if d > 1 else jnp.zeros((1, 0), ityp)
        ok, lo_s, hi_s = _row_runs(fr, x, rows, s_i)
        length = jnp.where(ok[:, 0], jnp.maximum(hi_s[:, 0] - lo_s[:, 0], 0), 0)

        def entry(k, c):
            js = jnp.clip(lo_s[:, 0] + k, 0, n - 1)
            r = xr[:, :d] - x_sorted[js]
            keep = (k < length) & (sum_components(r * r) < xr[:, d] * xr[:, d])
            return c + keep.astype(jnp.int32)

        count = jax.lax.fori_loop(0, jnp.max(length), entry, count)
        return cand + jnp.sum(length.astype(ityp)), count

    cand, count = jax.lax.fori_loop(0, n_rows, row, (jnp.asarray(0, ityp),
                                                     jnp.zeros((n,), jnp.int32)))
    return dict(stencil=fr["need_stencil"], candidates=cand, pairs=jnp.sum(count.astype(ityp)),
                cloud=jnp.max(count), id_overflow=fr["id_over"])


_needs_jit = jax.jit(gather_needs, static_argnums=(3,))


def needs_programs() -> int:
    """The programs :func:`state_needs` has compiled so far (one per size, dtype and support,
    whatever the state)."""
    return _needs_jit._cache_size()


def state_needs(x, h, active, support: float = 2.0) -> dict:
    """:func:`gather_needs` of a state (outside jit) as Python ints (and the cell-id overflow
    flag), refusing with :class:`~pecm_jax.exceptions.InputError` what no capacity can take:
    cell ids that overflow, or smoothing lengths spread wider than :data:`STENCIL_MAX` : 1."""
    nd = {k: int(v) if k != "id_overflow" else bool(v)
          for k, v in _needs_jit(jnp.asarray(x), jnp.asarray(h), jnp.asarray(active),
                                 float(support)).items()}
    if nd["id_overflow"]:
        raise InputError("the clouds spread over more cells than the cell ids can count; "
                         "turn on float64 (x64) or bound the domain")
    if nd["stencil"] > STENCIL_MAX:
        raise InputError(f"the smoothing lengths spread {nd['stencil']}:1, more than the "
                         f"gather search takes ({STENCIL_MAX}:1)")
    return nd


def find_gather(x, h, active, capacity: GatherCapacity, support: float = 2.0):
    """The gather neighbours of every cloud, |**r**_ij| < support · h_i (the self pair
    included), in free space (jittable; ``capacity`` and ``support`` static), as a
    :class:`NeighbourTable` (``sees`` marks them all; ``seen`` those where j's kernel reaches i
    too; ``need_cell`` holds the candidates needed, ``need_cloud`` the table slots).

    Where the smoothing lengths vary (a shock compresses the clouds ×16 behind it, and their h
    by 4), a cell list sized by the largest reach makes every cloud scan the 3^d cells of that
    reach: a compressed cloud then tests some 9 × 144 candidates for its ~20 neighbours. Here the
    cells have the side of the *smallest* reach, and each cloud scans the cells within its own
    reach: s_i = ⌈reach_i / cell⌉ cells either way along each axis. With the cells' ids
    row-major (x fastest) and the clouds sorted by id, each row of a cloud's stencil is one
    contiguous run of the sorted clouds, found by two bisections; the runs of all clouds are
    laid end to end in one ragged candidate list of static length ``capacity.candidates``, so
    the work follows the candidates that exist. Overflow (more candidates, table slots or
    stencil cells than the capacity) is flagged with the counts needed, never dropped silently.
    Periodic axes are not supported (:func:`find_neighbours` takes them). Returns the table
    and the stencil half-width needed."""
    g = _gather_candidates(x, h, active, capacity.candidates, capacity.stencil, support)
    n, i, keep, dist2, act = (g[k] for k in ("n", "i", "keep", "dist2", "act"))
    j = g["order"][g["js"]].astype(jnp.int32)
    reach = support * h
    count = jax.ops.segment_sum(keep.astype(jnp.int32), i, num_segments=n)
    first = jnp.cumsum(count) - count
    rank = jnp.cumsum(keep.astype(jnp.int32)) - 1 - first[i]
    per_cloud = capacity.per_cloud
    dest = jnp.where(keep & (rank < per_cloud), rank, per_cloud)
    idx = jnp.full((n, per_cloud + 1), n, jnp.int32).at[i, dest].set(j)[:, :per_cloud]
    seen_pair = keep & (dist2 < reach[j] * reach[j])
    seen = jnp.zeros((n, per_cloud + 1), bool).at[i, dest].set(seen_pair)[:, :per_cloud]
    sees = idx < n
    need_cloud = jnp.max(count).astype(jnp.int32)
    overflow = g["over_c"] | (need_cloud > per_cloud) | g["over_s"] | g["id_over"]
    first_over = jnp.argmax(jnp.where(act, jnp.where(g["over_s"], g["s_i"], count), -1)
                            ).astype(jnp.int32)
    return NeighbourTable(
        idx=idx, sees=sees, seen=seen, count=count, overflow=overflow,
        need_cell=jnp.minimum(g["need_cand"], jnp.iinfo(jnp.int32).max).astype(jnp.int32),
        need_cloud=need_cloud, short_period=jnp.asarray(False), id_overflow=g["id_over"],
        first_overflow=first_over, per_cell=capacity.candidates, per_cloud=per_cloud
    ), g["need_stencil"]


def allocate_gather(x, h, active, support: float = 2.0, headroom: float = 1.25
                    ) -> GatherCapacity:
    """The gather capacity for a state (outside jit): ``headroom`` × its needs. Raises
    :class:`~pecm_jax.exceptions.InputError` when the reaches spread wider than
    :data:`STENCIL_MAX` : 1, the cell ids overflow, or the lists exceed their memory bounds."""
    n = int(np.shape(x)[0])
    nd = state_needs(x, h, active, support)
    cap = GatherCapacity(max(n, 1), 1, 1).grown(nd["candidates"], nd["cloud"], nd["stencil"],
                                                headroom)
    if cap.candidates > MAX_CANDIDATES or n * cap.per_cloud > MAX_TABLE:
        raise InputError(f"the gather search needs {cap.candidates} candidates and {n} x "
                         f"{cap.per_cloud} table entries, more than the memory bounds "
                         f"({MAX_CANDIDATES}, {MAX_TABLE})")
    return cap



# ----- the pair list: the gather search's pairs end to end, no padding per cloud ---------------

#: the largest pair list a run may allocate (pairs): a pair pass keeps a few dozen float64
#: temporaries per pair
MAX_PAIRS = MAX_TABLE


@dataclasses.dataclass(frozen=True)
class PairCapacity:
    """Static capacity of :func:`find_pair_list`: ``candidates`` slots of the gather search's
    ragged candidate list, ``pairs`` slots of the pair list (all clouds together) and the
    largest ``stencil`` half-width (in cells) a cloud may need."""

    candidates: int
    pairs: int
    stencil: int

    def __post_init__(self):
        _check_stencil_capacity(self, "pair")

    def grown(self, need_candidates: int, need_pairs: int, need_stencil: int,
              factor: float = 1.25) -> "PairCapacity":
        """A capacity holding the needs with headroom (never below the present one)."""
        up = lambda need, have: max(have, int(math.ceil(factor * max(int(need), 1) / 64.0)) * 64)
        return PairCapacity(up(need_candidates, self.candidates), up(need_pairs, self.pairs),
                            min(STENCIL_MAX, max(self.stencil, int(need_stencil))))

    def fits(self) -> bool:
        """Within the memory bounds (:data:`MAX_CANDIDATES`, :data:`MAX_PAIRS`)."""
        return self.candidates <= MAX_CANDIDATES and self.pairs <= MAX_PAIRS


class PairList(eqx.Module):
    """The directed pairs (i, j) with |**r**_ij| < support · h_i (the self pair included), end to
    end: ``i`` non-decreasing, the slots past the pairs found padding (``mask`` False, i = j =
    N − 1, so that ``i`` stays sorted and every gather reads a real cloud). ``count[i]``: the
    pairs of cloud i. Overflow and the needs as in :class:`NeighbourTable`: the candidates, the
    pairs and the stencil half-width needed, and the first cloud whose pairs did not fit."""

    i: Int[Array, " P"]
    j: Int[Array, " P"]
    mask: Bool[Array, " P"]
    count: Int[Array, " N"]
    overflow: Bool[Array, ""]
    need_candidates: Int[Array, ""]
    need_pairs: Int[Array, ""]
    need_stencil: Int[Array, ""]
    id_overflow: Bool[Array, ""]
    first_overflow: Int[Array, ""]
    pairs: int = eqx.field(static=True)


def compact(keep, size: int):
    """The indices of the True entries of ``keep``, in order, in ``size`` static slots: a
    prefix sum gives each its slot and one scatter writes its index there (jittable). Returns
    (indices (the slots past the count read 0), the slots used, the count needed, each
    entry's slot); a count above ``size`` is the caller's overflow, never a silent cut."""
    slot = jnp.cumsum(keep.astype(jnp.int32)) - 1
    need = slot[-1] + 1
    dest = jnp.where(keep & (slot < size), slot, size)
    src = jnp.zeros((size + 1,), jnp.int32).at[dest].set(
        jnp.arange(keep.shape[0], dtype=jnp.int32))[:size]
    return src, jnp.arange(size) < need, need, slot


def find_pair_list(x, h, active, capacity: PairCapacity, support: float = 2.0) -> PairList:
    """The gather pairs of every cloud (those of :func:`find_gather`) as one list of static
    length ``capacity.pairs`` (jittable; ``capacity`` and ``support`` static), in free space.

    The candidates of :func:`find_gather` are already cloud-major; the pairs among them are
    moved to the front in that order (a prefix sum gives each its slot), so a pass over the
    list costs the pairs that exist, where a padded table costs N × the most pairs of any cloud
    (on a Noh run, four times the mean: the clouds ahead of the shock see the dense ones behind
    it). A list longer than its capacity is flagged with the pairs needed, never cut silently."""
    g = _gather_candidates(x, h, active, capacity.candidates, capacity.stencil, support)
    n, i, keep, act = (g[k] for k in ("n", "i", "keep", "act"))
    p = capacity.pairs
    src, mask, need_pairs, slot = compact(keep, p)
    last = jnp.asarray(max(n - 1, 0), jnp.int32)
    pi = jnp.where(mask, i[src], last)
    pj = jnp.where(mask, g["order"][g["js"][src]].astype(jnp.int32), last)
    count = jax.ops.segment_sum(keep.astype(jnp.int32), i, num_segments=n)
    over_p = need_pairs > p
    overflow = g["over_c"] | over_p | g["over_s"] | g["id_over"]
    # the first cloud that did not fit: the one of the first pair past the list, or of the
    # widest stencil, or (candidates) the fullest
    cut = i[jnp.argmax(keep & (slot >= p))]
    first_over = jnp.where(over_p & ~g["over_c"], cut, jnp.argmax(
        jnp.where(act, jnp.where(g["over_s"], g["s_i"], count), -1))).astype(jnp.int32)
    i32 = lambda a: jnp.minimum(a, jnp.iinfo(jnp.int32).max).astype(jnp.int32)
    return PairList(i=pi, j=pj, mask=mask, count=count, overflow=overflow,
                    need_candidates=i32(g["need_cand"]), need_pairs=i32(need_pairs),
                    need_stencil=g["need_stencil"].astype(jnp.int32), id_overflow=g["id_over"],
                    first_overflow=first_over, pairs=p)



def largest_capacity(caps):
    """One capacity every one of ``caps`` (all of one kind) fits in: the largest of each
    count (a batch of runs shares one static capacity)."""
    kind = type(caps[0])
    if any(type(c) is not kind for c in caps):
        raise InputError(f"capacities of different kinds cannot be merged: "
                         f"{sorted({type(c).__name__ for c in caps})}")
    return kind(*(max(getattr(c, f.name) for c in caps) for f in dataclasses.fields(kind)))


def allocate_pair_list(x, h, active, support: float = 2.0, headroom: float = 1.25
                       ) -> PairCapacity:
    """The pair-list capacity for a state (outside jit): ``headroom`` × its needs. Raises
    :class:`~pecm_jax.exceptions.InputError` when the reaches spread wider than
    :data:`STENCIL_MAX` : 1, the cell ids overflow, or the lists exceed their memory bounds."""
    n = int(np.shape(x)[0])
    nd = state_needs(x, h, active, support)
    cap = PairCapacity(max(n, 1), max(n, 1), 1).grown(nd["candidates"], nd["pairs"],
                                                      nd["stencil"], headroom)
    if not cap.fits():
        raise InputError(f"the pair list needs {cap.candidates} candidates and {cap.pairs} "
                         f"pairs, more than the memory bounds ({MAX_CANDIDATES}, {MAX_PAIRS})")
    return cap


def pair_list_pairs(pl: PairList):
    """The pairs (i, j) of a list as numpy arrays (outside jit; for tests)."""
    m = np.asarray(pl.mask)
    return np.asarray(pl.i)[m], np.asarray(pl.j)[m]
