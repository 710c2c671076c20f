"""Kernels behind the interface: the Wendland C2 kernel next to the cubic spline."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax.exceptions import InputError
from pecm_jax.kernels import KERNELS, CubicSpline, WendlandC2, get_kernel
from pecm_jax.order import member_errors

ALL = [CubicSpline(), WendlandC2()]


@pytest.mark.parametrize("k", ALL, ids=lambda k: k.name)
def test_kernel_shape(k):
    h = 0.7
    r = jnp.linspace(-k.support * h, k.support * h, 40001)
    # a round-off bound: the trapezoid rule is exact here (the grid holds the breakpoints 0 and
    # ±h; the error terms telescope), measured 0.0 for both kernels on 2026-12-18
    assert float(jnp.trapezoid(k.w(r, h), r)) == pytest.approx(1.0, abs=1e-12)
    rr = jnp.asarray([-1.9, -1.2, -0.3, 0.2, 0.9, 1.5, 1.99]) * h
    auto = jax.vmap(jax.grad(lambda q: k.w(q, h)))(rr)
    np.testing.assert_allclose(np.asarray(k.dw(rr, h)), np.asarray(auto), rtol=1e-12)
    w, dw = k.w_dw(rr, h)
    np.testing.assert_allclose(np.asarray(w), np.asarray(k.w(rr, h)), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(dw), np.asarray(k.dw(rr, h)), rtol=1e-14)
    out = jnp.asarray([k.support * h, 1.01 * k.support * h, -3.0 * h])
    assert np.all(np.asarray(k.w(out, h)) == 0.0) and np.all(np.asarray(k.dw(out, h)) == 0.0)
    assert float(k.dw(jnp.asarray(0.0), h)) == 0.0 and get_kernel(k.name) == k
    assert k.name in KERNELS


# Σ b_j W_ij − 1 on the lattice, 1.5x the +0.41 % (cubic spline) and +0.31 % (Wendland C2)
# measured on 2026-12-18
LATTICE_SUM_TOL = {"cubic_spline": 0.0062, "wendland_c2": 0.0046}


@pytest.mark.parametrize("k", ALL, ids=lambda k: k.name)
def test_lattice_consistency(k):
    """On a uniform lattice (h = 1.5 ΔX): Σ b_j ∇W_ij = 0 (zero-order, by symmetry) and the
    SPH gradient of a linear field is close to 1 (first-order, not exact for n_c = 0: −1.23 %
    for both kernels, measured on 2026-12-18; the bound 1.5x it); Σ b_j W_ij close to 1."""
    dx, h = 1e-3, 1.5e-3
    xj = jnp.arange(-3, 4) * dx
    dw = k.dw(0.0 - xj, h)
    assert abs(float(jnp.sum(dx * dw))) <= 1e-12 / dx
    grad_lin = float(jnp.sum(dx * (xj - 0.0) * dw))          # Σ b_j (x_j − x_i) ∇_i W_ij
    assert grad_lin == pytest.approx(1.0, rel=0.019)
    assert float(jnp.sum(dx * k.w(xj, h))) == pytest.approx(1.0, rel=LATTICE_SUM_TOL[k.name])


def test_scene_kernel_option_and_ghosts():
    sc = pj.load_scene("model1")
    s1 = pj.build(sc, "pecm", dx=4e-3)
    s2 = pj.build(sc, "pecm", dx=4e-3, options={"kernel": "wendland_c2"})
    assert s2.model.opts.kernel == "wendland_c2"
    # support × h0/ΔX + 1 (both kernels have support 2)
    for k, s in ((CubicSpline(), s1), (WendlandC2(), s2)):
        assert s.n_ghost == int(np.ceil(k.support * sc.h0_over_dx)) + 1


@pytest.mark.slow
def test_model2_exact_with_wendland():
    """Paper Model 2 (moving contact, equal p and v): PECM with the Wendland kernel keeps it to
    round-off over the whole run, as with the cubic spline."""
    sc = pj.load_scene("model2")
    s = pj.build(sc, "pecm", options={"kernel": "wendland_c2"})
    r = pj.run(s, progress=False, on_error="return")
    assert r.ok and r.t == pytest.approx(5e-6, rel=0, abs=0)
    f = r.fields()
    real = ~f["ghost"] & f["active"]
    rho0 = np.asarray(s.clouds.rho)[np.asarray(s.clouds.real)]
    e0 = np.asarray(s.clouds.e)[np.asarray(s.clouds.real)]
    assert np.max(np.abs(f["rho"][real] / rho0 - 1)) <= 1e-12
    assert np.max(np.abs(f["e"][real] / e0 - 1)) <= 1e-12
    assert np.max(np.abs(f["v"][real] / 2000.0 - 1)) <= 1e-12
    assert np.max(np.abs(f["p"][real] / 2e10 - 1)) <= 1e-12


@pytest.mark.slow
def test_model1_with_wendland_close_to_cubic():
    """Model 1's normalised L1 of ρ with the Wendland kernel: 1.132 % against the cubic spline's
    1.106 % (2.3 % larger) measured on 2026-12-18; both bounds 1.5x that (3.5 % larger, and
    1.7 %)."""
    sc = pj.load_scene("model1")
    errs = {}
    for kern in ("cubic_spline", "wendland_c2"):
        r = pj.run(pj.build(sc, "pecm", options={"kernel": kern}), progress=False)
        assert r.ok
        errs[kern] = member_errors(r)["rho"]["all"]["L1_norm"]
    assert errs["wendland_c2"] <= 1.035 * errs["cubic_spline"]
    assert errs["wendland_c2"] < 0.017


# ----- d dimensions ------------------------------------------------------------------------------

# (Σ_j V_j W_ij − 1, diag of Σ_j V_j (x_j − x_i) ⊗ ∇_i W_ij − I) at the centre of a square/cubic
# lattice with h = 1.5 ΔX, measured on 2026-12-18; the bounds below are 1.5x each
LATTICE_ND = {("cubic_spline", 2): (3.44e-3, 6.72e-3), ("cubic_spline", 3): (1.79e-3, 1.01e-2),
              ("wendland_c2", 2): (5.14e-3, -2.60e-3), ("wendland_c2", 3): (3.14e-3, 6.19e-4)}


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("k", ALL, ids=lambda k: k.name)
def test_kernel_normalised_in_every_dimension(k, dim):
    """∫ W dV = σ_d S_d ∫ f_d(q) q^(d−1) dq = 1 (S_d the unit sphere's measure), by
    Gauss–Legendre on the two polynomial pieces [0, 1] and [1, 2] (exact for these degrees:
    measured ≤ 1.1e-16, a round-off bound)."""
    x, wq = np.polynomial.legendre.leggauss(12)
    total = 0.0
    for a, b in ((0.0, 1.0), (1.0, k.support)):
        q = 0.5 * (b - a) * x + 0.5 * (a + b)
        f, _ = k.profile(jnp.asarray(q), dim)
        total += 0.5 * (b - a) * np.sum(wq * np.asarray(f) * q ** (dim - 1))
    sphere = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}[dim]
    assert k.sigma(dim) * sphere * total == pytest.approx(1.0, abs=1e-14)
    # the profile vanishes at the support and beyond
    f, g = k.profile(jnp.asarray([k.support, 1.3 * k.support]), dim)
    assert np.all(np.asarray(f) == 0.0) and np.all(np.asarray(g) == 0.0)


@pytest.mark.parametrize("k,dim", [(CubicSpline(), 2),
                                   pytest.param(WendlandC2(), 2, marks=pytest.mark.slow),
                                   pytest.param(CubicSpline(), 3, marks=pytest.mark.slow),
                                   pytest.param(WendlandC2(), 3, marks=pytest.mark.slow)],
                         ids=["cubic_spline-2", "wendland_c2-2", "cubic_spline-3",
                              "wendland_c2-3"])
def test_vector_gradient_is_the_gradient_and_smooth_at_the_origin(k, dim):
    """∇_i W from ``w_dw_nd`` equals autodiff of W to round-off (measured ≤ 1.7e-16), and its
    Jacobian at r = 0 is σ_d f''(0) / h^(d+2) I (f''(0) = −3 for M4, −5 for Wendland C2 in
    d ≥ 2): finite, no NaN from |r|."""
    rng = np.random.default_rng(3)
    r = jnp.asarray(np.concatenate([rng.uniform(-2.2, 2.2, (40, dim)), np.zeros((1, dim)),
                                    np.eye(dim)[:1]]))          # the origin and q = 1 exactly
    h = jnp.full(len(r), 0.8)
    auto = jax.vmap(jax.grad(lambda x, hh: k.w_nd(x, hh)))(r, h)
    np.testing.assert_allclose(np.asarray(k.w_dw_nd(r, h)[1]), np.asarray(auto), rtol=0,
                               atol=1e-14 / 0.8 ** (dim + 1))
    f2 = {"cubic_spline": -3.0, "wendland_c2": -5.0}[k.name]
    for jac in (jax.jacfwd, jax.jacrev):
        J = jac(lambda x: k.w_dw_nd(x, jnp.asarray(0.8))[1])(jnp.zeros(dim))
        np.testing.assert_allclose(np.asarray(J), k.sigma(dim) * f2 / 0.8 ** (dim + 2)
                                   * np.eye(dim), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("k", ALL, ids=lambda k: k.name)
def test_the_one_dimensional_form_is_the_1d_kernel(k):
    x = jnp.linspace(-2.3, 2.3, 47)
    w, dw = k.w_dw_nd(x[:, None], jnp.full(47, 0.9))
    np.testing.assert_allclose(np.asarray(w), np.asarray(k.w(x, 0.9)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(dw[:, 0]), np.asarray(k.dw(x, 0.9)), rtol=0,
                               atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("k", ALL, ids=lambda k: k.name)
def test_lattice_consistency_in_d_dimensions(k, dim):
    """On a square/cubic lattice (h = 1.5 ΔX): Σ V_j ∇W_ij = 0 and the off-diagonal of the
    linear-field gradient are zero by symmetry (round-off); Σ V_j W_ij and the diagonal near 1,
    within 1.5x the deviations measured (``LATTICE_ND``)."""
    ax = np.arange(-4, 5, dtype=float)
    g = np.stack(np.meshgrid(*([ax] * dim), indexing="ij"), -1).reshape(-1, dim)
    w, dw = k.w_dw_nd(jnp.asarray(-g), jnp.full(len(g), 1.5))
    s0, s1 = float(jnp.sum(w)), np.asarray(jnp.sum(dw, axis=0))
    m = np.asarray(jnp.einsum("ja,jb->ab", jnp.asarray(g), dw))
    dev0, dev1 = LATTICE_ND[k.name, dim]
    assert abs(s0 - 1.0) <= 1.5 * abs(dev0) and np.abs(s1).max() <= 1e-15
    assert np.all(np.abs(np.diag(m) - 1.0) <= 1.5 * abs(dev1))
    assert np.abs(m - np.diag(np.diag(m))).max() <= 1e-15


def test_a_separation_of_four_components_is_refused():
    with pytest.raises(InputError, match="d = 1, 2 or 3"):
        CubicSpline().w_dw_nd(jnp.zeros((3, 4)), jnp.ones(3))
