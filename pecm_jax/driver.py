"""The driver: chunked jitted runs with a progress bar, overflow reallocation, snapshots, status.

The package exports its :func:`run` as ``pecm_jax.run``. :func:`run` advances a :class:`~pecm_jax.scene.Setup` to t_end in chunks of jitted
``lax.scan`` blocks (:func:`pecm_jax.integrate.advance`). Before the first chunk it allocates
room for the extra pairs of the initial state (:func:`pecm_jax.neighbours.allocate`). Between
chunks it advances the progress bar and reads the status: on neighbour overflow it grows the
extra-pair capacity to what the refused step needed, with headroom, and reruns the chunk from
its start (pairs are never dropped; after ``max_reallocations``, or past the memory bound
:data:`pecm_jax.neighbours.MAX_EXTRA`, it stops like any other refused step); on any other
refused step it raises
:class:`SimulationError` (``on_error='raise'``, default) or returns the result with the status
and the last good state (``on_error='return'``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import jax
import numpy as np

from .integrate import (OK, OVERFLOW, QUANTITY_NAMES, STATUS_NAMES, advance, init_carry,
                        stable_dt)
from .kernels import get_kernel
from .neighbours import MAX_EXTRA, allocate
from .progress import BY_FRACTION, move_to
from .progress import bar as progress_bar
from .scheme import eos
from .state import Clouds

__all__ = ["run", "Result", "SimulationError", "estimate_steps", "advance_chunk",
           "initial_capacity", "reallocate", "overflow_text", "status_report", "describe"]


class SimulationError(RuntimeError):
    """A run stopped by a runtime diagnostic; ``.report`` holds the details."""

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report


@dataclasses.dataclass
class Result:
    """The outcome of :func:`run`. ``clouds`` is the final (or last good) state; ``setup`` the
    run's setup with the neighbour capacity the run ended with (``k_half``, ``n_extra``; the
    caller's setup is not changed)."""

    setup: Any
    clouds: Clouds
    t: float
    steps: int
    status: dict
    wall_time: float
    compile_time: float
    snapshots: dict | None = None
    k_half: int = 0
    n_extra: int = 0
    reallocations: int = 0

    @property
    def ok(self) -> bool:
        return self.status["code"] == OK

    def fields(self, include_ghosts: bool = False) -> dict:
        """Numpy arrays of x, v, rho, e, p, h, m, district, ... (real clouds unless asked)."""
        c = self.clouds
        p, cs = eos(c, self.setup.model.mats)
        d = c.to_numpy()
        d["p"], d["c"] = np.asarray(p), np.asarray(cs)
        keep = d["active"] & (include_ghosts | ~d["ghost"])
        return {k: v[keep] for k, v in d.items()}


def _chunk_fn():
    def f(carry, model, params, n_blocks, block, save):
        return advance(carry, model, params, n_blocks, block, save)
    return jax.jit(f, static_argnames=("n_blocks", "block", "save"))


advance_chunk = _chunk_fn()
"""The driver's chunk, jitted: ``advance_chunk(carry, model, params, n_blocks, block, save)``
is :func:`pecm_jax.integrate.advance` (``n_blocks`` scan blocks of ``block`` steps; with
``save``, the state after every block), compiled once per shape and static arguments."""


def estimate_steps(setup) -> int:
    """Step count at the initial time step (the driver keeps going if more are needed)."""
    _, c = eos(setup.clouds, setup.model.mats)
    dt = float(stable_dt(setup.clouds, c, setup.params.tau))
    return max(1, int(math.ceil(float(setup.model.t_end) / dt)))


def initial_capacity(model, clouds):
    """``model`` with room for the extra pairs of ``clouds`` (never less than it had)."""
    cap = allocate(clouds.x, clouds.h, clouds.active, model.k_half,
                   get_kernel(model.opts.kernel).support, model.opts.kernel_h,
                   minimum=model.n_extra)
    return dataclasses.replace(model, n_extra=cap.n_extra)


def reallocate(model, status):
    """``model`` grown to the extra pairs a refused step needed (``status.value``), or None when
    that is past the memory bound :data:`~pecm_jax.neighbours.MAX_EXTRA`."""
    grown = model.reallocated(int(float(status.value)))
    return grown if grown.n_extra <= MAX_EXTRA else None


def overflow_text(model, rep, realloc) -> str:
    """What an overflow report adds: the pairs needed against the capacity."""
    need = int(rep.get("value", 0))
    why = (f"more than the memory bound of {MAX_EXTRA}" if model.capacity.grown(need).n_extra
           > MAX_EXTRA else f"after {realloc} reallocations")
    return (f": the step needs {need} pairs beyond the window of k_half = {model.k_half}, "
            f"capacity {model.n_extra} ({why})")


def status_report(status, clouds: Clouds | None = None, method: str = "") -> dict:
    """A :class:`~pecm_jax.integrate.Status` as a dict: ``code`` and ``name``, and for a refused
    step where, when and why (step, time, cloud, quantity, value; with ``clouds`` the cloud's
    district and x; ``method`` if given)."""
    code = int(status.code)
    rep = {"code": code, "name": STATUS_NAMES.get(code, "?")}
    if code != OK:
        q = int(status.quantity)
        cloud = int(status.cloud)
        rep.update(step=int(status.step), time=float(status.time), cloud=cloud,
                   quantity=QUANTITY_NAMES[q] if q >= 0 else None, value=float(status.value))
        if clouds is not None and cloud >= 0:
            rep["district"] = int(clouds.district[cloud])
            rep["x"] = float(clouds.x[cloud])
        if method:
            rep["method"] = method
    return rep


def describe(rep: dict) -> str:
    """One line of a :func:`status_report`: ``'ok'``, or where, when and why the run stopped."""
    if rep["code"] == OK:
        return "ok"
    s = f"{rep.get('method', '').upper()} run stopped at step {rep['step']} (t = {rep['time']:.6g} s): {rep['name']}"
    if rep.get("cloud", -1) >= 0:
        s += (f" in cloud {rep['cloud']} (district {rep.get('district')}, x = {rep.get('x', 0):.6g} m), "
              f"quantity {rep['quantity']} = {rep['value']:.6g}")
    elif rep.get("quantity"):
        s += f" (quantity {rep['quantity']} = {rep['value']:.6g})"
    return s


def run(setup, *, snapshot_every: int | None = None, chunk_steps: int = 500, block: int = 50,
        max_steps: int | None = None, progress: bool | None = None, on_error: str = "raise",
        max_reallocations: int = 8, allocate: bool = True) -> Result:
    """Run ``setup`` to its t_end.

    **Arguments:**

    - ``snapshot_every``: save the state every k steps (``Result.snapshots``), else only the end.
    - ``chunk_steps``: steps per jitted call; the progress bar advances between calls.
    - ``max_steps``: give up (status: time step collapsed) after this many steps; default
      100 × the estimate at the initial time step.
    - ``progress``: a bar by simulated time on stderr (:func:`pecm_jax.progress.bar`): shown
      when stderr is a terminal, never with ``False``.
    - ``on_error``: ``'raise'`` a :class:`SimulationError`, or ``'return'`` the result with its
      status and last good state.
    - ``max_reallocations``: how often the extra-pair capacity may grow during the run.
    - ``allocate``: size the extra-pair capacity from the initial state before the first chunk
      (else start from ``setup.model.n_extra`` as it is).
    """
    if on_error not in ("raise", "return"):
        raise ValueError(f"on_error must be 'raise' or 'return', got {on_error!r}")
    if snapshot_every is not None and snapshot_every < 1:
        raise ValueError(f"snapshot_every must be >= 1, got {snapshot_every}")
    for key, val, lo in (("chunk_steps", chunk_steps, 1), ("block", block, 1),
                         ("max_steps", max_steps, 1), ("max_reallocations", max_reallocations, 0)):
        if val is None and key == "max_steps":
            continue
        if isinstance(val, bool) or not isinstance(val, int) or val < lo:
            raise ValueError(f"{key} must be an integer >= {lo}, got {val!r}")
    est = estimate_steps(setup)
    max_steps = max_steps or 100 * est + 100
    if snapshot_every:
        block = snapshot_every
    n_blocks = max(1, chunk_steps // block)
    model = initial_capacity(setup.model, setup.clouds) if allocate else setup.model
    params = setup.params
    carry = init_carry(setup.clouds)
    snaps = [] if snapshot_every else None
    if snaps is not None:
        snaps.append((setup.clouds, 0.0, 0))
    t_end = float(model.t_end)
    bar = progress_bar(t_end, f"{setup.scene.name}/{model.opts.method}", progress,
                       bar_format=BY_FRACTION)
    compile_time = 0.0
    compiled = {}
    realloc = 0
    wall0 = time.perf_counter()
    while True:
        key = (model.k_half, model.n_extra, n_blocks, block, bool(snapshot_every))
        if key not in compiled:
            tc = time.perf_counter()
            compiled[key] = advance_chunk.lower(carry, model, params, n_blocks, block,
                                         bool(snapshot_every)).compile()
            compile_time += time.perf_counter() - tc
        new, out = compiled[key](carry, model, params)
        code = int(new.status.code)
        if code == OVERFLOW and realloc < max_reallocations:
            grown = reallocate(model, new.status)
            if grown is not None:
                realloc += 1
                model = grown
                continue
        carry = new  # on a refused step: the state just before it
        if snaps is not None:
            steps_arr = np.asarray(out[2])
            last = snaps[-1][2]
            for b in range(n_blocks):
                if steps_arr[b] > last:
                    snaps.append((jax.tree_util.tree_map(lambda a: a[b], out[0]),
                                  float(out[1][b]), int(steps_arr[b])))
                    last = steps_arr[b]
        t, steps = float(carry.t), int(carry.step)
        move_to(bar, min(t, t_end), t=t, steps=steps)
        if code != OK or t >= t_end:
            break
        if steps >= max_steps:
            break
    bar.close()
    jax.block_until_ready(carry)
    wall = time.perf_counter() - wall0 - compile_time
    rep = status_report(carry.status, carry.clouds, model.opts.method)
    t, steps = float(carry.t), int(carry.step)
    if rep["code"] == OVERFLOW:
        rep["name"] += overflow_text(model, rep, realloc)
    elif rep["code"] == OK and t < t_end:
        rep = {"code": -1, "name": f"step limit {max_steps} reached at t = {t:.6g} < t_end",
               "step": steps, "time": t, "cloud": -1, "quantity": "dt", "value": 0.0,
               "method": model.opts.method}
    snapshot_dict = None
    if snaps is not None:
        snapshot_dict = {
            "t": np.asarray([s[1] for s in snaps]), "step": np.asarray([s[2] for s in snaps])}
        for k in ("x", "v", "rho", "e", "h"):
            snapshot_dict[k] = np.stack([np.asarray(getattr(s[0], k)) for s in snaps])
    res = Result(setup=dataclasses.replace(setup, model=model), clouds=carry.clouds, t=t, steps=steps, status=rep, wall_time=wall,
                 compile_time=compile_time, snapshots=snapshot_dict, k_half=model.k_half,
                 n_extra=model.n_extra, reallocations=realloc)
    if rep["code"] != OK and on_error == "raise":
        raise SimulationError(describe(rep), rep)
    return res
