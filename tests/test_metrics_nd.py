"""Errors of d-dimensional fields against exact radial and planar solutions (pecm_jax.metrics:
radial_errors, planar_errors), on filled scenes."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pecm_jax.exact.models import sod
from pecm_jax.exact.noh import noh
from pecm_jax.exceptions import InputError
from pecm_jax.metrics import planar_errors, radial_errors
from pecm_jax.regions import Lattice, Rectangle, Region, fill
from pecm_jax.verify_nd import successive_order


def _noh2d(r, t):
    return noh(r, t, 2)


def _square(lo, hi, dx):
    return fill([Region("gas", Rectangle(lo, hi))], Lattice("square", dx))


def test_the_exact_noh_fields_score_zero_and_a_known_perturbation_its_volume():
    f = _square((-1.0, -1.0), (1.0, 1.0), 0.02)
    r = np.linalg.norm(f.x, axis=1)
    ex = noh(r, 0.6, 2)
    unit = f.x / r[:, None]
    v = ex["v_r"][:, None] * unit
    err = radial_errors(f.x, f.volume, ex["rho"], v, ex["p"], ex["e"], _noh2d, 0.6, r_max=0.5)
    for k in ("rho", "v_r", "v_t", "p", "e"):
        assert float(err[k]["L1"]) <= 1e-14 * (16.0 if k == "rho" else 1.0), k
    # ρ + 0.1 on the clouds with r < 0.3: L1 = 0.1 Σ V over them, L1_mean that over Σ V (r < 0.5)
    bump = np.where(r < 0.3, 0.1, 0.0)
    err = radial_errors(f.x, f.volume, ex["rho"] + bump, v, ex["p"], ex["e"], _noh2d, 0.6,
                        r_max=0.5)
    v_in, v_all = np.sum(f.volume[r < 0.3]), np.sum(f.volume[r < 0.5])
    assert float(err["rho"]["L1"]) == pytest.approx(0.1 * v_in, rel=1e-12)
    assert float(err["rho"]["L1_mean"]) == pytest.approx(0.1 * v_in / v_all, rel=1e-12)
    assert float(err["rho"]["Linf"]) == pytest.approx(0.1, rel=1e-12)
    # a rotating (non-radial) velocity shows as v_t, not in v_r
    rot = np.stack([-f.x[:, 1], f.x[:, 0]], axis=1)
    err = radial_errors(f.x, f.volume, ex["rho"], v + rot, ex["p"], ex["e"], _noh2d, 0.6,
                        r_max=0.5)
    assert float(err["v_r"]["L1"]) <= 1e-13
    assert float(err["v_t"]["L1"]) == pytest.approx(np.sum((f.volume * r)[r < 0.5]), rel=1e-12)


def test_radial_errors_are_jittable_and_differentiable_at_the_centre_cloud():
    x = jnp.asarray([[0.0, 0.0], [0.1, 0.0], [0.0, 0.3]])
    vol = jnp.ones(3) * 0.01

    def loss(rho):
        err = radial_errors(x, vol, rho, jnp.zeros((3, 2)), jnp.zeros(3), jnp.zeros(3),
                            _noh2d, 0.6, r_max=0.5)
        return err["rho"]["L1"] + err["v_t"]["L1"]

    g = jax.jit(jax.grad(loss))(jnp.asarray([15.0, 17.0, 1.5]))
    assert bool(jnp.all(jnp.isfinite(g)))
    np.testing.assert_allclose(np.asarray(g), [-0.01, 0.01, -0.01], rtol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0])
def test_a_rotated_tube_is_scored_along_its_normal(angle):
    sol = sod()
    a = np.deg2rad(angle)
    n = np.array([np.cos(a), np.sin(a)])
    f = _square((-0.5, -0.5), (0.5, 0.5), 0.01)
    s = f.x @ n
    ex = sol.sample(s, 0.1)
    v = ex["v"][:, None] * n
    err = planar_errors(f.x, f.volume, ex["rho"], v, ex["p"], ex["e"], sol, 0.1, normal=n,
                        origin=(0.0, 0.0), region=(-0.4, 0.4))
    for k in ("rho", "v_n", "v_t", "p", "e"):
        assert float(err[k]["L1"]) <= 1e-14, (k, float(err[k]["L1"]))
    # scored along the wrong normal the same fields are wrong
    wrong = planar_errors(f.x, f.volume, ex["rho"], v, ex["p"], ex["e"], sol, 0.1,
                          normal=(np.cos(a + 0.3), np.sin(a + 0.3)), origin=(0.0, 0.0),
                          region=(-0.4, 0.4))
    assert float(wrong["rho"]["L1_mean"]) > 1e-3


def test_an_empty_selection_and_a_bad_normal_are_refused():
    x = np.array([[0.9, 0.9]])
    with pytest.raises(InputError, match="no cloud lies in r < 0.5"):
        radial_errors(x, np.ones(1), np.ones(1), np.zeros((1, 2)), np.zeros(1), np.zeros(1),
                      _noh2d, 0.6, r_max=0.5)
    with pytest.raises(InputError, match="normal must not be zero"):
        planar_errors(x, np.ones(1), np.ones(1), np.zeros((1, 2)), np.zeros(1), np.zeros(1),
                      sod(), 0.1, normal=(0.0, 0.0), origin=(0.0, 0.0))


def test_an_order_needs_two_completed_runs():
    """successive_order: log(L1 ratio)/log(ΔX ratio) between completed runs; NaN when either
    run was refused (its error is of where it stopped, e.g. 0 at its first step), never a
    division by zero that ends a sweep."""
    row = lambda dx, l1, status="ok": {"dx": dx, "status": status,
                                       "errors": {"rho": {"L1": l1}}}
    assert successive_order(row(0.04, 0.8), row(0.02, 0.2)) == pytest.approx(2.0, rel=1e-14)
    assert np.isnan(successive_order(row(0.04, 0.8), row(0.02, 0.0, "refused (e < 0)")))
    assert np.isnan(successive_order(row(0.04, 0.0, "refused (e < 0)"), row(0.02, 0.2)))
