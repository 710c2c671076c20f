"""The pair engine: finite gradients at the edges of the parameter ranges, the unrolled and
vmapped pair loops, and the extra-pair list against a wide window."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj


@pytest.fixture(scope="module")
def model1():
    return pj.build(pj.load_scene("model1"), "pecm", dx=4e-3, check=False)


def _state_loss(prm, clouds, model):
    """A smooth function of the state after 20 steps."""
    c = pj.simulate(clouds, model, prm, n_steps=20, block=10).clouds
    return jnp.sum(jnp.where(c.real, (c.rho / 1800.0 - 1.0) ** 2 + (c.e / 1e5) ** 2, 0.0))


_LOSS = jax.jit(_state_loss)
_GRAD = jax.jit(jax.grad(_state_loss))      # one program for every parameter set


@pytest.mark.slow
@pytest.mark.parametrize("edge", [{"theta": 0.0}, {"eps": 0.0}, {"eta": 0.0},
                                  {"alpha": 0.0, "beta": 0.0}])
def test_gradient_is_finite_at_the_edges_of_the_parameter_ranges(model1, edge):
    """The factors are masked on padded and absent pairs (double where): d/dδ is finite at
    θ = 0 and ε = 0 (the window engine gave NaN there: its factors were evaluated unmasked on
    the edge-padded partner columns, where r = 0) and agrees with central differences."""
    prm = pj.Params.make(**edge)
    args = (model1.clouds, model1.model)
    g = float(_GRAD(prm, *args).delta)
    h = 1e-4
    shift = lambda d: dataclasses.replace(prm, delta=prm.delta + d)
    fd = (float(_LOSS(shift(h), *args)) - float(_LOSS(shift(-h), *args))) / (2 * h)
    assert np.isfinite(g) and g != 0.0
    assert abs(g - fd) <= 1e-6 * abs(fd), (g, fd)


@pytest.mark.slow
def test_vmapped_pair_loop_equals_unrolled(model1):
    prm = model1.params
    vm = dataclasses.replace(model1.model, pair_loop="vmapped")
    a = pj.simulate(model1.clouds, model1.model, prm, n_steps=40, block=20).clouds
    b = pj.simulate(model1.clouds, vm, prm, n_steps=40, block=20).clouds
    for k in ("x", "v", "rho", "e"):
        x, y = np.asarray(getattr(a, k)), np.asarray(getattr(b, k))
        assert np.max(np.abs(x - y)) <= 1e-13 * np.max(np.abs(x)), k
    with pytest.raises(ValueError, match="pair_loop"):
        dataclasses.replace(model1.model, pair_loop="sideways")


@pytest.mark.slow
@pytest.mark.parametrize("name,method,dx,k_wide", [("sod", "pecm", 1 / 180, 24),
                                                   ("model3", "rkpm", 4e-3, 32)])
def test_extra_pairs_equal_a_wide_window(name, method, dx, k_wide):
    """Sod's light clouds next to the contact see many heavy ones, and RKPM's smoothing
    lengths grow on Model 3: the hybrid (window 3 + the extra list) equals a window wide
    enough for every pair with no extra list."""
    s = pj.build(pj.load_scene(name), method, dx=dx, check=False)
    hyb = dataclasses.replace(s.model, n_extra=1024)
    wide = dataclasses.replace(s.model, k_half=k_wide, n_extra=0)
    a = pj.simulate(s.clouds, hyb, s.params, n_steps=100, block=50)
    b = pj.simulate(s.clouds, wide, s.params, n_steps=100, block=50)
    assert int(a.status.code) == int(b.status.code) == 0 and int(a.step) == 100
    pairs = pj.find_pairs(a.clouds.x, a.clouds.h, a.clouds.active, hyb.capacity)
    assert int(pairs.need) > 0                       # the extra list is in use
    for k in ("x", "v", "rho", "e", "h"):
        x, y = np.asarray(getattr(a.clouds, k)), np.asarray(getattr(b.clouds, k))
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y)), k


@pytest.mark.parametrize("preset,options", [
    pytest.param(None, {"reconstruct": "van_leer"}, marks=pytest.mark.slow),
    ("accurate", {})])
def test_float32_rate_gradients_are_finite_at_the_parameter_edges(preset, options):
    """Reverse mode through one rate evaluation of a Sod state in float32 is finite for the
    fields and every parameter, at Table III / the preset's values and at the edges θ = 0,
    ε = 0, η = 0, α = β = 0, δ = 0, g1 = g2 = 0. (The van Leer limiter's φ = 4ab/(a+b)² left
    0/0 in this gradient in float32, where small slopes flush to zero.)"""
    from pecm_jax.engine import rates
    s = pj.build(pj.load_scene("sod"), "pecm", dx=1 / 90, check=False, preset=preset,
                 options=options)
    c64 = pj.simulate(s.clouds, s.model, s.params, n_steps=60, block=30).clouds
    f32 = lambda t: jax.tree_util.tree_map(
        lambda a: a.astype(jnp.float32) if jnp.issubdtype(jnp.asarray(a).dtype, jnp.floating)
        else a, t)
    c, mats = f32(c64), f32(s.model.mats)
    pairs = pj.find_pairs(c.x, c.h, c.active, s.model.capacity, 2.0, s.model.opts.kernel_h)

    @jax.jit
    def grads(prm):
        def f(x, v, rho, e, prm):
            r = rates(dataclasses.replace(c, x=x, v=v, rho=rho, e=e), pairs, mats, prm,
                      s.model.opts)
            return jnp.sum(jnp.where(c.real, jnp.tanh(r.v) + jnp.tanh(r.e), 0.0))
        return jax.grad(f, argnums=(0, 1, 2, 3, 4))(c.x, c.v, c.rho, c.e, prm)

    for edge in ({}, {"theta": 0.0}, {"eps": 0.0}, {"eta": 0.0}, {"alpha": 0.0, "beta": 0.0},
                 {"delta": 0.0}, {"g1": 0.0, "g2": 0.0}):
        prm = dataclasses.replace(s.params, **{k: jnp.asarray(v) for k, v in edge.items()})
        leaves = jax.tree_util.tree_leaves(grads(prm.astype(jnp.float32)))
        assert all(bool(jnp.all(jnp.isfinite(g))) for g in leaves), edge
        assert any(float(jnp.max(jnp.abs(g))) > 0 for g in leaves[:4]), edge


@pytest.fixture(scope="module")
def sod_accurate():
    """A Sod state of the accurate preset after 60 steps (shock, contact and fan formed), its
    pairs, and the preset's rates evaluated with each pair once (the default) and with the
    full window (a variant of the scheme with ``rate_symmetry = 0``, as if its terms had no
    symmetry: a scheme instance of its own, handed to the engine, never a class edited)."""
    from pecm_jax.engine import rates
    s = pj.build(pj.load_scene("sod"), "pecm", dx=1 / 180, check=False, preset="accurate")
    c = pj.simulate(s.clouds, s.model, s.params, n_steps=60, block=30).clouds
    pairs = pj.find_pairs(c.x, c.h, c.active, s.model.capacity, 2.0, s.model.opts.kernel_h)
    assert s.model.scheme.rate_symmetry == -1
    out = {}
    f = jax.jit(lambda c, p, loop, scheme: rates(c, p, s.model.mats, s.params, s.model.opts,
                                                 loop=loop, scheme=scheme),
                static_argnums=(2, 3))
    for loop in ("unrolled", "vmapped"):
        for sym in (-1, 0):
            out[loop, sym] = f(c, pairs, loop,
                               dataclasses.replace(s.model.scheme, rate_symmetry=sym))
    return c, pairs, out


@pytest.mark.slow
def test_mirrored_rate_pass_equals_the_full_window(sod_accurate):
    """The accurate preset's rate pass evaluates each window pair once and hands the partner
    the negated terms (``Frame._mirrored``), and each face once: its rates equal the full
    window's, in both pair loops, to round-off; and Σ m dv/dt and Σ m dE/dt, which the full
    window conserves only to round-off, stay at round-off."""
    c, _, out = sod_accurate
    real = np.asarray(c.real)
    m = np.asarray(c.m)
    for loop in ("unrolled", "vmapped"):
        a, b = out[loop, -1], out[loop, 0]
        for k in ("v", "E", "V", "rho"):
            x, y = np.asarray(getattr(a, k))[real], np.asarray(getattr(b, k))[real]
            assert np.max(np.abs(x - y)) <= 1e-13 * np.max(np.abs(y)), (loop, k)
        for k in ("v", "E"):      # over the real and ghost clouds: the walls' forces too
            q = m * np.asarray(getattr(a, k))
            assert abs(float(np.sum(q))) <= 1e-13 * float(np.sum(np.abs(q))), (loop, k)


@pytest.mark.slow
def test_a_mirrored_pass_needs_the_terms_symmetry_and_a_symmetric_window(sod_accurate):
    """Frame.pass_ with ``mirror``: a symmetric term (|r|) mirrored with +1 equals its full
    window, with −1 it does not (the mirror is not a no-op); an antisymmetric term (r)
    mirrored with −1 equals its full window; a one-sided window or a mirror other than ±1 is
    refused."""
    from pecm_jax.engine import Frame
    c, pairs, _ = sod_accurate
    x = pairs.to_sorted(c.x)[0]
    fr = Frame(pairs, {"x": x}, "unrolled")
    offs = [o for o in pairs.offsets if o != 0]
    sym = lambda I, J, M: (jnp.where(M, jnp.abs(I["x"] - J["x"]), 0.0),)
    anti = lambda I, J, M: (jnp.where(M, I["x"] - J["x"], 0.0),)
    full_s, full_a = fr.window(sym, offs)[0], fr.window(anti, offs)[0]
    np.testing.assert_allclose(fr._mirrored(sym, offs, 1)[0], full_s, rtol=1e-14, atol=0)
    np.testing.assert_allclose(fr._mirrored(anti, offs, -1)[0], full_a, rtol=0,
                               atol=1e-15 * float(jnp.max(jnp.abs(x))))
    assert float(jnp.max(jnp.abs(fr._mirrored(sym, offs, -1)[0] - full_s))) > 1e-3
    with pytest.raises(ValueError, match="symmetric window"):
        fr.pass_(anti, [1, 2], mirror=-1)
    with pytest.raises(ValueError, match="mirror must be"):
        fr.pass_(anti, offs, mirror=2)


def test_rates_refuses_an_overflowed_pair_set():
    """pj.rates over pairs that did not fit their capacity: outside jit an error with the
    count needed, inside jit a runtime error naming the capacity; never truncated sums."""
    from pecm_jax.neighbours import Capacity
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    c = s.clouds
    small = pj.find_pairs(c.x, c.h, c.active, Capacity(1, 0))
    need = int(small.need)
    assert bool(small.overflow) and need > 0
    with pytest.raises(ValueError, match=f"needs {need} extra pairs"):
        pj.rates(c, small, s.model.mats, s.params, s.model.opts)
    f = jax.jit(lambda c, p: pj.rates(c, p, s.model.mats, s.params, s.model.opts).v)
    with pytest.raises(RuntimeError, match="overflowed their capacity"):   # JAX's runtime error
        jax.block_until_ready(f(c, small))
    ok = pj.find_pairs(c.x, c.h, c.active, Capacity(1, 2 * need))
    assert not bool(ok.overflow)
    assert np.all(np.isfinite(np.asarray(f(c, ok))))          # with room: no error
