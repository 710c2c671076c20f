"""Documented, optional extensions of the scheme: the symmetric kernel (``kernel_h='h_ij'``) and
same-material heat flux (``heat_pairs='same_material'``). Each keeps the paper's exactness claims
(Model 2) and is measured against the default reading on a problem where it matters."""

import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax.neighbours import Capacity, pair_list
from pecm_jax.metrics import errors_against

EXT = {"kernel_h": "h_ij", "heat_pairs": "same_material"}


@pytest.mark.slow
def test_symmetric_pairs_match_brute_force():
    rng = np.random.default_rng(7)
    n = 60
    x = np.sort(rng.uniform(0, 1, n))
    rng.shuffle(x)
    h = rng.uniform(0.005, 0.04, n)          # an 8x spread of smoothing lengths
    active = np.ones(n, bool)
    active[:3] = False
    pairs = pj.find_pairs(jnp.asarray(x), jnp.asarray(h), jnp.asarray(active),
                          Capacity(3, 512), kernel_h="h_ij")
    assert not bool(pairs.overflow)
    got = [set() for _ in range(n)]
    for i, j in zip(*pair_list(pairs)):      # the self pairs included, as in `want`
        got[i].add(int(j))
    for i in range(n):
        want = {j for j in range(n)
                if active[i] and active[j] and abs(x[i] - x[j]) < (h[i] + h[j])}
        assert got[i] == want
    # symmetric: j sees i exactly when i sees j
    for i in range(n):
        for j in got[i]:
            assert i in got[j]
    with pytest.raises(ValueError, match="kernel_h"):
        pj.find_pairs(jnp.asarray(x), jnp.asarray(h), jnp.asarray(active), 16, kernel_h="h_max")


@pytest.mark.slow
def test_model2_stays_exact_with_the_extensions(paper_scenes):
    s = pj.build(paper_scenes["model2"], "pecm", dx=4e-3, options=EXT)
    r = pj.run(s, progress=False)
    f = r.fields()
    assert r.ok and r.t == s.scene.t_end          # the run stops at t_end exactly
    assert np.max(np.abs(f["v"] / 2000.0 - 1)) <= 1e-12
    assert np.max(np.abs(f["p"] / 2e10 - 1)) <= 1e-12
    rho0 = np.asarray(s.clouds.rho)[np.asarray(s.clouds.real)]
    assert np.max(np.abs(f["rho"] / rho0 - 1)) <= 1e-12


def _sod(options):
    sc = pj.load_scene("sod")
    s = pj.build(sc, "pecm", dx=1e-2, options=options)
    c0 = s.clouds
    real = np.asarray(c0.real)
    m = np.asarray(c0.m)[real]
    e_tot0 = np.sum(m * (np.asarray(c0.e)[real] + 0.5 * np.asarray(c0.v)[real] ** 2))
    r = pj.run(s, progress=False)
    f = r.fields()
    assert r.ok
    mom = np.sum(f["m"] * f["v"])
    e_tot = np.sum(f["m"] * (f["e"] + 0.5 * f["v"] ** 2))
    err = errors_against(sc.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                         f["m"] / f["rho"], f["district"], f["active"])
    return r, mom, e_tot / e_tot0 - 1.0, err


@pytest.mark.slow
def test_symmetric_kernel_restores_sods_momentum_and_contact():
    """Sod between fixed-state ghosts: the exact total momentum grows at p_L − p_R (0.9) and
    the total energy is constant. With the gather kernel (h_i) PECM's spacing jump at the contact
    (h changes 4x) starves the light side of the heavy side's pressure: measured, 18 % of the
    momentum is missing and the contact lags. With h_ij both are restored.

    Measured on 2026-12-18, each bound 1.5x it (over 1.5 for the lower bound): momentum −2.42 %
    with h_ij (−17.8 % with h_i, 7.3 times as far off), energy −1.90e-3 (the 3e-3 bound is
    1.58x), L1 ratios h_ij / h_i ρ 0.49, v 0.38, p 0.54 (the 0.75 bound is 1.52x and 1.40x for
    ρ and p)."""
    sc = pj.load_scene("sod")
    r_i, mom_i, de_i, err_i = _sod(None)
    r_s, mom_s, de_s, err_s = _sod({"kernel_h": "h_ij"})
    exact_mom = (sc.left.p - sc.right.p) * r_s.t
    assert abs(mom_s / exact_mom - 1) < 0.036
    assert abs(mom_i / exact_mom - 1) > 4.9 * abs(mom_s / exact_mom - 1)
    assert abs(de_s) < 3e-3
    for k, ratio in (("rho", 0.75), ("v", 0.57), ("p", 0.75)):
        assert float(err_s[k]["all"]["L1_norm"]) < ratio * float(err_i[k]["all"]["L1_norm"]), k


@pytest.mark.slow
def test_same_material_heat_flux_keeps_the_metal_cool(paper_scenes):
    """Model 3: with heat flux across the interface the first metal cloud is heated far above the
    exact e; restricting H to same-material pairs removes most of that error (the metal's e
    error 8.4 % against 69.9 %, a ratio of 0.12 measured on 2026-12-18; the bound 1.5x it)."""
    sc = paper_scenes["model3"]

    def metal_e_error(options):
        s = pj.build(sc, "pecm", dx=2e-3, options=options)
        r = pj.run(s, progress=False)
        f = r.fields()
        err = errors_against(sc.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                             f["m"] / f["rho"], f["district"], f["active"])
        return float(err["e"]["d1"]["L1_norm"])

    assert metal_e_error({"heat_pairs": "same_material"}) < 0.18 * metal_e_error(None)


def test_calibration_scenes_carry_the_options():
    """The calibration loss sees the same scheme as a run with the options: Model 2 stays exact
    (loss at round-off) and the options reach the model's static configuration."""
    from pecm_jax import calibrate as cal
    rows = cal.evaluate(["model2@0.004"], options=EXT, keep_results=True)
    assert rows[0]["ok"] and rows[0]["loss"] < 1e-10
    spec = cal.with_options(cal.parse_scene("model2@0.004"), EXT)
    assert dict(spec.options) == EXT


@pytest.mark.parametrize("cmd", [["run", "model2"], ["paper", "--models", "model2"],
                                 ["order", "model2", "--methods", "pecm"],
                                 ["calibrate", "model2", "--quiet"]])
def test_cli_options_are_validated(cmd, tmp_path, capsys):
    """--options on every command: bad JSON and unknown values are refused with a message (exit
    code 2) before anything runs."""
    from pecm_jax.cli import main
    out = ["--out-dir", str(tmp_path)] if cmd[0] in ("paper", "order") else []
    assert main(cmd + out + ["--options", "{not json"]) == 2
    assert "not a JSON" in capsys.readouterr().err
    assert main(cmd + out + ["--options", '{"kernel_h": "h_max"}']) == 2
    assert "kernel_h" in capsys.readouterr().err


# ----- smooth-flow extensions: renormalised gradient, pressure difference, limited reconstruction

SMOOTH = {"gradient": "renormalised", "pressure": "difference", "reconstruct": "van_leer"}


@pytest.mark.parametrize("method", ["pecm", "rkpm"])
@pytest.mark.parametrize("n_c", [0, 1])
def test_renormalised_gradient_makes_the_continuity_equation_exact_for_linear_flow(method, n_c):
    """v = x on a jittered lattice of one uniform state: dρ/dt = −ρ ∂v/∂x = −ρ exactly with the
    renormalised gradient; the frozen gradient is off by the lattice error."""
    import dataclasses
    from pecm_jax.materials import Material
    d = pj.District.make(Material(gamma=1.4), 1.0, 0.0, p=1.0)
    sc = pj.Scene(name="uniform", left=d, right=d, t_end=0.1, dx=0.01, domain=(-0.3, 0.3),
                  n_c=n_c)
    rng = np.random.default_rng(3)
    worst = {}
    for grad in ("frozen", "renormalised"):
        s = pj.build(sc, method, options={"gradient": grad})
        c = s.clouds
        x = np.asarray(c.x) + np.where(np.asarray(c.real), rng.uniform(-2e-3, 2e-3, c.n), 0.0)
        rng = np.random.default_rng(3)            # the same jitter for both gradients
        c = dataclasses.replace(c, x=jnp.asarray(x), v=jnp.asarray(x))
        r = pj.rates(c, pj.find_pairs(c.x, c.h, c.active, s.model.k_half), s.model.mats,
                     s.params, s.model.opts)
        inner = np.asarray(c.real) & (np.abs(x) < 0.15)
        rel = np.asarray(r.rho)[inner] / np.asarray(c.rho)[inner] + 1.0
        worst[grad] = np.max(np.abs(rel))
    assert worst["renormalised"] <= 1e-12
    # the frozen gradient's lattice error: 0.249 (n_c = 0) and 0.248 (n_c = 1) measured on
    # 2026-12-18, for both methods; the bound that over 1.5
    assert worst["frozen"] >= 0.16


@pytest.mark.parametrize("opts", [
    pytest.param({"gradient": "renormalised"}, marks=pytest.mark.slow),
    pytest.param({"pressure": "difference"}, marks=pytest.mark.slow),
    pytest.param({"reconstruct": "van_leer"}, marks=pytest.mark.slow),
    pytest.param(SMOOTH, marks=pytest.mark.slow)])
def test_model2_stays_exact_with_the_smooth_flow_extensions(paper_scenes, opts):
    s = pj.build(paper_scenes["model2"], "pecm", dx=4e-3, options=opts)
    r = pj.run(s, progress=False)
    f = r.fields()
    assert r.ok
    assert np.max(np.abs(f["v"] / 2000.0 - 1)) <= 1e-12
    assert np.max(np.abs(f["p"] / 2e10 - 1)) <= 1e-12


@pytest.mark.slow
def test_smooth_flow_extensions_give_second_order_with_table_iii_numerics():
    """The weak simple wave at the paper's h0 = 1.5 ΔX with every artificial term on (Table
    III): second order with the three extensions (measured 1.90, 1.93 on 2026-12-18: the bound
    1.85 is order 2 less 1.5x the larger shortfall), none without them (the error at 1 mm 139
    times as large measured; the bound that over 1.5)."""
    from pecm_jax.smooth import SimpleWave
    sw = SimpleWave(amplitude=1e-4, t_end=0.05, h0_over_dx=1.5)

    def l1(dx, options):
        r = pj.run(sw.build("pecm", dx=dx, options=options), progress=False)
        f = r.fields()
        ex = sw.sample(f["x"], r.t)
        assert r.ok
        return float(np.sum(np.abs(f["v"] - ex["v"]) * f["m"] / f["rho"]))

    errs = [l1(dx, SMOOTH) for dx in (4e-3, 2e-3, 1e-3)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders >= 1.85), orders
    assert l1(1e-3, None) >= 93 * errs[-1]


@pytest.mark.slow
def test_limited_reconstruction_sharpens_model1(paper_scenes):
    """reconstruct='van_leer' leaves shocks to the limiter: Model 1's errors fall in every field."""
    from pecm_jax.metrics import errors_against
    sc = paper_scenes["model1"]
    out = {}
    for opts in (None, {"reconstruct": "van_leer"}):
        r = pj.run(pj.build(sc, "pecm", dx=2e-3, options=opts), progress=False)
        f = r.fields()
        assert r.ok
        out[bool(opts)] = errors_against(sc.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                                         f["m"] / f["rho"], f["district"], f["active"])
    for fld in ("rho", "v", "p", "e"):
        assert float(out[True][fld]["all"]["L1"]) < float(out[False][fld]["all"]["L1"]), fld
