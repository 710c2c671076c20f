"""Stability at the extremes: every runtime diagnostic provoked (and the state frozen from the
refused step), and a reduced stress matrix in which no run ends in a silent NaN or ρ ≤ 0.

Determinism (two identical runs bit-identical) is asserted in
``test_core.py::test_jit_matches_unjitted_and_runs_are_bit_identical``; overflow reallocation
and the overflow error through the driver in ``test_neighbour_overflow_reallocates_or_raises``.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax import integrate as I
from pecm_jax import stress as S
from pecm_jax.run import _CHUNK, status_report

N_TEST = 30          # clouds per district in these tests: 2 x (30 + 4) = 68 slots, padded to 128


@pytest.fixture(scope="module")
def uniform():
    """A small uniform gas at rest: 2 x (30 + 4) clouds, padded to 128 like the stress cases."""
    d = pj.District.make(pj.Material(gamma=1.4), 1.0, 0.0, p=1.0e5)
    sc = pj.Scene(name="uniform", left=d, right=d, t_end=1e-3, dx=0.01, domain=(-0.3, 0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # "a wave reaches the ghosts": there is no wave
        return pj.build(sc, "pecm")


def _chunk(carry, model, params):
    """One jitted chunk of 100 steps, the program the stress runs use (run._CHUNK)."""
    return _CHUNK(carry, model, params, 4, 25, False)[0]


def _fields(c):
    return {k: np.asarray(getattr(c, k)) for k in ("x", "v", "rho", "e", "h")}


def _assert_frozen(before, after):
    for k, a in _fields(before).items():
        assert np.array_equal(a, _fields(after)[k], equal_nan=True), k


def _poke(clouds, name, k, value):
    a = getattr(clouds, name).at[k].set(value)
    return dataclasses.replace(clouds, **{name: a})


@pytest.mark.parametrize("field,value", [("v", math.inf), ("e", math.nan)])
def test_nonfinite_value_is_refused_and_named(uniform, field, value):
    """A non-finite value appears at step 0: the chunk refuses it and every later step."""
    s = uniform
    k = int(np.flatnonzero(np.asarray(s.clouds.real))[20])
    carry = I.init_carry(_poke(s.clouds, field, k, value))
    out = _chunk(carry, s.model, s.params)
    assert int(out.status.code) == I.NONFINITE
    rep = status_report(out.status, out.clouds, "pecm")
    assert rep["step"] == 0 and rep["time"] == 0.0 and rep["quantity"] in ("x", "v", "e", "rho")
    assert abs(rep["cloud"] - k) <= 3 and rep["district"] == int(s.clouds.district[rep["cloud"]])
    _assert_frozen(carry.clouds, out.clouds)          # frozen for the 99 steps after it
    assert int(out.step) == 0 and float(out.t) == 0.0


def test_time_step_collapse_is_refused(uniform):
    """After 100 good steps one cloud is heated 10^14-fold: its sound speed jumps 10^7-fold,
    the next time step falls below 10^-6 of the first, and the run stops there."""
    s = uniform
    c1 = _chunk(I.init_carry(s.clouds), s.model, s.params)
    assert int(c1.status.code) == I.OK and int(c1.step) == 100
    k = int(np.flatnonzero(np.asarray(s.clouds.real))[5])
    hot = dataclasses.replace(c1, clouds=_poke(c1.clouds, "e", k, float(c1.clouds.e[k]) * 1e14))
    out = _chunk(hot, s.model, s.params)
    rep = status_report(out.status, out.clouds, "pecm")
    assert rep["code"] == I.DT_COLLAPSE and rep["quantity"] == "dt" and rep["step"] == 100
    assert 0.0 < rep["value"] < 1e-6 * float(c1.dt0)
    assert rep["time"] == float(c1.t) and float(out.t) == float(c1.t)
    _assert_frozen(hot.clouds, out.clouds)


def test_diagnostics_switch_off_for_benchmarks(uniform):
    """check=False: a NaN is carried on (no refusal): the switch really removes the tests."""
    s = uniform
    k = int(np.flatnonzero(np.asarray(s.clouds.real))[20])
    model = dataclasses.replace(s.model, check=False)
    out = _chunk(I.init_carry(_poke(s.clouds, "e", k, math.nan)), model, s.params)
    assert int(out.status.code) == I.OK and int(out.step) == 100
    assert not np.all(np.isfinite(np.asarray(out.clouds.e)))


@pytest.mark.parametrize("case,code,quantity", [
    # RKPM's kernel averages density across a 1e8 jump: the light clouds' density is driven
    # negative in the very first step.
    (S.Case("ideal", 1e8, 1e2, 0.0), I.RHO_NONPOS, "rho"),
    # A gas at p = 0 (e = 0) beside a 2e10 Pa metal: RKPM's energy equation gives e < 0.
    (S.Case("stiffened", 1.0, math.inf, 0.0), I.E_NEG, "e"),
])
def test_driver_reports_step_time_cloud_district_and_quantity(case, code, quantity):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = pj.build(S.scene_of(case, N_TEST), "rkpm")
    with pytest.raises(pj.SimulationError) as info:
        pj.run(s, chunk_steps=100, block=25)
    rep = info.value.report
    assert rep["code"] == code and rep["quantity"] == quantity
    assert rep["district"] == 1 and rep["cloud"] >= 0 and rep["step"] >= 0
    msg = str(info.value)
    for word in ("step", "t =", "cloud", "district", quantity):
        assert word in msg
    res = pj.run(s, on_error="return", chunk_steps=100, block=25)   # the last good state
    assert res.status["code"] == code and res.steps == rep["step"]
    f = res.fields()
    assert np.all(np.isfinite(f["rho"])) and np.all(f["rho"] > 0)
    if rep["step"] == 0:
        _assert_frozen(s.clouds, res.clouds)


# The reduced matrix: corners and the middle of the full one (benchmarks/stress.py), at 30
# clouds per district. To keep the compiled programs few, PECM may grow its extra-pair capacity
# once and RKPM not at all: a larger need stops with the neighbour-overflow diagnostic (pairs
# are never dropped).
REDUCED = [S.Case("ideal", 1.0, 1e2, 0.0), S.Case("stiffened", 1e8, 1e10, -2e4),
           S.Case("stiffened", 1e5, 1e4, 1e3), S.Case("ideal", 1e8, math.inf, 2e4),
           S.Case("ideal", 1e5, 1e10, -5e3)]


@pytest.fixture(scope="module")
def reduced():
    return {m: S.run_cases(REDUCED, m, n_per_district=N_TEST, progress=False,
                           max_reallocations=r) for m, r in (("pecm", 1), ("rkpm", 0))}


def test_reduced_matrix_far_pairs_go_to_the_extra_list(reduced):
    """A 1e5 density jump with a 1e10 pressure ratio: the heavy gas expands ~1e5-fold and its
    smoothing lengths grow with it. With the window alone (k_half 4 -> 8) it stopped on a
    neighbour overflow; the extra-pair list takes the far pairs and the run completes,
    accurately (the overflow path is tested in test_core)."""
    o = reduced["pecm"][4]
    assert o.cls == "accurate" and o.status["code"] == I.OK and o.t == o.t_end


def test_reduced_matrix_has_no_silent_failure(reduced):
    for method, outs in reduced.items():
        for o in outs:
            assert o.cls in ("accurate", "inaccurate", "stopped"), (method, o.case, o.cls)
            if o.cls == "stopped":
                assert o.status["code"] != 0 and o.status["name"], (method, o.case)
            else:
                assert o.t == o.t_end and math.isfinite(o.error)


def test_reduced_matrix_pecm_completes_and_is_accurate_where_expected(reduced):
    pecm = reduced["pecm"]
    assert all(o.cls != "stopped" for o in pecm[:3]), [o.status for o in pecm]
    # a pressure jump in one gas (Sod-like) and a metal separating from a 1e8-lighter gas
    assert pecm[0].cls == "accurate" and pecm[1].cls == "accurate"
    assert pecm[0].error <= S.BOUND and pecm[1].error <= S.BOUND


def test_error_scales_are_the_exact_extremes():
    sc = S.scene_of(S.Case("stiffened", 1e5, 1e4, 1e3), N_TEST)
    sol = sc.exact()
    sc_ = S.error_scales(sol, sc.t_end, -0.03, 0.03)
    assert sc_["rho"][0] == pytest.approx(max(sc.left.rho, sol.rho_star_L), rel=1e-12)
    assert sc_["rho"][1] == pytest.approx(max(sc.right.rho, sol.rho_star_R), rel=1e-12)
    assert sc_["p"][0] == pytest.approx(max(sc.left.p, sol.p_star), rel=1e-12)
    assert sc_["v"][0] == pytest.approx(max(abs(sc.left.v), abs(sc.right.v),
                                            abs(sol.u_star)), rel=1e-12)
