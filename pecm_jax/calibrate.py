"""Calibrate the scheme parameters α, β, δ, θ (optionally g1, g2, ε, η) by gradient descent.

The loss
--------
For one scene the *calibration error* of the final state (at t_end) against the exact Riemann
solution is a smooth version of the normalised L1 error of :mod:`pecm_jax.metrics`, averaged over
the fields ρ, v, p, e::

    loss = mean_f  Σ_i b_i (sqrt(d_fi² + (κ s_f)²) − κ s_f) / (L s_f),   d_fi = f_i − f_exact(x_i, t_end)

over the real clouds i (not ghosts, not padding), with b_i = m_i/ρ_i the cloud length, L the
total initial length of the real clouds and s_f the field's scale max|f_exact| over the domain at
t_end (both fixed numbers per scene, so the normalisation does not move with the parameters).
κ (``smooth``, default 1e-4) rounds L1's kink at d = 0 off (|d| → sqrt(d² + κ²s²) − κs, which
is within κ of |d| per unit length): the loss is within κ of the mean normalised L1 error and is
differentiable where L1 is not. Points where the exact value is not finite (v, e inside a vacuum)
are left out, as in the metrics. The true L1 errors are reported next to it
(:func:`pecm_jax.metrics.errors_against`).

Where the clouds are: the comparison is made *at the clouds*, the exact solution sampled at each
cloud's final position x_i, and x_i is **not** stop-gradient-ed: the derivative contains the
exact profile's slope times ∂x_i/∂(parameter). The exact solution is piecewise smooth, so this
term is zero in constant states and finite in rarefaction fans; with it the gradient is the true
derivative of the loss (which is what the finite-difference check in the tests compares), while a
stop-gradient would silently drop the fan contribution. What neither choice sees is a cloud
crossing an exact discontinuity (a finite jump of the loss): the loss is piecewise smooth and
the gradient is its derivative between such crossings.

The run
-------
The loss runs :func:`pecm_jax.integrate.simulate` — one ``lax.scan`` over ``jax.checkpoint``-ed
blocks of ``block`` steps, so reverse-mode memory grows with the number of blocks — for a fixed
step count: 1.25 × the steps of a run at the initial parameters, rounded up to whole blocks (steps
past t_end are frozen no-ops). A loss whose run did not reach t_end, or stopped on a runtime
diagnostic, is reported as failed (``aux['ok']``) instead of being used.

Parameters are optimised in log space, p = exp(u) (positive, and Adam's steps are relative), one
jitted ``value_and_grad`` per scene (compiled once, reused for every optimiser step).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .exceptions import InputError
from .cache import Compiled, signature
from .integrate import Model, simulate
from .status import Code
from .metrics import FIELDS, errors_against
from .progress import bar as progress_bar
from .progress import move_to
from .scheme import Params, eos
from .scene import load_scene
from .driver import run
from .scene import build
from .driver import describe
from .io import read_json_table

__all__ = ["DEFAULT_NAMES", "OPTIONAL_NAMES", "TrainScene", "Prepared", "CalibrationResult",
           "prepare", "final_state_loss", "make_loss", "compile_value_and_grad", "program_key",
           "share_programs",
           "unstable_parameter", "log_params",
           "params_from_log", "field_scales", "with_options",
           "calibrate", "evaluate", "parse_scene", "resolve", "default_spacing",
           "save_params", "load_params"]

DEFAULT_NAMES = ("alpha", "beta", "delta", "theta")
OPTIONAL_NAMES = ("g1", "g2", "eps", "eta")
CALIBRATABLE = DEFAULT_NAMES + OPTIONAL_NAMES


@dataclasses.dataclass(frozen=True)
class TrainScene:
    """A scene to calibrate on: a shipped name (or .toml path), its spacing (``None``:
    :func:`default_spacing`, a coarse training resolution) and optionally another end time."""

    scene: str
    dx: float | None = None
    t_end: float | None = None
    method: str = "pecm"
    options: tuple = ()      # scheme Options overrides, as sorted (key, value) pairs
    preset: str | None = None  # a scheme preset (pecm_jax.presets); None: the scene's



def parse_scene(text: str) -> TrainScene:
    """``'sod'`` or ``'sod@0.005'`` (scene name or path, optional spacing in metres)."""
    if isinstance(text, TrainScene):
        return text
    name, _, dx = str(text).partition("@")
    if not name:
        raise InputError(f"empty scene name in {text!r}")
    if dx:
        try:
            dxv = float(dx)
        except ValueError:
            raise InputError(f"bad spacing in {text!r}: {dx!r} is not a number") from None
        if not (dxv > 0.0 and math.isfinite(dxv)):
            raise InputError(f"bad spacing in {text!r}: dx must be > 0")
        return TrainScene(name, dxv)
    return TrainScene(name)


def resolve(spec) -> tuple:
    """(scene, spacing, label ``'name@dx'``) of a training scene or its string."""
    spec = parse_scene(spec)
    sc = load_scene(spec.scene)
    dx = spec.dx if spec.dx is not None else default_spacing(sc)
    return sc, dx, f"{sc.name}@{dx:.4g}"


def default_spacing(scene) -> float:
    """Coarse training spacing: 2× the scene's dx (paper models: 2 mm), 4× for a scene on a
    fixed domain (Sod: 0.01, 100 clouds), so that the default CLI run fits in 15 minutes."""
    return (4.0 if scene.domain is not None else 2.0) * scene.dx


@dataclasses.dataclass
class Prepared:
    """A training scene laid out and sized: setup (with the neighbour capacity a run at the
    initial parameters needed), step count, exact solution and the fixed normalisers."""

    spec: TrainScene
    setup: object
    model: Model
    n_steps: int
    block: int
    solution: object
    scales: dict          # field -> s_f
    length: float         # L
    label: str


def field_scales(solution, extent, t, n: int = 4001) -> dict:
    """The loss normalisers s_f: the largest finite |f_exact| of ρ, v, p, e at time ``t`` on
    ``n`` points of ``extent`` (1 for a field that is zero or nowhere finite there)."""
    x = np.linspace(extent[0], extent[1], n)
    ex = solution.sample(x, t)
    out = {}
    for f in FIELDS:
        a = np.asarray(ex[f], float)
        a = a[np.isfinite(a)]
        s = float(np.max(np.abs(a))) if a.size else 0.0
        out[f] = s if s > 0.0 else 1.0
    return out


def prepare(spec: TrainScene | str, params: dict | None = None, *, block: int = 25,
            margin: float = 1.25, check: bool = True) -> Prepared:
    """Build ``spec``, run it once at ``params`` (to size the step count and the neighbour
    capacity) and fix the loss normalisers.

    Where the sizing run needed no pair beyond the window (``Result.need_max`` = 0), the
    loss's program has no extra-pair list: it compiles and runs faster in reverse mode
    (docs/calibration.md). A calibration step that needs more pairs than the capacity grows
    it and recompiles (:func:`calibrate`); no pair is dropped."""
    spec = parse_scene(spec)
    sc, dx, label = resolve(spec)
    setup = build(sc, spec.method, dx=dx, t_end=spec.t_end, params=params, check=check,
                  options=dict(spec.options) or None, preset=spec.preset)
    res = run(setup, progress=False, on_error="return")
    if not res.ok:
        raise InputError(f"calibration scene {spec.scene} (dx={dx:.4g}) does not run at the "
                         f"initial parameters: {describe(res.status)}")
    setup = res.setup      # with the neighbour capacity the run needed
    # The loss runs without the runtime diagnostics (a failed run shows as a non-finite loss or
    # t < t_end instead; a non-finite x or h and a neighbour overflow are still named), the
    # window offsets summed by one vmapped body, frozen steps skipped (``skip_done``): the same
    # values to round-off, and the reverse-mode program docs/calibration.md measures.
    model = dataclasses.replace(setup.model, check=False, pair_loop="vmapped",
                                n_extra=setup.model.n_extra if res.need_max else 0)
    n_steps = int(math.ceil(margin * res.steps / block)) * block
    real = np.asarray(setup.clouds.real)
    length = float(np.sum(np.asarray(setup.clouds.b)[real]))
    sol = setup.scene.exact()
    scales = field_scales(sol, setup.extent, setup.scene.t_end)
    return Prepared(spec=spec, setup=setup, model=model, n_steps=n_steps, block=block,
                    solution=sol, scales=scales, length=length, label=label)


def final_state_loss(clouds, mats, solution, t, scales: dict, length: float, *,
                     smooth: float = 1e-4, fields=FIELDS):
    """The smooth normalised L1 loss (module docstring) of a state ``clouds`` at time ``t``;
    returns (loss, per-field losses). Jittable and differentiable, NaN-free on masked slots."""
    valid = clouds.real
    p, _ = eos(clouds, mats)
    x_safe = jnp.where(valid, clouds.x, jnp.asarray(solution.x0, clouds.x.dtype))
    ex = solution.sample(x_safe, t)
    rho_safe = jnp.where(valid, clouds.rho, 1.0)
    b = jnp.where(valid, clouds.m / rho_safe, 0.0)
    sim = {"rho": clouds.rho, "v": clouds.v, "p": p, "e": clouds.e}
    per = {}
    for f in fields:
        fx = ex[f]
        ok = valid & jnp.isfinite(fx)
        fx_safe = jnp.where(ok, fx, 0.0)
        d = jnp.where(ok, jnp.where(ok, sim[f], 0.0) - fx_safe, 0.0)
        k = smooth * scales[f]
        term = jnp.sqrt(d * d + k * k) - k          # ≥ 0, argument ≥ k² > 0: safe sqrt
        per[f] = jnp.sum(jnp.where(ok, b * term, 0.0)) / (length * scales[f])
    loss = sum(per.values()) / len(per)
    return loss, per


def params_from_log(base: Params, logp: dict) -> Params:
    """``base`` with each parameter of ``logp`` (name → log value) set to exp(value)."""
    return dataclasses.replace(base, **{k: jnp.exp(v) for k, v in logp.items()})


def _run_loss(logp, clouds, model, base, *, solution, scales, length, n_steps, block, smooth,
              fields):
    """(loss, aux) of one run: ``simulate`` at ``base`` with the parameters of ``logp``
    (frozen steps skipped, ``skip_done``), then :func:`final_state_loss` at the model's t_end.
    ``aux``: per-field losses, final time, status code and value (for an overflow, the extra
    pairs needed), ``ok`` (reached t_end, status 0)."""
    prm = params_from_log(base, logp)
    carry = simulate(clouds, model, prm, n_steps, block, skip_done=True)
    t_end = model.t_end
    loss, per = final_state_loss(carry.clouds, model.mats, solution, t_end, scales, length,
                                 smooth=smooth, fields=fields)
    ok = (carry.status.code == 0) & (carry.t >= t_end)
    return loss, {"per_field": per, "t": carry.t, "code": carry.status.code,
                  "value": carry.status.value, "ok": ok}


def _loss_settings(prep: Prepared, smooth, fields) -> dict:
    return dict(solution=prep.solution, scales=dict(prep.scales), length=float(prep.length),
                n_steps=int(prep.n_steps), block=int(prep.block), smooth=float(smooth),
                fields=tuple(fields))


def make_loss(prep: Prepared, base: Params | None = None, *, smooth: float = 1e-4,
              fields=FIELDS):
    """``f(logp) -> (loss, aux)`` for one prepared scene, with logp a dict name → log(value)
    of the parameters being calibrated (others from ``base``, default the setup's).
    ``aux``: per-field losses, final time, status code, ``ok`` (reached t_end, status 0)."""
    base = prep.setup.params if base is None else base
    kw = _loss_settings(prep, smooth, fields)
    return lambda logp: _run_loss(logp, prep.setup.clouds, prep.model, base, **kw)


def _final_state(logp, clouds, model, base, n_steps, block):
    """The final (x, v, ρ, e, h) of ``simulate`` at ``base`` with the parameters of ``logp``
    (frozen steps skipped), and its time and status."""
    carry = simulate(clouds, model, params_from_log(base, logp), n_steps, block, skip_done=True)
    c = carry.clouds
    return (c.x, c.v, c.rho, c.e, c.h), {"t": carry.t, "code": carry.status.code,
                                         "value": carry.status.value}


def _forward(logp, clouds, model, base, *, n_steps, block):
    """The run's final state and status, and its pullback (``jax.vjp``: a pytree of the
    residuals the backward pass needs)."""
    state, pullback, aux = jax.vjp(lambda q: _final_state(q, clouds, model, base, n_steps,
                                                          block), logp, has_aux=True)
    return state, aux, pullback


def _state_loss(state, clouds, model, *, solution, scales, length, smooth, fields):
    """:func:`final_state_loss` of a final (x, v, ρ, e, h) at the model's t_end."""
    x, v, rho, e, h = state
    c = dataclasses.replace(clouds, x=x, v=v, rho=rho, e=e, h=h)
    return final_state_loss(c, model.mats, solution, model.t_end, scales, length,
                            smooth=smooth, fields=fields)


def _loss_baked(prep: Prepared, smooth, fields) -> dict:
    return dict(solution=prep.solution, scales=dict(prep.scales), length=float(prep.length),
                smooth=float(smooth), fields=tuple(fields))


def _sorted_items(kw: dict) -> tuple:
    return tuple(sorted((k, tuple(sorted(v.items())) if isinstance(v, dict) else v)
                        for k, v in kw.items()))


def program_key(prep: Prepared, logp: dict, base: Params | None = None, *,
                smooth: float = 1e-4, fields=FIELDS) -> tuple:
    """The keys under which :func:`compile_value_and_grad` keeps its programs: (run, loss).

    - The run (the scan and its pullback, shared by every scene of the same signature): the
      signature of its inputs (:func:`pecm_jax.cache.signature` of log-parameters, clouds,
      model and base parameters: every static field of the model, its options and scheme,
      every shape and dtype) and the step count and block it bakes in.
    - The loss of the final state (one per scene): the signature of the clouds and model and
      every value it bakes in (exact solution, normalisers, smoothing, fields)."""
    base = prep.setup.params if base is None else base
    clouds, model = prep.setup.clouds, prep.model
    run_key = signature((logp, clouds, model, base), "run", int(prep.n_steps), int(prep.block))
    loss_key = signature((clouds, model), "loss",
                         _sorted_items(_loss_baked(prep, smooth, fields)))
    return run_key, loss_key


def compile_value_and_grad(prep: Prepared, logp: dict, *, smooth: float = 1e-4, fields=FIELDS):
    """``vg(logp) -> ((loss, aux), grad)``: the value and gradient of :func:`make_loss` at the
    shapes of ``logp``, from three compiled programs kept by :func:`program_key` and called
    with new parameter values every optimiser step: the run with its pullback (``jax.vjp``,
    shared by the scenes of one signature and step count: :func:`calibrate` gives scenes of
    one layout one capacity and step count), the loss of the final state and its gradient
    (one per scene: it bakes in the scene's exact solution), and the pullback of that
    gradient. ``aux``: per-field losses, final time, status code and value (an overflow's
    pairs needed), ``ok`` (reached t_end, status 0)."""
    base = prep.setup.params
    clouds, model = prep.setup.clouds, prep.model
    run_key, loss_key = program_key(prep, logp, base, smooth=smooth, fields=fields)
    n_steps, block = int(prep.n_steps), int(prep.block)
    fwd = PROGRAMS.get(run_key, lambda: jax.jit(functools.partial(
        _forward, n_steps=n_steps, block=block)).lower(logp, clouds, model, base).compile())[0]
    state_shape = tuple(jax.ShapeDtypeStruct(clouds.x.shape, clouds.x.dtype) for _ in range(5))
    kw = _loss_baked(prep, smooth, fields)
    loss = PROGRAMS.get(loss_key, lambda: jax.jit(jax.value_and_grad(functools.partial(
        _state_loss, **kw), has_aux=True)).lower(state_shape, clouds, model).compile())[0]

    # the pullback's program, lowered on the abstract outputs of the run's (the same tree: the
    # run's program hands back its pullback in that structure)
    _, _, pb_shape = fwd.out_info
    bwd = PROGRAMS.get(run_key + ("pullback",), lambda: jax.jit(
        lambda pb, c: pb(c)[0]).lower(pb_shape, state_shape).compile())[0]

    def vg(lp):
        state, aux, pullback = fwd(lp, clouds, model, base)
        (val, per), ct = loss(state, clouds, model)
        grad = bwd(pullback, ct)
        ok = (aux["code"] == 0) & (aux["t"] >= model.t_end)
        return (val, {"per_field": per, **aux, "ok": ok}), grad

    return vg


def share_programs(preps) -> None:
    """Give the prepared scenes of one layout (the same shapes, options and scheme: only their
    states, materials' values and exact solutions differ) one neighbour capacity (the largest)
    and one step count (the largest), so that they share the run's compiled program
    (:func:`compile_value_and_grad`). A scene's frozen steps past its t_end are skipped, and
    its capacity is room, not work: its loss and gradient are unchanged."""
    groups: dict = {}
    for p in preps:
        layout = dataclasses.replace(p.model, n_extra=0)
        key = signature((p.setup.clouds, layout, p.setup.params), int(p.block))
        groups.setdefault(key, []).append(p)
    for group in groups.values():
        n_extra = max(p.model.n_extra for p in group)
        n_steps = max(p.n_steps for p in group)
        for p in group:
            p.model = dataclasses.replace(p.model, n_extra=n_extra)
            p.n_steps = n_steps


# compiled value_and_grad programs by program_key: reused by every calibrate() call in this
# process
PROGRAMS = Compiled()


def _with_params(prep: Prepared, logp: dict):
    """``prep``'s setup (with the capacity its loss runs with, diagnostics on) at the
    parameters of ``logp``."""
    prm = params_from_log(prep.setup.params, logp)
    model = dataclasses.replace(prep.setup.model, n_extra=prep.model.n_extra)
    return dataclasses.replace(prep.setup, params=prm, model=model)


def unstable_parameter(prep: Prepared, good: dict, bad: dict) -> dict:
    """Which parameter took ``prep``'s run out of its stable range between the accepted values
    ``good`` and the failed ``bad`` (name → value): the forward run (the driver, runtime
    diagnostics on) at ``bad``, then, parameter by parameter in order of their relative
    change, at ``good`` with that one parameter alone moved to its ``bad`` value, until one
    fails alone. Returns ``{'scene', 'status', 'parameter'}`` (``parameter`` None when no
    single one fails alone: the combination)."""
    def status(vals):
        logp = {k: jnp.log(jnp.asarray(v, prep.setup.dtype)) for k, v in vals.items()}
        return run(_with_params(prep, logp), progress=False, on_error="return", allocate=False,
                   max_reallocations=2)

    res = status(bad)
    out = {"scene": prep.label, "status": describe(res.status), "parameter": None}
    if res.ok:
        return out
    order = sorted(bad, key=lambda k: -abs(math.log(bad[k] / good[k])))
    for k in order:
        if bad[k] != good[k] and not status({**good, k: bad[k]}).ok:
            out["parameter"] = f"{k} {good[k]:.6g} -> {bad[k]:.6g}"
            break
    return out


def log_params(params, names=DEFAULT_NAMES) -> dict:
    """{name: log(value)} from a :class:`~pecm_jax.scheme.Params` or a dict."""
    get = (lambda k: params[k]) if isinstance(params, dict) else (lambda k: getattr(params, k))
    return {k: jnp.log(jnp.asarray(float(get(k)), jnp.float64)) for k in names}


@dataclasses.dataclass
class CalibrationResult:
    """What :func:`calibrate` returns. ``params``: the calibrated values (the best step's);
    ``history``: one dict per optimiser step (loss, per-scene losses, parameters, gradient, lr)."""

    params: dict
    initial_params: dict
    initial_loss: float
    best_loss: float
    best_step: int
    history: list
    scenes: list
    stop_reason: str
    wall_time: float
    compile_time: float
    settings: dict

    @property
    def reduction(self) -> float:
        """Relative reduction of the training loss, 1 − best/initial."""
        return 1.0 - self.best_loss / self.initial_loss

    def to_dict(self) -> dict:
        opts = dict(self.settings.get("options") or {})
        return {"params": dict(self.params), "options": opts,
                "calibration": {"initial_params": self.initial_params,
                                "initial_loss": self.initial_loss, "best_loss": self.best_loss,
                                "reduction": self.reduction, "best_step": self.best_step,
                                "scenes": self.scenes, "stop_reason": self.stop_reason,
                                "wall_time": self.wall_time, "compile_time": self.compile_time,
                                "settings": self.settings, "history": self.history}}

    def save(self, path) -> Path:
        return save_params(path, self)


def save_params(path, result: CalibrationResult) -> Path:
    """Write ``{"params": {...}, "calibration": {...}}``; ``pecm-jax run/paper --params`` read
    the ``params`` table (only the calibrated parameters: the rest stay the scene's)."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result.to_dict(), indent=1, default=float) + "\n")
    return path


def load_params(path) -> dict:
    """The parameter table of a file written by :func:`save_params` (or a flat table), checked
    key by key (:func:`pecm_jax.io.read_json_table`)."""
    return read_json_table(Path(path), "params") or {}


def calibrate(scenes, *, steps: int = 40, lr: float = 0.1, names=DEFAULT_NAMES,
              init: dict | None = None, smooth: float = 1e-4, block: int = 25,
              patience: int = 8, rtol: float = 1e-3, optimizer=None, progress: bool | None = None,
              max_failures: int = 5, options: dict | None = None,
              preset: str | None = None) -> CalibrationResult:
    """Calibrate ``names`` on several scenes at once with an optax optimiser (Adam by default).

    - ``scenes``: :class:`TrainScene` s or strings ``'name'`` / ``'name@dx'`` (see
      :func:`parse_scene`; default spacing :func:`default_spacing`).
    - The objective is the mean over scenes of :func:`final_state_loss`. Parameters are
      optimised as u = log p (kept positive); ``init`` overrides the starting values (default:
      the scenes' own, Table III for the paper models).
    - ``steps``: at most this many optimiser steps; early stop when the best loss has not
      improved by a relative ``rtol`` for ``patience`` steps.
    - A scene whose run needs more steps than allotted (the parameters changed the time
      steps) gets 1.5× as many, and one whose pairs outgrow its neighbour capacity the
      capacity they need (one recompile each; no pair is dropped). A step whose run fails
      (non-finite, or stopped) is undone and the learning rate halved (at most
      ``max_failures`` times); the history records, for each failed step, the scene, its
      status and the parameter whose change alone takes the run out of its stable range
      (:func:`unstable_parameter`).
    - ``optimizer``: an ``optax.GradientTransformation`` replacing Adam(``lr``).
    - ``options``: scheme :class:`~pecm_jax.scheme.Options` overrides for every scene (e.g.
      ``{'kernel_h': 'h_ij'}``); saved with the result (``pecm-jax run --options FILE`` reads
      them back).
    - ``preset``: a scheme preset for every scene (:mod:`pecm_jax.presets`, e.g.
      ``'accurate'``); its parameters are the starting point unless ``init`` gives others.
    - ``progress``: a bar of the optimiser steps showing the loss, the parameters and the time
      per step (:func:`pecm_jax.progress.bar`: on a terminal, never with ``False``).

    Returns a :class:`CalibrationResult` with the best parameters seen and the history.
    """
    names = tuple(names)
    bad = [n for n in names if n not in CALIBRATABLE]
    if bad:
        raise InputError(f"cannot calibrate {bad}; choose from {CALIBRATABLE} (tau is not "
                         "calibrated)")
    if not names:
        raise InputError("no parameters to calibrate")
    if steps < 0:
        raise InputError(f"steps must be >= 0, got {steps}")
    specs = [with_options(parse_scene(s), options, preset) for s in scenes]
    if not specs:
        raise InputError("give at least one scene to calibrate on")
    init = dict(init or {})
    for k, v in init.items():
        if k in names and not (float(v) > 0.0):
            raise InputError(f"initial {k} must be > 0 for the log parametrisation, got {v}")

    wall0 = time.perf_counter()
    preps = [prepare(s, init, block=block) for s in specs]
    share_programs(preps)
    base0 = preps[0].setup.params
    for k in names:
        v = float(getattr(base0, k))
        if not v > 0.0:
            raise InputError(f"{k} = {v} cannot be calibrated in log space (must be > 0)")
    logp = log_params(base0, names)
    tc = time.perf_counter()
    compiled = [compile_value_and_grad(p, logp, smooth=smooth) for p in preps]
    compile_time = time.perf_counter() - tc

    def evaluate_all(lp, regrow=3):
        """Mean loss and gradient over the scenes, and the labels of the scenes whose run
        failed. A scene whose run needed more steps than allotted (finite, but t < t_end) gets
        1.5× the steps, and one that needed more neighbour pairs than its capacity the
        capacity they need (:meth:`~pecm_jax.integrate.Model.reallocated`); each is one
        recompile, and the scene is redone."""
        tot, grads, per, failed = 0.0, None, {}, []
        for i, prep in enumerate(preps):
            for _ in range(regrow + 1):
                (val, aux), g = compiled[i](lp)
                v = float(val)
                finite = math.isfinite(v) and all(math.isfinite(float(x)) for x in g.values())
                code = int(aux["code"])
                if code == Code.OVERFLOW:
                    # more pairs than the capacity: grow it if the run at these parameters is
                    # sound (the driver, diagnostics on, reallocating as it goes), else it is
                    # a failed run (an unstable one scatters its clouds)
                    fwd = run(_with_params(prep, lp), progress=False, on_error="return",
                              allocate=False, max_reallocations=4)
                    if not fwd.ok:
                        break
                    prep.model = dataclasses.replace(prep.model, n_extra=fwd.n_extra)
                elif finite and code == 0 and float(aux["t"]) < float(prep.model.t_end):
                    prep.n_steps = int(math.ceil(1.5 * prep.n_steps / prep.block)) * prep.block
                else:
                    break
                compiled[i] = compile_value_and_grad(prep, lp, smooth=smooth)
            per[prep.label] = v
            if not (bool(aux["ok"]) and finite):
                failed.append(i)
            tot += v / len(preps)
            g = {k: x / len(preps) for k, x in g.items()}
            grads = g if grads is None else {k: grads[k] + g[k] for k in g}
        return tot, grads, per, failed

    opt = optimizer if optimizer is not None else optax.inject_hyperparams(optax.adam)(
        learning_rate=lr)
    state = opt.init(logp)
    history = []
    bar = progress_bar(steps, "calibrate", progress, unit="step")
    loss, grads, per, failed = evaluate_all(logp)
    if failed:
        raise InputError(f"the loss is not defined at the initial parameters ({per})")
    cur = lambda lp: {k: float(jnp.exp(v)) for k, v in lp.items()}
    initial_loss = loss
    best = (loss, 0, cur(logp))
    since_best, failures, reason = 0, 0, f"reached {steps} steps"
    cur_lr = lr

    def record(k, loss, per, lp, grads, accepted, failure=None):
        history.append({"step": k, "loss": loss, "scenes": per, "params": cur(lp),
                        "grad": {n: float(g) for n, g in grads.items()} if grads else {},
                        "lr": cur_lr, "accepted": accepted, "failure": failure,
                        "time": time.perf_counter() - wall0})

    record(0, loss, per, logp, grads, True)
    move_to(bar, 0, loss=loss, **cur(logp))
    k = 0
    while k < steps:
        updates, new_state = opt.update(grads, state, logp)
        new_lp = optax.apply_updates(logp, updates)
        n_loss, n_grads, n_per, n_failed = evaluate_all(new_lp)
        if n_failed:
            failures += 1
            why = [unstable_parameter(preps[i], cur(logp), cur(new_lp)) for i in n_failed]
            text = "; ".join(f"{w['scene']}: {w['status']}" + (
                f" (out of its stable range by {w['parameter']})" if w["parameter"] else
                " (no single parameter alone: their combination)") for w in why)
            record(k + 1, n_loss, n_per, new_lp, None, False, failure=text)
            if failures > max_failures or optimizer is not None:
                reason = f"a run failed at {cur(new_lp)} ({failures} failures)"
                break
            cur_lr *= 0.5
            state.hyperparams["learning_rate"] = jnp.asarray(cur_lr)
            continue
        k += 1
        logp, state, loss, grads, per = new_lp, new_state, n_loss, n_grads, n_per
        record(k, loss, per, logp, grads, True)
        move_to(bar, k, loss=loss, **cur(logp))
        if loss < best[0] * (1.0 - rtol):
            since_best = 0
        else:
            since_best += 1
        if loss < best[0]:
            best = (loss, k, cur(logp))
        if since_best >= patience:
            reason = f"early stop: no relative improvement > {rtol:g} in {patience} steps"
            break
    bar.close()
    init_params = {n: float(getattr(base0, n)) for n in names}
    return CalibrationResult(
        params=best[2], initial_params=init_params, initial_loss=initial_loss,
        best_loss=best[0], best_step=best[1], history=history,
        scenes=[{"label": p.label, "scene": p.spec.scene, "dx": float(p.setup.scene.dx),
                 "n_clouds": p.setup.n_real, "n_steps": p.n_steps} for p in preps],
        stop_reason=reason, wall_time=time.perf_counter() - wall0, compile_time=compile_time,
        settings={"lr": lr, "smooth": smooth, "block": block, "patience": patience,
                  "rtol": rtol, "names": list(names), "max_steps": steps,
                  "options": dict(options or {}), "preset": preset})


def with_options(spec: TrainScene, options: dict | None, preset: str | None = None
                  ) -> TrainScene:
    """``spec`` with the scheme ``options`` merged over its own (and ``preset``, if given)."""
    if preset is not None:
        spec = dataclasses.replace(spec, preset=preset)
    if not options:
        return spec
    return dataclasses.replace(spec, options=tuple(sorted({**dict(spec.options),
                                                            **options}.items())))


def evaluate(scenes, params: dict | None = None, *, smooth: float = 1e-4,
             progress: bool = False, keep_results: bool = False,
             options: dict | None = None, preset: str | None = None) -> list[dict]:
    """Run each scene (plain driver, no gradient) at ``params`` and return one row per scene:
    the smooth loss (as in training), the normalised L1 error per field (all clouds), ρ's
    unnormalised L1 (Σ b_i |ρ_i − ρ_exact|) and the status (and the
    :class:`~pecm_jax.driver.Result` under ``'result'`` with ``keep_results``)."""
    rows = []
    for s in scenes:
        spec = with_options(parse_scene(s), options, preset)
        sc, dx, label = resolve(spec)
        setup = build(sc, spec.method, dx=dx, t_end=spec.t_end, params=params,
                      options=dict(spec.options) or None, preset=spec.preset)
        length = float(np.sum(np.asarray(setup.clouds.b)[np.asarray(setup.clouds.real)]))
        res = run(setup, progress=progress, on_error="return")
        sol = setup.scene.exact()
        scales = field_scales(sol, setup.extent, setup.scene.t_end)
        t = jnp.asarray(res.t, setup.dtype)
        loss, per = final_state_loss(res.clouds, setup.model.mats, sol, t, scales, length,
                                     smooth=smooth)
        c = res.clouds
        p, _ = eos(c, setup.model.mats)
        err = errors_against(sol, t, c.x, c.rho, c.v, p, c.e, c.b, c.district, c.real)
        rows.append({"scene": label, "dx": dx, "n_clouds": setup.n_real,
                     "loss": float(loss), "ok": res.ok, "status": describe(res.status),
                     "L1_norm": {f: float(err[f]["all"]["L1_norm"]) for f in FIELDS},
                     "L1_norm_mean": float(np.mean([float(err[f]["all"]["L1_norm"])
                                                    for f in FIELDS])),
                     "rho_L1": float(err["rho"]["all"]["L1"])})
        if keep_results:
            rows[-1]["result"] = res
    return rows
