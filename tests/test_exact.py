"""Tests of the exact Riemann solver (pecm_jax.exact)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

from pecm_jax import exact
from pecm_jax.exact import paper_model, solve
from pecm_jax.materials import Material

GAS14 = Material(gamma=1.4, name="ideal-1.4")

# Toro, Riemann Solvers and Numerical Methods for Fluid Dynamics, Table 4.1 (data) and
# Table 4.3 (exact star values), printed digits kept as strings.
TORO = {
    1: ((1.0, 0.0, 1.0, 0.125, 0.0, 0.1),
        ("0.30313", "0.92745", "0.42632", "0.26557"), ("rarefaction", "shock")),
    2: ((1.0, -2.0, 0.4, 1.0, 2.0, 0.4),
        ("0.00189", "0.00000", "0.02185", "0.02185"), ("rarefaction", "rarefaction")),
    3: ((1.0, 0.0, 1000.0, 1.0, 0.0, 0.01),
        ("460.894", "19.5975", "0.57506", "5.99924"), ("rarefaction", "shock")),
    4: ((1.0, 0.0, 0.01, 1.0, 0.0, 100.0),
        ("46.0950", "-6.19633", "5.99242", "0.57511"), ("shock", "rarefaction")),
    5: ((5.99924, 19.5975, 460.894, 5.99242, -6.19633, 46.0950),
        ("1691.64", "8.68975", "14.2823", "31.0426"), ("shock", "shock")),
}


def toro(n):
    rl, ul, pl, rr, ur, pr = TORO[n][0]
    return solve(GAS14, rl, ul, pl, GAS14, rr, ur, pr)


def assert_printed(value, printed, units=0.5):
    """value agrees with the printed number to ``units`` of its last printed digit."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    tol = units * 10.0 ** (-decimals) * (1 + 1e-9)
    assert abs(value - float(printed)) <= tol, (value, printed)


PAPER = {n: solve(**paper_model(n)) for n in range(1, 6)}
SOD = exact.sod()
NOH = exact.noh()
TOROS = {n: toro(n) for n in TORO}
ALL = {**{f"model{n}": s for n, s in PAPER.items()}, "sod": SOD, "noh": NOH,
       **{f"toro{n}": s for n, s in TOROS.items()}}


# ------------------------------------------------------------------------------------------
# Published values
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", sorted(TORO))
def test_toro_table_4_3(n):
    sol = TOROS[n]
    p, u, rl, rr = TORO[n][1]
    # Tests 1-4 round to every printed digit. Test 5 (whose data are themselves rounded star
    # states of tests 3/4) differs from the exact solution of its printed data by up to 2.4 units
    # of the last digit (p* = 1691.647 vs 1691.64, u* = 8.689774 vs 8.68975; relative 4e-6 and
    # 3e-6), consistent with the 1e-6 relative pressure tolerance of Toro's iteration; it is
    # held to 3 units (relative <= 1.8e-5).
    units = 0.5 if n != 5 else 3.0
    assert_printed(sol.p_star, p, units)
    assert_printed(sol.u_star, u, units)
    assert_printed(sol.rho_star_L, rl, units)
    assert_printed(sol.rho_star_R, rr, units)
    assert (sol.waves[0].kind, sol.waves[2].kind) == TORO[n][2]
    assert sol.waves[1].kind == "contact" and not sol.vacuum


def test_sod_and_noh_values():
    assert_printed(SOD.p_star, "0.30313")
    # planar Noh: two shocks at ±1/3, post-shock density 4 (p = 1e-6 gives 4(1 − O(1e-6)))
    assert NOH.u_star == 0.0
    assert NOH.rho_star_L == pytest.approx(4.0, rel=1e-5)
    assert NOH.rho_star_R == pytest.approx(4.0, rel=1e-5)
    assert NOH.waves[2].speed == pytest.approx(1.0 / 3.0, rel=1e-5)
    assert NOH.p_star == pytest.approx(4.0 / 3.0, rel=1e-5)


# ------------------------------------------------------------------------------------------
# Rankine-Hugoniot, rarefaction invariants, contact
# ------------------------------------------------------------------------------------------

def rh_residuals(rho0, u0, p0, e0, rho1, u1, p1, e1, S):
    """Relative residuals of the mass, momentum and energy jump conditions at speed S."""
    out = []
    for terms0, terms1 in (
        ((rho0 * (u0 - S),), (rho1 * (u1 - S),)),
        ((rho0 * (u0 - S) * u0, p0), (rho1 * (u1 - S) * u1, p1)),
        ((rho0 * (u0 - S) * (e0 + 0.5 * u0 ** 2), p0 * u0),
         (rho1 * (u1 - S) * (e1 + 0.5 * u1 ** 2), p1 * u1)),
    ):
        scale = max(sum(abs(t) for t in terms0), sum(abs(t) for t in terms1))
        out.append(abs(sum(terms0) - sum(terms1)) / scale)
    return out


def shocks():
    for name, sol in ALL.items():
        for w in (sol.waves[0], sol.waves[2]):
            if w.kind == "shock":
                yield name, sol, w


SHOCKS = list(shocks())


def test_every_expected_shock_is_present():
    names = {(n, w.side) for n, _, w in SHOCKS}
    for need in [("model1", "left"), ("model1", "right"), ("model3", "right"),
                 ("model4", "left"), ("sod", "right"), ("noh", "left"), ("noh", "right")]:
        assert need in names


@pytest.mark.parametrize("name,sol,w", SHOCKS, ids=[f"{n}-{w.side}" for n, _, w in SHOCKS])
def test_rankine_hugoniot(name, sol, w):
    if w.side == "left":
        pre = (sol.rho_L, sol.u_L, sol.p_L, sol.e_L)
        post = (sol.rho_star_L, sol.u_star, sol.p_star, sol.e_star_L)
        mat = sol.mat_L
    else:
        pre = (sol.rho_R, sol.u_R, sol.p_R, sol.e_R)
        post = (sol.rho_star_R, sol.u_star, sol.p_star, sol.e_star_R)
        mat = sol.mat_R
    res = rh_residuals(*pre, *post, w.speed)
    assert max(res) <= 1e-12, res
    # the star energy is the material's own EOS energy
    assert post[3] == pytest.approx(mat.e(post[0], post[2]), rel=1e-14, abs=1e-9)
    # entropy condition: Lax (characteristics run into the shock)
    c_pre = mat.c(pre[0], pre[2])
    c_post = mat.c(post[0], post[2])
    if w.side == "left":
        assert pre[1] - c_pre > w.speed > post[1] - c_post
    else:
        assert pre[1] + c_pre < w.speed < post[1] + c_post


def rarefactions():
    for name, sol in ALL.items():
        for w in (sol.waves[0], sol.waves[2]):
            if w.kind == "rarefaction":
                yield name, sol, w


RAREFACTIONS = list(rarefactions())


def test_every_expected_rarefaction_is_present():
    names = {(n, w.side) for n, _, w in RAREFACTIONS}
    for need in [("model3", "left"), ("model4", "right"), ("model5", "left"),
                 ("model5", "right"), ("sod", "left"), ("toro2", "left"), ("toro2", "right")]:
        assert need in names


@pytest.mark.parametrize("name,sol,w", RAREFACTIONS,
                         ids=[f"{n}-{w.side}" for n, _, w in RAREFACTIONS])
def test_rarefaction_invariants(name, sol, w):
    left = w.side == "left"
    mat = sol.mat_L if left else sol.mat_R
    rK, uK, pK = (sol.rho_L, sol.u_L, sol.p_L) if left else (sol.rho_R, sol.u_R, sol.p_R)
    g, P = mat.gamma, mat.p_inf
    cK = math.sqrt(g * (pK + P) / rK)
    K = (pK + P) / rK ** g
    t = 1.0
    frac = np.linspace(0.02, 0.98, 9)
    xi = w.speed + frac * (w.tail_speed - w.speed)
    s = sol.sample(sol.x0 + xi * t, t)
    assert np.all(s["region"] == (1 if left else 5))
    for i in range(xi.size):
        rho, u, p, e = (float(s[k][i]) for k in ("rho", "v", "p", "e"))
        # entropy (p + P)/rho^gamma
        assert abs((p + P) / rho ** g - K) <= 1e-10 * K
        # Riemann invariant u ± ∫ c/ρ dρ along the isentrope, integral done numerically
        integral, _ = quad(lambda r: math.sqrt(g * K * r ** (g - 1.0)) / r, rK, rho,
                           epsabs=0.0, epsrel=1e-13, limit=200)
        inv = u + integral if left else u - integral
        assert abs(inv - uK) <= 1e-10 * (abs(uK) + cK)
        # self-similar: xi is the characteristic speed u ∓ c
        c = mat.c(rho, p)
        assert (u - c if left else u + c) == pytest.approx(xi[i], rel=1e-12, abs=1e-12 * cK)
        assert e == pytest.approx(mat.e(rho, p), rel=1e-10, abs=1e-10 * abs(mat.e_shift) + 1e-12)
        assert p >= -1e-6 * (pK + P)
    # continuity at the head and the tail
    head = sol.sample(np.array([sol.x0 + w.speed * (1 - 1e-12 * np.sign(w.speed))]), 1.0)
    assert float(head["rho"][0]) == pytest.approx(rK, rel=1e-9)
    star_rho = sol.rho_star_L if left else sol.rho_star_R
    eps = 1e-10 * (abs(w.tail_speed) + cK)
    inside_tail = w.tail_speed + (eps if left else -eps)
    tail = sol.sample(np.array([sol.x0 + inside_tail]), 1.0)
    assert float(tail["rho"][0]) == pytest.approx(star_rho, rel=1e-8, abs=1e-12)


@pytest.mark.parametrize("name", [n for n, s in ALL.items() if not s.vacuum])
def test_contact_p_u_continuous(name):
    sol = ALL[name]
    t = 1.0
    d = 1e-9 * (abs(sol.u_star) + 1.0)
    s = sol.sample(np.array([sol.u_star * t - d, sol.u_star * t + d]) + sol.x0, t)
    assert list(s["region"]) == [2, 4]
    assert s["p"][0] == s["p"][1] == sol.p_star
    assert s["v"][0] == s["v"][1] == sol.u_star
    assert sol.waves[1].kind == "contact" and sol.waves[1].speed == sol.u_star


# ------------------------------------------------------------------------------------------
# The paper's models
# ------------------------------------------------------------------------------------------

def test_model2_pure_contact():
    sol = PAPER[2]
    assert sol.p_star == 2.0e10
    assert sol.u_star == 2000.0
    assert [w.kind for w in sol.waves] == ["none", "contact", "none"]
    assert sol.rho_star_L == 2000.0 and sol.rho_star_R == 2.0e4
    assert sol.e_star_L == pytest.approx(5.0e6, rel=1e-15)
    assert sol.e_star_R == pytest.approx(2.5e5, rel=1e-15)
    x = np.linspace(-0.05, 0.05, 201)
    t = 5e-6
    s = sol.sample(x, t)
    left = x < 2000.0 * t
    assert np.all(s["p"] == 2.0e10) and np.all(s["v"] == 2000.0)
    assert np.all(s["rho"][left] == 2000.0) and np.all(s["rho"][~left] == 2.0e4)


def test_model5_vacuum():
    sol = PAPER[5]
    assert sol.vacuum and math.isnan(sol.u_star) and sol.p_star == 0.0
    assert [w.kind for w in sol.waves] == ["rarefaction", "vacuum", "rarefaction"]
    assert sol.waves[0].cavitates and sol.waves[2].cavitates
    mL, mR = sol.mat_L, sol.mat_R
    # independent closed forms: rho_cav, c_cav, u_free = u ± 2(c_K − c_cav)/(γ − 1)
    for mat, rK, uK, pK, rcav, ufree, sign in (
            (mL, 2500.0, -7000.0, 3.5e10, sol.rho_star_L, sol.u_free_L, -1),
            (mR, 2000.0, 7000.0, 2.5e10, sol.rho_star_R, sol.u_free_R, +1)):
        P = mat.c0sq * mat.rho0 / mat.gamma
        rc = rK * (P / (pK + P)) ** (1.0 / mat.gamma)
        assert rcav == pytest.approx(rc, rel=1e-13)
        cK = math.sqrt(mat.gamma * (pK + P) / rK)
        cc = math.sqrt(mat.gamma * P / rc)
        uf = uK - sign * 2.0 * (cK - cc) / (mat.gamma - 1.0)
        assert ufree == pytest.approx(uf, rel=1e-12)
    # against the reference numbers of shared/notes/interpretation.md
    assert sol.u_free_L == pytest.approx(-2909.0, abs=1.0)
    assert sol.u_free_R == pytest.approx(4257.0, abs=1.0)
    assert sol.rho_star_L == pytest.approx(968.4, abs=0.1)
    # sampled structure: fan -> cavitated layer (rho_cav, p=0, u_free) -> vacuum -> ...
    t = 2.5e-6
    xi = np.array([sol.waves[0].tail_speed + 1.0, sol.u_free_L - 1.0, sol.u_free_L + 1.0,
                   0.0, sol.u_free_R - 1.0, sol.u_free_R + 1.0, sol.waves[2].tail_speed - 1.0])
    s = sol.sample(xi * t, t)
    assert list(s["region"]) == [2, 2, 3, 3, 3, 4, 4]
    np.testing.assert_array_equal(s["p"], 0.0)
    np.testing.assert_array_equal(s["rho"], [sol.rho_star_L] * 2 + [0.0] * 3
                                  + [sol.rho_star_R] * 2)
    np.testing.assert_array_equal(s["v"][[0, 1, 5, 6]], [sol.u_free_L] * 2 + [sol.u_free_R] * 2)
    assert np.all(np.isnan(s["v"][2:5])) and np.all(np.isnan(s["e"][2:5]))
    assert sol.min_speed() == sol.waves[0].speed and sol.max_speed() == sol.waves[2].speed


def test_model_star_states_reference():
    """Regression numbers (docs/exact.md) and consistency with shared/notes."""
    assert PAPER[1].u_star == 0.0 and PAPER[1].p_star == pytest.approx(6.6290455870e10, rel=1e-9)
    assert PAPER[3].e_star_R == pytest.approx(5.7e4, rel=0.01)
    assert PAPER[4].p_star == pytest.approx(2.35e6, rel=0.01)
    assert [w.kind for w in PAPER[1].waves] == ["shock", "contact", "shock"]
    assert [w.kind for w in PAPER[3].waves] == ["rarefaction", "contact", "shock"]
    assert [w.kind for w in PAPER[4].waves] == ["shock", "contact", "rarefaction"]
    assert not PAPER[4].waves[2].cavitates


def test_paper_models_validate_energy():
    # Table I gives e and p; they are consistent with the EOS of Table II
    for n in range(1, 6):
        kw = paper_model(n)
        sol = solve(**kw)
        assert sol.e_L == kw["e_L"] and sol.e_R == kw["e_R"]


# ------------------------------------------------------------------------------------------
# Weak waves, one-sided vacuum, tension option
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("delta", [1e-6, 1e-9, 1e-12])
def test_weak_waves_acoustic_limit(delta):
    m = Material(gamma=3.0, c0sq=3.6e6, rho0=1800.0)
    rL, rR, p0 = 2500.0, 2000.0, 3.0e10
    pL = p0 * (1 + delta)
    sol = solve(m, rL, 0.0, pL, m, rR, 0.0, p0)
    ZL, ZR = rL * m.c(rL, pL), rR * m.c(rR, p0)
    p_lin = (ZR * pL + ZL * p0) / (ZL + ZR)
    u_lin = (pL - p0) / (ZL + ZR)
    assert sol.waves[0].kind == "rarefaction" and sol.waves[2].kind == "shock"
    # second-order agreement, down to the float spacing of p itself
    ulp = 8 * np.spacing(p0)
    assert (sol.p_star - p0) == pytest.approx(p_lin - p0, rel=10 * delta + 1e-6, abs=ulp)
    assert sol.u_star == pytest.approx(u_lin, rel=10 * delta + 1e-6 + ulp / (pL - p0))
    res = rh_residuals(rR, 0.0, p0, sol.e_R, sol.rho_star_R, sol.u_star, sol.p_star,
                       sol.e_star_R, sol.waves[2].speed)
    assert max(res) <= 1e-12


def test_equal_states_no_waves():
    m = Material(gamma=1.4)
    sol = solve(m, 1.0, 0.3, 1.0, m, 1.0, 0.3, 1.0)
    assert sol.p_star == 1.0 and sol.u_star == 0.3
    assert [w.kind for w in sol.waves] == ["none", "contact", "none"]


def test_initial_vacuum_right_ideal_gas():
    sol = solve(GAS14, 1.0, 0.5, 1.0, GAS14, 0.0, 123.0, 0.0)
    c = math.sqrt(1.4)
    assert sol.vacuum and sol.u_free_L == pytest.approx(0.5 + 2 * c / 0.4, rel=1e-14)
    assert sol.rho_star_L == 0.0 and math.isinf(sol.u_free_R)
    assert sol.min_speed() == pytest.approx(0.5 - c) and sol.max_speed() == sol.u_free_L
    s = sol.sample(np.array([0.5 - c - 1e-3, 0.5, sol.u_free_L + 1e-3]), 1.0)
    assert list(s["region"]) == [0, 1, 3]
    assert s["rho"][2] == 0.0 and math.isnan(s["v"][2])
    # inside the fan towards the free surface rho -> 0 continuously
    s = sol.sample(np.array([sol.u_free_L - 1e-6]), 1.0)
    assert 0.0 < s["rho"][0] < 1e-4 and s["e"][0] >= 0.0


def test_initial_vacuum_left_stiffened():
    m = Material(gamma=3.0, c0sq=3.6e6, rho0=1800.0, no_tension=True)
    sol = solve(m, 0.0, 0.0, 0.0, m, 2500.0, 100.0, 3.5e10)
    P = m.p_inf
    rc = 2500.0 * (P / (3.5e10 + P)) ** (1 / 3)
    assert sol.vacuum and sol.rho_star_R == pytest.approx(rc, rel=1e-13)
    assert sol.waves[2].kind == "rarefaction" and sol.waves[2].cavitates
    assert sol.min_speed() == sol.u_free_R and sol.u_free_R < 100.0
    s = sol.sample(np.array([sol.u_free_R - 1.0, sol.u_free_R + 1.0]) * 1e-6, 1e-6)
    assert list(s["region"]) == [3, 4] and s["rho"][1] == rc and s["p"][1] == 0.0


def test_cold_sides_separating():
    # both sides at p = 0 (Model 3's right material), pulled apart: free surfaces at u_K
    m = Material(gamma=5.0, c0sq=1.5e7, rho0=2.0e4, no_tension=True)
    sol = solve(m, 2.0e4, -10.0, 0.0, m, 2.0e4, 10.0, 0.0)
    assert sol.vacuum and sol.u_free_L == -10.0 and sol.u_free_R == 10.0
    assert sol.rho_star_L == 2.0e4


def test_allow_tension_expands_to_zero_density():
    m = Material(gamma=3.0, c0sq=3.6e6, rho0=1800.0)
    sol = solve(m, 2500.0, -7000.0, 3.5e10, m, 2500.0, 7000.0, 3.5e10, allow_tension=True)
    c = m.c(2500.0, 3.5e10)
    assert sol.vacuum and sol.p_floor == -m.p_inf
    assert sol.rho_star_L == 0.0 and sol.u_free_L == pytest.approx(-7000.0 + c, rel=1e-13)
    # mild separation: with tension allowed the star pressure may go negative
    sol = solve(m, 2500.0, -700.0, 1e8, m, 2500.0, 700.0, 1e8, allow_tension=True)
    assert not sol.vacuum and -m.p_inf < sol.p_star < 0.0
    assert solve(m, 2500.0, -700.0, 1e8, m, 2500.0, 700.0, 1e8, allow_tension=False).vacuum
    # the default follows the materials: tension without the floor, vacuum with it
    assert not solve(m, 2500.0, -700.0, 1e8, m, 2500.0, 700.0, 1e8).vacuum
    mf = Material(gamma=3.0, c0sq=3.6e6, rho0=1800.0, no_tension=True)
    assert solve(mf, 2500.0, -700.0, 1e8, mf, 2500.0, 700.0, 1e8).vacuum


# ------------------------------------------------------------------------------------------
# Sampling
# ------------------------------------------------------------------------------------------

def region_states(sol):
    """Constant regions code -> (rho, v, p)."""
    st = {0: (sol.rho_L, sol.u_L, sol.p_L), 6: (sol.rho_R, sol.u_R, sol.p_R),
          2: (sol.rho_star_L, sol.u_star_L, sol.p_star),
          4: (sol.rho_star_R, sol.u_star_R, sol.p_star)}
    return st


@pytest.mark.parametrize("name", sorted(ALL))
def test_just_inside_each_region(name):
    sol = ALL[name]
    b = list(sol.xi_bounds)
    scale = max(abs(sol.min_speed()), abs(sol.max_speed()))
    eps = 1e-9 * scale
    states = region_states(sol)
    t = 0.7
    checked = 0
    # region k lies between bounds b[k-1] and b[k] (b[-1] = -inf, b[6] = +inf)
    edges = [-math.inf] + b + [math.inf]
    for code in range(7):
        lo, hi = edges[code], edges[code + 1]
        if not hi > lo:
            continue
        pts = [lo + eps if math.isfinite(lo) else hi - 10 * scale,
               hi - eps if math.isfinite(hi) else lo + 10 * scale]
        s = sol.sample(sol.x0 + np.array(pts) * t, t)
        assert np.all(s["region"] == code), (code, s["region"])
        if code in states:
            r, u, p = states[code]
            np.testing.assert_array_equal(s["rho"], r)
            np.testing.assert_array_equal(s["v"], u)
            np.testing.assert_array_equal(s["p"], p)
        elif code == 3:
            np.testing.assert_array_equal(s["rho"], 0.0)
            assert np.all(np.isnan(s["v"]))
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("name", sorted(ALL))
def test_self_similarity(name):
    sol = ALL[name]
    x0 = 0.37
    sol = solve(sol.mat_L, sol.rho_L, sol.u_L, sol.p_L, sol.mat_R, sol.rho_R, sol.u_R, sol.p_R,
                x0=x0)
    t = 3e-3
    w = 1.2 * max(abs(sol.min_speed()), abs(sol.max_speed())) * t
    dx = np.linspace(-w, w, 401)
    a = sol.sample(x0 + dx, t)
    b = sol.sample(x0 + 2 * dx, 2 * t)
    for k in ("rho", "v", "p", "e"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=0, equal_nan=True)
    np.testing.assert_array_equal(a["region"], b["region"])


@pytest.mark.parametrize("name", ["model3", "model5", "sod", "toro2"])
def test_sample_under_jit(name):
    sol = ALL[name]
    t = 1e-6 if name.startswith("model") else 0.2
    w = 1.2 * max(abs(sol.min_speed()), abs(sol.max_speed())) * t
    x = np.linspace(-w, w, 333)
    ref = sol.sample(x, t)
    assert isinstance(ref["rho"], np.ndarray) and ref["rho"].dtype == np.float64
    f = jax.jit(lambda xx, tt: sol.sample(xx, tt))
    got = f(jnp.asarray(x), jnp.asarray(t))
    for k in ("rho", "v", "p", "e"):
        assert got[k].dtype == jnp.float64
        # XLA and NumPy pow/sqrt may differ by an ulp: compare relative to the field's scale
        scale = np.nanmax(np.abs(ref[k]))
        np.testing.assert_allclose(np.asarray(got[k]), ref[k], rtol=1e-14, atol=1e-14 * scale,
                                   equal_nan=True)
    np.testing.assert_array_equal(np.asarray(got["region"]), ref["region"])
    # closing over a Python-float t also traces
    g = jax.jit(lambda xx: sol.sample(xx, t)["p"])
    np.testing.assert_allclose(np.asarray(g(jnp.asarray(x))), ref["p"], rtol=1e-14,
                               atol=1e-14 * np.max(np.abs(ref["p"])))


def test_sample_dtype_and_time_check():
    s = SOD.sample(np.linspace(-1, 1, 5, dtype=np.float32), 0.2)
    assert s["rho"].dtype == np.float32
    s = SOD.sample(np.arange(-2, 3), 1.0)
    assert s["rho"].dtype == np.float64
    with pytest.raises(ValueError, match="t must be"):
        SOD.sample(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="t must be"):
        SOD.sample(np.zeros(3), -1.0)


def test_table_and_main(capsys):
    txt = PAPER[5].table()
    assert "VACUUM" in txt and "rarefaction" in txt
    assert exact.main(["2", "--extra"]) == 0
    out = capsys.readouterr().out
    assert "Model 2" in out and "Sod" in out and "none" in out


# ------------------------------------------------------------------------------------------
# Input errors
# ------------------------------------------------------------------------------------------

def test_material_rejections():
    with pytest.raises(ValueError, match="gamma"):
        Material(gamma=1.0)
    with pytest.raises(ValueError, match="gamma"):
        Material(gamma=0.5)
    with pytest.raises(ValueError, match="c0sq"):
        Material(gamma=3.0, c0sq=-1.0, rho0=1.0)
    with pytest.raises(ValueError, match="rho0"):
        Material(gamma=3.0, c0sq=1.0, rho0=-1.0)


@pytest.mark.parametrize("args,kw,match", [
    ((1.0, 0.0, -1.0, 0.125, 0.0, 0.1), {}, "pressure must be >= 0"),
    ((1.0, 0.0, 1.0, 0.125, 0.0, -1e-3), {}, "pressure must be >= 0"),
    ((-1.0, 0.0, 1.0, 0.125, 0.0, 0.1), {}, "density must be >= 0"),
    ((1.0, 0.0, 1.0, -0.125, 0.0, 0.1), {}, "density must be >= 0"),
    ((math.nan, 0.0, 1.0, 0.125, 0.0, 0.1), {}, "finite"),
    ((1.0, math.inf, 1.0, 0.125, 0.0, 0.1), {}, "finite"),
    ((1.0, 0.0, 1.0, 0.125, 0.0, math.nan), {}, "finite"),
    ((1.0, 0.0, 1.0, 0.125, 0.0, 0.1), {"e_L": 3.0}, "disagrees with EOS"),
    ((1.0, 0.0, 1.0, 0.125, 0.0, 0.1), {"e_R": math.inf}, "finite"),
    ((1.0, 0.0, 1.0, 0.0, 0.0, 0.1), {}, "vacuum"),
    ((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), {}, "both sides are vacuum"),
])
def test_solve_rejections(args, kw, match):
    rl, ul, pl, rr, ur, pr = args
    with pytest.raises(ValueError, match=match):
        solve(GAS14, rl, ul, pl, GAS14, rr, ur, pr, **kw)


def test_consistent_energy_accepted_and_p_from_e():
    sol = solve(GAS14, 1.0, 0.0, 1.0, GAS14, 0.125, 0.0, 0.1, e_L=2.5, e_R=2.0)
    assert sol.p_star == SOD.p_star
    sol2 = solve(GAS14, 1.0, 0.0, None, GAS14, 0.125, 0.0, None, e_L=2.5, e_R=2.0)
    assert sol2.p_star == pytest.approx(SOD.p_star, rel=1e-15)
    m = Material(gamma=3.0, c0sq=3.6e6, rho0=1800.0)
    with pytest.raises(ValueError, match="negative"):
        # p = 0 with e that makes the EOS pressure negative (rho < rho0, tension)
        solve(m, 1000.0, 0.0, None, m, 1800.0, 0.0, 0.0, e_L=0.0)
