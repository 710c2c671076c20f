"""The notebooks run top to bottom (in fast mode: ``PECM_NOTEBOOK_FAST=1``, the reduced sizes),
and the values they compute are right: each notebook records its results
(``notebooks/nbvalues.py``), and they are checked against the physics and against the same
quantities computed in this process (a second process: the same numbers)."""
import json
from pathlib import Path

import numpy as np
import pytest

import pecm_jax as pj
from conftest import notebook_text, notebook_values, run_notebook

ROOT = Path(__file__).resolve().parents[1]
FAST = {"PECM_NOTEBOOK_FAST": "1"}
GOLDEN_CAL = json.loads((ROOT / "tests" / "golden" / "golden_calibration.json").read_text())

pytestmark = pytest.mark.slow


def _l1(res, sol):
    f = res.fields()
    err = pj.errors_against(sol, res.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                            f["m"] / f["rho"], f["district"], f["active"])
    return {d: {k: float(err[k][d]["L1_norm"]) for k in ("rho", "v", "p", "e")}
            for d in ("d0", "d1")}


def test_paper_models_notebook():
    """Model 2 exact under PECM and not under RKPM; Model 4's RKPM run stops and PECM's
    completes; Model 4's error table equals this process's runs of the same setups."""
    nb = run_notebook(ROOT / "notebooks" / "paper_models.ipynb", FAST)
    assert "DX = 4 mm" in notebook_text(nb)
    v = notebook_values(nb)
    assert v["dx"] == 4e-3
    assert v["model2_max_rel"]["pecm"] <= 1e-12 and v["model2_max_rel"]["rkpm"] > 1e-3
    assert v["model4_ok"] == {"pecm": True, "rkpm": False}
    scene = pj.load_scene("model4")
    for method in ("pecm", "rkpm"):
        res = pj.run(pj.build(scene, method, dx=4e-3), progress=False, on_error="return")
        assert res.steps == v["model4_steps"][method]
        here = _l1(res, scene.exact())
        for d, per in here.items():
            for k, val in per.items():
                assert v["model4_L1_norm"][method][d][k] == pytest.approx(val, rel=1e-12,
                                                                          abs=1e-15)


def test_calibrate_notebook():
    """The notebook's training loss at the initial parameters is the golden calibration loss of
    its scene (tests/golden/golden_calibration.json, the same program's value); the loss falls;
    the held-back table's before-loss of the training scene is that same loss."""
    nb = run_notebook(ROOT / "notebooks" / "calibrate.ipynb", FAST)
    v = notebook_values(nb)
    assert v["train"] == ["model1@6e-3"]
    want = GOLDEN_CAL["cases"]["model1@6e-3/paper/all"]["loss"]
    assert v["initial_loss"] == pytest.approx(want, rel=1e-12)
    assert v["best_loss"] < v["initial_loss"]
    assert v["reduction"] == pytest.approx(1 - v["best_loss"] / v["initial_loss"], rel=1e-12)
    assert all(p > 0 for p in v["params"].values()) and v["params"] != v["initial_params"]
    row = v["evaluation"]["model1@0.006"]
    assert row["ok_before"] and row["ok_after"]
    assert row["loss_before"] == pytest.approx(v["initial_loss"], rel=1e-9)
    assert row["loss_after"] <= row["loss_before"]


def test_order_and_cost_notebook():
    """The smooth pulse with the shock terms off converges at second order in the notebook's
    fast sweep (three resolutions), and its Sod grid's errors equal this process's runs."""
    nb = run_notebook(ROOT / "notebooks" / "order_and_cost.ipynb", FAST)
    text = notebook_text(nb)
    assert "fast mode" in text and "Pareto" in text
    v = notebook_values(nb)
    assert v["dxs"] == [8e-3, 4e-3, 2e-3]
    assert v["orders"]["PECM"]["rho"] >= 1.8 and v["orders"]["PECM"]["v"] >= 1.8
    sod = pj.load_scene("sod")
    for dx in (1e-2, 5e-3):
        r = pj.run(pj.build(sod, "pecm", dx=dx, params={"tau": 0.1},
                            pad_to=128 * int(np.ceil((1.0 / 5e-3 + 10) / 128))), progress=False)
        l1 = _l1(r, sod.exact())
        f = r.fields()
        e = pj.errors_against(sod.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                              f["m"] / f["rho"], f["district"], f["active"])
        mean = float(np.mean([float(e[k]["all"]["L1_norm"]) for k in ("rho", "v", "p", "e")]))
        assert l1 and v["sod_grid"][f"PECM f64 dx={dx:g} tau=0.1"]["err"] == pytest.approx(
            mean, rel=1e-12)
