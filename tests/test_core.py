"""Core solver: paper-model physics, consistency, determinism, and the failure paths."""

import copy
import dataclasses
import importlib
import importlib.machinery
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from conftest import shared_run
from pecm_jax.integrate import init_carry, step
from pecm_jax import stress
from pecm_jax.kernels import CubicSpline
from pecm_jax.scheme import eos


def _dev(snap, ref, real):
    return np.max(np.abs(snap[:, real] / ref[real] - 1.0))


@pytest.fixture(scope="module")
def model2_runs(paper_scenes):
    # (RKPM's error waves on Model 2 are pinned in tests/test_paper_pinned.py: ρ left 89 %.)
    s = pj.build(paper_scenes["model2"], "pecm", k_half=4)
    return {"pecm": (s, pj.run(s, snapshot_every=1, on_error="return"))}


def test_model2_pecm_exact_to_round_off(model2_runs):
    """Paper Model 2: PECM keeps the moving contact free of error over the whole run."""
    s, r = model2_runs["pecm"]
    assert r.ok and r.t == pytest.approx(5e-6, rel=0, abs=0)
    sn = r.snapshots
    assert sn["step"][-1] == r.steps and len(sn["t"]) == r.steps + 1
    real = np.asarray(s.clouds.real)
    rho0, e0 = np.asarray(s.clouds.rho), np.asarray(s.clouds.e)
    mats = s.model.mats
    p = []
    for k in range(len(sn["t"])):
        c = dataclasses.replace(s.clouds, rho=jnp.asarray(sn["rho"][k]), e=jnp.asarray(sn["e"][k]))
        p.append(np.asarray(eos(c, mats)[0]))
    p = np.stack(p)
    assert _dev(sn["rho"], rho0, real) <= 1e-12
    assert _dev(sn["e"], e0, real) <= 1e-12
    assert np.max(np.abs(sn["v"][:, real] / 2000.0 - 1)) <= 1e-12
    assert np.max(np.abs(p[:, real] / 2e10 - 1)) <= 1e-12


# Per case (name, ΔX): the bounds on the plateau pressure against p* (relative), on the contact
# against the exact one (in ΔX) and on Model 5's vacuum gap beyond the exact one (in ΔX), each
# 1.5x the error measured on 2026-12-18 (in the comments). Model 1 is a symmetric impact: its
# contact is at the exact one to round-off (1e-16 and 2e-15 ΔX measured), a round-off bound.
PAPER_TOL = {
    ("model1", 1e-3): dict(p=0.017, contact=1e-12),        # p 1.15 %
    ("model3", 1e-3): dict(p=0.11, contact=0.69),          # p 7.29 %, contact 0.461 ΔX
    ("model4", 1e-3): dict(p=0.17, contact=0.60),          # p 11.2 % (the wall dip), 0.402 ΔX
    ("model5", 1e-3): dict(gap=7.2, contact=0.35),         # gap 4.83 ΔX, contact 0.236 ΔX
    ("model1", 5e-4): dict(p=0.016, contact=1e-12),        # p 1.06 %
    ("model3", 5e-4): dict(p=0.063, contact=0.81),         # p 4.17 %, contact 0.543 ΔX
    ("model4", 5e-4): dict(p=0.14, contact=0.60),          # p 9.12 %, contact 0.397 ΔX
    ("model5", 5e-4): dict(gap=5.3, contact=0.072),        # gap 3.54 ΔX, contact 0.048 ΔX
}


@pytest.mark.parametrize("name", ["model1", "model3", "model4", "model5"])
@pytest.mark.parametrize("dx", [1e-3, pytest.param(5e-4, marks=pytest.mark.slow)])
def test_pecm_paper_models_put_the_contact_and_star_state_where_the_exact_solution_does(
        paper_scenes, name, dx):
    """PECM on the paper's models at ΔX = 1 and 0.5 mm (``run`` raises on NaN, ρ ≤ 0 or e < 0):
    the contact, midway between the two interface clouds, is near the exact one; the median
    pressure of the clouds within 3 ΔX of it is near p*; on Model 5 the vacuum gap is wider than
    the exact one, by a few ΔX. The bounds are per case, in ``PAPER_TOL``."""
    sc = paper_scenes[name]
    tol = PAPER_TOL[name, dx]
    sol = sc.exact()
    r = pj.run(pj.build(sc, "pecm", dx=dx))
    f = r.fields()
    assert r.t == sc.t_end
    d = f["district"]
    il = np.flatnonzero(d == 0)[np.argmax(f["x"][d == 0])]
    ir = np.flatnonzero(d == 1)[np.argmin(f["x"][d == 1])]
    x_c = 0.5 * (f["x"][il] + f["x"][ir])
    if sol.vacuum:
        w = sol.waves[1]
        x_exact = sc.interface + 0.5 * (w.speed + w.tail_speed) * r.t
        gap, gap_exact = f["x"][ir] - f["x"][il], (w.tail_speed - w.speed) * r.t
        assert gap_exact < gap < gap_exact + tol["gap"] * dx, (gap / dx, gap_exact / dx)
    else:
        x_exact = sc.interface + sol.u_star * r.t
        near = np.abs(f["x"] - x_exact) < 3 * dx
        assert np.median(f["p"][near]) == pytest.approx(sol.p_star, rel=tol["p"])
    assert abs(x_c - x_exact) <= tol["contact"] * dx, (x_c - x_exact) / dx


@pytest.mark.slow
def test_thermodynamic_consistency():
    """With Π2 = H = Φ = 0 (α = β = g1 = g2 = δ = 0), eqs. (23) and (25) give
    de/dt = (p/ρ²) dρ/dt exactly."""
    sc = pj.load_scene("model3")
    s = pj.build(sc, "pecm", params=dict(alpha=0.0, beta=0.0, g1=0.0, g2=0.0, delta=0.0))
    c = s.clouds
    rng = np.random.default_rng(0)
    c = dataclasses.replace(c, v=c.v + jnp.asarray(rng.normal(0, 300, c.n)),
                            x=c.x + jnp.asarray(rng.uniform(-1e-4, 1e-4, c.n)))
    pairs = pj.find_pairs(c.x, c.h, c.active, s.model.k_half)
    r = pj.rates(c, pairs, s.model.mats, s.params, s.model.opts)
    p, _ = eos(c, s.model.mats)
    lhs, rhs = np.asarray(r.e), np.asarray(p / c.rho**2 * r.rho)
    scale = np.max(np.abs(rhs))
    assert scale > 0
    assert np.max(np.abs(lhs - rhs)) <= 1e-13 * scale


@pytest.mark.slow
def test_jit_matches_unjitted():
    """Three steps traced eagerly (``jax.disable_jit``) and jitted agree to round-off (bit
    identity of whole runs across processes: tests/test_reruns.py)."""
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    carry = init_carry(s.clouds)
    eager = carry
    with jax.disable_jit():
        for _ in range(3):
            eager = step(eager, s.model, s.params)
    jstep = jax.jit(step)
    jitted = carry
    for _ in range(3):
        jitted = jstep(jitted, s.model, s.params)
    for k in ("x", "v", "rho", "e", "h"):
        a, b = np.asarray(getattr(eager.clouds, k)), np.asarray(getattr(jitted.clouds, k))
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)


def test_simulate_is_one_pure_call_and_matches_the_driver():
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    n = pj.run.__module__ and 200
    carry = jax.jit(pj.simulate, static_argnames=("n_steps", "block"))(
        s.clouds, s.model, s.params, n_steps=n, block=25)
    assert float(carry.t) == s.scene.t_end and int(carry.status.code) == 0
    r = pj.run(s, block=25, chunk_steps=200)
    assert int(carry.step) == r.steps
    np.testing.assert_array_equal(np.asarray(carry.clouds.rho), np.asarray(r.clouds.rho))


@pytest.mark.slow
def test_float32_run_close_to_float64():
    r64 = shared_run("model1", dx=2e-3)
    r32 = shared_run("model1", dx=2e-3, precision="f32")
    assert r32.clouds.rho.dtype == jnp.float32
    rel = np.max(np.abs(np.asarray(r32.clouds.rho, np.float64) / np.asarray(r64.clouds.rho) - 1))
    assert rel < 4.6e-6          # 1.5x the 3.1e-6 measured on 2026-12-18 (float32 ε is 1.2e-7)


def test_neighbour_overflow_reallocates_or_raises(monkeypatch):
    run_module = importlib.import_module("pecm_jax.driver")
    sc = pj.load_scene("model1")
    ref = shared_run("model1", dx=2e-3)
    # A window of one slot: every other pair goes to the extra list; the same result up to the
    # order of summation.
    small = pj.run(pj.build(sc, "pecm", dx=2e-3, k_half=1))
    assert small.k_half == 1 and ref.k_half == 3
    np.testing.assert_allclose(np.asarray(small.clouds.rho), np.asarray(ref.clouds.rho),
                               rtol=1e-13)
    # RKPM's smoothing lengths grow on Model 3: the pair count outgrows the first allocation,
    # and the driver reallocates (to what the refused step needed, with headroom) and reruns.
    grown = shared_run("model3", "rkpm", dx=2e-3)
    assert grown.ok and grown.reallocations >= 1 and grown.n_extra > 64
    # Not allowed to reallocate: a clear error naming the need and the capacity, never a
    # silently dropped pair.
    with pytest.raises(pj.SimulationError, match=r"neighbour overflow.*needs \d+ pairs.*capacity"):
        pj.run(pj.build(pj.load_scene("model3"), "rkpm", dx=2e-3), max_reallocations=0)
    # A capacity past the memory bound: the same error, saying so.
    monkeypatch.setattr(run_module, "MAX_EXTRA", 64)
    with pytest.raises(pj.SimulationError, match="memory bound of 64"):
        pj.run(pj.build(pj.load_scene("model3"), "rkpm", dx=2e-3))


def test_one_driver_shares_compiled_programs_and_reports_status_by_name():
    """run and the stress matrix's run_one go through one loop (driver.drive) and one cache of
    compiled chunks: the second run of a shape compiles nothing and both give the same bits.
    The status is a Code with its words, written to JSON as the integer."""
    from pecm_jax.status import Code
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    r1, r2 = pj.run(s), pj.run(s)
    assert r2.compile_time == 0.0
    clouds, t, steps, rep = stress.run_one(s, 10**6, chunk_steps=500, block=50)
    assert t == r1.t and steps == r1.steps
    for k in ("x", "v", "rho", "e"):
        assert np.array_equal(np.asarray(getattr(clouds, k)), np.asarray(getattr(r1.clouds, k)))
    assert rep["code"] is Code.OK and r1.status["code"] is Code.OK and pj.describe(rep) == "ok"
    assert json.loads(json.dumps(r1.status)) == {"code": 0, "name": "ok"}
    # a step limit is a status of its own, named and described
    short = pj.run(s, max_steps=10, chunk_steps=10, block=10, on_error="return")
    assert short.status["code"] is Code.STEP_LIMIT and short.steps == 10
    assert pj.describe(short.status).startswith("PECM run stopped at step 10") \
        and "step limit 10" in pj.describe(short.status)


def test_the_driver_module_is_not_shadowed_by_the_run_function():
    """pecm_jax.run is the function; its module is pecm_jax.driver, and no module pecm_jax.run
    exists that the package attribute would hide."""
    drv = importlib.import_module("pecm_jax.driver")
    assert pj.run is drv.run and pj.run.__module__ == "pecm_jax.driver"
    # searched in the package's own directory (an editable install's finder may look elsewhere)
    assert importlib.machinery.PathFinder.find_spec("pecm_jax.run", pj.__path__) is None
    assert importlib.machinery.PathFinder.find_spec("pecm_jax.driver", pj.__path__) is not None


def test_run_leaves_the_setup_as_it_was_and_setups_are_frozen():
    """run() returns the capacity it grew to on the Result (and its setup), never on the
    caller's Setup, which cannot be changed in place."""
    s = pj.build(pj.load_scene("model3"), "rkpm", dx=2e-3)
    before = copy.copy(s)
    n_extra = s.model.n_extra
    res = pj.run(s)
    assert res.reallocations >= 1 and res.n_extra > n_extra       # the capacity did grow
    for f in dataclasses.fields(s):
        assert getattr(s, f.name) is getattr(before, f.name), f.name
    assert s.model.n_extra == n_extra
    assert res.setup.model.n_extra == res.n_extra and res.setup.model.k_half == res.k_half
    assert res.setup.clouds is s.clouds and res.setup.scene is s.scene
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.model = res.setup.model
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.smooth = None


@pytest.mark.slow
def test_kernel_normalised_and_gradient_consistent():
    k = CubicSpline()
    h = 0.7
    r = jnp.linspace(-2 * h, 2 * h, 20001)
    integral = float(jnp.trapezoid(k.w(r, h), r))
    # a round-off bound: the trapezoid rule is exact here (the grid holds the kernel's
    # breakpoints 0 and ±h; the error terms telescope), measured 0.0 on 2026-12-18
    assert integral == pytest.approx(1.0, abs=1e-12)
    rr = jnp.asarray([-1.9, -1.2, -0.3, 0.2, 0.9, 1.5]) * h
    auto = jax.vmap(jax.grad(lambda q: k.w(q, h)))(rr)
    np.testing.assert_allclose(np.asarray(k.dw(rr, h)), np.asarray(auto), rtol=1e-12)


def test_uniform_state_has_zero_rates_pecm_and_rkpm():
    """A uniform lattice at rest with one state: no rates (interior and, via ghosts, ends)."""
    from pecm_jax.materials import Material
    mat = Material(gamma=1.4)
    d = pj.District.make(mat, 1.0, 0.0, p=1.0)
    sc = pj.Scene(name="uniform", left=d, right=d, t_end=0.1, dx=0.01, domain=(-0.2, 0.2))
    for method in ("pecm", "rkpm"):
        s = pj.build(sc, method)
        c = s.clouds
        r = pj.rates(c, pj.find_pairs(c.x, c.h, c.active, s.model.k_half), s.model.mats,
                     s.params, s.model.opts)
        real = np.asarray(c.real)
        assert np.max(np.abs(np.asarray(r.v)[real])) < 1e-10
        assert np.max(np.abs(np.asarray(r.rho)[real])) < 1e-12


def test_eos_inconsistent_state_is_rejected():
    from pecm_jax.materials import Material
    mat = Material(gamma=3.0, c0sq=3.6e6, rho0=1.8e3)
    with pytest.raises(pj.SceneError, match="disagrees with EOS"):
        pj.District.make(mat, 2.5e3, 1500.0, e=6.496e6, p=3.6e10, where="left")


def test_bad_scene_inputs_raise_clear_errors(tmp_path):
    with pytest.raises(pj.SceneError, match="unknown scene"):
        pj.load_scene("no_such_scene")
    bad = tmp_path / "bad.toml"
    bad.write_text("t_end = [\n")
    with pytest.raises(pj.SceneError, match="malformed TOML"):
        pj.load_scene(bad)
    src = (pj.scene.SCENE_DIR / "model1.toml").read_text()
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(src.replace("tau = 0.1", "tau = 1.5"))
    with pytest.raises(pj.SceneError, match="tau"):
        pj.load_scene(wrong)
    wrong.write_text(src.replace("dx = 1.0e-3", "dx = -1.0e-3"))
    with pytest.raises(pj.SceneError, match="dx"):
        pj.load_scene(wrong)
    wrong.write_text(src.replace("h0_over_dx = 1.5", "h0_over_dx = 0.5"))
    with pytest.raises(pj.SceneError, match="h0_over_dx"):
        pj.load_scene(wrong)
    wrong.write_text(src.replace("gamma = 3.0 }", "gamma = 1.0 }", 1))
    with pytest.raises(pj.SceneError, match="gamma"):
        pj.load_scene(wrong)
    wrong.write_text(src.replace("t_end = 5.0e-6", "t_end = 0.0"))
    with pytest.raises(pj.SceneError, match="t_end"):
        pj.load_scene(wrong)
    wrong.write_text(src.replace("alpha = 1.0", "alpha = 1.0\nalpah = 2.0"))
    with pytest.raises(pj.SceneError, match="alpah"):
        pj.load_scene(wrong)
    with pytest.raises(pj.SceneError, match="unknown method"):
        pj.build(pj.load_scene("model1"), "sph")
    with pytest.raises(pj.SceneError, match="inside the domain"):
        pj.load_scene("sod").replace(domain=(0.1, 0.5))
    with pytest.raises(pj.SceneError, match="too few clouds"):
        pj.build(pj.load_scene("sod"), dx=0.1)


def test_runtime_diagnostic_names_step_cloud_and_quantity():
    """RKPM breaks down on Model 4 (paper §V): the run stops with a diagnostic, not a NaN."""
    s = pj.build(pj.load_scene("model4"), "rkpm")
    with pytest.raises(pj.SimulationError) as info:
        pj.run(s)
    rep = info.value.report
    assert rep["code"] != 0 and rep["step"] >= 0 and rep["cloud"] >= 0
    assert rep["quantity"] in ("x", "v", "rho", "e", "h")
    assert "step" in str(info.value) and "cloud" in str(info.value)
    res = pj.run(s, on_error="return")
    f = res.fields()
    assert np.all(np.isfinite(f["rho"])) and np.all(f["rho"] > 0)  # the last good state


def test_no_tension_floor_and_model5_with_it(paper_scenes):
    from pecm_jax.materials import pressure
    p = pressure(jnp.asarray([900.0, 2500.0]), jnp.asarray([0.0, 0.0]), 3.6e6, 1.8e3, 3.0,
                 jnp.asarray([True, True]))
    assert float(p[0]) == 0.0 and float(p[1]) > 0.0     # raw EOS: −3.24e9 Pa and +2.52e9 Pa
    sc = paper_scenes["model5"]
    floored = lambda d: dataclasses.replace(
        d, material=dataclasses.replace(d.material, no_tension=True))
    sc = sc.replace(left=floored(sc.left), right=floored(sc.right))
    r = pj.run(pj.build(sc, "pecm", dx=2e-3))
    f = r.fields()
    assert r.ok and np.all(f["p"] >= 0.0) and np.all(f["rho"] > 0)
    # the districts separate: a gap wider than two kernel supports (2 × 2h0, no pair across it)
    # opens at the interface (measured 13.7 ΔX against 6 ΔX on 2026-12-18)
    xl = f["x"][f["district"] == 0].max()
    xr = f["x"][f["district"] == 1].min()
    assert xr - xl > 2 * CubicSpline().support * sc.h0_over_dx * 2e-3


@pytest.mark.slow
def test_gradient_through_a_whole_run_matches_finite_differences():
    """jax.grad through the full lax.scan run (NaN-free; checked against central differences)."""
    s = pj.build(pj.load_scene("model1"), "pecm", dx=6e-3)

    def loss(alpha):
        prm = dataclasses.replace(s.params, alpha=alpha)
        c = pj.simulate(s.clouds, s.model, prm, n_steps=60, block=10)
        real = c.clouds.real
        return jnp.sum(jnp.where(real, c.clouds.m * c.clouds.e, 0.0)) / jnp.sum(
            jnp.where(real, c.clouds.m, 0.0))

    a0 = jnp.asarray(1.0)
    val, g = jax.jit(jax.value_and_grad(loss))(a0)
    assert np.isfinite(float(g)) and float(g) != 0.0
    f = jax.jit(loss)
    eps = 1e-5
    fd = (float(f(a0 + eps)) - float(f(a0 - eps))) / (2 * eps)
    # a round-off bound: the central quotient's round-off is ε_mach |f| / (eps |fd|) = 2.0e-9
    # relative (its truncation error, 3.2e-8 at eps = 1e-3, is 3e-12 at 1e-5); measured 4.3e-10
    # on 2026-12-18
    assert abs(float(g) - fd) <= 1e-8 * abs(fd)


def test_compiled_programs_kept_are_the_most_recently_used():
    from pecm_jax.cache import Compiled
    made = []
    kept = Compiled(size=2)
    make = lambda k: (lambda: made.append(k) or f"exe-{k}")
    assert kept.get("a", make("a"))[0] == "exe-a"
    kept.get("b", make("b"))
    assert kept.get("a", make("a"))[0] == "exe-a" and made == ["a", "b"]   # kept: not made
    kept.get("c", make("c"))                  # evicts b, the least recently used
    assert "a" in kept and "c" in kept and "b" not in kept and len(kept) == 2
    kept.get("b", make("b"))
    assert made == ["a", "b", "c", "b"]
    from pecm_jax.cache import release_compiled
    release_compiled()
    assert len(kept) == 0
