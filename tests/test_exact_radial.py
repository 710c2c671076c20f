"""Tests of the exact radial / multi-D verification solutions: Noh (planar, cylindrical,
spherical), Sedov–Taylor and the Gresho–Chan vortex (pecm_jax.exact.noh / .sedov / .gresho).

Each test asserts physics: published values, jump conditions, conservation integrals and the
residuals of the Euler equations by finite differences. Every tolerance is about 1.5x the error
measured with the helper the test calls (the ``_..._err`` functions below; the measured number
is in the comment, and in docs/exact_radial.md).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pecm_jax.exceptions import InputError
from pecm_jax.exact.gresho import GRESHO_P_OUTER, gresho
from pecm_jax.exact.noh import noh, noh_shock_radius
from pecm_jax.exact.sedov import SIGMA, sedov, sedov_alpha

GEOMS = (1, 2, 3)


def _d4(f, x, h):
    """Fourth-order central difference of f at x with the relative step h."""
    return (-f(x * (1 + 2 * h)) + 8 * f(x * (1 + h)) - 8 * f(x * (1 - h))
            + f(x * (1 - 2 * h))) / (12 * h * x)


def _gauss(a, b, n):
    x, w = np.polynomial.legendre.leggauss(n)
    return a + (b - a) * (x + 1) / 2, (b - a) * w / 2


# =============================================================================================
# Noh
# =============================================================================================

def test_noh_cylindrical_plateau_and_shock_radius():
    """2D (cylindrical) γ = 5/3: post-shock plateau ρ = 16, r_shock(0.6) = 0.2; the other
    geometries' plateaus ((γ+1)/(γ−1))^n = 4, 64; p = (γ−1)ρ u0²/2; the pre-shock density
    ρ0 (1 + u0 t/r)^(n−1). The fields are closed-form: compared to 2 ulp."""
    r = np.array([0.0, 0.1, 0.199, 0.2, 0.3, 1.0])
    d = noh(r, 0.6, "cylindrical")
    assert d["r_shock"] == pytest.approx(0.2, rel=2.3e-16)
    np.testing.assert_allclose(d["rho"], [16, 16, 16, 1 + 0.6 / 0.2, 1 + 0.6 / 0.3, 1.6],
                               rtol=4.5e-16)
    np.testing.assert_allclose(d["p"], [16 / 3] * 3 + [0] * 3, rtol=4.5e-16, atol=0)
    np.testing.assert_array_equal(d["v_r"], [0, 0, 0, -1, -1, -1])
    np.testing.assert_array_equal(d["e"], [0.5] * 3 + [0] * 3)
    for n, plateau in ((1, 4.0), (3, 64.0)):
        assert noh(np.array([0.05]), 0.6, n)["rho"][0] == pytest.approx(plateau, rel=4.5e-16)
    # at t = 0 every point has the initial state
    d0 = noh(np.array([0.0, 0.5]), 0.0, 3)
    np.testing.assert_array_equal(d0["rho"], [1, 1])
    np.testing.assert_array_equal(d0["v_r"], [-1, -1])


def _noh_rh_and_mass_err():
    """max relative mismatch of the shock-frame mass, momentum and energy fluxes across the
    shock, and of the mass inside R = 3 r_shock against the initial mass inside R + u0 t."""
    rh = mass = 0.0
    for n in GEOMS:
        for g in (5 / 3, 1.4):
            u0, rho0, t = 1.3, 0.7, 0.6
            rs = float(noh_shock_radius(t, g, u0))
            pre = noh(np.array([rs]), t, n, g, u0, rho0)            # on the shock: outer state
            post = noh(np.array([rs * (1 - 1e-15)]), t, n, g, u0, rho0)
            D = rs / t
            m1, m2 = pre["rho"] * (pre["v_r"] - D), post["rho"] * (post["v_r"] - D)
            P1, P2 = pre["p"] + m1 * (pre["v_r"] - D), post["p"] + m2 * (post["v_r"] - D)
            H1 = pre["e"] + pre["p"] / pre["rho"] + 0.5 * (pre["v_r"] - D) ** 2
            H2 = post["e"] + post["p"] / post["rho"] + 0.5 * (post["v_r"] - D) ** 2
            rh = max(rh, abs(m1[0] / m2[0] - 1), abs(P1[0] / P2[0] - 1), abs(H1[0] / H2[0] - 1))
            M = 0.0
            for a, b in ((0.0, rs), (rs, 3 * rs)):
                r, w = _gauss(a, b, 40)
                M += SIGMA[n] * np.sum(w * noh(r, t, n, g, u0, rho0)["rho"] * r ** (n - 1))
            mass = max(mass, abs(M / (SIGMA[n] * rho0 * (3 * rs + u0 * t) ** n / n) - 1))
    return rh, mass


def test_noh_rankine_hugoniot_and_mass():
    """The jump satisfies the Rankine–Hugoniot conditions (mass flux m = ρ(v − D), momentum
    p + m(v − D), enthalpy e + p/ρ + (v − D)²/2) in all three geometries for γ = 5/3, 1.4, and
    the mass inside R = 3 r_shock (40-point Gauss–Legendre on each side of the shock) is the
    initial mass inside R + u0 t."""
    rh, mass = _noh_rh_and_mass_err()
    assert rh <= 6.7e-16     # measured 4.4e-16 (rounding of the closed form)
    assert mass <= 1e-15     # measured 6.7e-16


def _noh_continuity_err():
    """max over geometries of |ρ_t + r^(1−n) (r^(n−1) ρ v)_r| / (|ρ_t| + |div| + ρ u0 / r)
    ahead of the shock, fourth-order differences at h = 1e-3."""
    worst = 0.0
    for n in GEOMS:
        g, u0, rho0, t = 5 / 3, 1.3, 0.7, 0.6
        rs = float(noh_shock_radius(t, g, u0))
        r = np.linspace(1.1 * rs, 3 * rs, 20)
        F = lambda rr, tt: noh(rr, tt, n, g, u0, rho0)  # noqa: E731
        rho_t = _d4(lambda tt: F(r, tt)["rho"], t, 1e-3)
        div = _d4(lambda rr: rr ** (n - 1) * F(rr, t)["rho"] * F(rr, t)["v_r"], r,
                  1e-3) / r ** (n - 1)
        scale = np.abs(rho_t) + np.abs(div) + F(r, t)["rho"] * u0 / r
        worst = max(worst, np.max(np.abs(rho_t + div) / scale))
    return worst


def test_noh_preshock_density_solves_continuity():
    """The converging pre-shock flow ρ0 (1 + u0 t/r)^(n−1), v = −u0 satisfies the continuity
    equation."""
    assert _noh_continuity_err() <= 2.7e-13   # measured 1.8e-13 (differencing error)


def test_noh_traceable_and_bad_input():
    """The same function under jax.jit (JAX arrays in) equals the NumPy result; its t-gradient
    of the pre-shock density is the analytic (n−1) ρ0 (1 + u0 t/r)^(n−2) u0/r. Bad input:
    InputError."""
    r = np.linspace(0.0, 1.0, 11)
    f = jax.jit(lambda r, t: noh(r, t, 3))
    dj = f(jnp.asarray(r), 0.6)
    dn = noh(r, 0.6, 3)
    for k in ("rho", "v_r", "p", "e"):
        np.testing.assert_array_equal(np.asarray(dj[k]), dn[k])
    grad = jax.jit(jax.grad(lambda t: noh(jnp.asarray([0.5]), t, 3)["rho"][0]))(0.6)
    assert float(grad) == pytest.approx(2 * (1 + 0.6 / 0.5) / 0.5, rel=2.3e-16)
    for bad in (dict(geometry=4), dict(geometry="spherical", gamma=1.0),
                dict(geometry=2, u0=-1.0), dict(geometry=True)):
        with pytest.raises(InputError):
            noh(r, 0.6, **bad)
    with pytest.raises(InputError):
        noh(np.array([-0.1]), 0.6, 2)
    with pytest.raises(InputError):
        noh(r, -1.0, 2)


# =============================================================================================
# Sedov–Taylor
# =============================================================================================

# Kamm & Timmes (2007), LA-UR-07-2849, Table 4, γ = 1.4, ω = 0 (as transcribed in
# lanl/ExactPack, exactpack/tests/test_sedov_doebling.py): J1, J2, α per geometry.
KT_TABLE4 = {1: (0.197928, 0.175834, 0.538548),
             2: (6.54053e-02, 4.95650e-02, 9.84041e-01),
             3: (2.96269e-02, 2.11647e-02, 8.51060e-01)}


def test_sedov_energy_constants_published():
    """α against the published constants.

    - Kamm & Timmes's J1 (kinetic) to the 6 printed digits (half a unit of the last digit).
    - The standard spherical test problem's E0 = 0.851072 (r_shock = 1 at t = 1, ρ0 = 1: the
      Kamm & Timmes / ExactPack value of α to 6 digits).
    - γ = 5/3 spherical: ξ0 = α^(−1/5) = 1.15167, the coefficient of R = ξ0 (E t²/ρ)^(1/5).
    - Kamm & Timmes's printed J2 and α: their quadrature in V misses part of the integrable
      singularity of dλ/dV at the centre (strongest in planar geometry), so their values sit
      below ours by 3.6e-4 (planar), 3.4e-5 (cylindrical), 1.4e-5 (spherical), relative —
      the independent ODE integration of test_sedov_alpha_by_similarity_odes agrees with ours
      to 6e-15.
    """
    for n, (J1, J2, alpha) in KT_TABLE4.items():
        s = sedov(n, 1.4)
        # printed to 6 digits; measured |J1 − printed| 1.8e-7, 1.2e-8, 6.6e-9
        assert s.J1 == pytest.approx(J1, abs={1: 2.7e-7, 2: 1.8e-8, 3: 1e-8}[n])
        assert s.alpha == pytest.approx(SIGMA[n] * (0.5 * s.J1 + s.J2 / 0.4), rel=1e-15)
        rel = s.alpha / alpha - 1
        assert 0 < rel <= {1: 5.4e-4, 2: 5.1e-5, 3: 2.1e-5}[n]  # measured 3.6e-4, 3.4e-5, 1.4e-5
    assert sedov_alpha(3, 1.4) == pytest.approx(0.851072, abs=2.2e-7)   # measured 1.5e-7
    assert sedov_alpha(3, 5 / 3) ** -0.2 == pytest.approx(1.15167, abs=5.4e-6)  # measured 3.6e-6
    # planar: the energy of the half-space x >= 0 (Kamm & Timmes's dV = dr)
    # (0.0673185 = 0.538548 x 0.5³ was chosen with their α: measured 1.2e-4 off 0.5)
    assert sedov(1, 1.4, energy=0.0673185).shock_radius(1.0) == pytest.approx(0.5, rel=1.8e-4)


def _alpha_ode(n, g, xi_end=1e-9):
    """α from the similarity ODEs of the Euler equations (ρ = ρ0 G, v = Ṙ U, p = ρ0 Ṙ² P in
    ξ = r/R), integrated from the strong-shock state at ξ = 1 inwards with DOP853 (rtol 1e-13),
    the core below ξ_end added at its central pressure. Independent of the closed form."""
    def rhs(x, y):
        G, U, P, _ = y
        w = U - x
        b1, b2, b3 = -(n - 1) * G * U / x, 0.5 * n * U, float(n)
        dU = (b2 * w - (P / G) * (b3 + g * b1 / G)) / (w * w - g * P / G)
        dG = (b1 - G * dU) / w
        dP = P * (b3 + g * w * dG / G) / w
        return [dG, dU, dP, -(0.5 * G * U * U + P / (g - 1)) * x ** (n - 1)]

    y0 = [(g + 1) / (g - 1), 2 / (g + 1), 2 / (g + 1), 0.0]
    sol = solve_ivp(rhs, (1.0, xi_end), y0, method="DOP853", rtol=1e-13, atol=1e-20)
    integral = sol.y[3, -1] + sol.y[2, -1] / (g - 1) * xi_end ** n / n
    return SIGMA[n] * (2 / (n + 2)) ** 2 * integral


def test_sedov_alpha_by_similarity_odes():
    """The closed-form α equals the α of a direct integration of the similarity ODEs (so the
    published planar 0.538548 is Kamm & Timmes's quadrature error, not ours)."""
    worst = max(abs(_alpha_ode(n, g) / sedov_alpha(n, g) - 1)
                for n in GEOMS for g in (1.4, 5 / 3, 2.0))
    assert worst <= 2.1e-14     # measured 1.4e-14 (planar γ = 2; 5.6e-15 for γ = 1.4, 5/3)


def _sedov_rh_err():
    """max relative deviation of the state just inside the shock (λ = 1 − 1e-13) from the
    strong-shock jump, and of shock_speed from a central difference of shock_radius."""
    jump = speed = 0.0
    for n in GEOMS:
        for g in (1.4, 5 / 3):
            rho0, t = 1.3, 0.37
            s = sedov(n, g, rho0=rho0, energy=0.7)
            rs, D = s.shock_radius(t), s.shock_speed(t)
            d = s.sample(np.array([rs * (1 - 1e-13), rs]), t)
            expect = {"rho": rho0 * (g + 1) / (g - 1), "v_r": 2 * D / (g + 1),
                      "p": 2 * rho0 * D * D / (g + 1)}
            for k, v in expect.items():
                jump = max(jump, abs(d[k][0] / v - 1))
            assert (d["rho"][1], d["v_r"][1], d["p"][1]) == (rho0, 0.0, 0.0)
            h = 1e-4
            fd = (-s.shock_radius(t + 2 * h * t) + 8 * s.shock_radius(t + h * t)
                  - 8 * s.shock_radius(t - h * t) + s.shock_radius(t - 2 * h * t)) / (12 * h * t)
            speed = max(speed, abs(fd / D - 1))
    return jump, speed


def test_sedov_rankine_hugoniot():
    """Just inside the shock: ρ = ρ0 (γ+1)/(γ−1), v = 2D/(γ+1), p = 2ρ0D²/(γ+1) with
    D = dr_shock/dt; on the shock itself the ambient state."""
    jump, speed = _sedov_rh_err()
    assert jump <= 3.1e-12      # measured 2.1e-12 (the profiles' slope x 1e-13)
    assert speed <= 5e-12       # measured 4.7e-13 and 2.5e-12 (the difference's rounding)


def _sedov_integral_err(cases=((1, 1.4), (2, 1.4), (3, 1.4), (2, 5 / 3), (3, 5 / 3), (3, 2.0))):
    """max relative errors of σ∫(ρe + ½ρv²) r^(n−1) dr against E and of σ∫ρ r^(n−1) dr
    against the swept-up mass σρ0 r_s^n/n, 100-point Gauss–Legendre on [0, r_shock] of the
    sampled profiles."""
    e_err = m_err = 0.0
    for n, g in cases:
        s = sedov(n, g, rho0=1.3, energy=0.7)
        t = 0.37
        rs = s.shock_radius(t)
        r, w = _gauss(0.0, rs, 100)
        d = s.sample(r, t)
        E = SIGMA[n] * np.sum(w * d["energy_density"] * r ** (n - 1))
        M = SIGMA[n] * np.sum(w * d["rho"] * r ** (n - 1))
        e_err = max(e_err, abs(E / 0.7 - 1))
        m_err = max(m_err, abs(M / (SIGMA[n] * 1.3 * rs ** n / n) - 1))
    return e_err, m_err


def test_sedov_energy_and_mass_integrals():
    """The energy in the blast, integrated from the sampled profiles, is E, and its mass is the
    swept-up ambient mass (geometries 1–3, γ = 1.4, 5/3 and the special γ = 2)."""
    e_err, m_err = _sedov_integral_err()
    assert e_err <= 2e-15       # measured 1.3e-15
    assert m_err <= 4.7e-15     # measured 3.1e-15


def _sedov_euler_err(cases=((1, 1.4), (2, 1.4), (3, 1.4), (2, 5 / 3), (3, 2.0))):
    """max over cases and λ ∈ [0.5, 0.98] of the normalised residuals of the Euler equations
    (mass, momentum, entropy: each residual / the sum of its terms' magnitudes), fourth-order
    differences in r and t at the relative step 3e-4."""
    worst = np.zeros(3)
    lam, h, t = np.linspace(0.5, 0.98, 25), 3e-4, 1.0
    for n, g in cases:
        s = sedov(n, g, rho0=1.3, energy=0.7)
        r = lam * s.shock_radius(t)
        c = s.sample(r, t)
        at_r = lambda k: (lambda rr: s.sample(rr, t)[k])  # noqa: E731
        at_t = lambda k: (lambda tt: s.sample(r, tt)[k])  # noqa: E731
        rho_t, v_t = _d4(at_t("rho"), t, h), _d4(at_t("v_r"), t, h)
        def flux(rr):
            d = s.sample(rr, t)
            return rr ** (n - 1) * d["rho"] * d["v_r"]

        div = _d4(flux, r, h) / r ** (n - 1)
        v_r, p_r = _d4(at_r("v_r"), r, h), _d4(at_r("p"), r, h)
        ent = lambda d: np.log(d["p"]) - g * np.log(d["rho"])  # noqa: E731
        S_t = _d4(lambda tt: ent(s.sample(r, tt)), t, h)
        S_r = c["v_r"] * _d4(lambda rr: ent(s.sample(rr, t)), r, h)
        terms = ((rho_t, div), (c["rho"] * v_t, c["rho"] * c["v_r"] * v_r, p_r), (S_t, S_r))
        for i, tr in enumerate(terms):
            worst[i] = max(worst[i], np.max(np.abs(sum(tr)) / sum(np.abs(x) for x in tr)))
    return worst


def test_sedov_solves_euler_equations():
    """The sampled ρ, v, p satisfy ρ_t + r^(1−n)(r^(n−1)ρv)_r = 0, ρ(v_t + v v_r) + p_r = 0 and
    (ln p − γ ln ρ)_t + v (ln p − γ ln ρ)_r = 0 behind the shock."""
    mass, mom, ent = _sedov_euler_err()
    assert mass <= 2.9e-10      # measured 1.9e-10 (spherical γ = 1.4; truncation ∝ h⁴)
    assert mom <= 8.9e-11       # measured 5.9e-11
    assert ent <= 5.6e-12       # measured 3.7e-12


# Kamm & Timmes (2007) Tables 1–3, γ = 1.4: λ, f = v/v2, g = ρ/ρ2, h = p/p2 (4 decimals; as
# transcribed in lanl/ExactPack, exactpack/tests/test_sedov_doebling.py).
KT_TABLES = {
    1: ([0.9797, 0.9420, 0.9013, 0.8565, 0.8050, 0.7419, 0.7029, 0.6553, 0.5925, 0.5396,
         0.4912, 0.4589, 0.4161, 0.3480, 0.2810, 0.2320, 0.1680, 0.1040],
        [0.9699, 0.9157, 0.8598, 0.8017, 0.7390, 0.6677, 0.6263, 0.5780, 0.5173, 0.4682,
         0.4244, 0.3957, 0.3580, 0.2988, 0.2410, 0.1989, 0.1440, 0.0891],
        [0.8620, 0.6662, 0.5159, 0.3981, 0.3020, 0.2201, 0.1823, 0.1453, 0.1075, 0.0826,
         0.0641, 0.0535, 0.0415, 0.0263, 0.0153, 0.0095, 0.0042, 0.0013],
        [0.9159, 0.7917, 0.6922, 0.6119, 0.5458, 0.4905, 0.4661, 0.4437, 0.4230, 0.4112,
         0.4037, 0.4001, 0.3964, 0.3929, 0.3911, 0.3905, 0.3901, 0.3900]),
    2: ([0.9998, 0.9802, 0.9644, 0.9476, 0.9295, 0.9096, 0.8725, 0.8442, 0.8094, 0.7629,
         0.7242, 0.6894, 0.6390, 0.5745, 0.5180, 0.4748, 0.4222, 0.3654, 0.3000, 0.2500,
         0.2000, 0.1500, 0.1000],
        [0.9996, 0.9645, 0.9374, 0.9097, 0.8812, 0.8514, 0.7999, 0.7638, 0.7226, 0.6720,
         0.6327, 0.5990, 0.5521, 0.4943, 0.4448, 0.4074, 0.3620, 0.3133, 0.2572, 0.2143,
         0.1714, 0.1286, 0.0857],
        [0.9972, 0.7651, 0.6281, 0.5161, 0.4233, 0.3450, 0.2427, 0.1892, 0.1415, 0.0974,
         0.0718, 0.0545, 0.0362, 0.0208, 0.0123, 0.0079, 0.0044, 0.0021, 0.0008, 0.0003,
         0.0001, 0.0000, 0.0000],
        [0.9984, 0.8658, 0.7829, 0.7122, 0.6513, 0.5982, 0.5266, 0.4884, 0.4545, 0.4241,
         0.4074, 0.3969, 0.3867, 0.3794, 0.3760, 0.3746, 0.3737, 0.3732, 0.3730, 0.3729,
         0.3729, 0.3729, 0.3729]),
    3: ([0.9913, 0.9773, 0.9622, 0.9342, 0.9080, 0.8747, 0.8359, 0.7950, 0.7493, 0.6788,
         0.5794, 0.4560, 0.3600, 0.2960, 0.2000, 0.1040],
        [0.9814, 0.9529, 0.9238, 0.8745, 0.8335, 0.7872, 0.7398, 0.6952, 0.6497, 0.5844,
         0.4971, 0.3909, 0.3086, 0.2537, 0.1714, 0.0891],
        [0.8388, 0.6454, 0.4984, 0.3248, 0.2275, 0.1508, 0.0968, 0.0620, 0.0379, 0.0174,
         0.0052, 0.0009, 0.0001, 0.0000, 0.0000, 0.0000],
        [0.9116, 0.7992, 0.7082, 0.5929, 0.5238, 0.4674, 0.4273, 0.4021, 0.3857, 0.3732,
         0.3672, 0.3656, 0.3655, 0.3655, 0.3655, 0.3655]),
}


def _sedov_table_err():
    """max |computed − printed| of f, g, h at Kamm & Timmes's tabulated λ (t = 1, ρ0 = 1)."""
    worst = 0.0
    for n, (lam, f, g, h) in KT_TABLES.items():
        s = sedov(n, 1.4)
        t, gam = 1.0, 1.4
        rs, D = s.shock_radius(t), s.shock_speed(t)
        d = s.sample(np.array(lam) * rs, t)
        calc = (d["v_r"] / (2 * D / (gam + 1)), d["rho"] / ((gam + 1) / (gam - 1)),
                d["p"] / (2 * D * D / (gam + 1)))
        worst = max(worst, *(np.max(np.abs(c - np.array(ref))) for c, ref in zip(calc, (f, g, h))))
    return worst


def test_sedov_profiles_match_kamm_timmes_tables():
    """The profiles at the λ of Kamm & Timmes's Tables 1–3 (γ = 1.4) agree with the printed
    f, g, h to their 4 decimals (half a unit of the last digit)."""
    assert _sedov_table_err() <= 5e-5   # measured 4.99e-5 (all 57 rows x 3 functions)


def _sedov_similarity_err():
    """(max |similarity(V2) − 1| of λ, f, g, h; max relative difference between ``sample`` at
    r = λ(V) r_shock, which inverts λ(V) by bisection, and ``similarity(V)`` itself, on 50
    values of V between V0 and V2), geometries 1–3, γ = 1.4, 5/3, 2."""
    at_shock = inverse = 0.0
    for n in GEOMS:
        for g in (1.4, 5 / 3, 2.0):
            s = sedov(n, g, rho0=1.3)
            V0, V2 = 2 / ((n + 2) * g), 4 / ((n + 2) * (g + 1))
            one = s.similarity([V2])
            at_shock = max(at_shock, *(abs(one[k][0] - 1) for k in one))
            sim = s.similarity(V0 + (V2 - V0) * np.linspace(0.02, 0.98, 50))
            assert np.all(np.diff(sim["lambda"]) > 0)
            rs, D = s.shock_radius(1.0), s.shock_speed(1.0)
            d = s.sample(sim["lambda"] * rs, 1.0)
            for calc, ref in ((d["v_r"] / (2 * D / (g + 1)), sim["f"]),
                              (d["rho"] / (1.3 * (g + 1) / (g - 1)), sim["g"]),
                              (d["p"] / (2 * 1.3 * D * D / (g + 1)), sim["h"])):
                inverse = max(inverse, np.max(np.abs(calc / ref - 1)))
    return at_shock, inverse


def test_sedov_similarity_functions():
    """Kamm & Timmes's functions of V: λ(V) increases, λ = f = g = h = 1 at the shock V2, and
    ``sample`` (which inverts λ(V)) returns the same f, g, h as ``similarity(V)``."""
    at_shock, inverse = _sedov_similarity_err()
    assert at_shock <= 4.2e-15      # measured 2.8e-15
    assert inverse <= 4e-15         # measured 2.7e-15


def test_sedov_profiles_monotone_and_centre():
    """Behind the shock ρ and v increase with r, p does not decrease, e decreases; at the
    centre ρ = 0 (and ρ ∝ λ^(n/(γ−1)) near it), v/r → 2/((n+2)γt) and p is finite, e = inf."""
    for n in GEOMS:
        for g in (1.4, 5 / 3):
            s = sedov(n, g)
            t = 1.0
            rs = s.shock_radius(t)
            r = np.linspace(0.0, rs * (1 - 1e-12), 2001)
            d = s.sample(r, t)
            for k in ("rho", "v_r"):
                assert np.all(np.diff(d[k]) > 0), (n, g, k)
            # p: flat to rounding in the core (equal neighbours up to λ = 0.025, spherical
            # γ = 1.4, measured), strictly increasing beyond λ = 0.05, never decreasing
            dp = np.diff(d["p"])
            assert np.all(dp >= 0) and np.all(dp[r[1:] >= 0.05 * rs] > 0), (n, g)
            assert np.all(np.diff(d["e"][1:]) < 0)
            assert d["rho"][0] == 0.0 and d["v_r"][0] == 0.0 and d["e"][0] == math.inf
            assert math.isfinite(d["p"][0]) and d["p"][0] > 0
            c = s.sample(rs * np.array([1e-4, 1e-3]), t)
            # v/r at λ = 1e-4: measured relative deviation 2.9e-15 (planar γ = 5/3)
            assert c["v_r"][0] / (rs * 1e-4) == pytest.approx(2 / ((n + 2) * g * t),
                                                             rel=4.4e-15)
            # log-slope of ρ between λ = 1e-4 and 1e-3: measured deviation 7.2e-12 (planar 5/3)
            slope = math.log10(c["rho"][1] / c["rho"][0])
            assert slope == pytest.approx(n / (g - 1), rel=1.1e-11)


def _sedov_gamma_two_err(h=1e-5):
    """max over geometries of the second differences |f(2−h) − 2f(2) + f(2+h)|/|f(2)| of α
    and of p at λ = 0.3, 0.7, 0.95 (t = 1) across γ = 2."""
    lam = np.array([0.3, 0.7, 0.95])
    da = dp = 0.0
    for n in GEOMS:
        sols = [sedov(n, 2.0 + k * h) for k in (-1, 0, 1)]
        a = [s.alpha for s in sols]
        p = [s.sample(lam * s.shock_radius(1.0), 1.0)["p"] for s in sols]
        da = max(da, abs(a[0] - 2 * a[1] + a[2]) / a[1])
        dp = max(dp, np.max(np.abs(p[0] - 2 * p[1] + p[2]) / p[1]))
    return da, dp


def test_sedov_gamma_two_is_regular():
    """γ = 2 (Kamm & Timmes's special case ω3 = n(2 − γ) = 0, where their exponents a4, a5
    diverge) is evaluated without a 0/0 and without a bump: the second differences across
    γ = 2 are those of a smooth function (they scale as h², 2.7e-6 at h = 1e-3, 2.7e-8 at 1e-4,
    2.7e-10 at 1e-5 for α), so a value at γ = 2 off by more than ~1e-10 would fail. (γ = 2 is
    also in the ODE, energy and Euler checks.)"""
    da, dp = _sedov_gamma_two_err()
    assert da <= 4e-10          # measured 2.7e-10 (planar)
    assert dp <= 6e-11          # measured 4.0e-11 (cylindrical)


def test_sedov_traceable_and_bad_input():
    """jit(sample) equals the NumPy result; the t-gradient agrees with a central difference.
    Bad input: InputError."""
    s = sedov(2, 5 / 3)
    t = 0.3
    r = np.linspace(0.0, 1.2, 61) * s.shock_radius(t)
    dj = jax.jit(lambda r, t: s.sample(r, t))(jnp.asarray(r), t)
    dn = s.sample(r, t)
    for k in ("rho", "v_r", "p", "energy_density"):
        err = np.max(np.abs(np.asarray(dj[k]) - dn[k])) / np.max(np.abs(dn[k]))
        assert err <= 1.6e-15, k                    # measured 1.0e-15 (rho)
    x = np.array([0.3 * s.shock_radius(t)])
    grad = float(jax.jit(jax.grad(lambda tt: s.sample(jnp.asarray(x), tt)["p"][0]))(t))
    h = 1e-6
    fd = (s.sample(x, t + h)["p"][0] - s.sample(x, t - h)["p"][0]) / (2 * h)
    assert grad == pytest.approx(fd, rel=2e-10)     # measured 4.2e-11 and 7.3e-11 (the difference's error)
    for args in ((3, 7.0), (3, 8.0), (4, 1.4), ("conical", 1.4), (2, 1.0)):
        with pytest.raises(InputError):
            sedov(*args)
    with pytest.raises(InputError):
        sedov(3, 1.4, energy=0.0)
    with pytest.raises(InputError):
        s.sample(r, 0.0)
    with pytest.raises(InputError):
        s.sample(np.array([-1.0]), 1.0)


# =============================================================================================
# Gresho–Chan vortex
# =============================================================================================

def _on_ray(r, centre=(0.5, 0.5), **kw):
    return gresho(np.stack([centre[0] + r, centre[1] + 0 * r], axis=1), centre, **kw)


def _gresho_continuity_err():
    """max |f(r0(1 + 1e-12)) − f(r0(1 − 1e-12))| of v_φ and p at r0 = 0.2 and 0.4."""
    worst = 0.0
    for r0 in (0.2, 0.4):
        d = _on_ray(np.array([r0 * (1 - 1e-12), r0 * (1 + 1e-12)]))
        worst = max(worst, abs(d["v_phi"][1] - d["v_phi"][0]), abs(d["p"][1] - d["p"][0]))
    return worst


def test_gresho_continuity_at_the_kinks():
    """v_φ and p are continuous at r = 0.2 and 0.4 (the values there: v_φ = 1, 0; p = 5.5,
    3 + 4 ln 2); across ±1e-12 r0 the change is the slope's (|dp/dr| = 5 at 0.2)."""
    assert _gresho_continuity_err() <= 3e-12        # measured 2.0e-12 (p at 0.2: slope x 2δ)
    d = _on_ray(np.array([0.2, 0.4, 0.45]))
    np.testing.assert_allclose(d["v_phi"], [1.0, 0.0, 0.0], atol=4.5e-16)
    np.testing.assert_allclose(d["p"], [5.5, GRESHO_P_OUTER, GRESHO_P_OUTER], rtol=4.5e-16)


def _gresho_balance_err():
    """max |dp/dr − ρ v_φ²/r| on radii in each piece (fourth-order differences, h = 1e-3)."""
    r = np.concatenate([np.linspace(0.01, 0.19, 19), np.linspace(0.21, 0.39, 19),
                        np.linspace(0.41, 0.49, 9)])
    c = _on_ray(r)
    dp = _d4(lambda rr: _on_ray(rr)["p"], r, 1e-3)
    return np.max(np.abs(dp - c["rho"] * c["v_phi"] ** 2 / r))


def test_gresho_radial_momentum_balance():
    """dp/dr = ρ v_φ²/r (the centripetal balance that makes the vortex steady)."""
    assert _gresho_balance_err() <= 2.8e-11         # measured 1.9e-11


def _gresho_euler_err():
    """max |∇·v| and max |(v·∇)v + ∇p/ρ| (Cartesian, fourth-order differences at h = 1e-4) at
    375 random points of the unit box away from the kinks (|r − 0.2|, |r − 0.4| > 0.01)."""
    X = np.random.default_rng(0).uniform(0, 1, (400, 2))
    r = np.hypot(X[:, 0] - 0.5, X[:, 1] - 0.5)
    X = X[(np.abs(r - 0.2) > 0.01) & (np.abs(r - 0.4) > 0.01) & (r > 0.01)]
    h = 1e-4

    def d(k, ax):
        e = np.zeros(2)
        e[ax] = h
        F = lambda s: gresho(X + s * e)[k]  # noqa: E731
        return (-F(2) + 8 * F(1) - 8 * F(-1) + F(-2)) / (12 * h)

    c = gresho(X)
    vx, vy = c["v"][:, 0], c["v"][:, 1]
    dvx, dvy = d("v", 0), d("v", 1)
    div = dvx[:, 0] + dvy[:, 1]
    mx = vx * dvx[:, 0] + vy * dvy[:, 0] + d("p", 0) / c["rho"]
    my = vx * dvx[:, 1] + vy * dvy[:, 1] + d("p", 1) / c["rho"]
    return np.max(np.abs(div)), max(np.max(np.abs(mx)), np.max(np.abs(my)))


def test_gresho_steady_euler():
    """The 2D velocity field is divergence-free and satisfies the steady Euler momentum
    equation (v·∇)v + ∇p/ρ = 0."""
    div, mom = _gresho_euler_err()
    assert div <= 6e-12         # measured 3.9e-12
    assert mom <= 2.7e-11       # measured 1.8e-11


def test_gresho_state_periodicity_and_jax():
    """ρ = 1, e = p/((γ−1)ρ), v = v_φ(−dy, dx)/r; a periodic image (x + (1, −2)) gives the same
    state; a moved centre moves the vortex; no periodicity (box=None) leaves a far point in the
    outer state; jit equals NumPy. Bad input: InputError."""
    X = np.random.default_rng(1).uniform(0, 1, (50, 2))
    c = gresho(X, gamma=1.4)
    np.testing.assert_array_equal(c["rho"], 1.0)
    np.testing.assert_allclose(c["e"], c["p"] / (1.4 - 1.0), rtol=2.3e-16)
    d = X - 0.5
    speed = np.hypot(c["v"][:, 0], c["v"][:, 1])
    np.testing.assert_allclose(speed, c["v_phi"], rtol=4.5e-16, atol=2.3e-16)
    np.testing.assert_allclose(np.sum(c["v"] * d, axis=1), 0.0, atol=2.3e-16)   # azimuthal
    im = gresho(X + np.array([1.0, -2.0]), gamma=1.4)
    for k in ("v", "p", "r"):
        np.testing.assert_allclose(im[k], c[k], rtol=0, atol=2.7e-15)   # measured 1.8e-15
    moved = gresho(X + 0.1, centre=(0.6, 0.6), gamma=1.4)
    # measured 0 (equal); allowed 1 ulp of p ≈ 5.8 (the rounding of X + 0.1 − 0.6)
    np.testing.assert_allclose(moved["p"], c["p"], rtol=0, atol=8.9e-16)
    far = gresho(np.array([[0.5, 1.4]]), box=None)
    assert far["p"][0] == GRESHO_P_OUTER and far["v_phi"][0] == 0.0
    assert gresho(np.array([[0.5, 1.4]]))["p"][0] == pytest.approx(5 + 12.5 * 0.1 ** 2)
    dj = jax.jit(lambda x: gresho(x))(jnp.asarray(X))
    dn = gresho(X)
    for k in ("v", "p", "e"):
        np.testing.assert_allclose(np.asarray(dj[k]), dn[k], rtol=4.5e-16, atol=4.5e-16)
    for bad in (dict(box=0.5), dict(gamma=1.0), dict(centre=(0.5,))):
        with pytest.raises(InputError):
            gresho(X, **bad)
    with pytest.raises(InputError):
        gresho(np.zeros((3, 3)))
