"""Sweeps of d-dimensional runs (:func:`pecm_jax.sweep.sweep`): members of several resolutions
padded and advanced together under ``jax.vmap`` (one shared pair-list capacity, grown for the
whole batch when a member's pairs outgrow it), or one after another in one program, each ending
where its own run ends; an ensemble of parameter sets of one size under vmap."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from pecm_jax.driver import run
from pecm_jax.scene_nd import build_nd, load_scene_nd
from pecm_jax.sweep import sweep

FIELDS = ("x", "v", "rho", "e", "h")
NOH = load_scene_nd("noh2d").replace(t_end=0.2)


def _same(a, b, tol):
    assert a.ok and b.ok and a.steps == b.steps and a.t == b.t
    for k in FIELDS:
        x, y = np.asarray(getattr(a.clouds, k)), np.asarray(getattr(b.clouds, k))
        assert x.shape == y.shape, k
        assert np.max(np.abs(x - y)) <= tol * max(np.max(np.abs(y)), 1e-300), k


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["vmap", "sequence"])
def test_a_2d_resolution_sweep_equals_separate_runs(layout):
    """Noh 2D at ΔX = 0.2, 0.1 (100 and 400 clouds) to t = 0.2, grown capacity included: each
    member ends in its own run's state (to 1e-12: the batch's vmapped passes may fuse and round
    otherwise) after the same steps."""
    setups = [build_nd(NOH, "pecm", dx=dx) for dx in (0.2, 0.1)]
    res = sweep(setups, layout=layout, progress=False)
    assert res.layout == layout and len(res) == 2
    if layout == "sequence":     # what 'auto' picks for a d-dimensional batch
        assert sweep(setups, progress=False).layout == "sequence"
    for r, s in zip(res.results, setups):
        _same(r, run(s, progress=False), 1e-12)
        assert r.clouds.x.shape == s.clouds.x.shape       # the padding is removed
    if layout == "vmap":       # one capacity for the batch, at least each member's own need
        assert res.results[0].setup.model.capacity == res.results[1].setup.model.capacity


@pytest.mark.slow
def test_an_ensemble_of_parameters_runs_under_vmap_in_one_program():
    """Three (α, β) of Table III's neighbourhood on one Noh 2D lattice under vmap (asked for:
    'auto' runs a d-dimensional batch as a sequence, measured faster on the CPU); each member
    equals its own run, and the members differ."""
    base = build_nd(NOH, "pecm", dx=0.1)
    setups = [dataclasses.replace(base, params=dataclasses.replace(
        base.params, alpha=jnp.asarray(a), beta=jnp.asarray(2.0 * a))) for a in (0.8, 1.0, 1.2)]
    res = sweep(setups, layout="vmap", progress=False)
    assert res.layout == "vmap" and res.compile_time >= 0.0
    for r, s in zip(res.results, setups):
        _same(r, run(s, progress=False), 1e-12)
    assert not np.array_equal(np.asarray(res[0].clouds.rho), np.asarray(res[2].clouds.rho))



def test_buffers_keep_each_members_values_under_vmap():
    """``neighbours.materialise`` under a vmap with the batch's predicate: a member whose first
    value is NaN becomes NaN, every other member keeps its values to the bit (the branch taken
    scales each member by its own 1 or NaN)."""
    import jax
    from pecm_jax.neighbours import materialise
    a = jnp.asarray([[1.5, -2.0, 3.25], [jnp.nan, 1.0, 2.0], [0.0, -0.0, 7.0]])
    t = a * 3.0
    out = jax.vmap(lambda u, v: materialise(u, v, "b"), axis_name="b")(t, a)
    ref = jax.vmap(lambda u, v: materialise(u, v))(t, a)
    assert np.array_equal(np.asarray(out[0]), np.asarray(t[0]))
    assert np.array_equal(np.asarray(out[2]), np.asarray(t[2]))
    assert np.all(np.isnan(np.asarray(out[1])))
    assert np.array_equal(np.asarray(out), np.asarray(ref), equal_nan=True)
    fine = jax.vmap(lambda u, v: materialise(u, v, "b"), axis_name="b")(t[::2], a[::2])
    assert np.array_equal(np.asarray(fine), np.asarray(t[::2]))
