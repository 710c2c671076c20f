"""No compiled program is served stale: every key under which one is kept changes with every
static field of the model (its options, scheme flags, capacity, loops, stages, checks) and with
every value the program bakes in; a changed field compiles a program of its own; and no test
changes a class for the process (a scheme variant is an instance)."""
import ast
import dataclasses
from pathlib import Path

import jax.numpy as jnp
import pytest

import pecm_jax as pj
from pecm_jax import calibrate as C
from pecm_jax import driver
from pecm_jax.integrate import init_carry

ROOT = Path(__file__).resolve().parents[1]
SMALL = "model1@6e-3"


@pytest.fixture(scope="module")
def prep():
    return C.prepare(SMALL)


def static_variants(model):
    """One changed copy of ``model`` per static field: every field of the model marked static
    (options, scheme, capacity, loops, stages, check, batch axis), an option and a scheme flag
    among them."""
    opts = dataclasses.replace(model.opts, heat_gate_tol=2 * model.opts.heat_gate_tol)
    changes = {
        "opts": dict(opts=opts),
        "scheme": dict(scheme=dataclasses.replace(model.scheme, self_pair=not model.scheme.self_pair)),
        "k_half": dict(k_half=model.k_half + 1),
        "n_extra": dict(n_extra=model.n_extra + 64),
        "check": dict(check=not model.check),
        "unroll_stages": dict(unroll_stages=not model.unroll_stages),
        "pair_loop": dict(pair_loop="unrolled" if model.pair_loop != "unrolled" else "vmapped"),
        "pair_adjoint": dict(pair_adjoint="pass" if model.pair_adjoint != "pass" else "autodiff"),
        "batch_axis": dict(batch_axis="members"),
    }
    static = {f.name for f in dataclasses.fields(model) if f.metadata.get("static")}
    assert static == set(changes), "a static field of Model without a variant here"
    return {k: dataclasses.replace(model, **kw) for k, kw in changes.items()}


def _old_calibration_key(prep, logp):
    """The calibration key before this test (commit 9f1f289): it left out the model's static
    fields (pair_loop, unroll_stages, pair_adjoint, k_half, ...) and the values baked in."""
    return (prep.label, prep.spec, prep.n_steps, prep.block, prep.model.capacity, 1e-4,
            ("rho", "v", "p", "e"), tuple(sorted(logp)),
            tuple(sorted(prep.setup.params.to_dict().items())), prep.setup.clouds.n)


def baked_variants(prep):
    """One changed copy of ``prep`` per value the calibration program bakes in."""
    other = pj.load_scene("model2").exact()
    return {
        "solution": dataclasses.replace(prep, solution=other),
        "scales": dataclasses.replace(prep, scales={**prep.scales, "rho": 2 * prep.scales["rho"]}),
        "length": dataclasses.replace(prep, length=2 * prep.length),
        "n_steps": dataclasses.replace(prep, n_steps=prep.n_steps + prep.block),
        "block": dataclasses.replace(prep, block=prep.block + 5),
    }


def test_the_calibration_key_changes_with_every_static_field_and_baked_value(prep):
    logp = C.log_params(prep.setup.params)
    key = C.program_key(prep, logp)
    assert C.program_key(prep, logp) == key                   # deterministic
    old, stale = _old_calibration_key(prep, logp), []
    for name, model in static_variants(prep.model).items():
        var = dataclasses.replace(prep, model=model)
        assert C.program_key(var, logp) != key, name
        stale += [name] if _old_calibration_key(var, logp) == old else []
    for name, var in baked_variants(prep).items():
        assert C.program_key(var, logp) != key, name
    assert C.program_key(prep, logp, smooth=2e-4) != key
    assert C.program_key(prep, logp, fields=("rho", "v")) != key
    assert C.program_key(prep, {**logp, "eta": logp["alpha"]}) != key
    # the key before this change served a stale program for these
    assert {"scheme", "check", "unroll_stages", "pair_loop", "pair_adjoint"} <= set(stale)


@pytest.mark.slow
def test_a_changed_static_field_compiles_a_program_of_its_own(prep):
    """The programs are compiled once per key (a second call compiles nothing) and anew for a
    changed field (the pair loop), with the same loss and gradient."""
    logp = C.log_params(prep.setup.params)
    C.compile_value_and_grad(prep, logp)
    n = C.PROGRAMS.misses
    C.compile_value_and_grad(prep, logp)
    assert C.PROGRAMS.misses == n
    unrolled = dataclasses.replace(prep, model=dataclasses.replace(prep.model,
                                                                   pair_loop="unrolled"))
    (a, _), ga = C.compile_value_and_grad(prep, logp)(logp)
    (b, _), gb = C.compile_value_and_grad(unrolled, logp)(logp)
    assert C.PROGRAMS.misses == n + 3          # its run, the run's pullback and its loss
    assert float(a) == pytest.approx(float(b), rel=1e-12)     # the same loss, another program
    for k in ga:
        assert float(ga[k]) == pytest.approx(float(gb[k]), rel=1e-9), k


def test_the_driver_key_changes_with_every_static_field():
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    carry = init_carry(s.clouds)
    key = lambda m: driver.chunk_key(driver.advance_chunk, carry, m, s.params, n_blocks=10,
                                     block=50, save=False)
    ref = key(s.model)
    for name, model in static_variants(s.model).items():
        assert key(model) != ref, name
    assert key(dataclasses.replace(s.model, t_end=jnp.asarray(1.0, s.dtype))) == ref  # an array
    assert driver.chunk_key(driver.advance_chunk, carry, s.model, s.params, n_blocks=20,
                            block=50, save=False) != ref


def test_a_scheme_variant_runs_its_own_program_through_the_driver():
    """A scheme flag changed on an instance (not the class) reaches the trace: the accurate
    preset without its mirrored pass (rate_symmetry = 0) compiles a chunk of its own and gives
    the same state to round-off; the class keeps its flag."""
    from pecm_jax.gpecm import GodunovPECM
    s = pj.build(pj.load_scene("sod"), "pecm", dx=1 / 50, preset="accurate")
    a = pj.run(s, progress=False)
    n = driver.PROGRAMS.misses
    var = dataclasses.replace(s, model=dataclasses.replace(
        s.model, scheme=dataclasses.replace(s.model.scheme, rate_symmetry=0)))
    b = pj.run(var, progress=False)
    assert driver.PROGRAMS.misses == n + 1 and b.compile_time > 0
    assert GodunovPECM().rate_symmetry == -1 and s.model.scheme.rate_symmetry == -1
    assert b.steps == a.steps
    for k in ("x", "v", "rho", "e"):
        x, y = getattr(a.clouds, k), getattr(b.clouds, k)
        assert float(jnp.max(jnp.abs(x - y))) <= 1e-12 * float(jnp.max(jnp.abs(y))), k


def test_a_scheme_for_other_options_is_replaced_and_flags_are_checked():
    s = pj.build(pj.load_scene("model1"), "pecm", dx=4e-3)
    rk = pj.build(pj.load_scene("model1"), "rkpm", dx=4e-3)
    # another method's options: the model takes that method's scheme
    m = dataclasses.replace(s.model, opts=rk.model.opts)
    assert type(m.scheme) is type(rk.model.scheme)
    with pytest.raises(ValueError, match="rate_symmetry"):
        dataclasses.replace(s.model.scheme, rate_symmetry=2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.model.scheme.self_pair = False


def _class_mutations(tree):
    """``Name.attr = ...`` (or ``+=``) where Name is capitalised: a class changed in place."""
    out = []
    for node in ast.walk(tree):
        targets = node.targets if isinstance(node, ast.Assign) else (
            [node.target] if isinstance(node, ast.AugAssign) else [])
        for t in targets:
            if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) \
                    and t.value.id[:1].isupper():
                out.append((node.lineno, ast.unparse(t)))
    return out


def test_no_test_changes_a_class_for_the_process():
    assert _class_mutations(ast.parse("GodunovPECM.rate_symmetry = 0\nx.y = 1\n")) == [
        (1, "GodunovPECM.rate_symmetry")]
    found = [f"{p.name}:{ln}: {t}" for p in sorted((ROOT / "tests").glob("*.py"))
             for ln, t in _class_mutations(ast.parse(p.read_text()))]
    assert found == []
