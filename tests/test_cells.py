"""The cell-list neighbour table for d = 1, 2, 3 (pecm_jax.cells) against brute force.

Every table the tests build is compared pair for pair with the N² reference
(``brute_force_pairs``): adversarial smoothing lengths (a 30x spread), clouds far outside the
initial region, clustered clouds, inactive and non-finite clouds, periodic boxes, both kernel
radii; and the capacity contract: a table too small says so with the counts needed, never
drops a pair silently, and the grown capacity reproduces brute force."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax.cells as cells
from pecm_jax.cells import (CellCapacity, allocate_cells, brute_force_pairs, find_neighbours,
                            table_pairs)
from pecm_jax.exceptions import InputError


def _pairs(t, which):
    i, j = table_pairs(t, which)
    return set(zip(i.tolist(), j.tolist()))


def _reference(x, h, act, kernel_h, box):
    i, j = brute_force_pairs(x, h, act, 2.0, kernel_h, box)
    return set(zip(i.tolist(), j.tolist()))


_find = jax.jit(find_neighbours, static_argnums=(3, 4, 5, 6))


def _table(x, h, act, kernel_h="h_i", box=None, capacity=None):
    """The table with ``capacity``, by default one that holds any state of these N clouds
    (N per cell, N per cloud), so that the cases of one d share one compiled program; the
    capacity contract has its own tests below."""
    n = len(x)
    cap = capacity or CellCapacity(n, n)
    box = None if box is None else tuple(None if b is None else tuple(b) for b in box)
    return _find(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), cap, 2.0, kernel_h, box)


def _assert_exact(x, h, act, kernel_h="h_i", box=None):
    t = _table(x, h, act, kernel_h, box)
    assert not bool(t.overflow)
    ref = _reference(x, h, act, kernel_h, box)
    assert _pairs(t, "sees") == ref
    assert _pairs(t, "seen") == {(j, i) for i, j in ref}
    # the candidates hold both directions (exactly their union for the gather radius), no
    # slot twice
    both = ref | {(j, i) for i, j in ref}
    cand = _pairs(t, "candidates")
    assert cand == both if kernel_h == "h_i" else cand >= both
    assert int(np.sum(np.asarray(t.idx) < len(x))) == int(np.sum(np.asarray(t.count)))
    return t, ref


def _adversarial(d, n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, d))
    h = 0.01 * np.exp(rng.uniform(0.0, np.log(30.0), n))          # a 30x spread
    act = rng.uniform(size=n) > 0.1
    x[:15] += 40.0                                                   # far outside the region
    x[15:18] -= 1e3
    return x, h, act


@pytest.mark.parametrize("kernel_h", ["h_i", pytest.param("h_ij", marks=pytest.mark.slow)])
@pytest.mark.parametrize("d", [pytest.param(1, marks=pytest.mark.slow), 2,
                               pytest.param(3, marks=pytest.mark.slow)])
def test_adversarial_smoothing_lengths_and_far_clouds_match_brute_force(d, kernel_h):
    x, h, act = _adversarial(d)
    _, ref = _assert_exact(x, h, act, kernel_h)
    assert len(ref) > 5 * len(x)            # not a trivially sparse case (7x to 40x)


def test_clustered_clouds_and_non_finite_ones_match_brute_force():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0.0, 0.01, (150, 2)), rng.uniform(-1, 1, (150, 2))])
    h = np.full(300, 0.02)
    act = np.ones(300, bool)
    x[7] = np.nan                     # a cloud with a non-finite x takes no part
    h[9] = np.inf
    t, ref = _assert_exact(x, h, act)
    assert not any(7 in p or 9 in p for p in ref)
    assert int(t.count[7]) == 0 and int(t.count[9]) == 0


@pytest.mark.parametrize("d", [pytest.param(1, marks=pytest.mark.slow), 2,
                               pytest.param(3, marks=pytest.mark.slow)])
def test_periodic_boxes_use_the_minimum_image(d):
    rng = np.random.default_rng(2)
    n = 300
    x = rng.uniform(0.0, 1.0, (n, d))
    x[:10] += 3.0                     # a cloud outside the box wraps into it
    box = [(0.0, 1.0)] * d
    h = np.full(n, 0.05)
    t, ref = _assert_exact(x, h, np.ones(n, bool), box=box)
    # pairs across the boundary exist and are found
    xs = np.mod(x, 1.0)
    across = [(i, j) for i, j in ref if np.any(np.abs(xs[i] - xs[j]) > 0.5)]
    assert len(across) > 0
    # mixed: periodic in x, free in y
    if d == 2:
        _assert_exact(x, h, np.ones(n, bool), box=[(0.0, 1.0), None])


def test_lattice_neighbour_count():
    """A square lattice at h = 1.5 ΔX: every interior cloud has the 25 lattice points of
    |r| < 3 ΔX (i² + j² < 9, self included)."""
    ax = np.arange(15, dtype=float)
    x = np.stack(np.meshgrid(ax, ax, indexing="ij"), -1).reshape(-1, 2)
    t = _table(x, np.full(len(x), 1.5), np.ones(len(x), bool), capacity=CellCapacity(16, 32))
    interior = np.all((x >= 3) & (x <= 11), axis=1)
    assert np.all(np.asarray(t.count)[interior] == 25)


@pytest.mark.slow
def test_a_small_table_overflows_with_the_counts_needed_and_the_grown_one_is_exact():
    x, h, act = _adversarial(2, seed=3)
    t0 = _table(x, h, act)
    need_cell, need_cloud = int(t0.need_cell), int(t0.need_cloud)
    for cap in (CellCapacity(need_cell - 1, need_cloud), CellCapacity(need_cell, need_cloud - 1)):
        t = _table(x, h, act, capacity=cap)
        assert bool(t.overflow)
        # the cell count is exact; the candidates beyond a full cell's slots are not scanned, so
        # with a cell overflow the per-cloud count is a lower bound (grow, then measure again)
        assert int(t.need_cell) == need_cell
        assert int(t.need_cloud) == need_cloud if cap.per_cell >= need_cell else \
            int(t.need_cloud) <= need_cloud
        # the cloud it names is one whose candidates did not fit
        c = int(t.first_overflow)
        assert act[c] and (int(t.count[c]) > cap.per_cloud or need_cell > cap.per_cell)
    grown = CellCapacity(1, 1).grown(need_cell, need_cloud)
    assert grown.per_cell >= need_cell and grown.per_cloud >= need_cloud
    t = _table(x, h, act, capacity=grown)
    assert not bool(t.overflow) and _pairs(t, "sees") == _reference(x, h, act, "h_i", None)


@pytest.mark.slow
def test_inside_jit_the_capacity_is_static_and_the_table_follows_moving_clouds():
    """One compiled program serves states that move (free space: the clouds expand 5x, so the
    capacity of the densest state holds them all)."""
    x, h, act = _adversarial(2, seed=4)
    cap = allocate_cells(x, h, act)
    need = _table(x, h, act)         # allocate_cells holds what the state needs, with headroom
    assert cap.per_cell >= 1.25 * int(need.need_cell) >= cap.per_cell - 1
    assert cap.per_cloud >= 1.25 * int(need.need_cloud) >= cap.per_cloud - 1
    traces = []

    def counted(*args):
        traces.append(1)
        return find_neighbours(*args)

    f = jax.jit(counted, static_argnums=(3, 4, 5, 6))
    for scale in (1.0, 2.0, 5.0):
        t = f(jnp.asarray(x * scale), jnp.asarray(h), jnp.asarray(act), cap, 2.0, "h_i", None)
        assert not bool(t.overflow)
        assert _pairs(t, "sees") == _reference(x * scale, h, act, "h_i", None)
    assert len(traces) == 1


def test_bad_input_is_refused():
    x = np.zeros((4, 2))
    h = np.ones(4)
    act = np.ones(4, bool)
    with pytest.raises(InputError, match=r"shape \(N, d\)"):
        _table(np.zeros((4, 4)), h, act, capacity=CellCapacity(4, 4))
    with pytest.raises(InputError, match="kernel_h"):
        _table(x, h, act, kernel_h="h_max", capacity=CellCapacity(4, 4))
    with pytest.raises(InputError, match="one entry per axis"):
        _table(x, h, act, box=[(0.0, 1.0)], capacity=CellCapacity(4, 4))
    with pytest.raises(InputError, match="per_cloud"):
        CellCapacity(4, 0)
    # a period shorter than three supports
    with pytest.raises(InputError, match="shorter than three kernel supports"):
        allocate_cells(np.random.default_rng(0).uniform(0, 1, (50, 2)), np.full(50, 0.2),
                       np.ones(50, bool), box=[(0.0, 1.0)] * 2)


def test_the_scan_in_blocks_gives_the_same_table(monkeypatch):
    """The candidate scan goes through the clouds in blocks (bounded temporaries): with blocks
    of a few clouds, the last one partial, the table is the one-block table, slot for slot."""
    x, h, act = _adversarial(2, seed=5)
    cap = CellCapacity(len(x), 64)
    whole = _table(x, h, act, capacity=cap)
    monkeypatch.setattr(cells, "BLOCK_ENTRIES", 7 * 9 * len(x))      # blocks of 7 clouds
    blocked = jax.jit(cells.find_neighbours, static_argnums=(3, 4, 5, 6))(
        jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), cap, 2.0, "h_i", None)
    for k in ("idx", "sees", "seen", "count", "need_cloud", "need_cell", "overflow"):
        np.testing.assert_array_equal(np.asarray(getattr(blocked, k)),
                                      np.asarray(getattr(whole, k)), err_msg=k)


# ----- the gather search (find_gather): a stencil per cloud, one ragged candidate list ---------

_gather = jax.jit(cells.find_gather, static_argnums=(3, 4))


def _assert_gather_exact(x, h, act, capacity=None):
    cap = capacity or cells.allocate_gather(x, h, act)
    t, _ = _gather(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), cap, 2.0)
    assert not bool(t.overflow)
    ref = _reference(x, h, act, "h_i", None)
    assert _pairs(t, "sees") == ref
    seen = {(i, j) for i, j in ref if np.linalg.norm(x[i] - x[j]) < 2.0 * h[j]}
    assert _pairs(t, "seen") == seen
    return t, ref


@pytest.mark.slow
@pytest.mark.parametrize("d", [1, 2, 3])
def test_gather_search_matches_brute_force_with_a_30x_spread_and_far_clouds(d):
    x, h, act = _adversarial(d)
    _, ref = _assert_gather_exact(x, h, act)
    assert len(ref) > 3 * len(x)


_pair_list = jax.jit(cells.find_pair_list, static_argnums=(3, 4))


def _assert_pair_list_exact(x, h, act, capacity=None):
    cap = capacity or cells.allocate_pair_list(x, h, act)
    pl = _pair_list(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), cap, 2.0)
    assert not bool(pl.overflow)
    i, j = cells.pair_list_pairs(pl)
    assert np.all(np.diff(np.asarray(pl.i)) >= 0)           # sorted, padding included
    pairs = set(zip(i.tolist(), j.tolist()))
    assert len(pairs) == len(i)                              # no pair twice
    assert pairs == _reference(x, h, act, "h_i", None)
    assert int(pl.need_pairs) == len(i)
    np.testing.assert_array_equal(np.asarray(pl.count), np.bincount(i, minlength=len(x)))
    return pl


@pytest.mark.parametrize("layout", [pytest.param("table", marks=pytest.mark.slow), "list"])
def test_gather_search_with_clustered_and_non_finite_clouds(layout):
    """Clustered clouds (150 within 0.01 of the origin) among scattered ones, one with a NaN
    position and one with an infinite h: exact, and the two non-finite clouds in no pair —
    into the padded table and into the pair list."""
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0.0, 0.01, (150, 2)), rng.uniform(-1, 1, (150, 2))])
    h = np.full(300, 0.02)
    act = np.ones(300, bool)
    x[7] = np.nan
    h[9] = np.inf
    if layout == "table":
        t, ref = _assert_gather_exact(x, h, act)
        assert not any(7 in p or 9 in p for p in ref)
    else:
        t = _assert_pair_list_exact(x, h, act)
    assert int(t.count[7]) == 0 and int(t.count[9]) == 0


@pytest.mark.slow
def test_gather_search_overflows_with_its_needs_and_the_grown_capacity_is_exact():
    x, h, act = _adversarial(2)
    cap = cells.allocate_gather(x, h, act)
    for small in (cells.GatherCapacity(cap.candidates // 2, cap.per_cloud, cap.stencil),
                  cells.GatherCapacity(cap.candidates, cap.per_cloud // 2, cap.stencil),
                  cells.GatherCapacity(cap.candidates, cap.per_cloud, 1)):
        t, s_need = _gather(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), small, 2.0)
        assert bool(t.overflow)
        grown = small.grown(int(t.need_cell), int(t.need_cloud), int(s_need))
        _assert_gather_exact(x, h, act, grown)


@pytest.mark.parametrize("d", [pytest.param(1, marks=pytest.mark.slow), 2,
                               pytest.param(3, marks=pytest.mark.slow)])
def test_pair_list_matches_brute_force_with_a_30x_spread_and_far_clouds(d):
    x, h, act = _adversarial(d)
    _assert_pair_list_exact(x, h, act)


def test_pair_list_overflows_with_its_needs_and_the_grown_capacity_is_exact():
    """Too few candidate slots, pair slots or stencil cells: the list is flagged with the
    counts needed (the pairs' count exact when the candidates fit), and the capacity grown
    from them holds every pair."""
    x, h, act = _adversarial(2)
    cap = cells.allocate_pair_list(x, h, act)
    full = _pair_list(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), cap, 2.0)
    for small in (cells.PairCapacity(cap.candidates // 2, cap.pairs, cap.stencil),
                  cells.PairCapacity(cap.candidates, int(full.need_pairs) - 1, cap.stencil),
                  cells.PairCapacity(cap.candidates, cap.pairs, 1)):
        pl = _pair_list(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), small, 2.0)
        assert bool(pl.overflow)
        if small.candidates == cap.candidates and small.stencil == cap.stencil:
            assert int(pl.need_pairs) == int(full.need_pairs)
            assert int(pl.count[pl.first_overflow]) > 0
        grown = small.grown(int(pl.need_candidates), int(pl.need_pairs), int(pl.need_stencil))
        _assert_pair_list_exact(x, h, act, grown)


@pytest.mark.parametrize("d", [pytest.param(1, marks=pytest.mark.slow), 2,
                               pytest.param(3, marks=pytest.mark.slow)])
def test_gather_needs_are_the_searchs_counts_without_a_capacity(d):
    """gather_needs counts, with no capacity, what the search finds: the stencil, the
    candidates at that stencil, the pairs (the brute-force count) and the most pairs of one
    cloud; sizing a capacity from one state and then another of the same size compiles
    nothing new (one program serves every state of a size)."""
    x, h, act = _adversarial(d)
    nd = cells.state_needs(x, h, act, 2.0)
    ref = _reference(x, h, act, "h_i", None)
    assert nd["pairs"] == len(ref)
    assert nd["cloud"] == max(np.bincount([i for i, _ in ref], minlength=len(x)))
    exact = cells.PairCapacity(nd["candidates"], nd["pairs"], nd["stencil"])
    pl = _pair_list(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), exact, 2.0)
    assert not bool(pl.overflow)
    assert (int(pl.need_candidates), int(pl.need_stencil)) == (nd["candidates"], nd["stencil"])
    # one fewer of any of them overflows
    for small in (cells.PairCapacity(nd["candidates"] - 1, nd["pairs"], nd["stencil"]),
                  cells.PairCapacity(nd["candidates"], nd["pairs"] - 1, nd["stencil"]),
                  cells.PairCapacity(nd["candidates"], nd["pairs"], nd["stencil"] - 1)):
        assert bool(_pair_list(jnp.asarray(x), jnp.asarray(h), jnp.asarray(act), small,
                               2.0).overflow)
    before = cells.needs_programs()
    cells.allocate_pair_list(x * 1.5, h * 0.9, act)
    cells.allocate_gather(x, h * 1.1, act)
    assert cells.needs_programs() == before


@pytest.mark.slow
def test_gather_search_cost_follows_the_compressed_clouds():
    """A Noh-like cloud (the inner disc 16x denser, with h/4): the gather search tests a few
    times the pairs that exist, where the cell list of the largest reach scans 9 × its
    fullest cell for every cloud."""
    g = (np.arange(60) + 0.5) / 60 - 0.5
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    r = np.linalg.norm(x, axis=1)
    inner = r < 0.25
    x[inner] *= 0.25                       # the inner disc squeezed ×16 in area
    h = np.where(inner, 0.25, 1.0) * 1.5 / 60
    act = np.ones(len(x), bool)
    t, ref = _assert_gather_exact(x, h, act)
    cell_cap = allocate_cells(x, h, act, 2.0, "h_i", None, headroom=1.0)
    cell_slots = len(x) * 9 * cell_cap.per_cell
    assert int(t.need_cell) < 6 * len(ref)
    assert int(t.need_cell) * 4 < cell_slots
