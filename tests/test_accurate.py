"""The ``accurate`` preset: the conservative Godunov-type PECM (pecm_jax.gpecm).

Its building blocks (the Riemann solver, the limited midpoint states), its conservation to
round-off in an isolated system, Model 2's exactness, and its accuracy against the exact
solutions where docs/accurate_scheme.md quotes figures; then the preset's rules (bad input)."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax.cli import main
from pecm_jax.gpecm import (face_velocity, impedances, mc_slope, midpoint_states,
                             riemann_two_shock, volume_consistency, volume_rate)
from pecm_jax.exact import solve
from pecm_jax.materials import Material
from pecm_jax.metrics import errors_against
from pecm_jax.presets import PRESETS, get_preset


def _rs(l, r, alpha=1.0, beta=2.0, floor=-np.inf):
    """(P*, u*) for left/right states (ρ, u, p, c)."""
    (rho_l, u_l, p_l, c_l), (rho_r, u_r, p_r, c_r) = (map(jnp.asarray, s) for s in (l, r))
    w_l, w_r = impedances(rho_l, u_l, c_l, rho_r, u_r, c_r, alpha, beta)
    p, u = riemann_two_shock(p_l, u_l, w_l, p_r, u_r, w_r, floor, jnp.asarray(True))
    return float(p), float(u)


def test_riemann_solver_is_exact_for_the_strong_shock_of_noh():
    # ρ = 1, u = ±1, cold gas: the exact star state (pecm_jax.exact.solve: P* = 4/3 at rest for
    # γ = 5/3); with α = 1 and β = (γ + 1)/4 the two-shock impedances give it exactly (to
    # round-off: measured 0 on 2026-12-18)
    gas = Material(gamma=5 / 3)
    exact = solve(gas, 1.0, 1.0, 0.0, gas, 1.0, -1.0, 0.0)
    p, u = _rs((1.0, 1.0, 0.0, 0.0), (1.0, -1.0, 0.0, 0.0), beta=(gas.gamma + 1) / 4)
    assert p == pytest.approx(exact.p_star, rel=1e-14) and abs(u - exact.u_star) < 1e-15


def test_riemann_solver_keeps_uniform_states_and_contacts():
    # same p and u across a density and sound-speed jump (a contact, Model 2): P* = p, u* = u
    p, u = _rs((20000.0, 2000.0, 2e10, 5000.0), (1.0, 2000.0, 2e10, 300.0))
    assert p == pytest.approx(2e10, rel=1e-15) and u == pytest.approx(2000.0, rel=1e-15)


def test_riemann_solver_is_mirror_symmetric_and_acoustic():
    L, R = (1.0, 0.3, 1.0, 1.2), (0.125, -0.1, 0.1, 1.05)
    p1, u1 = _rs(L, R)
    mirror = lambda s: (s[0], -s[1], s[2], s[3])
    p2, u2 = _rs(mirror(R), mirror(L))
    assert p1 == pytest.approx(p2, rel=1e-15) and u1 == pytest.approx(-u2, rel=1e-15)
    # β = 0: the linearised (acoustic) solver, P* − p = Z (u_l − u*) on the left wave
    p, u = _rs(L, R, beta=0.0)
    assert p - L[2] == pytest.approx(L[0] * L[3] * (L[1] - u), rel=1e-13)
    assert R[2] - p == pytest.approx(R[0] * R[3] * (R[1] - u), rel=1e-13)


def test_riemann_solver_floors_tension_and_survives_vacuum():
    # two no-tension states pulling apart: P* would be negative, the floor keeps 0
    p, _ = _rs((1.0, -5.0, 1.0, 1.0), (1.0, 5.0, 1.0, 1.0), floor=0.0)
    assert p == 0.0
    # a pair at rest in vacuum (zero impedance): the mean, not a NaN
    p, u = _rs((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    assert p == 0.0 and u == 0.0


def test_face_volumes_are_conservative_and_mirror_at_free_surfaces():
    """dV_i/dt = v_{i+½} − v_{i−½}: over a chain of clouds the volume changes only by its two
    end faces, which move as mirrors of their clouds' inner faces (v_end = 2 v − v_inner); a
    face's velocity is v* where v* is within the smaller sound speed of the clouds' velocity
    range, else clipped to it."""
    rng = np.random.default_rng(1)
    v = jnp.asarray(rng.normal(size=7))
    faces = jnp.asarray(rng.normal(size=6))           # between clouds k and k + 1
    has_hi = jnp.arange(7) < 6
    has_lo = jnp.arange(7) > 0
    v_hi = jnp.where(has_hi, jnp.concatenate([faces, jnp.zeros(1)]), 0.0)
    v_lo = jnp.where(has_lo, jnp.concatenate([jnp.zeros(1), faces]), 0.0)
    dV = volume_rate(has_hi, v_hi, has_lo, v_lo, v)
    ends = (2 * v[-1] - faces[-1]) - (2 * v[0] - faces[0])
    assert float(jnp.sum(dV)) == pytest.approx(float(ends), abs=1e-14)
    assert float(dV[3]) == float(faces[3] - faces[2])
    # an isolated cloud keeps its volume
    assert float(volume_rate(jnp.asarray(False), 0.0, jnp.asarray(False), 0.0, 3.0)) == 0.0
    assert float(face_velocity(0.93, 0.0, 0.0, 1.06)) == 0.93          # Sod at t = 0: v* itself
    assert float(face_velocity(1600.0, 910.0, 1160.0, 0.0)) == 1160.0   # cold light side
    # a cloud whose volume has fallen to half its spacing closes its faces' bound 16-fold
    k = float(volume_consistency(jnp.asarray([0.0, 1.0, 2.0]), jnp.asarray([1.0, 0.5, 1.0]),
                                 jnp.ones(3, bool))[1])
    assert k == 0.5
    # v* = 3 clipped to the range's top, 1, plus k⁴ c_min (= 1.125; measured exact on
    # 2026-12-18, so a round-off bound)
    assert float(face_velocity(3.0, 0.0, 1.0, 2.0, k ** 4)) == pytest.approx(1.0 + k ** 4 * 2.0,
                                                                              rel=1e-15)


def test_midpoint_states_are_exact_on_linear_data_and_first_order_at_a_jump():
    x = np.linspace(0.0, 1.0, 11)
    q = 2.0 + 3.0 * x
    s = mc_slope(jnp.full(11, 3.0), jnp.full(11, 3.0))
    qi, qj = midpoint_states(q[5], q[6], s[5], s[6], x[5] - x[6])
    mid = 2.0 + 3.0 * 0.5 * (x[5] + x[6])
    assert float(qi) == pytest.approx(mid, rel=1e-15) and float(qj) == pytest.approx(mid, rel=1e-15)
    # a jump seen from one side only: the slope is 0, the states are the raw values
    assert float(mc_slope(jnp.asarray(0.0), jnp.asarray(1e10))) == 0.0
    # never past the midpoint, never crossing, even with slopes far too steep
    qi, qj = midpoint_states(jnp.asarray(0.0), jnp.asarray(1.0), jnp.asarray(100.0),
                             jnp.asarray(100.0), jnp.asarray(-0.1))
    # clipped at the midpoint 0.5 (measured exact on 2026-12-18: a round-off bound)
    assert 0.0 <= float(qi) <= float(qj) <= 1.0 and float(qi) == pytest.approx(0.5, rel=1e-15)


def _totals(c):
    m, v, e, a = (np.asarray(getattr(c, k), np.float64) for k in ("m", "v", "e", "active"))
    return np.sum(m * a), np.sum(m * v * a), np.sum(m * (e + 0.5 * v * v) * a)


@pytest.mark.parametrize("scene", ["noh", "model3"])
def test_mass_momentum_and_energy_are_conserved_to_round_off(scene):
    """An isolated system (``boundary = 'free'``: no ghost clouds): Noh (ideal gas, the wall
    heating test) and Model 3 (explosive gas against a cold heavy metal, two EOS)."""
    sc = dataclasses.replace(pj.load_scene(scene), boundary="free")
    s = pj.build(sc, "pecm", preset="accurate", dx=2 * sc.dx if scene == "model3" else None)
    m0, p0, e0 = _totals(s.clouds)
    r = pj.run(s, progress=False)
    assert r.ok and r.steps > 30
    m1, p1, e1 = _totals(r.clouds)
    # momentum scale: Σ m|v| at the start or the end (Model 3 starts at rest)
    scale = max(np.sum(np.asarray(c.m) * np.abs(np.asarray(c.v))) for c in (s.clouds, r.clouds))
    assert m1 == m0
    assert abs(p1 - p0) <= 1e-13 * scale
    assert abs(e1 / e0 - 1.0) <= 1e-12
    # and the energy really moved between kinetic and internal (not a trivial run; measured
    # 0.92 e0 on Noh and 0.28 e0 on Model 3 on 2026-12-18)
    kin1 = np.sum(np.asarray(r.clouds.m) * 0.5 * np.asarray(r.clouds.v) ** 2)
    kin0 = np.sum(np.asarray(s.clouds.m) * 0.5 * np.asarray(s.clouds.v) ** 2)
    assert abs(kin1 - kin0) > 0.05 * e0


@pytest.mark.slow
def test_the_paper_scheme_does_not_conserve_noh_energy():
    """The contrast that makes the conservation test meaningful: eqs. (24)–(25) lose energy
    (12.8 % measured on 2026-12-18; the bound is that over 1.5)."""
    sc = dataclasses.replace(pj.load_scene("noh"), boundary="free")
    s = pj.build(sc, "pecm")
    _, _, e0 = _totals(s.clouds)
    r = pj.run(s, progress=False)
    assert abs(_totals(r.clouds)[2] / e0 - 1.0) > 0.085


def test_model2_stays_exact(paper_scenes):
    s = pj.build(paper_scenes["model2"], "pecm", dx=2e-3, preset="accurate")
    r = pj.run(s, progress=False)
    f = r.fields()
    assert r.ok and r.t == s.scene.t_end          # the run stops at t_end exactly
    rho0 = np.asarray(s.clouds.rho)[np.asarray(s.clouds.real)]
    assert np.max(np.abs(f["v"] / 2000.0 - 1)) <= 1e-12
    assert np.max(np.abs(f["p"] / 2e10 - 1)) <= 1e-12
    assert np.max(np.abs(f["rho"] / rho0 - 1)) <= 1e-12


def _l1_vol(scene, dx=None, preset="accurate"):
    sc = pj.load_scene(scene)
    r = pj.run(pj.build(sc, "pecm", dx=dx, preset=preset), progress=False)
    f = r.fields()
    real = f["active"] & ~f["ghost"]
    ex = sc.exact().sample(f["x"][real], r.t)
    l1v = float(np.sum((f["m"] / f["rho"])[real] * np.abs(f["rho"][real] - np.asarray(ex["rho"]))))
    err = errors_against(sc.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                         f["m"] / f["rho"], f["district"], f["active"])
    return r, l1v, err


@pytest.mark.slow
def test_sod720_beats_pysph_magma2():
    """PySPH's Sod tube at 720 clouds: L1_vol(ρ) = Σ b_i |ρ_i − ρ_exact| at or below the issue's
    1.6e-3, below PySPH magma2's 2.11e-3 (measured 8.30e-4 on 2026-12-18, so the 9e-4 bound is
    1.08x it, kept below 1.5x on purpose: with the MC limiter in place of superbee 1.00e-3, which
    it refuses; the paper scheme gives 1.76e-2: docs/accurate_scheme.md)."""
    r, l1v, _ = _l1_vol("sod", 1 / 720)
    assert r.ok and l1v <= 9e-4


def _plateau(r, scene, lo, hi, symmetric=False):
    """Mean relative deviation of ρ and p from the exact solution over lo < x < hi (over
    lo < |x| < hi if ``symmetric``)."""
    f = r.fields()
    real = f["active"] & ~f["ghost"]
    x = f["x"][real]
    ex = scene.exact().sample(x, r.t)
    y = np.abs(x) if symmetric else x
    m = (y > lo) & (y < hi)
    return {q: float(np.mean(f[q][real][m] / np.asarray(ex[q])[m]) - 1.0) for q in ("rho", "p")}


def test_the_state_behind_a_shock_satisfies_rankine_hugoniot():
    """The volumes evolve through the faces' Riemann velocities and are updated as volumes, so
    the state behind a shock is the Rankine–Hugoniot state, with no offset that would survive
    refinement: Sod's post-shock plateau at ΔX = 1/720 within 1.5e-4 in ρ and 2.5e-5 in p (1.5x
    the −9.9e-5 and −1.7e-5 measured on 2026-12-18; a continuity equation in gradient form left
    +0.33 %, the order then 0.90), Noh's plateau density, the exact one, within 8.2e-5 at τ = 0.25
    (1.5x the 5.4e-5 measured; updating ρ instead of V = m/ρ left it 1.3 % light)."""
    sod = pj.load_scene("sod")
    dev = _plateau(pj.run(pj.build(sod, "pecm", dx=1 / 720, preset="accurate"), progress=False),
                   sod, 0.16, 0.24)
    assert abs(dev["rho"]) <= 1.5e-4 and abs(dev["p"]) <= 2.5e-5, dev
    noh = pj.load_scene("noh")
    dev = _plateau(pj.run(pj.build(noh, "pecm", preset="accurate"), progress=False),
                   noh, 0.05, 0.15, symmetric=True)
    assert abs(dev["rho"]) <= 8.2e-5, dev


@pytest.mark.slow
def test_blastwave_beats_pysph_gsph():
    """PySPH's blast wave (400 clouds): L1_vol(ρ) below PySPH gsph's 3.00e-2, the issue's
    target (docs/accurate_scheme.md), not a tolerance: measured 8.36e-3 on 2026-12-18."""
    r, l1v, _ = _l1_vol("blastwave")
    assert r.ok and l1v < 3.0e-2


@pytest.mark.slow
def test_noh_within_two_percent():
    """Noh at its 5 mm spacing: normalised L1 of ρ and e ≤ 2 %, the issue's target
    (docs/accurate_scheme.md), not a tolerance: measured 0.99 % and 1.35 % on 2026-12-18 (the
    paper scheme: 11.9 % and 17.3 %)."""
    r, _, err = _l1_vol("noh")
    assert r.ok and float(err["rho"]["all"]["L1_norm"]) <= 0.02
    assert float(err["e"]["all"]["L1_norm"]) <= 0.02


@pytest.mark.slow
def test_sod_converges():
    """Observed order of L1 of ρ, v, p, e on Sod between ΔX = 1/180 and 1/360 ≥ 0.85: the
    scheme's order 1 less 1.5x the largest shortfall measured on 2026-12-18 (ρ 0.99, v 0.90,
    p 1.00, e 0.92; the 1/360 → 1/1440 measurement with `pecm-jax order`, against the issue's
    ≥ 0.9, is in docs/accurate_scheme.md)."""
    errs = [_l1_vol("sod", dx)[2] for dx in (1 / 180, 1 / 360)]
    for q in ("rho", "v", "p", "e"):
        e0, e1 = (float(e[q]["all"]["L1"]) for e in errs)
        assert np.log2(e0 / e1) >= 0.85, q


@pytest.mark.slow
def test_gradient_through_a_run_matches_finite_differences():
    """d/dα and d/dβ of a run's weighted energy against central differences, at the preset's
    values and at β = 0 (the edge of its range); δ takes no part in the preset (its gradient
    is exactly 0)."""
    sc = pj.load_scene("sod")
    s = pj.build(sc, "pecm", dx=5e-2, t_end=0.05, preset="accurate")
    from pecm_jax.integrate import simulate
    # traced as calibration traces reverse mode (one vmapped body over the window offsets)
    model = dataclasses.replace(s.model, pair_loop="vmapped")

    def loss(alpha, beta, delta=s.params.delta):
        prm = dataclasses.replace(s.params, alpha=alpha, beta=beta, delta=delta)
        c = simulate(s.clouds, model, prm, 60, block=20).clouds
        return jnp.sum(jnp.where(c.active & ~c.ghost, c.m * c.e * c.rho, 0.0))

    f = jax.jit(jax.value_and_grad(loss, argnums=(0, 1, 2)))
    for a0, b0 in ((1.0, 2.0), (1.0, 0.0)):
        a0, b0, d0 = jnp.asarray(a0), jnp.asarray(b0), jnp.asarray(0.4)
        _, (ga, gb, gd) = f(a0, b0, d0)
        assert all(np.isfinite(float(g)) for g in (ga, gb))
        assert float(gd) == 0.0
        h = 1e-5
        # a round-off bound: the central quotient's round-off, ε_mach |f| / (2h) = 1.3e-11 per
        # ulp of f (|f| = 1.19); measured 6.0e-11 and 8.2e-12 (d/dα), 2.8e-11 (d/dβ) on
        # 2026-12-18, against |d/dα| = 1.1e-2, |d/dβ| = 6.7e-5
        fd_a = (f(a0 + h, b0, d0)[0] - f(a0 - h, b0, d0)[0]) / (2 * h)
        assert float(ga) == pytest.approx(float(fd_a), rel=0, abs=1e-10)
        assert abs(float(ga)) > 0.0
        if float(b0) > 0:
            fd_b = (f(a0, b0 + h, d0)[0] - f(a0, b0 - h, d0)[0]) / (2 * h)
            assert float(gb) == pytest.approx(float(fd_b), rel=0, abs=1e-10)


# ----- the preset's rules ------------------------------------------------------------------------

def test_presets_are_listed_and_set_what_they_say(capsys):
    assert main(["presets"]) == 0
    out = capsys.readouterr().out
    for name, p in PRESETS.items():
        assert name in out
        for k, v in p.options.items():
            assert f"{k}={v!r}" in out
    s = pj.build(pj.load_scene("model1"), "pecm", preset="accurate")
    acc = get_preset("accurate")
    for k, v in acc.options.items():
        assert getattr(s.model.opts, k) == v
    assert s.model.opts.n_c == acc.numerics["n_c"]
    assert s.scene.h0_over_dx == acc.numerics["h0_over_dx"]
    for k, v in acc.params.items():
        assert float(getattr(s.params, k)) == v
    # explicit parameters win over the preset's; the resolved scene builds again unchanged
    s2 = pj.build(pj.load_scene("model1"), "pecm", preset="accurate", params={"tau": 0.2})
    assert float(s2.params.tau) == 0.2
    s3 = pj.build(s.scene, "pecm")
    assert s3.model.opts == s.model.opts and s3.params.to_dict() == s.params.to_dict()


def test_a_scene_file_can_name_the_preset(tmp_path):
    src = pj.load_scene("sod").source
    text = open(src).read().replace("[numerics]", '[numerics]\npreset = "accurate"')
    p = tmp_path / "sod_accurate.toml"
    p.write_text(text)
    s = pj.build(pj.load_scene(p), "pecm")
    assert s.model.opts.terms == "godunov" and s.scene.preset == "accurate"
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('"accurate"', '"acurate"'))
    with pytest.raises(ValueError, match="known presets: paper, accurate"):
        pj.load_scene(bad)


@pytest.mark.parametrize("argv, needle", [
    (["run", "sod", "--preset", "fast"], "unknown preset 'fast'; known presets: paper, accurate"),
    (["run", "sod", "--preset", "accurate", "--options", '{"kernel_h": "h_i"}'],
     "preset 'accurate' sets option kernel_h='h_ij'"),
    (["run", "sod", "--preset", "accurate", "--method", "rkpm"], "keeps the paper's baseline"),
    (["paper", "--preset", "accurate", "--options", '{"reconstruct": "off"}', "--models", "sod"],
     "preset 'accurate' sets option reconstruct='superbee'"),
])
def test_bad_preset_input_is_a_clear_error(argv, needle, capsys, tmp_path):
    if argv[0] == "paper":
        argv = argv + ["--out-dir", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err


def test_the_godunov_terms_are_pecm_only():
    with pytest.raises(ValueError, match="PECM term set"):
        pj.Options(method="rkpm", terms="godunov")
    json.dumps(dataclasses.asdict(pj.Options(terms="godunov")))


def test_superbee_is_exact_on_linear_data_steeper_than_mc_and_zero_at_an_extremum():
    """The preset's limiter (:func:`superbee_slope`): s for equal one-sided slopes, the larger
    of min(2|s₋|, |s₊|) and min(|s₋|, 2|s₊|) where they agree in sign (steeper than MC's),
    0 at an extremum; and the option is refused with the paper's terms."""
    from pecm_jax.gpecm import superbee_slope
    assert float(superbee_slope(jnp.asarray(3.0), jnp.asarray(3.0))) == 3.0
    assert float(superbee_slope(jnp.asarray(1.0), jnp.asarray(4.0))) == 2.0     # MC: 2.0
    assert float(superbee_slope(jnp.asarray(1.0), jnp.asarray(1.5))) == 1.5     # MC: 1.25
    assert float(mc_slope(jnp.asarray(1.0), jnp.asarray(1.5))) == 1.25
    assert float(superbee_slope(jnp.asarray(-1.0), jnp.asarray(-1.5))) == -1.5
    assert float(superbee_slope(jnp.asarray(1.0), jnp.asarray(-1.0))) == 0.0
    with pytest.raises(ValueError, match="superbee"):
        pj.Options(reconstruct="superbee")


@pytest.mark.slow
def test_model5_cells_fall_from_1_to_half_a_millimetre():
    """Model 5 (two materials moving apart, a vacuum opening): every district's normalised L1
    of ρ, v, p, e is smaller at ΔX = 0.5 mm than at 1 mm, as `pecm-jax paper` computes them
    (measured left ρ 1.65 → 1.13 %; with the MC limiter it rose, 1.83 → 1.97 %: the surface
    cloud then sat in the exact vacuum)."""
    from pecm_jax.paper.running import case_setup
    errs = []
    for dx in (1e-3, 5e-4):
        s = case_setup("model5", "pecm", dx=dx, preset="accurate")
        r = pj.run(s, progress=False)
        f = r.fields()
        err = errors_against(s.scene.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                             f["m"] / f["rho"], f["district"], f["active"])
        errs.append({(q, d): float(err[q][d]["L1_norm"]) for q in ("rho", "v", "p", "e")
                     for d in ("d0", "d1")})
    coarse, fine = errs
    assert all(fine[k] < coarse[k] for k in coarse), {k: (coarse[k], fine[k]) for k in coarse}
