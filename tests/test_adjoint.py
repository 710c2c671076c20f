"""The pass-level reverse mode (``pair_adjoint='pass'``, :func:`pecm_jax.engine.adjoint_pass`):
the same cotangents as JAX's own transpose of the pair passes for every option, both schemes,
the shipped accurate preset (superbee, n_c = 1) and both precisions; a rate evaluation's
gradient against central differences on every differentiable parameter; a whole run's gradient
against central differences (the shipped preset); and a clear error for forward mode."""
import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax.engine import rates
from pecm_jax.neighbours import Capacity, find_pairs

pytestmark = pytest.mark.slow

# each choice of every Options field appears at least once (the defaults in the first rows)
VARIANTS = [
    ("pecm", dict(), "unrolled", jnp.float64),
    ("pecm", dict(n_c=1, kernel_h="h_ij", heat_pairs="same_material", gradient="renormalised",
                  pressure="difference", reconstruct="van_leer", heat_density="mean",
                  pi2_density="mean", mu_h="h_j", kernel="wendland_c2", heat_gate_tol=0.0),
     "vmapped", jnp.float32),
    ("rkpm", dict(n_c=1, kernel_h="h_ij", reconstruct="van_leer"), "unrolled", jnp.float64),
    ("pecm", dict(terms="godunov", kernel_h="h_ij", reconstruct="van_leer", n_c=0),
     "vmapped", jnp.float64),
    # the accurate preset as it ships (pecm_jax.presets.AccuratePreset, n_c = 1)
    ("pecm", dict(n_c=1, **pj.get_preset("accurate").options), "unrolled", jnp.float64),
]


@pytest.fixture(scope="module")
def sod_state():
    """Sod mid-run (the contact's clouds see many partners), in float64."""
    s = pj.build(pj.load_scene("sod"), "pecm", dx=1 / 90, check=False)
    c = pj.simulate(s.clouds, s.model, s.params, n_steps=60, block=30).clouds
    return s, c


def _rates_fn(c, mats, opts, loop, adjoint, pairs):
    """(dv, dρ, de) of one rate evaluation as a function of (x, v, ρ, e, h) and the parameters,
    over fixed pairs (which carry no derivative)."""
    def f(x, v, rho, e, h, prm):
        cl = dataclasses.replace(c, x=x, v=v, rho=rho, e=e, h=h)
        r = rates(cl, pairs, mats, prm, opts, loop, adjoint)
        return r.v, r.rho, r.e
    return f


@pytest.mark.parametrize("method,opts,loop,dtype", VARIANTS,
                         ids=[f"{m}-{i}-{lp}-{jnp.dtype(d).name}"
                              for i, (m, _, lp, d) in enumerate(VARIANTS)])
def test_pass_adjoint_equals_autodiff(sod_state, method, opts, loop, dtype):
    """Cotangents of every field and parameter: pass adjoint = JAX's transpose, ≤ 1e-10
    relative in float64 (≤ 1e-5 in float32, where the two sum the offsets' cotangents in
    different orders), with the extra-pair list in use (window k_half = 1)."""
    s, c64 = sod_state
    c = jax.tree_util.tree_map(lambda a: a.astype(dtype) if jnp.issubdtype(a.dtype, jnp.floating)
                               else a, c64)
    o = dataclasses.replace(s.model.opts, method=method, **opts)
    prm = s.params.astype(dtype)
    mats = jax.tree_util.tree_map(lambda a: a.astype(dtype) if jnp.issubdtype(
        jnp.asarray(a).dtype, jnp.floating) else a, s.model.mats)
    cap = Capacity(1, 512)
    rng = np.random.default_rng(7)
    cts = tuple(jnp.asarray(rng.standard_normal(c.n), dtype) for _ in range(3))
    pairs = find_pairs(c.x, c.h, c.active, cap, pj.get_kernel(o.kernel).support,
                       o.kernel_h)
    assert 0 < int(pairs.need) <= 512 and not bool(pairs.overflow)   # extra pairs in use

    @functools.partial(jax.jit, static_argnums=0)
    def run(adj, c, prm, pairs):
        f = _rates_fn(c, mats, o, loop, adj, pairs)
        return jax.vjp(f, c.x, c.v, c.rho, c.e, c.h, prm)[1](cts)

    a = jax.tree_util.tree_leaves(run("autodiff", c, prm, pairs))
    b = jax.tree_util.tree_leaves(run("pass", c, prm, pairs))
    tol = 1e-10 if dtype == jnp.float64 else 1e-5
    assert len(a) == len(b) == 5 + 9
    nonzero = 0
    for x, y in zip(a, b):
        x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        assert np.all(np.isfinite(y))
        scale = np.max(np.abs(x))
        nonzero += scale > 0
        assert np.max(np.abs(x - y)) <= tol * max(scale, 1e-300), (np.max(np.abs(x - y)), scale)
    assert nonzero >= 5                              # the fields' cotangents are not all zero


_NAMES = ("alpha", "beta", "delta", "theta", "g1", "g2", "eps", "eta")


def test_pass_adjoint_matches_central_differences_on_every_parameter():
    """d/d(parameter) of a weighted sum of the rates of Model 1 behind its shock, with the pass
    adjoint, against central differences on α, β, δ, θ, g1, g2, ε, η (≤ 1e-6 relative); each
    of them moves the rates there."""
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3, check=False)
    c = pj.simulate(s.clouds, s.model, s.params, n_steps=40, block=20).clouds
    pairs = find_pairs(c.x, c.h, c.active, s.model.capacity)
    w = np.random.default_rng(3).standard_normal((3, c.n))
    scale = [1.0 / float(jnp.max(jnp.abs(a))) for a in _rates_fn(
        c, s.model.mats, s.model.opts, "unrolled", "autodiff", pairs)(
        c.x, c.v, c.rho, c.e, c.h, s.params)]

    @functools.partial(jax.jit, static_argnums=0)
    def loss(adj, prm):
        out = _rates_fn(c, s.model.mats, s.model.opts, "unrolled", adj, pairs)(
            c.x, c.v, c.rho, c.e, c.h, prm)
        return sum(jnp.sum(wk * sk * ok) for wk, sk, ok in zip(w, scale, out))

    g = jax.jit(jax.grad(loss, argnums=1), static_argnums=0)("pass", s.params)
    for k in _NAMES:
        v = float(getattr(s.params, k))
        h = 1e-5 * max(abs(v), 1e-2)
        at = lambda d: float(loss("autodiff", dataclasses.replace(s.params,
                                                                **{k: jnp.asarray(v + d)})))
        fd = (at(h) - at(-h)) / (2 * h)
        gk = float(getattr(g, k))
        assert np.isfinite(gk) and fd != 0.0, (k, gk, fd)
        assert abs(gk - fd) <= 1e-6 * abs(fd), (k, gk, fd)


def test_forward_mode_through_the_pass_adjoint_is_a_clear_error(sod_state):
    s, c = sod_state
    cap = Capacity(2, 512)
    pairs = find_pairs(c.x, c.h, c.active, cap)

    def f(rho):
        return rates(dataclasses.replace(c, rho=rho), pairs, s.model.mats, s.params,
                     s.model.opts, "unrolled", "pass").v

    with pytest.raises(TypeError, match="custom_vjp"):
        jax.jvp(f, (c.rho,), (jnp.ones_like(c.rho),))
    with pytest.raises(ValueError, match="pair_adjoint"):
        dataclasses.replace(s.model, pair_adjoint="by hand")


#: relative agreement of central differences (and of two steps) with the gradient, for α and β:
#: 1.5x what was measured on 2026-12-18 (α 3.9e-8; β 1.46e-5: its derivative is 5e-4 of α's,
#: so the differences of the loss are round-off limited)
TOL_FD = (6e-8, 2.2e-5)


def test_a_whole_runs_pass_adjoint_gradient_matches_central_differences():
    """The shipped accurate preset (superbee, n_c = 1) on Sod, a whole run (60 steps through
    the checkpointed scan): d/dα and d/dβ of a weighted sum of the final ρ, v, e by the pass
    adjoint equal JAX's transpose (1e-10) and central differences (:data:`TOL_FD`; steps 1e-5
    and 2e-5 relative, which agree with each other as closely)."""
    s = pj.build(pj.load_scene("sod").replace(n_c=1), "pecm", dx=1 / 40, check=False,
                 preset="accurate")
    assert s.model.opts.reconstruct == "superbee" and s.model.opts.n_c == 1
    w = np.random.default_rng(11).standard_normal((3, s.clouds.n))
    real = np.asarray(s.clouds.real)

    def loss(adj, alpha, beta):
        m = dataclasses.replace(s.model, pair_adjoint=adj)
        prm = dataclasses.replace(s.params, alpha=alpha, beta=beta)
        c = pj.simulate(s.clouds, m, prm, n_steps=60, block=20).clouds
        return sum(jnp.sum(jnp.where(real, wk * q / jnp.max(jnp.abs(q)), 0.0))
                   for wk, q in zip(w, (c.rho, c.v, c.e)))

    f = jax.jit(loss, static_argnums=0)
    g_pass = jax.jit(jax.grad(loss, argnums=(1, 2)), static_argnums=0)(
        "pass", s.params.alpha, s.params.beta)
    g_auto = jax.jit(jax.grad(loss, argnums=(1, 2)), static_argnums=0)(
        "autodiff", s.params.alpha, s.params.beta)
    for k, (gp, ga) in enumerate(zip(g_pass, g_auto)):
        gp, ga = float(gp), float(ga)
        assert np.isfinite(gp) and gp != 0.0
        assert abs(gp - ga) <= 1e-10 * abs(ga)
        x0 = [s.params.alpha, s.params.beta]
        fds = []
        for rel in (1e-5, 2e-5):
            h = rel * float(x0[k])
            up, dn = list(x0), list(x0)
            up[k], dn[k] = x0[k] + h, x0[k] - h
            fds.append((float(f("autodiff", *up)) - float(f("autodiff", *dn))) / (2 * h))
        assert abs(fds[0] - fds[1]) <= TOL_FD[k] * abs(gp), fds
        assert abs(fds[0] - gp) <= TOL_FD[k] * abs(gp), (k, gp, fds)
