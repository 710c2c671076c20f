"""CLI, output files, scene layout, padding and the n_c = 1 correction."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax.cli import main
from pecm_jax.kernels import CubicSpline
from pecm_jax.engine import Frame, pair_geometry
from pecm_jax.neighbours import Capacity
from pecm_jax.scheme import correction_coefficients, corrected_gradient, moments


def test_cli_scenes_exact_and_run(tmp_path, capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in ("model1", "model2", "model3", "model4", "model5", "sod", "noh"):
        assert name in out
    assert main(["exact", "model2"]) == 0
    assert "2000" in capsys.readouterr().out
    npz, png = tmp_path / "m2.npz", tmp_path / "m2.png"
    assert main(["run", "model2", "--dx", "2e-3", "--out", str(npz), "--plot", str(png),
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "status=ok" in out and "normalised L1 error" in out
    data = np.load(npz)
    assert {"x", "rho", "v", "e", "p", "district", "ghost"} <= set(data.files)
    side = json.loads(npz.with_suffix(".json").read_text())
    assert side["method"] == "pecm" and side["status"]["code"] == 0
    assert side["params"]["alpha"] == 1.0 and side["scene"]["name"] == "model2"
    assert png.stat().st_size > 10_000
    assert main(["run", "no_such_scene"]) == 2


@pytest.mark.slow
def test_cli_runs_a_2d_scene_with_its_score_figure_and_vtk(tmp_path, capsys):
    """`pecm-jax run noh2d` at a coarse spacing: status ok, the capacity and the L1 score and
    Noh's plateau printed, a figure and ParaView point data written."""
    png, vtk = tmp_path / "noh.png", tmp_path / "vtk"
    assert main(["run", "noh2d", "--dx", "0.2", "--t-end", "0.1", "--plot", str(png),
                 "--vtk", str(vtk), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "status=ok" in out and "PairCapacity(" in out
    assert "volume-weighted L1 error: rho=" in out and "plateau=" in out
    assert png.stat().st_size > 10_000
    assert any(vtk.iterdir())


@pytest.mark.slow
def test_cli_order_sweeps_a_2d_scene(tmp_path, capsys):
    """`pecm-jax order sod2d` over two spacings: both runs ok, L1(ρ) and L1(v_n) fall with ΔX,
    the successive order is the one of the two errors, and the json and figure are written."""
    assert main(["order", "sod2d", "--dx", "0.1", "0.05", "--methods", "pecm",
                 "--out-dir", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "least-squares order:" in out
    data = json.loads((tmp_path / "order_sod2d.json").read_text())
    coarse, fine = data["runs"]["pecm"]
    assert coarse["dx"] == 0.1 and fine["dx"] == 0.05
    for f in ("rho", "v_n"):
        assert fine["errors"][f]["L1"] < 0.8 * coarse["errors"][f]["L1"], f
    q = np.log(coarse["errors"]["rho"]["L1"] / fine["errors"]["rho"]["L1"]) / np.log(2.0)
    assert fine["order_rho"] == pytest.approx(q, rel=1e-12)
    assert (tmp_path / "order_sod2d.png").stat().st_size > 10_000


# The faint precursor at the far-field edge clouds at t_end, 2 mm: bounds on |ρ/ρ_K − 1| and
# |v − v_K| (m/s) per scene, 1.5x the largest of its two districts measured on 2026-12-18
# (Model 1 4.7e-6 and 0.033 m/s, Model 3 1.4e-7 and 6.2e-4 m/s, Model 4 2.1e-6 and 0.012 m/s)
EDGE_TOL = {"model1": (7.0e-6, 0.049), "model3": (2.1e-7, 9.4e-4), "model4": (3.1e-6, 0.018)}


def test_domain_is_sized_from_the_waves(paper_scenes):
    """No wave reaches the ghosts: the far-field clouds next to them keep their state at t_end
    (to a faint numerical precursor, ``EDGE_TOL``)."""
    for name, (tol_rho, tol_v) in EDGE_TOL.items():
        s = pj.build(paper_scenes[name], "pecm", dx=2e-3)
        r = pj.run(s)
        f = r.fields()
        for d, ref in ((0, s.scene.left), (1, s.scene.right)):
            sel = np.where(f["district"] == d)[0]
            edge = sel[0] if d == 0 else sel[-1]
            # the exact jumps are 10-100 %: the edge clouds see at most a faint precursor
            assert abs(f["rho"][edge] / ref.rho - 1) < tol_rho, (name, d)
            assert abs(f["v"][edge] - ref.v) <= tol_v, (name, d)
        # and the domain is not much larger than that: the scene's margin of kernel supports
        # (2h0 each) beyond the waves, rounded up to a whole cloud (the excess over the margin
        # measured on 2026-12-18: 0.14, 0.80 and 0.016 ΔX)
        sol = s.scene.exact()
        need_l = (s.scene.left.v - sol.min_speed()) * s.scene.t_end
        margin = s.scene.margin_supports * 2 * s.scene.h0_over_dx * 2e-3
        assert s.n_left * 2e-3 < need_l + margin + 2e-3


def test_equal_mass_spacing():
    sc = pj.load_scene("sod").replace(spacing="equal_mass", dx=2.5e-3)
    s = pj.build(sc, "pecm")
    m = np.asarray(s.clouds.m)[np.asarray(s.clouds.active)]
    assert np.allclose(m, m[0], rtol=1e-12)
    # ΔX_R = ΔX ρ_L/ρ_R (0.02), the districts filled (200 and 25 clouds), h = h0/ΔX × ΔX_R
    # (0.03): round-off bounds, measured exact on 2026-12-18
    assert sc.dx_right == pytest.approx(sc.dx * sc.left.rho / sc.right.rho, rel=1e-14)
    lo, hi = sc.domain
    assert (s.n_left, s.n_right) == (round((sc.interface - lo) / sc.dx),
                                     round((hi - sc.interface) / sc.dx_right))
    right = np.asarray(s.clouds.active) & (np.asarray(s.clouds.district) == 1)
    np.testing.assert_allclose(np.asarray(s.clouds.h)[right], sc.h0_over_dx * sc.dx_right,
                               rtol=1e-14)


@pytest.mark.slow
def test_padding_clouds_take_no_part():
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    ref = pj.run(s)
    padded = dataclasses.replace(s, clouds=s.clouds.pad_to(s.clouds.n + 9))
    res = pj.run(padded)
    n = s.clouds.n
    np.testing.assert_allclose(np.asarray(res.clouds.rho)[:n], np.asarray(ref.clouds.rho),
                               rtol=1e-14)
    assert np.all(np.asarray(res.clouds.rho)[n:] == 1.0)


@pytest.mark.parametrize("weight", ["b", "m"])
def test_linear_correction_reproduces_constants_and_linears(weight):
    """n_c = 1 (eqs. 9–10 / 17–18): Σ ω_j C_ij W_ij = 1 and Σ ω_j C_ij W_ij r_ij = 0 on a
    disordered cloud set with varying masses, summed by the engine over a window of 2 and the
    extra pairs beyond it."""
    rng = np.random.default_rng(3)
    n = 40
    x = jnp.asarray(np.cumsum(rng.uniform(0.6, 1.4, n)) * 1e-3)
    h = jnp.full(n, 1.6e-3)
    om = jnp.asarray(rng.uniform(1.0, 20.0, n) / (rng.uniform(1.0, 5.0, n) if weight == "b" else 1))
    pairs = pj.find_pairs(x, h, jnp.ones(n, bool), Capacity(2, 256))
    assert not bool(pairs.overflow) and int(pairs.need) > 0      # the extra pairs are used
    geo = lambda I, J, M: pair_geometry(I, J, M, CubicSpline())

    @jax.jit
    def corrected_sums(pairs, x, h, om):
        fr = Frame(pairs, {"x": x, "h": h, "w": om}, "unrolled")
        mom = fr.pass_(lambda I, J, M: moments(jnp.where(M, J["w"], 0.0), geo(I, J, M), 1),
                       pairs.offsets)
        a0, a1 = correction_coefficients(mom, 1)
        fr = fr.with_fields(a0=a0, a1=a1)

        def sums(I, J, M):
            g = geo(I, J, M)
            c = jnp.where(M, J["w"], 0.0) * (I["a0"] + I["a1"] * g.r) * g.w
            grad = corrected_gradient(I["a0"], I["a1"], g, 1)
            return c, c * g.r, jnp.where(jnp.isfinite(grad), 0.0, 1.0)

        return fr.pass_(sums, pairs.offsets)

    s0, s1, bad = corrected_sums(pairs, x, h, om)
    np.testing.assert_allclose(np.asarray(s0), 1.0, rtol=1e-12)
    assert np.max(np.abs(np.asarray(s1))) < 1e-15
    assert float(jnp.sum(bad)) == 0.0


@pytest.mark.slow
def test_n_c_1_runs_model1():
    """n_c = 1 on Model 1 at 2 mm: the peak density is the exact star density ρ*_L of the
    exact solver, to 1.5x the 0.19 % measured."""
    scene = pj.load_scene("model1")
    r = pj.run(pj.build(scene.replace(n_c=1), "pecm", dx=2e-3))
    f = r.fields()
    assert r.ok and np.all(f["rho"] > 0) and r.fallback_steps == 0
    assert f["rho"].max() == pytest.approx(scene.exact().rho_star_L, rel=0.003)
