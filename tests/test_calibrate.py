"""Gradient calibration: reverse mode against central differences and forward mode, the optax
loop, the CLI and its parameter file, and the notebook (reduced size)."""

import dataclasses
import json
import math
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

import pecm_jax as pj
from pecm_jax import calibrate as C
from pecm_jax.cli import main
from pecm_jax.io import read_json_table
from pecm_jax.scheme import eos
from conftest import fake_terminal

ROOT = Path(__file__).resolve().parents[1]
SMALL = "model1@6e-3"     # 50 real clouds, 75 steps to t_end: small enough for a test


@pytest.fixture(scope="module")
def small():
    return C.prepare(SMALL)


def test_reverse_mode_matches_central_differences_and_forward_mode(small):
    """value_and_grad through the whole lax.scan run (checkpointed blocks) against central
    differences (step 1e-4 in log space) and jax.jvp, for each of α, β, δ, θ, in float64."""
    prep = small
    assert prep.setup.dtype == jnp.float64
    lp = C.log_params(prep.setup.params)
    (val, aux), grad = C.compile_value_and_grad(prep, lp)(lp)
    assert bool(aux["ok"]) and float(aux["t"]) == pytest.approx(float(prep.model.t_end))
    f = C.make_loss(prep)
    jvp = jax.jit(lambda l, t: jax.jvp(lambda q: f(q)[0], (l,), (t,))).lower(lp, lp).compile()
    # the primal of jvp is the forward loss: it serves the finite differences too
    assert float(jvp(lp, lp)[0]) == pytest.approx(float(val), rel=1e-12)
    for name in C.DEFAULT_NAMES:
        g = float(grad[name])
        assert math.isfinite(g) and g != 0.0, name
        tangent = {k: jnp.asarray(1.0 if k == name else 0.0) for k in lp}
        g_fwd = float(jvp(lp, tangent)[1])
        assert abs(g_fwd - g) <= 1e-10 * abs(g), (name, g, g_fwd)
        fds = []
        for h in (1e-4, 1e-5):
            up = float(jvp({**lp, name: lp[name] + h}, tangent)[0])
            dn = float(jvp({**lp, name: lp[name] - h}, tangent)[0])
            fds.append((up - dn) / (2 * h))
        # two FD steps agree with each other (no compression/heat gate flipped between the
        # perturbed runs: a flip would show as a jump of order 1/h) and with reverse mode
        assert abs(fds[0] - fds[1]) <= 1e-4 * abs(g), (name, fds)
        assert abs(fds[0] - g) <= 1e-4 * abs(g), (name, g, fds[0])


@pytest.mark.slow
def test_unrolled_columns_give_the_same_gradient_in_both_modes(small):
    """Traced as ``run`` traces it (unrolled pair columns, whose cotangents are materialised by
    the custom_jvp rules of :func:`pecm_jax.neighbours.cotangent_barrier` and the static column),
    reverse and forward mode agree with each other and with the vmapped path calibration uses."""
    prep = small
    assert prep.model.pair_loop == "vmapped"
    unr = dataclasses.replace(prep, model=dataclasses.replace(prep.model, pair_loop="unrolled"))
    lp = C.log_params(prep.setup.params)
    f = lambda q: C.make_loss(unr)(q)[0]
    g_unr = jax.jit(jax.grad(f))(lp)
    g_vm = C.compile_value_and_grad(prep, lp)(lp)[1]    # the program calibration runs (cached)
    tangent = {k: jnp.asarray(1.0 if k == "beta" else 0.0) for k in lp}
    t_unr = float(jax.jit(lambda l: jax.jvp(f, (l,), (tangent,))[1])(lp))
    assert abs(t_unr - float(g_unr["beta"])) <= 1e-10 * abs(float(g_unr["beta"]))
    for k in lp:
        a, b = float(g_unr[k]), float(g_vm[k])
        assert math.isfinite(a) and abs(a - b) <= 1e-9 * abs(b), (k, a, b)


def test_loss_is_the_smoothed_normalised_l1_error(small):
    """The loss equals the mean normalised L1 error of the metrics to within the smoothing."""
    from pecm_jax.metrics import errors_against
    from pecm_jax.driver import run
    prep = small
    res = run(prep.setup, progress=False)
    c = res.clouds
    p, _ = eos(c, prep.model.mats)
    t = jnp.asarray(res.t)
    err = errors_against(prep.solution, t, c.x, c.rho, c.v, p, c.e, c.b, c.district, c.real)
    loss, per = C.final_state_loss(c, prep.model.mats, prep.solution, t, prep.scales,
                                   prep.length, smooth=1e-4)
    for f in ("rho", "v", "p", "e"):
        # same L1, only normalised by fixed L and s_f (within 5 %) and rounded off by κ
        l1 = float(err[f]["all"]["L1"]) / (prep.length * prep.scales[f])
        assert float(per[f]) <= l1 + 1e-15
        assert float(per[f]) >= l1 - 1e-4 * 1.05
    assert 0.0 < float(loss) < 0.2


@pytest.mark.slow
def test_calibrate_cli_lowers_the_loss_and_writes_a_params_file(tmp_path, capsys, monkeypatch):
    out = tmp_path / "params.json"
    terminal = fake_terminal(monkeypatch)
    rc = main(["calibrate", SMALL, "--steps", "3", "--lr", "0.1", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "alpha" in text and "lower" in text
    # the progress bar: optimiser steps, the loss, every parameter, the time per step
    bar = terminal.getvalue().split("\r")[-1]
    assert bar.startswith("calibrate") and "3/3" in bar and "loss=" in bar
    assert all(f"{k}=" in bar for k in C.DEFAULT_NAMES)
    assert re.search(r"(s/step|step/s)", bar), bar
    d = json.loads(out.read_text())
    cal = d["calibration"]
    assert cal["best_loss"] < cal["initial_loss"]
    assert len(cal["history"]) >= 2 and all(h["loss"] > 0 for h in cal["history"])
    assert set(d["params"]) == set(C.DEFAULT_NAMES) and all(v > 0 for v in d["params"].values())
    # the round trip: run --params reads what calibrate wrote, and the run uses those values
    prm = read_json_table(str(out), "params", "--params")
    assert prm == d["params"] == C.load_params(out)
    s = pj.build(pj.load_scene("model1"), "pecm", dx=6e-3, params=prm)
    for k, v in prm.items():
        assert float(getattr(s.params, k)) == v
    assert float(s.params.tau) == 0.1                  # not calibrated, stays Table III
    assert main(["run", "model1", "--dx", "6e-3", "--params", str(out), "--quiet"]) == 0
    assert "normalised L1 error" in capsys.readouterr().out


def test_bad_input_is_refused_with_a_message(capsys):
    with pytest.raises(ValueError, match="tau is not calibrated"):
        C.calibrate([SMALL], names=("tau",))
    with pytest.raises(ValueError, match="bad spacing"):
        C.parse_scene("sod@abc")
    with pytest.raises(ValueError, match="must be > 0"):
        C.calibrate([SMALL], init={"delta": -0.1}, steps=1)
    assert main(["calibrate", "sod@-1", "--quiet"]) == 2
    assert "error" in capsys.readouterr().err


GOLDEN_CAL = json.loads((ROOT / "tests" / "golden" / "golden_calibration.json").read_text())
_GOLD_CASES = [pytest.param(k, marks=() if k.startswith("model1@6e-3") else pytest.mark.slow)
               for k in GOLDEN_CAL["cases"]]


@pytest.mark.parametrize("key", _GOLD_CASES)
def test_the_calibration_program_reproduces_its_golden_values(key):
    """The loss and gradient of each training scene at its starting parameters, as the programs
    calibration compiles now (a shared run with its pullback, a loss per scene) compute them,
    against the values the single value_and_grad program of commit 9f1f289 gave
    (tests/golden/make_calibration.py): 1e-12 relative (measured ≤ 2e-15)."""
    case = GOLDEN_CAL["cases"][key]
    prep = C.prepare(C.with_options(C.parse_scene(case["scene"]), None, case["preset"]))
    assert prep.n_steps == case["n_steps"]
    lp = C.log_params(prep.setup.params, tuple(case["names"]))
    (val, aux), g = C.compile_value_and_grad(prep, lp)(lp)
    assert bool(aux["ok"])
    assert float(val) == pytest.approx(case["loss"], rel=1e-12)
    for k, want in case["grad"].items():
        assert float(g[k]) == pytest.approx(want, rel=1e-12), k


def test_a_failed_step_names_the_parameter_that_took_the_run_out_of_range(small):
    """δ = 50 (from 0.1) makes Model 1's run refuse a step (ρ ≤ 0 at step 1): the report names
    the scene, the status (a forward run with the diagnostics on) and δ, the one parameter that
    fails alone; a change the run survives names none."""
    good = {"alpha": 1.0, "beta": 2.0, "delta": 0.1, "theta": 0.01}
    out = C.unstable_parameter(small, good, {**good, "alpha": 1.1, "delta": 50.0})
    assert out["scene"] == "model1@0.006"
    assert "stopped at step 1" in out["status"] and "density <= 0" in out["status"]
    assert out["parameter"] == "delta 0.1 -> 50"
    fine = C.unstable_parameter(small, good, {**good, "alpha": 1.1})
    assert fine["status"] == "ok" and fine["parameter"] is None
