"""Gradient calibration through a d-dimensional run (:mod:`pecm_jax.calibrate_nd`): the loss's
reverse-mode gradient against central differences on α and β (Noh 2D radially, Sod 2D turned
by 30° along its normal), finite gradients at the edges of the parameters' range, the optax
loop through the CLI, and the refusals."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pecm_jax.calibrate import log_params
from pecm_jax.calibrate_nd import make_loss_nd, prepare_nd
from pecm_jax.cli import main
from pecm_jax.exceptions import InputError

NOH = dict(scene="noh2d", dx=0.2, t_end=0.3)        # 100 clouds, 20 steps


@pytest.fixture(scope="module")
def noh():
    prep = prepare_nd(NOH["scene"], dx=NOH["dx"], t_end=NOH["t_end"])
    f = make_loss_nd(prep)
    return prep, jax.jit(jax.value_and_grad(f, has_aux=True)), jax.jit(lambda q: f(q)[0])


def _central(fl, logp, eps=1e-5):
    return {k: float((fl({**logp, k: logp[k] + eps}) - fl({**logp, k: logp[k] - eps}))
                     / (2 * eps)) for k in logp}


@pytest.mark.slow
def test_noh2d_loss_gradient_matches_central_differences(noh):
    """d loss / d log α and d log β of the smooth L1 of a 2D Noh run against its exact solution
    (the run, the pair list and the exact solution differentiated) equal central differences
    to 1e-7 relative; the loss is that of a finished run and both derivatives are nonzero."""
    prep, vg, fl = noh
    logp = log_params(prep.setup.params, ("alpha", "beta"))
    (loss, aux), g = vg(logp)
    assert bool(aux["ok"]) and 0.0 < float(loss) < 1.0
    fd = _central(fl, logp)
    for k in logp:
        assert abs(float(g[k])) > 1e-4, k
        np.testing.assert_allclose(float(g[k]), fd[k], rtol=1e-7, err_msg=k)


@pytest.mark.slow
def test_gradients_are_finite_at_the_edges_of_the_parameter_range(noh):
    """α, β at 1e-3 (no viscosity to speak of) and at 20 (a very viscous run): the loss and its
    gradient are finite (the double-where guards of the pair terms, the exact solution's
    radius and the masked clouds hold in reverse mode)."""
    prep, vg, _ = noh
    for a, b in ((1e-3, 1e-3), (20.0, 20.0), (1e-3, 20.0)):
        logp = {"alpha": jnp.log(jnp.asarray(a)), "beta": jnp.log(jnp.asarray(b))}
        (loss, _), g = vg(logp)
        assert np.isfinite(float(loss)), (a, b)
        assert all(np.isfinite(float(v)) for v in g.values()), (a, b, g)


@pytest.mark.slow
def test_sod2d_rotated_loss_gradient_matches_central_differences():
    """The same check along the normal of the Sod tube turned by 30°."""
    from pecm_jax.scene_nd import load_scene_nd
    prep = prepare_nd(load_scene_nd("sod2d").replace(rotation=30.0), dx=0.1, t_end=0.1)
    f = make_loss_nd(prep)
    logp = log_params(prep.setup.params, ("alpha", "beta"))
    (loss, aux), g = jax.jit(jax.value_and_grad(f, has_aux=True))(logp)
    assert bool(aux["ok"]) and float(loss) > 0.0
    fd = _central(jax.jit(lambda q: f(q)[0]), logp)
    for k in logp:
        np.testing.assert_allclose(float(g[k]), fd[k], rtol=1e-6, err_msg=k)


@pytest.mark.slow
def test_calibrate_cli_on_a_2d_scene_lowers_the_loss(tmp_path, capsys):
    """``pecm-jax calibrate noh2d@0.2 --t-end 0.3``: three Adam steps on α and β lower the loss
    and the L1 density error of the scored run, and the JSON holds the history."""
    out = tmp_path / "cal.json"
    rc = main(["calibrate", f"noh2d@{NOH['dx']}", "--t-end", str(NOH["t_end"]), "--steps", "3",
               "--names", "alpha,beta", "--quiet", "--out", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["best_loss"] < d["initial_loss"] and len(d["history"]) == 3
    assert all(h["accepted"] for h in d["history"])
    assert d["score_best"]["errors"]["rho"]["L1"] < d["score_initial"]["errors"]["rho"]["L1"]
    assert "calibrated on noh2d@0.2/pecm" in capsys.readouterr().out


def test_scenes_without_a_jax_exact_solution_and_bad_flags_are_refused(capsys):
    """Gresho's vortex and Sedov's blast have no exact solution in jax: a calibration on them
    is refused saying why, before anything runs; so are two 2D scenes at once and the 2D flags
    on a 1D scene."""
    for name in ("gresho", "sedov2d"):
        with pytest.raises(InputError, match="differentiates through an exact solution"):
            prepare_nd(name)
    assert main(["calibrate", "noh2d", "sod2d", "--quiet"]) == 2
    assert "takes one scene" in capsys.readouterr().err
    assert main(["calibrate", "model1", "--t-end", "1e-5", "--quiet"]) == 2
    assert "--t-end is for a d-dimensional calibration" in capsys.readouterr().err
