"""Tests of the exact Riemann solver (pecm_jax.exact)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

from pecm_jax.exact import solve
from pecm_jax.exact import models as exact_models
from pecm_jax.exact.models import paper_model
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
SOD = exact_models.sod()
NOH = exact_models.noh()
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


# Tables I–II as printed in the paper (shared/paper/pecm-code-verification.txt):
# Table II (c0², ρ0, γ) left / right; Table I (ρ, e, p, u) left / right.
PRINTED_TABLE_II = {
    1: ((3.6e6, 1.8e3, 3.0), (3.6e6, 1.8e3, 3.0)),
    2: ((2.25e6, 2.0e3, 3.0), (2.5e7, 2.0e4, 5.0)),
    3: ((0.0, 0.0, 3.0), (1.5e7, 2.0e4, 5.0)),
    4: ((0.0, 0.0, 1.5), (2.5e7, 2.0e4, 5.0)),
    5: ((3.6e6, 1.8e3, 3.0), (2.5e6, 1.6e3, 6.0)),
}
PRINTED_TABLE_I = {
    1: ((2.5e3, 6.496e6, 3.5e10, 1.5e3), (2.5e3, 6.496e6, 3.5e10, -1.5e3)),
    2: ((2.0e3, 5.0e6, 2.0e10, 2.0e3), (2.0e4, 2.5e5, 2.0e10, 2.0e3)),
    3: ((2.5e3, 7.0e6, 3.5e10, 0.0), (2.0e4, 0.0, 0.0, 0.0)),
    4: ((2.0e-1, 1.0e7, 1.0e6, 0.0), (2.0e4, 2.5e5, 2.0e10, -1.5e3)),
    5: ((2.5e3, 6.496e6, 3.5e10, -7.0e3), (2.0e3, 2.4e6, 2.5e10, 7.0e3)),
}


@pytest.mark.parametrize("n", range(1, 6))
def test_scene_files_are_the_papers_tables(n):
    """The scene files are the one source of Tables I–II (exact.paper_model reads them): they
    equal the printed tables, and every material holds no tension (the floor convention)."""
    import pecm_jax as pj
    sc = pj.load_scene(f"model{n}")
    kw = paper_model(n)
    for k, (d, key) in enumerate(((sc.left, "L"), (sc.right, "R"))):
        c0sq, rho0, gamma = PRINTED_TABLE_II[n][k]
        rho, e, p, u = PRINTED_TABLE_I[n][k]
        m = d.material
        assert (m.c0sq, m.rho0, m.gamma) == (c0sq, rho0, gamma)
        assert (d.rho, d.e, d.p, d.v) == (rho, e, p, u)
        assert m.no_tension is True and kw[f"mat_{key}"].no_tension is True
        assert (kw[f"rho_{key}"], kw[f"e_{key}"], kw[f"p_{key}"], kw[f"u_{key}"]) == (rho, e, p, u)
    # the exact solution the runs are compared with is the one of the paper model
    assert sc.exact().p_star == solve(**kw).p_star and sc.exact().p_floor == 0.0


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
    assert exact_models.main(["2", "--extra"]) == 0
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


# ------------------------------------------------------------------------------------------
# The general solver (any EOS of the form p = p_ref + Γρ(e − e_ref))
# ------------------------------------------------------------------------------------------

from scipy.integrate import solve_ivp  # noqa: E402

from pecm_jax.exact import ExactSolverError  # noqa: E402
from pecm_jax.materials import EOS, JWL, MieGruneisen, Tait  # noqa: E402

COPPER = MieGruneisen(rho0=8930.0, c0=3940.0, s=1.49, gamma0=2.0, name="copper")
COPPER_T = MieGruneisen(rho0=8930.0, c0=3940.0, s=1.49, gamma0=2.0, no_tension=False,
                        name="copper, tension")
AL = MieGruneisen(rho0=2703.0, c0=5240.0, s=1.40, gamma0=1.97, name="aluminium")
PBX = JWL(A=852.4e9, B=18.02e9, R1=4.6, R2=1.3, omega=0.38, rho0=1840.0, name="PBX-9404")
WATER = Tait(rho0=998.0, B=3.31e8, n=7.15, gamma0=0.11, p0=1.0e5, name="water")
E_PBX = 10.2e9 / 1840.0
RHO_CU_SHOCKED, E_CU_SHOCKED = COPPER.hugoniot(500.0)[0], 0.5 * 500.0 ** 2


def _args(sol):
    return dict(mat_L=sol.mat_L, rho_L=sol.rho_L, u_L=sol.u_L, p_L=sol.p_L, mat_R=sol.mat_R,
                rho_R=sol.rho_R, u_R=sol.u_R, p_R=sol.p_R, x0=sol.x0)


SHIPPED = {name: pj_scene.exact() for name, pj_scene in
           ((n, __import__("pecm_jax").load_scene(n)) for n in
            ("model1", "model2", "model3", "model4", "model5", "sod", "noh"))}
CLOSED = {**SHIPPED, **{f"toro{n}": s for n, s in TOROS.items()}}


@pytest.mark.parametrize("name", sorted(CLOSED))
def test_general_solver_reproduces_the_closed_form(name):
    """≤ 1e-10 on every shipped scene and Toro 1–5: star state, wave speeds, sampled fields."""
    a = CLOSED[name]
    b = solve(**_args(a), method="general")
    assert not a.fans and b.fans                          # really two different code paths
    assert [w.kind for w in b.waves] == [w.kind for w in a.waves] and b.vacuum == a.vacuum
    ps = max(abs(a.p_L), abs(a.p_R), abs(a.p_star))
    us = max(abs(a.u_L), abs(a.u_R), a.mat_L.c(a.rho_L, a.p_L), a.mat_R.c(a.rho_R, a.p_R))
    assert abs(b.p_star - a.p_star) <= 1e-10 * ps
    for x, y, sc in ((a.u_star_L, b.u_star_L, us), (a.u_star_R, b.u_star_R, us),
                     (a.rho_star_L, b.rho_star_L, a.rho_L), (a.rho_star_R, b.rho_star_R, a.rho_R)):
        assert abs(x - y) <= 1e-10 * sc, (x, y)
    for x, y in zip(a.xi_bounds, b.xi_bounds):
        assert (x == y) if not math.isfinite(x) else abs(x - y) <= 1e-10 * us
    w = 1.2 * max(abs(a.min_speed()), abs(a.max_speed()))
    xi = np.linspace(-w, w, 1201) + 1e-7 * w              # off the wave boundaries
    sa, sb = a.sample(a.x0 + xi, 1.0), b.sample(b.x0 + xi, 1.0)
    np.testing.assert_array_equal(sa["region"], sb["region"])
    for k in ("rho", "v", "p", "e"):
        fin = np.isfinite(sa[k])
        np.testing.assert_array_equal(fin, np.isfinite(sb[k]))
        scale = np.max(np.abs(sa[k][fin]))
        assert np.max(np.abs(sa[k][fin] - sb[k][fin])) <= 1e-10 * scale, k


GENERAL = {
    "copper_impact": solve(COPPER, 8930.0, 500.0, 0.0, COPPER, 8930.0, -500.0, 0.0),
    "al_on_copper": solve(AL, 2703.0, 2000.0, 0.0, COPPER, 8930.0, 0.0, 0.0),
    "jwl_copper": solve(PBX, 1840.0, 0.0, None, COPPER, 8930.0, 0.0, 0.0, e_L=E_PBX),
    "jwl_jwl_collision": solve(PBX, 1840.0, 800.0, None, PBX, 1000.0, -800.0, None,
                               e_L=E_PBX, e_R=3e6),
    "copper_release_cavitating": solve(COPPER, RHO_CU_SHOCKED, -600.0, None, COPPER,
                                       RHO_CU_SHOCKED, 600.0, None, e_L=E_CU_SHOCKED,
                                       e_R=E_CU_SHOCKED),
    "copper_into_jwl": solve(COPPER, RHO_CU_SHOCKED, 0.0, None, PBX, 300.0, 0.0, None,
                             e_L=E_CU_SHOCKED, e_R=2e6),
    "water_copper": solve(WATER, 1100.0, 300.0, None, COPPER, 8930.0, 0.0, 0.0,
                          e_L=float(WATER.e_ref(1100.0))),
    "water_release": solve(WATER, 1100.0, -20.0, None, WATER, 1100.0, 20.0, None,
                           e_L=float(WATER.e_ref(1100.0)), e_R=float(WATER.e_ref(1100.0))),
}
G_SHOCKS = [(n, s, w) for n, s in GENERAL.items() for w in (s.waves[0], s.waves[2])
            if w.kind == "shock"]
G_FANS = [(n, s, w) for n, s in GENERAL.items() for w in (s.waves[0], s.waves[2])
          if w.kind == "rarefaction"]


def test_general_cases_have_the_expected_waves():
    kinds = {n: (s.waves[0].kind, s.waves[2].kind, s.vacuum) for n, s in GENERAL.items()}
    assert kinds["copper_impact"] == ("shock", "shock", False)
    assert kinds["jwl_copper"] == ("rarefaction", "shock", False)
    assert kinds["copper_release_cavitating"] == ("rarefaction", "rarefaction", True)
    assert kinds["copper_into_jwl"] == ("rarefaction", "shock", False)
    assert len(G_SHOCKS) >= 8 and len(G_FANS) >= 5


@pytest.mark.parametrize("name,sol,w", G_SHOCKS, ids=[f"{n}-{w.side}" for n, _, w in G_SHOCKS])
def test_general_rankine_hugoniot(name, sol, w):
    left = w.side == "left"
    pre = (sol.rho_L, sol.u_L, sol.p_L, sol.e_L) if left else (sol.rho_R, sol.u_R, sol.p_R,
                                                              sol.e_R)
    post = ((sol.rho_star_L, sol.u_star, sol.p_star, sol.e_star_L) if left else
            (sol.rho_star_R, sol.u_star, sol.p_star, sol.e_star_R))
    mat = sol.mat_L if left else sol.mat_R
    assert max(rh_residuals(*pre, *post, w.speed)) <= 1e-12
    assert post[3] == pytest.approx(mat.e(post[0], post[2]), rel=1e-14, abs=1e-9)
    c_pre, c_post = mat.c(pre[0], pre[2]), mat.c(post[0], post[2])
    if left:
        assert pre[1] - c_pre > w.speed > post[1] - c_post
    else:
        assert pre[1] + c_pre < w.speed < post[1] + c_post


def test_mie_gruneisen_shock_from_rest_is_us_c0_plus_s_up():
    sol = GENERAL["copper_impact"]
    up = 500.0
    assert sol.u_star == 0.0 or abs(sol.u_star) <= 1e-9
    assert -sol.waves[0].speed + up == pytest.approx(3940.0 + 1.49 * up, rel=1e-12)
    assert sol.p_star == pytest.approx(8930.0 * (3940.0 + 1.49 * up) * up, rel=1e-12)


def _reference_isentrope(mat, rho_K, e_K, rho_end):
    """Independent reference: de/dρ = p(ρ, e)/ρ² in ρ (Radau), dense."""
    f = lambda r, y: [float(mat.pressure_raw(r, y[0])) / (r * r)]
    return solve_ivp(f, (rho_K, rho_end), [e_K], method="Radau", rtol=1e-13,
                     atol=1e-15 * max(abs(e_K), mat.c(rho_K, mat.p(rho_K, e_K)) ** 2),
                     dense_output=True).sol


@pytest.mark.parametrize("name,sol,w", G_FANS, ids=[f"{n}-{w.side}" for n, _, w in G_FANS])
def test_general_rarefaction_invariants(name, sol, w):
    """Sampled fan states lie on the isentrope through the initial state (e against an
    independent Radau integration in ρ) and carry the Riemann invariant u ± ∫c/ρ dρ (quad),
    both to ≤ 1e-10; ξ = u ∓ c; JWL also against its closed-form isentrope."""
    left = w.side == "left"
    mat = sol.mat_L if left else sol.mat_R
    rK, uK, pK, eK = ((sol.rho_L, sol.u_L, sol.p_L, sol.e_L) if left else
                      (sol.rho_R, sol.u_R, sol.p_R, sol.e_R))
    cK = mat.c(rK, pK)
    xi = w.speed + np.linspace(0.02, 0.98, 9) * (w.tail_speed - w.speed)
    s = sol.sample(sol.x0 + xi, 1.0)
    assert np.all(s["region"] == (1 if left else 5))
    rho_min = float(np.min(s["rho"]))
    ref = _reference_isentrope(mat, rK, eK, 0.999 * rho_min)
    e_scale = abs(eK) + cK * cK
    for i in range(xi.size):
        rho, u, p, e = (float(s[k][i]) for k in ("rho", "v", "p", "e"))
        assert abs(e - float(ref(rho)[0])) <= 1e-10 * e_scale          # entropy constant
        assert abs(p - mat.pressure_raw(rho, e)) <= 1e-12 * (abs(pK) + rK * cK * cK)

        def c_over_rho(r):
            er = float(ref(r)[0])
            return mat.c(r, float(mat.pressure_raw(r, er))) / r
        integral, _ = quad(c_over_rho, rK, rho, epsabs=0.0, epsrel=1e-13, limit=200)
        inv = u + integral if left else u - integral
        assert abs(inv - uK) <= 1e-10 * (abs(uK) + cK)                  # Riemann invariant
        c = mat.c(rho, p)
        assert (u - c if left else u + c) == pytest.approx(xi[i], rel=1e-10, abs=1e-10 * cK)
        if isinstance(mat, JWL):
            V, VK = mat.rho0 / rho, mat.rho0 / rK
            cold = lambda v: mat.A * math.exp(-mat.R1 * v) + mat.B * math.exp(-mat.R2 * v)
            C = (pK - cold(VK)) * VK ** (1.0 + mat.omega)
            assert abs(p - (cold(V) + C * V ** (-(1.0 + mat.omega)))) <= 1e-10 * pK


def test_general_cavitation_crosses_the_mie_gruneisen_kink():
    """Shocked copper released to p = 0 (no tension): the isentrope passes ρ0 (the piece
    boundary of the reference curve) and ends in a cavitated layer, then vacuum."""
    sol = GENERAL["copper_release_cavitating"]
    assert sol.p_star == 0.0 and sol.waves[0].cavitates and sol.waves[2].cavitates
    assert sol.rho_star_L < 8930.0 < RHO_CU_SHOCKED
    assert COPPER.p(sol.rho_star_L, sol.e_star_L) == pytest.approx(0.0, abs=1e-6 * 2.09e10)
    # symmetric: free surfaces at ∓(600 − release velocity)
    assert sol.u_free_L == pytest.approx(-sol.u_free_R, rel=1e-12)
    s = sol.sample(np.array([0.0]), 1e-6)
    assert s["region"][0] == 3 and s["rho"][0] == 0.0


def test_general_sampling_jit_and_gradient():
    """The jittable path (calibration): traced x and t agree with NumPy, and d/dx inside a fan
    (bisection + one Newton step) matches the profile's slope."""
    sol = GENERAL["jwl_copper"]
    t = 2e-6
    x = np.linspace(1.2 * sol.min_speed() * t, 1.2 * sol.max_speed() * t, 257)
    ref = sol.sample(x, t)
    got = jax.jit(lambda xx, tt: sol.sample(xx, tt))(jnp.asarray(x), jnp.asarray(t))
    for k in ("rho", "v", "p", "e"):
        np.testing.assert_allclose(np.asarray(got[k]), ref[k], rtol=1e-13,
                                   atol=1e-13 * np.max(np.abs(ref[k])))
    w = sol.waves[0]
    x_in = 0.5 * (w.speed + w.tail_speed) * t
    g = float(jax.grad(lambda xx: sol.sample(xx[None], t)["rho"][0])(jnp.asarray(x_in)))
    h = 1e-7
    fd = float((sol.sample(np.array([x_in + h]), t)["rho"][0]
                - sol.sample(np.array([x_in - h]), t)["rho"][0]) / (2 * h))
    assert g == pytest.approx(fd, rel=1e-5) and g != 0.0


@pytest.mark.slow
def test_general_cannot_bracket_names_state_and_branch():
    # rarefaction branch: copper allowed into tension (no floor), pulled apart faster than its
    # isentrope can expand down to the tension limit
    with pytest.raises(ExactSolverError, match=r"left state \(rho=8930 .*mie_gruneisen.*"
                                               r"rarefaction branch: cannot bracket .*tension limit"):
        solve(COPPER_T, 8930.0, -3.0e5, 0.0, COPPER_T, 8930.0, 3.0e5, 0.0)
    # ... but a tensile star state is found where one exists
    ten = solve(COPPER_T, 8930.0, -300.0, 0.0, COPPER_T, 8930.0, 300.0, 0.0)
    assert not ten.vacuum and ten.p_star < 0.0
    assert ten.p_star == pytest.approx(-8930.0 * 3940.0 * 300.0, rel=0.02)   # acoustic

    # shock branch: an EOS whose density domain ends before the Hugoniot's limit
    class CappedGas(EOS):
        gamma: float = 2.0
        no_tension: bool = False

        def p_ref(self, rho):
            return 0.0 * rho

        def e_ref(self, rho):
            return 0.0 * rho

        def G(self, rho):
            return (self.gamma - 1.0) * rho

        def ref_derivatives(self, rho):
            return 0.0 * rho, 0.0 * rho, self.gamma - 1.0 + 0.0 * rho

        @property
        def rho_max(self):
            return 1.5

    m = CappedGas()
    with pytest.raises(ExactSolverError, match=r"left state \(rho=1 .*shock branch: cannot "
                                               r"bracket the post-shock density"):
        solve(m, 1.0, 10.0, 1.0, m, 1.0, -10.0, 1.0)
    # never NaN: the error replaces it
    ok = solve(m, 1.0, 0.1, 1.0, m, 1.0, -0.1, 1.0)
    assert math.isfinite(ok.p_star) and ok.rho_star_L < 1.5
