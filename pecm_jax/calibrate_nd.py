"""Calibrate scheme parameters by gradient through a d-dimensional run.

The d-dimensional counterpart of :mod:`pecm_jax.calibrate`, for the scenes of
:mod:`pecm_jax.scene_nd` whose exact solution is written in ``jax.numpy`` (so that the loss
differentiates through it as well as through the run):

- ``noh`` (:func:`pecm_jax.exact.noh.noh`): the fields as functions of r = |x| over r < r_max
  (the scene's, default 0.5), the velocity as its radial component v · x̂;
- ``riemann`` (:func:`pecm_jax.verify_nd.tube`): the 1D solution along the scene's (rotated)
  normal over its ``s_range`` and |tangential| < ``tangential``, the velocity as v · n.

The loss
--------
The smooth normalised L1 of :mod:`pecm_jax.calibrate`, over the selected clouds of the final
state, averaged over the fields ρ, v (radial or normal), p, e::

    loss = mean_f  Σ_i V_i (sqrt(d_fi² + (κ s_f)²) − κ s_f) / (V s_f),   d_fi = f_i − f_exact

with V_i = m_i/ρ_i, V the selected volume of the sizing run and s_f the largest |f_exact| over
the selection (fixed numbers per scene). The comparison is made at the clouds' final positions,
which are not stop-gradient-ed (the derivative contains the exact profile's slope times
∂x_i/∂parameter); a cloud crossing a discontinuity of the exact solution or the edge of the
selection is a jump of the loss, which no gradient sees.

The run
-------
:func:`pecm_jax.integrate.simulate` for a fixed step count, 1.25 × the steps of a run at the
initial parameters (rounded up to whole blocks; steps past t_end are skipped by ``lax.cond``),
without the runtime diagnostics (``check=False``), on the pair list the sizing run grew to with
:data:`HEADROOM` more room. A step whose pairs outgrow it stops the run with the overflow
status: the optimiser step is reported as failed, the capacity is grown (recompiling once) and
the step is retried, so no pair is ever dropped. Parameters are optimised in log space with
Adam (optax), one jitted ``value_and_grad`` per capacity.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .calibrate import CALIBRATABLE, log_params, params_from_log
from .cells import PairCapacity
from .driver import describe, run
from .exact.noh import noh
from .exceptions import InputError
from .integrate import simulate
from .progress import bar as progress_bar
from .progress import move_to
from .scene_nd import SceneND, build_nd, load_scene_nd
from .scheme import eos
from .status import Code
from .verify_nd import score, tube

__all__ = ["PreparedND", "prepare_nd", "loss_nd", "make_loss_nd", "calibrate_nd",
           "CalibrationND", "KINDS", "HEADROOM"]

#: the exact solutions a d-dimensional calibration can differentiate through
KINDS = ("noh", "riemann")
#: extra room given to the sizing run's pair list (candidates, pairs; the stencil + 1)
HEADROOM = 1.25
FIELDS_ND = ("rho", "v", "p", "e")


@dataclasses.dataclass
class PreparedND:
    """A d-dimensional training scene built and sized: the setup, the loss's model (the
    sizing run's capacity with headroom, no runtime checks), its step count and the loss's
    fixed numbers."""

    scene: SceneND
    setup: object
    model: object
    n_steps: int
    block: int
    kind: str
    args: dict
    scales: dict
    volume: float
    label: str


def _with_room(cap: PairCapacity, f: float = HEADROOM) -> PairCapacity:
    up = lambda n: int(4 * math.ceil(f * n / 4))
    return PairCapacity(up(cap.candidates), up(cap.pairs), cap.stencil + 1)


def _exact_of(scene: SceneND, kind: str, args: dict, x, v, t, xp):
    """(the selection, the exact fields and the simulated velocity component) at points ``x``
    with velocities ``v`` at time ``t``, in NumPy or ``jax.numpy`` (``xp``)."""
    if kind == "noh":
        r2 = xp.sum(x * x, axis=-1)
        pos = r2 > 0.0
        r = xp.where(pos, xp.sqrt(xp.where(pos, r2, 1.0)), 0.0)
        unit = xp.where(pos[:, None], x / xp.where(pos, r, 1.0)[:, None], 0.0)
        ex = noh(r, t, args.get("geometry", scene.dim), gamma=args.get("gamma", 5 / 3),
                 u0=args.get("u0", 1.0))
        sel = r < args.get("r_max", 0.5)
        return sel, {"rho": ex["rho"], "v": ex["v_r"], "p": ex["p"], "e": ex["e"]}, \
            xp.sum(v * unit, axis=-1)
    sol, n, c, _ = tube(scene, np.zeros((1, scene.dim)))
    n, c = xp.asarray(n, x.dtype)[None, :], xp.asarray(c, x.dtype)[None, :]
    t_dir = xp.concatenate([-n[:, 1:], n[:, :1]], axis=1)
    s = xp.sum((x - c) * n, axis=-1)
    tang = xp.abs(xp.sum((x - c) * t_dir, axis=-1))
    lo, hi = tuple(args.get("s_range", (-0.4, 0.4)))
    sel = (tang < args.get("tangential", 0.2)) & (s > lo) & (s < hi)
    s_safe = xp.where(sel, s, 0.5 * (lo + hi))
    ex = sol.sample(s_safe, t)
    return sel, {k: ex[k] for k in FIELDS_ND}, xp.sum(v * n, axis=-1)


def prepare_nd(scene, method: str = "pecm", *, dx: float | None = None,
               t_end: float | None = None, params: dict | None = None, block: int = 25,
               margin: float = 1.25) -> PreparedND:
    """Build ``scene`` (a :class:`~pecm_jax.scene_nd.SceneND` or a shipped name), run it once
    at ``params`` (to size the step count and the pair list) and fix the loss's normalisers."""
    sc = load_scene_nd(scene) if isinstance(scene, str) else scene
    if t_end is not None:
        sc = sc.replace(t_end=float(t_end))
    if sc.exact is None or sc.exact[0] not in KINDS:
        kind = None if sc.exact is None else sc.exact[0]
        raise InputError(f"scene {sc.name!r}: a d-dimensional calibration differentiates "
                         f"through an exact solution of kind {KINDS}; this scene's is {kind!r}")
    kind, args = sc.exact[0], dict(sc.exact[1])
    su = build_nd(sc, method, dx=dx)
    if params:
        bad = sorted(set(params) - set(CALIBRATABLE))
        if bad:
            raise InputError(f"unknown parameters {bad}; calibratable: {list(CALIBRATABLE)}")
        su = dataclasses.replace(su, params=dataclasses.replace(
            su.params, **{k: jnp.asarray(v, su.dtype) for k, v in params.items()}))
    res = run(su, progress=False, on_error="return")
    if not res.ok:
        raise InputError(f"calibration scene {sc.name} (dx={sc.dx if dx is None else dx:.4g}) "
                         f"does not run at the initial parameters: {describe(res.status)}")
    cap = res.setup.model.capacity
    if not isinstance(cap, PairCapacity):
        raise InputError(f"scene {sc.name!r}: a d-dimensional calibration runs on the pair "
                         f"list, this run ended on {type(cap).__name__}")
    model = dataclasses.replace(res.setup.model, capacity=_with_room(cap), check=False)
    n_steps = int(math.ceil(margin * res.steps / block)) * block
    c = res.clouds
    x, v = np.asarray(c.x, np.float64), np.asarray(c.v, np.float64)
    real = np.asarray(c.active & ~c.ghost)
    sel, ex, _ = _exact_of(sc, kind, args, x, v, float(sc.t_end), np)
    sel = np.asarray(sel) & real
    if not sel.any():
        raise InputError(f"scene {sc.name!r}: no cloud in the region the exact solution is "
                         "compared over; refine dx")
    vol = np.asarray(c.m / c.rho, np.float64)
    scales = {}
    for f in FIELDS_ND:
        a = np.abs(np.asarray(ex[f], np.float64)[sel])
        a = a[np.isfinite(a)]
        scales[f] = float(a.max()) if a.size and a.max() > 0.0 else 1.0
    label = f"{sc.name}@{su.scene.dx:g}/{method}"
    return PreparedND(scene=su.scene, setup=su, model=model, n_steps=n_steps, block=block,
                      kind=kind, args=args, scales=scales, volume=float(vol[sel].sum()),
                      label=label)


def loss_nd(logp, prep: PreparedND, base=None, *, smooth: float = 1e-4):
    """(loss, aux) of one run of ``prep`` at ``base`` (default the setup's parameters) with
    the parameters of ``logp`` (name → log value): the module's smooth L1 of the final state.
    ``aux``: the per-field losses, the final time, the status code and ``ok`` (t_end reached,
    status 0). Jittable and differentiable; NaN-free on unselected clouds and padded pairs."""
    base = prep.setup.params if base is None else base
    model = prep.model
    carry = simulate(prep.setup.clouds, model, params_from_log(base, logp), prep.n_steps,
                     prep.block, skip_done=True)
    c = carry.clouds
    real = c.active & ~c.ghost
    x = jnp.where(real[:, None], c.x, 0.0)
    sel, ex, v_sim = _exact_of(prep.scene, prep.kind, prep.args, x, c.v, model.t_end, jnp)
    sel = sel & real
    p, _ = eos(c, model.mats)
    rho_safe = jnp.where(sel, c.rho, 1.0)
    vol = jnp.where(sel, c.m / rho_safe, 0.0)
    sim = {"rho": c.rho, "v": v_sim, "p": p, "e": c.e}
    per = {}
    for f in FIELDS_ND:
        ok = sel & jnp.isfinite(ex[f])
        d = jnp.where(ok, jnp.where(ok, sim[f], 0.0) - jnp.where(ok, ex[f], 0.0), 0.0)
        k = smooth * prep.scales[f]
        term = jnp.sqrt(d * d + k * k) - k
        per[f] = jnp.sum(jnp.where(ok, vol * term, 0.0)) / (prep.volume * prep.scales[f])
    loss = sum(per.values()) / len(per)
    ok = (carry.status.code == 0) & (carry.t >= model.t_end)
    return loss, {"per_field": per, "t": carry.t, "code": carry.status.code, "ok": ok}


def make_loss_nd(prep: PreparedND, base=None, *, smooth: float = 1e-4):
    """``f(logp) -> (loss, aux)`` of :func:`loss_nd` for one prepared scene."""
    return lambda logp: loss_nd(logp, prep, base, smooth=smooth)


@dataclasses.dataclass
class CalibrationND:
    """What :func:`calibrate_nd` ends with: the best parameters, the losses, the history of
    every optimiser step, the scores (:func:`pecm_jax.verify_nd.score`) of a run at the
    initial and at the best parameters, and the times (s)."""

    label: str
    params: dict
    initial_params: dict
    initial_loss: float
    best_loss: float
    best_step: int
    history: list
    score_initial: dict
    score_best: dict
    reallocations: int
    wall_time: float
    compile_time: float

    @property
    def reduction(self) -> float:
        return 1.0 - self.best_loss / self.initial_loss if self.initial_loss > 0 else 0.0


def _score(prep: PreparedND, values: dict) -> dict:
    su = dataclasses.replace(prep.setup, params=dataclasses.replace(
        prep.setup.params, **{k: jnp.asarray(v, prep.setup.dtype) for k, v in values.items()}))
    res = run(su, progress=False, on_error="return")
    c = res.clouds
    real = np.asarray(c.active & ~c.ghost)
    p, _ = eos(c, su.model.mats)
    sc = score(prep.scene, *(np.asarray(a)[real] for a in (c.x, c.v, c.rho, p, c.e, c.m)),
               res.t)
    sc["ok"] = res.ok
    return sc


def calibrate_nd(prep: PreparedND, *, steps: int = 20, lr: float = 0.1,
                 names=("alpha", "beta"), smooth: float = 1e-4, progress: bool | None = None,
                 max_reallocations: int = 3) -> CalibrationND:
    """Adam (optax) in log space on ``names`` for ``steps`` steps against ``prep``'s exact
    solution; a step whose run fails (overflow: the pair list is grown and the step retried;
    any other status or a non-finite loss or gradient: the step is rejected and the learning
    rate halved) never moves the parameters. Returns the best parameters seen."""
    names = tuple(names)
    bad = sorted(set(names) - set(CALIBRATABLE))
    if bad or not names:
        raise InputError(f"parameters to calibrate must be among {list(CALIBRATABLE)}, "
                         f"got {list(names)}")
    for key, val in (("steps", steps),):
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            raise InputError(f"{key} must be an integer >= 1, got {val!r}")
    if not (lr > 0.0 and math.isfinite(lr)):
        raise InputError(f"lr must be finite and > 0, got {lr!r}")
    logp = log_params(prep.setup.params, names)
    init_values = {k: float(np.exp(v)) for k, v in logp.items()}
    t_wall = time.perf_counter()
    compile_time, realloc = 0.0, 0

    def compiled():
        nonlocal compile_time
        t0 = time.perf_counter()
        f = jax.jit(jax.value_and_grad(make_loss_nd(prep, smooth=smooth), has_aux=True))
        f = f.lower(logp).compile()
        compile_time += time.perf_counter() - t0
        return f

    vg = compiled()
    opt = optax.inject_hyperparams(optax.adam)(learning_rate=lr)
    state = opt.init(logp)
    history, best, best_loss, best_step, initial_loss = [], dict(logp), math.inf, -1, None
    bar = progress_bar(steps, f"calibrate {prep.label}", progress)
    k = 0
    while k < steps:
        (loss, aux), grad = vg(logp)
        loss = float(loss)
        code = int(aux["code"])
        finite = math.isfinite(loss) and all(math.isfinite(float(g)) for g in grad.values())
        if code == Code.OVERFLOW and realloc < max_reallocations:
            realloc += 1
            prep = dataclasses.replace(prep, model=dataclasses.replace(
                prep.model, capacity=_with_room(prep.model.capacity, 1.5)))
            vg = compiled()
            continue
        entry = {"step": k, "loss": loss, "params": {n: float(np.exp(v))
                                                      for n, v in logp.items()},
                 "grad": {n: float(g) for n, g in grad.items()}, "code": code,
                 "accepted": bool(aux["ok"]) and finite}
        if initial_loss is None:
            if not entry["accepted"]:
                raise InputError(f"{prep.label}: the loss at the initial parameters did not "
                                 f"run (status code {code}, loss {loss})")
            initial_loss = loss
        if entry["accepted"]:
            if loss < best_loss:
                best, best_loss, best_step = dict(logp), loss, k
            updates, state = opt.update(grad, state, logp)
            logp = optax.apply_updates(logp, updates)
        else:                                   # back to the best point, smaller steps
            entry["failure"] = f"status code {code}" if code else "non-finite loss or gradient"
            logp = dict(best)
            state.hyperparams["learning_rate"] = 0.5 * state.hyperparams["learning_rate"]
        history.append(entry)
        k += 1
        move_to(bar, k, loss=f"{loss:.4g}")
    bar.close()
    best_values = {n: float(np.exp(v)) for n, v in best.items()}
    s0, s1 = _score(prep, init_values), _score(prep, best_values)
    return CalibrationND(label=prep.label, params=best_values, initial_params=init_values,
                         initial_loss=float(initial_loss), best_loss=float(best_loss),
                         best_step=best_step, history=history, score_initial=s0,
                         score_best=s1, reallocations=realloc,
                         wall_time=time.perf_counter() - t_wall, compile_time=compile_time)
