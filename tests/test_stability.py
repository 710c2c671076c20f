"""Stability at the extremes: every runtime diagnostic provoked (and the state frozen from the
refused step), and a reduced stress matrix run with the diagnostics off, where a NaN or ρ ≤ 0
the scheme produces is counted as silent (none from PECM) and the same runs with them on are
stopped and named.

Determinism (runs bit-identical across processes, compiled fresh and loaded from the cache) is
asserted in ``test_reruns.py``; overflow reallocation and the overflow error through the driver
in ``test_core.py::test_neighbour_overflow_reallocates_or_raises``.
"""

import dataclasses
import math
import warnings

import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from conftest import fake_terminal
from pecm_jax import integrate as I
from pecm_jax import stress as S
from pecm_jax.driver import advance_chunk, status_report
from pecm_jax.status import Code, Quantity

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
    """One jitted chunk of 100 steps, the program the stress runs use (driver.advance_chunk)."""
    return advance_chunk(carry, model, params, 4, 25, False)[0]


def _fields(c):
    return {k: np.asarray(getattr(c, k)) for k in ("x", "v", "rho", "e", "h")}


def _assert_frozen(before, after):
    for k, a in _fields(before).items():
        assert np.array_equal(a, _fields(after)[k], equal_nan=True), k


def _poke(clouds, name, k, value):
    a = getattr(clouds, name).at[k].set(value)
    return dataclasses.replace(clouds, **{name: a})


@pytest.mark.parametrize("field,value,reach", [("v", math.inf, 0), ("e", math.nan, 3)])
def test_nonfinite_value_is_refused_and_named(uniform, field, value, reach):
    """A non-finite value appears at step 0: the chunk refuses it and every later step. The cloud
    named is the poked one for v (measured on 2026-12-18); a NaN in e reaches the x of its
    neighbours within the step, and the one named was 2 clouds from it (the bound, 3, is 1.5x
    that, and the kernel's reach, support × h0/ΔX = 3 clouds)."""
    s = uniform
    k = int(np.flatnonzero(np.asarray(s.clouds.real))[20])
    carry = I.init_carry(_poke(s.clouds, field, k, value))
    out = _chunk(carry, s.model, s.params)
    assert int(out.status.code) == I.NONFINITE
    rep = status_report(out.status, out.clouds, "pecm")
    assert rep["step"] == 0 and rep["time"] == 0.0 and rep["quantity"] in ("x", "v", "e", "rho")
    assert abs(rep["cloud"] - k) <= reach
    assert rep["district"] == int(s.clouds.district[rep["cloud"]])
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
    """check=False removes the diagnostics' tests — a time step collapsed by a hot cloud is
    refused with them and carried on without them — but not the test of a cloud's x and h: a
    NaN in e reaches x within the step, and the step is refused and named whatever ``check``
    says (a non-finite x or h would take the cloud out of every pair), never an "ok"."""
    s = uniform
    k = int(np.flatnonzero(np.asarray(s.clouds.real))[20])
    off = dataclasses.replace(s.model, check=False)
    c1 = _chunk(I.init_carry(s.clouds), s.model, s.params)
    hot = dataclasses.replace(c1, clouds=_poke(c1.clouds, "e", k, float(c1.clouds.e[k]) * 1e14))
    assert int(_chunk(hot, s.model, s.params).status.code) == I.DT_COLLAPSE
    carried = _chunk(hot, off, s.params)
    assert int(carried.status.code) == I.OK and int(carried.step) == 200
    nan = _poke(s.clouds, "e", k, math.nan)
    for model in (s.model, off):
        out = _chunk(I.init_carry(nan), model, s.params)
        assert int(out.status.code) == I.NONFINITE and int(out.status.step) == 0
        assert Quantity(int(out.status.quantity)).label in ("x", "v", "rho", "e", "h")
        assert np.all(np.isfinite(np.asarray(out.clouds.x)))     # the refused step not taken
    assert Quantity(int(out.status.quantity)).label in ("x", "h")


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
    """PECM with the runtime diagnostics off (what the scheme itself produces); RKPM with them
    off and on."""
    return {(m, check): S.run_cases(REDUCED, m, n_per_district=N_TEST, progress=False,
                                    max_reallocations=r, check=check)
            for m, r, check in (("pecm", 1, False), ("rkpm", 0, False), ("rkpm", 0, True))}


@pytest.mark.slow
def test_the_matrix_shows_a_bar_of_its_cases_on_a_terminal(monkeypatch):
    terminal = fake_terminal(monkeypatch)
    out = S.run_cases(REDUCED[:1], "pecm", n_per_district=N_TEST, max_reallocations=1,
                      check=False)
    assert len(out) == 1
    bar = terminal.getvalue().split("\r")[-1]
    assert bar.startswith("pecm") and "1/1" in bar and "case" in bar
    terminal.truncate(0)
    terminal.seek(0)
    S.run_cases(REDUCED[:1], "pecm", n_per_district=N_TEST, max_reallocations=1, check=False,
                progress=False)
    assert terminal.getvalue() == ""


def test_the_matrix_is_the_documented_882_cases_and_holds_the_reduced_one():
    """docs/stability.md: density ratio 1 … 1e8 (9) × pressure ratio 1 … 1e10 and ∞ (7) ×
    velocity jump 0, ±1, ±5, ±20 km/s (7) × two material pairs; the reduced matrix is a part."""
    cases = S.matrix()
    density = [10.0 ** k for k in range(9)]
    pressure = [10.0 ** k for k in range(0, 11, 2)] + [math.inf]
    dv = [-2e4, -5e3, -1e3, 0.0, 1e3, 5e3, 2e4]
    materials = {"ideal", "stiffened"}
    n = len(density) * len(pressure) * len(dv) * len(materials)         # 882
    assert len(cases) == n == len({c.label for c in cases})
    assert sorted({c.density_ratio for c in cases}) == density
    assert sorted({c.pressure_ratio for c in cases}) == pressure
    assert sorted({c.dv for c in cases}) == dv
    assert {c.material for c in cases} == materials
    assert set(REDUCED) <= set(cases)
    for c in REDUCED:          # the scene of a case is that case
        sc = S.scene_of(c, N_TEST)
        assert sc.left.rho / sc.right.rho == pytest.approx(c.density_ratio, rel=1e-12)
        assert sc.right.p == pytest.approx(sc.left.p / c.pressure_ratio, rel=1e-12)
        assert sc.left.v - sc.right.v == pytest.approx(c.dv, abs=1e-9)


def test_reduced_matrix_far_pairs_go_to_the_extra_list(reduced):
    """A 1e5 density jump with a 1e10 pressure ratio: the heavy gas expands ~1e5-fold and its
    smoothing lengths grow with it. With the window alone (k_half 4 -> 8) it stopped on a
    neighbour overflow; the extra-pair list takes the far pairs and the run completes,
    accurately (the overflow path is tested in test_core)."""
    o = reduced[("pecm", False)][4]
    assert o.cls == "accurate" and o.status["code"] == I.OK and o.t == o.t_end


def test_pecm_produces_no_silent_state_with_the_diagnostics_off(reduced):
    """Nothing refuses a step here, so a NaN or ρ ≤ 0 from PECM would be counted as silent."""
    outs = reduced[("pecm", False)]
    assert all(not o.check for o in outs)
    assert S.summarise(outs)["silent"] == 0, [(o.case.label, o.cls) for o in outs]
    for o in outs:
        assert o.cls in ("accurate", "inaccurate"), (o.case.label, o.cls, o.status)
        assert o.t == o.t_end and math.isfinite(o.error)


def test_reduced_matrix_pecm_is_accurate_where_expected(reduced):
    pecm = reduced[("pecm", False)]
    # a pressure jump in one gas (Sod-like) and a metal separating from a 1e8-lighter gas; the
    # bound is the matrix's definition of "accurate" (S.BOUND, docs/stability.md), not a
    # tolerance: measured 0.076 and 0.064 on 2026-12-18
    assert pecm[0].cls == "accurate" and pecm[1].cls == "accurate"
    assert pecm[0].error <= S.BOUND and pecm[1].error <= S.BOUND


def test_rkpm_refusals_are_silent_states_with_the_diagnostics_off(reduced):
    """The RKPM runs the diagnostics stop on ρ ≤ 0 or e < 0 go on without them, into a state
    that is counted as silent — unless the step that goes wrong also overflows the neighbour
    capacity or leaves a cloud with a non-finite x or h, refusals that cannot be switched off
    (pairs are never dropped, and a cloud never leaves them unnamed). (In the full matrix some
    e < 0 refusals are transients the run recovers from: docs/stability.md.) The runs the
    diagnostics do not stop are the same either way."""
    on, off = reduced[("rkpm", True)], reduced[("rkpm", False)]
    refused = [a.status["code"] in (I.NONFINITE, I.RHO_NONPOS, I.E_NEG) for a in on]
    assert sum(refused) >= 2, [a.status for a in on]
    for a, b, r in zip(on, off, refused):
        assert a.check and not b.check and a.cls != "silent"
        if r:
            assert a.cls == "stopped"
            always = (b.status["code"] == I.OVERFLOW and b.steps == a.steps) or (
                b.status["code"] == I.NONFINITE and b.status["quantity"] in ("x", "h")
                and b.steps >= a.steps)
            assert b.cls == "silent" or (b.cls == "stopped" and always), (a.case.label, b.status)
        else:
            assert (b.cls, b.steps, b.status["code"]) == (a.cls, a.steps, a.status["code"])
    # the diagnostics matter: without them some of the refused runs end silent
    assert S.summarise(off)["silent"] >= 1 and S.summarise(on)["silent"] == 0


@pytest.mark.parametrize("check", [pytest.param(False, marks=pytest.mark.slow), True])
def test_a_nan_scheme_parameter_is_silent_without_diagnostics_and_stopped_with_them(check):
    """α = NaN (past Params.make, which refuses it) makes Π NaN in the first compressing pair:
    with the diagnostics it is stopped at step 0 on a non-finite value; without them it goes on
    until the NaN reaches a cloud's x or h, and is stopped there, named (never a silent
    "ok")."""
    case = S.Case("ideal", 1.0, 1.0, 1e3)         # an impact: compression from step 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = pj.build(S.scene_of(case, N_TEST), "pecm", check=check)
    s = dataclasses.replace(s, params=dataclasses.replace(s.params, alpha=jnp.asarray(math.nan)))
    o = S.run_setup(case, s)
    counts = S.summarise([o])
    if check:
        assert o.cls == "stopped" and counts["stopped"] == 1 and counts["silent"] == 0
        assert o.status["code"] == I.NONFINITE and o.status["step"] == 0
        assert o.status["name"] == Code.NONFINITE.text
    else:
        assert o.cls == "stopped" and counts["stopped"] == 1 and counts["silent"] == 0
        assert o.status["code"] == I.NONFINITE and o.status["quantity"] in ("x", "h")


def test_error_scales_are_the_exact_extremes():
    sc = S.scene_of(S.Case("stiffened", 1e5, 1e4, 1e3), N_TEST)
    sol = sc.exact()
    sc_ = S.error_scales(sol, sc.t_end, -0.03, 0.03)
    assert sc_["rho"][0] == pytest.approx(max(sc.left.rho, sol.rho_star_L), rel=1e-12)
    assert sc_["rho"][1] == pytest.approx(max(sc.right.rho, sol.rho_star_R), rel=1e-12)
    assert sc_["p"][0] == pytest.approx(max(sc.left.p, sol.p_star), rel=1e-12)
    assert sc_["v"][0] == pytest.approx(max(abs(sc.left.v), abs(sc.right.v),
                                            abs(sol.u_star)), rel=1e-12)
