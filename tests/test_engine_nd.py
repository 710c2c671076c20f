"""The d-dimensional pair engine (pecm_jax.engine_nd) and runs of d-dimensional scenes.

- in d = 1 it reproduces the 1D window engine's rates to round-off (its golden check);
- in 2D: a uniform state has zero rates, the n_c = 1 correction makes the continuity equation
  exact for a linear velocity field, the rates of a rotated cloud are the rotated rates;
- runs: the capacity grows without dropping a pair (the same state as a run sized from the
  start), bad scenes and options are refused with the reason.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pecm_jax.cells import (CellCapacity, PairCapacity, allocate_cells,
                            allocate_gather, allocate_pair_list, find_gather, find_neighbours,
                            find_pair_list)
from pecm_jax.driver import initial_capacity, run
from pecm_jax.engine import evaluate_rates
from pecm_jax.engine_nd import evaluate_rates_nd
from pecm_jax.exceptions import InputError
from pecm_jax.integrate import ModelND, advance, init_carry
from pecm_jax.kernels import get_kernel
from pecm_jax.materials import Material
from pecm_jax.neighbours import find_pairs
from pecm_jax.scene import build, load_scene
from pecm_jax.scene_nd import (SceneNDError, build_nd, list_scenes_nd, load_scene_nd,
                               scene_nd_from_dict)
from pecm_jax.scheme import Options, Params
from pecm_jax.state import Clouds, MaterialTable
from pecm_jax.status import Code
from pecm_jax.scheme import eos
from pecm_jax.exact import solve
from pecm_jax.verify_nd import score


def _rates_1d_and_nd(name, method, n_c):
    su = build(load_scene(name), method)
    opts = dataclasses.replace(su.model.opts, n_c=n_c)
    cl = su.clouds
    support = get_kernel(opts.kernel).support
    mats, cap1 = su.model.mats, su.model.capacity

    @jax.jit                                  # one program each, not op by op
    def rates_1d(cl, params):
        pairs = find_pairs(cl.x, cl.h, cl.active, cap1, support, opts.kernel_h)
        return evaluate_rates(cl, pairs, mats, params, opts)

    cn = eqx.tree_at(lambda c: (c.x, c.v), cl, (cl.x[:, None], cl.v[:, None]))
    cap = allocate_cells(cn.x, cn.h, cn.active, support, opts.kernel_h)

    @jax.jit
    def rates_nd(cn, params):
        table = find_neighbours(cn.x, cn.h, cn.active, cap, support, opts.kernel_h)
        return evaluate_rates_nd(cn, table, mats, params, opts)

    return cl, rates_1d(cl, su.params), rates_nd(cn, su.params)


CASES_1D = [("sod", "pecm", 0)]
CASES_1D_SLOW = [("model2", "rkpm", 1), ("sod", "pecm", 1), ("sod", "rkpm", 0), ("noh", "pecm", 1), ("noh", "rkpm", 1),
                 ("model2", "pecm", 0)]


@pytest.mark.parametrize("name,method,n_c", CASES_1D + [pytest.param(*c, marks=pytest.mark.slow)
                                                        for c in CASES_1D_SLOW])
def test_d1_reproduces_the_1d_engine(name, method, n_c):
    """The d-dimensional engine in d = 1 (a cell list, the vector forms of eqs. 13–15 and
    23–25, the (d + 1) × (d + 1) correction) gives the 1D window engine's rates to 1e-12 of
    their scale, on the shipped scenes as built (ghost clouds included)."""
    cl, r1, r2 = _rates_1d_and_nd(name, method, n_c)
    act = np.asarray(cl.active)
    for k in ("rho", "v", "e", "h"):
        a = np.asarray(getattr(r1, k))[act]
        b = np.asarray(getattr(r2, k)).reshape(-1)[act]
        scale = max(float(np.max(np.abs(a))), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, (k, np.max(np.abs(a - b)) / scale)
    assert int(r1.fallback) == int(r2.fallback)


def _periodic_lattice(n, jitter=0.0, seed=0):
    dx = 1.0 / n
    g = (np.arange(n) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    if jitter:
        x = x + jitter * dx * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    return x, dx


def _clouds(x, v, rho, e, h, dx):
    n = x.shape[0]
    f = lambda a: jnp.asarray(a, jnp.float64)
    return Clouds(x=f(x), v=f(v), rho=f(rho), e=f(e), h=f(h), m=f(rho * dx * dx),
                  material=jnp.zeros(n, jnp.int32), district=jnp.zeros(n, jnp.int32),
                  ghost=jnp.zeros(n, bool), active=jnp.ones(n, bool))


def _rates_2d(cl, opts, params=None, box=((0.0, 1.0), (0.0, 1.0))):
    mats = MaterialTable.from_materials([Material(gamma=1.4)])
    support = get_kernel(opts.kernel).support
    cap = allocate_cells(cl.x, cl.h, cl.active, support, opts.kernel_h, box)
    return _RATES_2D(cl, mats, params or Params.make(), cap, opts, box)


def _rates_jit(cl, mats, params, cap, opts, box):
    support = get_kernel(opts.kernel).support
    table = find_neighbours(cl.x, cl.h, cl.active, cap, support, opts.kernel_h, box)
    return evaluate_rates_nd(cl, table, mats, params, opts, box=box)


_RATES_2D = jax.jit(_rates_jit, static_argnums=(3, 4, 5))


@pytest.mark.parametrize("method", ["pecm", pytest.param("rkpm", marks=pytest.mark.slow)])
def test_uniform_state_has_zero_rates_2d(method):
    """A uniform state at rest on a periodic square lattice: every rate vanishes (the 2D form
    of the paper's Model 2 check), to round-off of the pressure scale."""
    x, dx = _periodic_lattice(16)
    n = x.shape[0]
    cl = _clouds(x, np.zeros((n, 2)), np.ones(n), np.full(n, 2.5), np.full(n, 1.5 * dx), dx)
    r = _rates_2d(cl, Options(method=method))
    for k in ("rho", "v", "e"):
        assert float(jnp.max(jnp.abs(getattr(r, k)))) < 1e-11, k


@pytest.mark.parametrize("method,n_c", [("pecm", 1),
                                        pytest.param("rkpm", 0, marks=pytest.mark.slow)])
def test_rates_are_galilean_invariant(method, n_c):
    """A state and the same state moving at a uniform velocity U have the same dρ/dt, dv/dt
    and de/dt (every term reads velocity differences only), on a jittered lattice in free
    space (boundary clouds included), to round-off."""
    x, dx = _periodic_lattice(12, jitter=0.3)
    n = x.shape[0]
    rng = np.random.default_rng(1)
    v = 0.2 * rng.standard_normal((n, 2))
    rho, e = 1.0 + 0.1 * rng.uniform(size=n), 2.0 + 0.5 * rng.uniform(size=n)
    h = np.full(n, 1.5 * dx)
    opts = Options(method=method, n_c=n_c)
    r0 = _rates_2d(_clouds(x, v, rho, e, h, dx), opts, box=None)
    r1 = _rates_2d(_clouds(x, v + np.array([3.0, -2.0]), rho, e, h, dx), opts, box=None)
    for k in ("rho", "v", "e"):
        a, b = np.asarray(getattr(r0, k)), np.asarray(getattr(r1, k))
        assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(a)), k
    # h follows the volume in 2D: h ∝ (m/ρ)^(1/2), dh/dt = −(h/(2ρ)) dρ/dt
    np.testing.assert_allclose(np.asarray(r0.h), -h / (2.0 * rho) * np.asarray(r0.rho),
                               rtol=1e-12, atol=1e-300)


def test_rates_rotate_with_the_cloud():
    """The rates of a state turned by 90° about the centre (each cloud at R x with velocity
    R v) are the turned rates R dv/dt and the same dρ/dt: Noh's inflow, every vector component
    in its place."""
    su = build_nd(load_scene_nd("noh2d"), "pecm", dx=0.1)
    cl = su.clouds
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    x = np.asarray(cl.x)
    xr = x @ rot.T
    opts = su.model.opts
    r = _rates_2d(cl, opts, su.params, box=None)
    cl2 = eqx.tree_at(lambda c: (c.x, c.v), cl, (jnp.asarray(xr), cl.v @ jnp.asarray(rot).T))
    r2 = _rates_2d(cl2, opts, su.params, box=None)
    dv, dv2 = np.asarray(r.v), np.asarray(r2.v)
    np.testing.assert_allclose(dv2, dv @ rot.T, atol=1e-12 * np.abs(dv).max())
    np.testing.assert_allclose(np.asarray(r2.rho), np.asarray(r.rho),
                               atol=1e-12 * np.abs(np.asarray(r.rho)).max())


@pytest.mark.slow
@pytest.mark.parametrize("method,n_c", [("pecm", 1), ("pecm", 0), ("rkpm", 1)])
def test_pair_list_gives_the_table_rates(method, n_c):
    """The rates over the pair list (what free-space runs use) are the rates over the padded
    table of the same search, to 1e-12 of their scale, on a deformed state: a Noh cloud with
    its inner disc squeezed ×4 in area and h halved there, jittered, so that the clouds' counts
    of pairs spread from under half to over 1.4 × their mean."""
    su = build_nd(load_scene_nd("noh2d"), method, dx=0.1)
    cl = su.clouds
    x = np.asarray(cl.x)
    rng = np.random.default_rng(3)
    inner = np.linalg.norm(x, axis=1) < 0.5
    x = np.where(inner[:, None], 0.5 * x, x) + 0.02 * rng.uniform(-1, 1, x.shape)
    h = np.where(inner, 0.5, 1.0) * np.asarray(cl.h)
    rho = np.where(inner, 4.0, 1.0) * np.asarray(cl.rho)
    e = 0.1 + rng.uniform(size=len(h))
    cl = eqx.tree_at(lambda c: (c.x, c.h, c.rho, c.e), cl,
                     tuple(jnp.asarray(a) for a in (x, h, rho, e)))
    opts = dataclasses.replace(su.model.opts, n_c=n_c)
    support = get_kernel(opts.kernel).support
    gcap = allocate_gather(cl.x, cl.h, cl.active, support)
    pcap = allocate_pair_list(cl.x, cl.h, cl.active, support)

    @jax.jit
    def both(cl):
        table, _ = find_gather(cl.x, cl.h, cl.active, gcap, support)
        pl = find_pair_list(cl.x, cl.h, cl.active, pcap, support)
        return (table.count, evaluate_rates_nd(cl, table, su.model.mats, su.params, opts),
                evaluate_rates_nd(cl, pl, su.model.mats, su.params, opts))

    count, ra, rb = both(cl)
    assert int(jnp.max(count)) > 1.4 * float(jnp.mean(count))
    for k in ("rho", "v", "e", "h"):
        a, b = np.asarray(getattr(ra, k)), np.asarray(getattr(rb, k))
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a)), k
    assert int(ra.fallback) == int(rb.fallback)


@pytest.mark.slow
def test_capacity_grows_without_dropping_pairs():
    """A Noh run on the cell list started from a capacity of one cloud per cell grows it
    through the driver's reallocations and ends in the same state as the run on the gather
    search sized from the start (to round-off: the tables hold the same pairs in another
    order)."""
    su = build_nd(load_scene_nd("noh2d").replace(t_end=0.05), "pecm", dx=0.1)
    tiny = dataclasses.replace(su, model=dataclasses.replace(su.model,
                                                             capacity=CellCapacity(1, 1)))
    a = run(tiny, allocate=False, progress=False)
    b = run(su, progress=False)
    assert a.reallocations >= 1 and a.setup.model.capacity != CellCapacity(1, 1)
    assert isinstance(b.setup.model.capacity, PairCapacity)
    assert a.steps == b.steps
    for k in ("x", "v", "rho", "e", "h"):       # a wider table sums in another order
        np.testing.assert_allclose(np.asarray(getattr(a.clouds, k)),
                                   np.asarray(getattr(b.clouds, k)), rtol=1e-12, atol=1e-14)


SCENE = dict(dim=2, t_end=0.1, lattice={"kind": "square", "dx": 0.1},
             domain={"lo": [0.0, 0.0], "hi": [1.0, 1.0], "boundary": "free"},
             region=[{"name": "a", "shape": {"kind": "rectangle", "lo": [0.0, 0.0],
                                             "hi": [1.0, 1.0]},
                      "material": {"eos": "ideal_gas", "gamma": 1.4}, "rho": 1.0, "p": 1.0}])


def _scene(**kw):
    d = {**SCENE, **kw}
    return scene_nd_from_dict(d, source="test.toml")


def test_bad_scenes_are_refused_with_the_reason():
    over = dict(SCENE["region"][0], name="b")
    with pytest.raises(SceneNDError, match="overlap"):
        build_nd(_scene(region=SCENE["region"] + [over]))
    with pytest.raises(SceneNDError, match="unknown boundary kind"):
        _scene(domain={**SCENE["domain"], "boundary": "sticky"})
    with pytest.raises(SceneNDError, match="whole number of lattice rows"):
        build_nd(_scene(domain={"lo": [0.0, 0.0], "hi": [1.05, 1.0], "boundary": "periodic"},
                        region=[dict(SCENE["region"][0], shape={"kind": "rectangle",
                                                                 "lo": [0.0, 0.0],
                                                                 "hi": [1.05, 1.0]})]))
    gap = dict(SCENE["region"][0], shape={"kind": "rectangle", "lo": [0.0, 0.0],
                                          "hi": [0.5, 1.0]})
    with pytest.raises(SceneNDError, match="gap"):
        build_nd(_scene(region=[gap]))
    with pytest.raises(SceneNDError, match="test.toml"):
        _scene(lattice={"kind": "square", "dx": -1.0})


def test_one_dimensional_options_are_refused_in_2d():
    su = build_nd(_scene())
    with pytest.raises(InputError, match="one-dimensional"):
        dataclasses.replace(su.model, opts=Options(method="pecm", terms="godunov",
                                                   kernel_h="h_ij"))
    with pytest.raises(InputError, match="one-dimensional"):
        build_nd(_scene(), options={"reconstruct": "van_leer"})
    with pytest.raises(InputError, match="2-dimensional"):
        m = ModelND(mats=su.model.mats, t_end=su.model.t_end, opts=su.model.opts,
                    capacity=CellCapacity(4, 8), n_clouds=4, dim=2)
        c1 = eqx.tree_at(lambda c: (c.x, c.v), su.clouds, (su.clouds.x[:, :1],
                                                            su.clouds.v[:, :1]))
        m.stage_rates(c1, su.params)


@pytest.mark.slow
def test_gradient_through_a_2d_run_matches_central_differences():
    """jax.grad of a loss of a short 2D Noh run (100 clouds, 6 steps) with respect to α and β
    of Table III agrees with central differences (rtol 1e-5): the cell list, the pair passes
    and the steps differentiate, and the padded slots give no NaN."""
    su = build_nd(load_scene_nd("noh2d").replace(t_end=0.5), "pecm", dx=0.2)
    m0 = initial_capacity(su.model, su.clouds)
    cap = m0.capacity                   # room for the compression of the six steps
    model = dataclasses.replace(m0, capacity=PairCapacity(4 * cap.candidates, 4 * cap.pairs,
                                                          cap.stencil + 2))
    carry0 = init_carry(su.clouds)
    end, _ = jax.jit(lambda c: advance(c, model, su.params, 1, 6))(carry0)
    assert int(end.status.code) == 0 and int(end.step) == 6     # the steps were taken

    def loss(ab):
        prm = dataclasses.replace(su.params, alpha=ab[0], beta=ab[1])
        c, _ = advance(carry0, model, prm, 1, 6)
        return jnp.sum(c.clouds.m * c.clouds.e) + jnp.sum(c.clouds.rho ** 2)

    ab = jnp.asarray([1.0, 2.0])
    g = jax.jit(jax.grad(loss))(ab)
    f = jax.jit(loss)
    eps = 1e-5
    fd = [(f(ab.at[k].add(eps)) - f(ab.at[k].add(-eps))) / (2 * eps) for k in range(2)]
    assert np.all(np.isfinite(np.asarray(g)))
    np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=1e-5)
    assert abs(float(g[0])) > 0.0


COARSE = {"noh2d": 0.2, "noh3d": 0.4, "sedov2d": 0.104, "sedov3d": 0.2, "gresho": 0.0625,
          "plate_impact2d": 4e-4, "plate_wall2d": 4e-4,
          "sod2d": 0.1, "riemann2d": 0.1, "kh2d": 0.0625}


def test_every_shipped_scene_builds_with_its_regions_states():
    """Each shipped d-dimensional scene builds at a coarse spacing: a state in every real
    cloud that its region (and initial field) set, masses ρ ΔX^d, Sedov's deposit adding its
    energy exactly, ghost clouds only where a side is far-field."""
    assert set(list_scenes_nd()) == set(COARSE)
    for name, dx in COARSE.items():
        sc = load_scene_nd(name)
        su = build_nd(sc, "pecm", dx=dx)
        c = su.clouds
        assert c.x.shape == (su.n_real + su.n_ghost, sc.dim)
        np.testing.assert_allclose(np.asarray(c.m), np.asarray(c.rho) * dx ** sc.dim,
                                   rtol=1e-12)
        far = any("far_field" in pair for pair in sc.boundaries)
        assert (su.n_ghost > 0) == far, name
        if name.startswith("sedov"):
            energy = dict(sc.exact[1])["energy"]
            e_amb = float(np.min(np.asarray(c.e)))
            added = float(np.sum(np.asarray(c.m) * (np.asarray(c.e) - e_amb)))
            assert abs(added - energy) < 1e-9, (name, added)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COARSE))
def test_every_shipped_scene_runs_a_few_steps(name):
    """Twenty steps of each shipped scene at a coarse spacing end with status ok and finite
    fields (both methods share the step)."""
    sc = load_scene_nd(name)
    su = build_nd(sc.replace(t_end=1e3), "pecm", dx=COARSE[name])
    res = run(su, max_steps=20, on_error="return", progress=False)
    assert res.steps == 20 or res.status["name"].startswith("step limit"), res.status
    for k in ("x", "v", "rho", "e", "h"):
        assert np.all(np.isfinite(np.asarray(getattr(res.clouds, k)))), (name, k)


@pytest.mark.slow
def test_plate_impact_centre_line_follows_the_1d_impact():
    """The shipped copper-on-steel plate impact (Mie–Grüneisen, 1 km/s) at a coarse ΔX = 0.2 mm
    to 0.5 µs: on the centre line (|y| < 1 mm), where the release from the flyer's edges has
    not arrived, the clouds between the two shocks carry the 1D impact's contact pressure and
    particle velocity (within 5 %), and the volume-weighted mean |ρ − ρ_exact| is under 2.5 %
    of the steel's density; the y-momentum stays zero (the scene's symmetry)."""
    sc = load_scene_nd("plate_impact2d")
    su = build_nd(sc, "pecm", dx=2e-4)
    res = run(su, progress=False)
    assert res.status["code"] == 0 and res.t == pytest.approx(sc.t_end, rel=1e-12)
    c = res.clouds
    real = np.asarray(c.active & ~c.ghost)
    p, _ = eos(c, su.model.mats)
    f = {k: np.asarray(getattr(c, k))[real] for k in ("x", "v", "rho", "e", "m")}
    f["p"] = np.asarray(p)[real]
    s = score(sc, f["x"], f["v"], f["rho"], f["p"], f["e"], f["m"], res.t)
    left, right = [r for r in sc.regions if not r.region.vacuum]
    sol = solve(left.material, left.rho, left.v[0], left.p, right.material, right.rho,
                right.v[0], right.p)
    x, y = f["x"][:, 0], f["x"][:, 1]
    ex = sol.sample(jnp.asarray(x), res.t)
    # the clouds a few spacings inside the shocked zone, on the centre line
    shocked = (np.abs(y) < 1e-3) & (np.asarray(ex["p"]) > 0.99 * float(sol.p_star))
    core = shocked & (np.abs(x - float(sol.u_star) * res.t) < 0.5e-3)
    assert core.sum() > 10
    np.testing.assert_allclose(np.median(f["p"][core]), float(sol.p_star), rtol=0.05)
    np.testing.assert_allclose(np.median(f["v"][core, 0]), float(sol.u_star), rtol=0.05)
    # the volume-weighted mean |ρ − ρ_exact| (L1 itself is Σ V|…|, in kg/m³ · m² here)
    assert s["errors"]["rho"]["L1_mean"] < 0.025 * right.rho
    # the scene is symmetric about y = 0: no y-momentum, to round-off; the paper's scheme is
    # not conservative (its corrected gradients are not antisymmetric): the x-momentum moves
    # by 0.13 % here, bounded at 0.5 %
    mom0 = np.sum(np.asarray(su.clouds.m)[:, None] * np.asarray(su.clouds.v), axis=0)
    mom1 = np.sum(f["m"][:, None] * f["v"], axis=0)
    assert abs(mom1[1]) < 1e-12 * mom0[0]
    assert abs(mom1[0] / mom0[0] - 1.0) < 5e-3


@pytest.mark.slow
def test_a_2d_run_animates_its_snapshots(tmp_path):
    """A coarse Noh run saved every 4 steps animates (matplotlib.animation, GIF): one frame per
    snapshot, and the frames differ (the inflow moves the clouds)."""
    from PIL import Image

    from pecm_jax.plotting_nd import animate
    sc = load_scene_nd("noh2d").replace(t_end=0.1)
    res = run(build_nd(sc, "pecm", dx=0.2), snapshot_every=4, progress=False)
    snaps = res.snapshots
    assert snaps["x"].shape[0] == len(snaps["t"]) >= 3
    path = animate(sc, snaps, tmp_path / "noh.gif", fps=5)
    with Image.open(path) as im:
        assert im.n_frames == len(snaps["t"])
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert np.mean(first != last) > 0.001


def _walled_box(method="pecm", n=12, boundary="wall"):
    """A uniform gas at rest filling the unit square, with ``boundary`` on every side."""
    sc = _scene(lattice={"kind": "square", "dx": 1.0 / n},
                domain={"lo": [0.0, 0.0], "hi": [1.0, 1.0], "boundary": boundary})
    return build_nd(sc, method)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["pecm", "rkpm"])
def test_walls_make_a_uniform_gas_at_rest_stay_at_rest(method):
    """A uniform gas at rest in a box walled on all four sides: with the mirror clouds (and the
    corners' images through both walls) every real cloud's kernel sums are complete, so every
    rate vanishes to round-off — where in free space the clouds along the sides are pushed
    out by their missing neighbours (the check can fail)."""
    su = _walled_box(method)
    m = initial_capacity(su.model, su.clouds)
    r = jax.jit(lambda c: m.stage_rates(c, su.params))(su.clouds)[0]
    for k in ("rho", "v", "e"):
        assert float(jnp.max(jnp.abs(getattr(r, k)))) < 1e-11, k
    free = _walled_box(method, boundary="free")
    mf = initial_capacity(free.model, free.clouds)
    rf = jax.jit(lambda c: mf.stage_rates(c, free.params))(free.clouds)[0]
    assert float(jnp.max(jnp.abs(rf.v))) > 1e-2
    # 12 × 12 clouds, each wall mirrors the clouds within a reach, then the corners
    assert m.mirrors >= 12 * 3


@pytest.mark.slow
def test_a_cloud_beyond_a_wall_is_a_named_status():
    """A cloud placed beyond the wall at x = 0: the step is refused as WALL_CROSSED, naming the
    cloud and its x, not run on into NaN."""
    su = _walled_box()
    x = su.clouds.x.at[5, 0].set(-0.01)
    su = dataclasses.replace(su, clouds=eqx.tree_at(lambda c: c.x, su.clouds, x))
    res = run(su, max_steps=3, on_error="return", progress=False)
    assert res.status["code"] == Code.WALL_CROSSED and res.status["cloud"] == 5
    assert res.status["quantity"] == "x" and "wall" in res.status["name"]


@pytest.mark.slow
def test_an_impact_on_a_rigid_wall_is_the_symmetric_impact():
    """The copper flyer at 500 m/s onto the rigid wall (plate_wall2d, ΔX = 0.2 mm, 0.5 µs): on
    the centre line the shocked copper comes to rest against the wall at the pressure of the
    symmetric copper impact at ±500 m/s (within 5 %), no cloud crosses the wall, and the y
    momentum stays zero."""
    sc = load_scene_nd("plate_wall2d")
    su = build_nd(sc, "pecm", dx=2e-4)
    res = run(su, progress=False)
    assert res.status["code"] == 0
    c = res.clouds
    real = np.asarray(c.active & ~c.ghost)
    x, v = np.asarray(c.x)[real], np.asarray(c.v)[real]
    p = np.asarray(eos(c, su.model.mats)[0])[real]
    cu = sc.regions[0]
    sol = solve(cu.material, cu.rho, 500.0, cu.p, cu.material, cu.rho, -500.0, cu.p)
    assert abs(float(sol.u_star)) < 1e-6 * 500.0
    core = (np.abs(x[:, 1]) < 1e-3) & (x[:, 0] > 0.3e-3) & (x[:, 0] < 1.0e-3)
    assert core.sum() > 5
    np.testing.assert_allclose(np.median(p[core]), float(sol.p_star), rtol=0.05)
    assert np.max(np.abs(v[core, 0])) < 0.1 * 500.0
    assert np.min(x[:, 0]) > 0.0
    m = np.asarray(c.m)[real]
    assert abs(np.sum(m * v[:, 1])) < 1e-9 * np.sum(m) * 500.0
    s = score(sc, x, v, np.asarray(c.rho)[real], p, np.asarray(c.e)[real], m, res.t)
    assert s["errors"]["rho"]["L1_mean"] < 0.025 * cu.rho


@pytest.mark.slow
def test_a_run_that_grows_its_capacity_goes_on_from_the_refused_step():
    """On neighbour overflow the driver grows the pair list and goes on from the refused step
    (which left the state as it was): the run ends bit for bit where the run that had the
    grown capacity from the start ends, with the same step count."""
    su = build_nd(load_scene_nd("noh2d").replace(t_end=0.3), "pecm", dx=0.1)
    # a run sized from its first state has the room of a Noh run (stencil_room): start this
    # one from too small a pair list and stencil
    n = su.clouds.x.shape[0]
    su = dataclasses.replace(su, model=dataclasses.replace(su.model, capacity=PairCapacity(
        12 * n, 12 * n, 1)))
    a = run(su, allocate=False, progress=False)
    assert a.ok and a.reallocations >= 1
    big = dataclasses.replace(su, model=dataclasses.replace(
        su.model, capacity=a.setup.model.capacity))
    b = run(big, allocate=False, progress=False)
    assert b.ok and b.reallocations == 0 and a.steps == b.steps and a.t == b.t
    for k in ("x", "v", "rho", "e", "h"):
        assert np.array_equal(np.asarray(getattr(a.clouds, k)), np.asarray(getattr(b.clouds, k))), k
