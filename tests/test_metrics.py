"""Tests of the error metrics (pecm_jax.metrics)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pecm_jax.exact import solve
from pecm_jax.exact.models import paper_model, sod
from pecm_jax.metrics import FIELDS, errors, errors_against, format_table

SOD = sod()
M5 = solve(**paper_model(5))
T = 0.2


def cloud_set(sol, t, n=100, n_pad=7, width=1.0):
    """Uniform clouds over [-width/2, width/2], district 0 left of x0, 1 right; plus ghost
    clouds (valid False) and padding slots holding NaN."""
    dx = width / n
    x = -0.5 * width + dx * (np.arange(n) + 0.5)
    ex = sol.sample(x, t)
    b = np.full(n, dx)
    district = (x > sol.x0).astype(np.int32)
    valid = np.ones(n, bool)
    valid[:2] = valid[-2:] = False          # ghosts
    pad = n_pad
    cat = lambda a, v: np.concatenate([a, np.full(pad, v, dtype=np.asarray(a).dtype)])  # noqa
    fields = {k: cat(ex[k], np.nan) for k in FIELDS}
    return dict(x=cat(x, np.nan), b=cat(b, np.nan), district=cat(district, 0),
                valid=cat(valid, False), **fields)


def call(cs, exact_fields, **kw):
    return errors(cs["x"], cs["rho"], cs["v"], cs["p"], cs["e"], cs["b"], cs["district"],
                  cs["valid"], exact_fields, **kw)


def exact_at(sol, cs, t):
    x = np.where(cs["valid"], cs["x"], 0.0)
    return sol.sample(x, t)


def test_exact_fields_give_zero_errors():
    cs = cloud_set(SOD, T)
    err = call(cs, exact_at(SOD, cs, T))
    for f in FIELDS:
        for key in ("d0", "d1", "all"):
            for m in ("L1", "Linf", "L1_norm", "Linf_norm"):
                assert float(err[f][key][m]) == 0.0, (f, key, m)


def test_known_perturbation():
    cs = cloud_set(SOD, T)
    exf = exact_at(SOD, cs, T)
    eps = 1e-3
    in_d0 = cs["valid"] & (cs["district"] == 0)
    cs["rho"] = np.where(in_d0, cs["rho"] + eps, cs["rho"])
    cs["p"] = np.where(cs["valid"], cs["p"] - 2 * eps, cs["p"])
    err = call(cs, exf)
    n0 = in_d0.sum()
    dx = 0.01
    L0 = n0 * dx
    assert float(err["rho"]["d0"]["L1"]) == pytest.approx(eps * L0, rel=1e-12)
    assert float(err["rho"]["d0"]["Linf"]) == pytest.approx(eps, rel=1e-9)
    rho_max0 = np.max(np.abs(exf["rho"][in_d0]))
    assert float(err["rho"]["d0"]["L1_norm"]) == pytest.approx(eps / rho_max0, rel=1e-9)
    assert float(err["rho"]["d0"]["Linf_norm"]) == pytest.approx(eps / rho_max0, rel=1e-9)
    assert float(err["rho"]["d1"]["L1"]) == 0.0
    assert float(err["rho"]["all"]["L1"]) == pytest.approx(eps * L0, rel=1e-12)
    n_all = cs["valid"].sum()
    assert float(err["p"]["all"]["L1"]) == pytest.approx(2 * eps * n_all * dx, rel=1e-12)
    p_max = np.max(np.abs(exf["p"][cs["valid"]]))
    assert float(err["p"]["all"]["L1_norm"]) == pytest.approx(2 * eps / p_max, rel=1e-9)
    # given district lengths replace sum(b)
    err2 = call(cs, exf, district_length=[2.0, 3.0])
    assert float(err2["rho"]["d0"]["L1_norm"]) == pytest.approx(eps * L0 / (2.0 * rho_max0),
                                                                 rel=1e-9)
    assert float(err2["p"]["all"]["L1_norm"]) == pytest.approx(
        2 * eps * n_all * dx / (5.0 * p_max), rel=1e-9)


def test_padding_and_ghosts_excluded():
    cs = cloud_set(SOD, T)
    exf = exact_at(SOD, cs, T)
    inval = ~cs["valid"]
    for k in FIELDS:
        cs[k] = np.where(inval, 1e30, cs[k])   # garbage in ghosts, padding stays NaN below
    cs["rho"][-1] = np.nan
    cs["b"] = np.where(inval, np.nan, cs["b"])
    err = call(cs, exf)
    leaves = jax.tree_util.tree_leaves(err)
    assert all(float(v) == 0.0 for v in leaves)


def test_zero_normaliser_falls_back_to_one():
    # Sod at t: v exact is 0 in the left initial region; a district with v_exact = 0 only
    x = np.array([-0.45, -0.44, 0.45])
    ex = SOD.sample(x, 0.05)
    assert np.all(ex["v"] == 0.0)
    v = np.array([0.1, 0.0, 0.0])
    err = errors(x, ex["rho"], v, ex["p"], ex["e"], np.full(3, 0.5), np.array([0, 0, 1]),
                 np.ones(3, bool), ex)
    assert float(err["v"]["d0"]["Linf_norm"]) == pytest.approx(0.1)      # scale 1
    assert float(err["v"]["d0"]["L1_norm"]) == pytest.approx(0.05 / 1.0)  # L = 1, scale 1



def test_an_empty_district_has_no_error():
    """A district with no valid clouds: an error naming it (outside jit), NaN entries (inside),
    never a silent 0; the other districts' errors are as without it."""
    x = np.array([-0.45, -0.44, 0.45])
    ex = SOD.sample(x, 0.05)
    args = (x, ex["rho"], ex["v"] + 0.1, ex["p"], ex["e"], np.full(3, 0.5), np.zeros(3, int),
            np.ones(3, bool), ex)
    with pytest.raises(ValueError, match="d2 have no valid clouds"):
        errors(*args, n_districts=3)
    err = jax.jit(lambda *a: errors(*a, n_districts=3))(*args)
    assert all(np.isnan(float(m)) for m in err["rho"]["d2"].values())
    assert float(err["v"]["d0"]["Linf"]) == pytest.approx(0.1)
    assert float(err["v"]["all"]["Linf"]) == pytest.approx(0.1)


def test_vacuum_points_handled():
    t = 2.5e-6
    cs = cloud_set(M5, t, width=0.08)
    exf = exact_at(M5, cs, t)
    vac = exf["region"] == 3
    assert vac[cs["valid"]].any()
    # solver clouds sitting in the exact vacuum with some state
    cs["rho"] = np.where(vac & cs["valid"], 500.0, cs["rho"])
    cs["v"] = np.where(vac & cs["valid"], 100.0, cs["v"])
    err = call(cs, exf)
    assert all(np.isfinite(float(v)) for v in jax.tree_util.tree_leaves(err))
    # rho counts in vacuum (exact 0), v does not (exact NaN)
    assert float(err["rho"]["all"]["Linf"]) == 500.0
    assert float(err["v"]["all"]["L1"]) == 0.0


def test_solver_nan_propagates():
    cs = cloud_set(SOD, T)
    exf = exact_at(SOD, cs, T)
    cs["p"][10] = np.nan
    err = call(cs, exf)
    assert np.isnan(float(err["p"]["all"]["L1"]))
    assert float(err["rho"]["all"]["L1"]) == 0.0


def test_jit_and_grad_with_masked_slots():
    cs = cloud_set(SOD, T)
    exf = exact_at(SOD, cs, T)
    rng = np.random.default_rng(0)
    rho = jnp.asarray(np.where(cs["valid"], cs["rho"] + 1e-3 * rng.standard_normal(cs["rho"].size),
                               np.nan))
    args = {k: jnp.asarray(v) for k, v in cs.items()}

    def loss(r, b):
        err = errors(args["x"], r, args["v"], args["p"], args["e"], b, args["district"],
                     args["valid"], exf)
        return (err["rho"]["all"]["L1"] + err["rho"]["d0"]["Linf"] + err["rho"]["d1"]["L1_norm"]
                + err["v"]["all"]["L1"])

    val = jax.jit(loss)(rho, args["b"])
    assert np.isfinite(float(val))
    gr, gb = jax.jit(jax.grad(loss, argnums=(0, 1)))(rho, args["b"])
    gr, gb = np.asarray(gr), np.asarray(gb)
    assert np.all(np.isfinite(gr)) and np.all(np.isfinite(gb))
    assert np.all(gr[~cs["valid"]] == 0.0) and np.all(gb[~cs["valid"]] == 0.0)
    assert np.any(gr[cs["valid"]] != 0.0)


def test_errors_against_and_table():
    cs = cloud_set(SOD, T)
    err = errors_against(SOD, T, cs["x"], cs["rho"], cs["v"], cs["p"], cs["e"], cs["b"],
                         cs["district"], cs["valid"])
    # samples via jax.numpy here, via NumPy in cloud_set: equal to an ulp
    for f in FIELDS:
        assert float(err[f]["all"]["Linf_norm"]) <= 1e-14
    f = jax.jit(lambda x, r, t: errors_against(SOD, t, x, r, cs["v"], cs["p"], cs["e"], cs["b"],
                                               cs["district"], cs["valid"]))
    err = f(jnp.asarray(cs["x"]), jnp.asarray(cs["rho"]) + 0.5, T)
    assert float(err["rho"]["all"]["Linf"]) == pytest.approx(0.5)
    txt = format_table(err)
    assert txt.startswith("| field | district |")
    assert "| rho | d0 |" in txt and "| e | all |" in txt
    assert len(txt.splitlines()) == 2 + 4 * 3
