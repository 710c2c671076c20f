"""The driver: chunked jitted runs with progress, overflow reallocation, snapshots and status.

One loop, :func:`drive`, advances a carry to its t_end in chunks of jitted ``lax.scan`` blocks
(:func:`pecm_jax.integrate.advance`) for every kind of run: :func:`run` (one setup, exported as
``pecm_jax.run``), :func:`pecm_jax.sweep.sweep` (a batch, vmapped or as a sequence of members in
one program) and :func:`pecm_jax.stress.run_one` (the stress matrix); calibration sizes its
runs with :func:`run`. A chunk stops after the block in which its run ended.
Between chunks :func:`drive` reads the status (:mod:`pecm_jax.status`) and moves the progress
bar. On neighbour overflow it grows the extra-pair capacity to what the refused step needed,
with headroom, and goes on from the refused step (the chunk is rerun from its start only
when it saves the state after every block; pairs are never dropped; after
``max_reallocations``, or past the memory bound :data:`pecm_jax.neighbours.MAX_EXTRA`, it stops
like any other refused step). A chunk is compiled once per input signature and kept for the
process (:func:`compiled`), so runs of one shape share their programs.

:func:`run` then raises :class:`SimulationError` on a refused step (``on_error='raise'``,
default) or returns the result with the status and the last good state (``on_error='return'``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .exceptions import InputError
from .cache import Compiled, signature
from .cells import (CellCapacity, GatherCapacity, PairCapacity, allocate_cells, allocate_gather,
                    allocate_pair_list, largest_capacity, stencil_room)
from .integrate import ModelND, Status, advance, init_carry, stable_dt
from .kernels import get_kernel
from .neighbours import MAX_EXTRA, allocate
from .progress import BY_FRACTION, move_to
from .progress import bar as progress_bar
from .scheme import eos
from .state import Clouds
from .status import Code, describe, report, step_limit_report
from jax.experimental import multihost_utils

__all__ = ["run", "Result", "SimulationError", "estimate_steps", "advance_chunk", "batched_chunk", "sequence_chunk", "BATCH_AXIS", "LAYOUTS", "drive",
           "Driven", "compiled", "chunk_key", "PROGRAMS", "fetch", "initial_capacity", "overflow_text",
           "final_report", "status_report", "describe"]

status_report = report
"""The status of a run as a dict (:func:`pecm_jax.status.report`)."""


class SimulationError(RuntimeError):
    """A run stopped by a runtime diagnostic; ``.report`` holds the details."""

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report


@dataclasses.dataclass
class Result:
    """The outcome of :func:`run`. ``clouds`` is the final (or last good) state; ``setup`` the
    run's setup with the neighbour capacity the run ended with (``k_half``, ``n_extra``; the
    caller's setup is not changed). ``fallback_steps``: the steps in which the n_c = 1
    correction of some real cloud fell back to n_c = 0 (a singular moment matrix), and
    ``fallback_max`` the most clouds that did so in one rate evaluation (0 and 0 for n_c = 0).
    ``need_max``: the most neighbour pairs beyond the window a step needed (0: the window held
    every pair of the run)."""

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
    fallback_steps: int = 0
    fallback_max: int = 0
    need_max: int = 0

    @property
    def ok(self) -> bool:
        return self.status["code"] == Code.OK

    def fields(self, include_ghosts: bool = False) -> dict:
        """Numpy arrays of x, v, rho, e, p, h, m, district, ... (real clouds unless asked)."""
        c = self.clouds
        p, cs = eos(c, self.setup.model.mats)
        d = c.to_numpy()
        d["p"], d["c"] = np.asarray(p), np.asarray(cs)
        keep = d["active"] & (include_ghosts | ~d["ghost"])
        return {k: v[keep] for k, v in d.items()}


def _skips(model) -> bool:
    """Whether a chunk skips its frozen steps (:func:`~pecm_jax.integrate.advance`'s
    ``skip_done``): a d-dimensional run's steps cost enough for the ``lax.cond`` to pay (the
    rest of the block in which the run ended or was refused is not computed); the 1D programs
    are kept as they were."""
    return isinstance(model, ModelND)


def _chunk_fn():
    def f(carry, model, params, n_blocks, block, save):
        return advance(carry, model, params, n_blocks, block, save, early_exit=not save,
                       skip_done=_skips(model))
    return jax.jit(f, static_argnames=("n_blocks", "block", "save"))


BATCH_AXIS = "members"
"""The axis name of the batched chunk's ``jax.vmap`` (``Model.batch_axis`` inside it)."""


def _batched_chunk_fn():
    def f(carry, model, params, n_blocks, block, save):
        model = dataclasses.replace(model, batch_axis=BATCH_AXIS)
        one = lambda c, m, p: advance(c, m, p, n_blocks, block, save, early_exit=not save)
        return jax.vmap(one, axis_name=BATCH_AXIS)(carry, model, params)
    return jax.jit(f, static_argnames=("n_blocks", "block", "save"))


advance_chunk = _chunk_fn()
"""The driver's chunk, jitted: ``advance_chunk(carry, model, params, n_blocks, block, save)``
is :func:`pecm_jax.integrate.advance` (``n_blocks`` blocks of ``block`` steps). With ``save``
it returns the state after every block; without, it stops after the block in which the run
ended (``early_exit``) and returns the number of blocks run."""

batched_chunk = _batched_chunk_fn()
""":data:`advance_chunk` vmapped over a leading batch axis of carry, model and params."""


def _sequence_chunk_fn():
    def f(carries, models, params, n_blocks, block, save):
        outs = [advance(c, m, p, n_blocks, block, False, early_exit=True,
                        skip_done=_skips(m)) for c, m, p in zip(carries, models, params)]
        return tuple(o[0] for o in outs), tuple(o[1] for o in outs)
    return jax.jit(f, static_argnames=("n_blocks", "block", "save"))


sequence_chunk = _sequence_chunk_fn()
""":data:`advance_chunk` of each member of tuples of carries, models and params (members of
any sizes, each with its own capacity), one after another in one compiled program; returns
the tuples of carries and of blocks run."""

#: the compiled chunks by input signature (:func:`pecm_jax.cache.signature`), kept for the
#: process
PROGRAMS = Compiled()


def chunk_key(fn, carry, model, params, **static) -> tuple:
    """The key under which :func:`compiled` keeps ``fn`` compiled for these inputs: the
    signature of carry, model and parameters (every static field of the model, its options
    and scheme; every shape and dtype: :func:`pecm_jax.cache.signature`), the chunk function
    and its static arguments. The chunk bakes in nothing else."""
    return signature((carry, model, params), id(fn), *sorted(static.items()))


def compiled(fn, carry, model, params, **static) -> tuple[Callable, float]:
    """``fn`` (:data:`advance_chunk` or :data:`batched_chunk`) compiled for these inputs and
    static arguments, and the seconds spent compiling it now (0 when this process compiled
    the same signature before)."""
    key = chunk_key(fn, carry, model, params, **static)
    return PROGRAMS.get(key, lambda: fn.lower(carry, model, params, **static).compile())


def fetch(tree):
    """Host NumPy copies of (possibly multi-process) global arrays: the whole array in every
    process (``process_allgather`` when a process does not hold all of it)."""
    def get(a):
        if getattr(a, "is_fully_addressable", True):
            return np.asarray(a)
        return np.asarray(multihost_utils.process_allgather(a, tiled=True))
    return jax.tree_util.tree_map(get, tree)


@dataclasses.dataclass
class Driven:
    """What :func:`drive` ends with: the carry (on a refused step, the state just before it),
    the model with the capacity it ended with, and the loop's counts and times (s)."""

    carry: Any
    model: Any
    reallocations: int
    compile_time: float
    wall_time: float            # compile excluded
    steps_run: int              # steps executed (a batch: by its longest-running member)
    halted: bool                # stopped by ``halt``


LAYOUTS = ("single", "vmap", "sequence")


def _fits(model) -> bool:
    """A grown capacity within its memory bound: :data:`MAX_EXTRA` extra pairs (1D), or
    :data:`pecm_jax.cells.MAX_TABLE` table entries (:meth:`ModelND.fits`)."""
    return model.fits() if isinstance(model, ModelND) else model.n_extra <= MAX_EXTRA


def drive(carry, model, params, *, limit, chunk_steps: int = 500, block: int = 50,
          save: bool = False, layout: str = "single", max_reallocations: int = 8,
          bar=None, halt: Callable | None = None, on_chunk: Callable | None = None) -> Driven:
    """Advance ``carry`` in jitted chunks of ``chunk_steps`` steps (whole blocks of ``block``)
    until every member has reached its t_end, been refused a step, or taken ``limit`` steps
    (an int, or one per member).

    ``layout``: ``'single'`` (one run), ``'vmap'`` (carry, model and params have a leading
    batch axis: :data:`batched_chunk`, one shared capacity) or ``'sequence'`` (tuples of
    members of any sizes, each with its own capacity, advanced one after another inside one
    compiled chunk: :data:`sequence_chunk`). ``save`` (single only): keep the state after every
    block; ``on_chunk(carry, out)`` receives each accepted chunk's output. ``halt(carry)``: a
    host-side test of each chunk's end state that stops the loop there (no reallocation).
    ``bar``: a progress bar of the least advanced member's fraction of its t_end, with the
    steps taken."""
    if layout not in LAYOUTS:
        raise InputError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    if save and layout != "single":
        raise InputError("drive: save= needs layout='single'")
    fn = {"single": advance_chunk, "vmap": batched_chunk, "sequence": sequence_chunk}[layout]
    seq = layout == "sequence"

    def per_member(tree, get):        # a host array with one entry per member
        if seq:
            return np.asarray([np.asarray(fetch(get(m))) for m in tree])
        return np.atleast_1d(fetch(get(tree)))

    n_blocks = max(1, chunk_steps // block)
    t_end = per_member(model, lambda m: m.t_end).astype(float)
    compile_time, realloc, steps_run, halted = 0.0, 0, 0, False
    wall0 = time.perf_counter()
    while True:
        call, tc = compiled(fn, carry, model, params, n_blocks=n_blocks, block=block, save=save)
        compile_time += tc
        new, out = call(carry, model, params)
        codes = per_member(new, lambda c: c.status.code)
        halted = halt is not None and bool(halt(new))
        over = codes == Code.OVERFLOW
        if not halted and realloc < max_reallocations and np.any(over):
            need = per_member(new, lambda c: c.status.value)
            if seq:
                grown = tuple((m.regrown(c.clouds, int(n)) if isinstance(m, ModelND)
                               else m.reallocated(int(n))) if o else m
                              for m, c, o, n in zip(model, new, over, need))
                fits = all(_fits(m) for m in grown)
            elif isinstance(model, ModelND) and layout == "vmap":
                grown = _regrown_batch(model, new.clouds, over, need)
                fits = _fits(grown)
            elif isinstance(model, ModelND):
                grown = model.regrown(new.clouds, int(need[0]))
                fits = _fits(grown)
            else:
                grown = model.reallocated(int(np.max(np.where(over, need, 0))))
                fits = _fits(grown)
            if fits:
                realloc += 1
                model = grown
                if not save:
                    # go on from the refused step: it left the state as it was before it (the
                    # steps before it are the same with the grown capacity: their pairs fit)
                    steps_run += int(np.max(per_member(out, lambda n: n))) * block
                    carry = _resumed(new, over, layout)
                continue
        carry = new
        steps_run += (n_blocks if save else int(np.max(per_member(out, lambda n: n)))) * block
        if on_chunk is not None:
            on_chunk(carry, out)
        t, steps = per_member(carry, lambda c: c.t), per_member(carry, lambda c: c.step)
        if bar is not None:
            frac = float(np.min(np.where(codes == Code.OK, np.minimum(t / t_end, 1.0), 1.0)))
            move_to(bar, frac, **({"t": float(t[0])} if layout == "single" else {}),
                    steps=int(steps.max()))
        if halted or np.all((t >= t_end) | (codes != Code.OK) | (steps >= limit)):
            break
    jax.block_until_ready(carry)
    return Driven(carry=carry, model=model, reallocations=realloc, compile_time=compile_time,
                  wall_time=time.perf_counter() - wall0 - compile_time, steps_run=steps_run,
                  halted=halted)


def _regrown_batch(model, clouds, over, need):
    """A batched d-dimensional ``model`` with the capacity each overflowed member's state
    (``clouds``, leading batch axis) needs (:meth:`~pecm_jax.integrate.ModelND.regrown`), the
    largest over them: the batch shares one (static) capacity."""
    grown = [model.regrown(jax.tree_util.tree_map(lambda a: a[i], clouds), int(need[i]))
             for i in np.flatnonzero(np.asarray(over))]
    return dataclasses.replace(model, capacity=largest_capacity([m.capacity
                                                                  for m in [model] + grown]),
                               mirrors=max(m.mirrors for m in [model] + grown))


def _resumed(carry, over, layout: str):
    """``carry`` with the status of each member refused for neighbour overflow (``over``, one
    entry per member) reset to OK: a refused step leaves the clouds, the time and the counts as
    they were before it, so the run goes on from that step."""
    def reset(c, dtype):
        return eqx.tree_at(lambda q: q.status, c, Status.ok(dtype))
    if layout == "sequence":
        return tuple(reset(c, c.t.dtype) if o else c for c, o in zip(carry, over))
    ok = Status.ok(carry.t.dtype)
    mask = np.asarray(over)
    if layout == "single":
        return reset(carry, carry.t.dtype) if bool(mask[0]) else carry
    sel = lambda a, b: jnp.where(jnp.asarray(mask).reshape((-1,) + (1,) * (a.ndim - 1)), b, a)
    status = jax.tree_util.tree_map(lambda a, b: sel(a, jnp.broadcast_to(b, a.shape)),
                                    carry.status, ok)
    return eqx.tree_at(lambda q: q.status, carry, status)


def final_report(status, clouds, model, *, t: float, t_end: float, steps: int, limit: int,
                 reallocations: int, method: str = "") -> dict:
    """The status report (:func:`pecm_jax.status.report`) of one member at the end of
    :func:`drive`: an overflow says what it needed against the capacity, and a run that is
    ``OK`` short of its t_end has reached the step limit."""
    rep = report(status, clouds, method)
    if rep["code"] == Code.OVERFLOW:
        rep["name"] += overflow_text(model, rep, reallocations)
    elif rep["code"] == Code.OK and t < t_end:
        rep = step_limit_report(limit, t, steps, method)
    return rep


def estimate_steps(setup) -> int:
    """Step count at the initial time step (the driver keeps going if more are needed)."""
    _, c = eos(setup.clouds, setup.model.mats)
    dt = float(stable_dt(setup.clouds, c, setup.params.tau))
    return max(1, int(math.ceil(float(setup.model.t_end) / dt)))


def initial_capacity(model, clouds):
    """``model`` with room for the extra pairs of ``clouds`` (never less than it had); a
    d-dimensional model (:class:`~pecm_jax.integrate.ModelND`) with room for the cell list of
    ``clouds`` (:func:`pecm_jax.cells.allocate_cells`)."""
    if isinstance(model, ModelND):
        support = get_kernel(model.opts.kernel).support
        model = model.with_room_for_mirrors(clouds)       # a wall's mirror clouds are searched
        clouds = model.with_mirrors(clouds)[0]
        have = model.capacity
        if isinstance(have, PairCapacity):
            cap = allocate_pair_list(clouds.x, clouds.h, clouds.active, support)
            return dataclasses.replace(model, capacity=PairCapacity(
                max(cap.candidates, have.candidates), max(cap.pairs, have.pairs),
                max(stencil_room(cap.stencil, model.dim), have.stencil)))
        if isinstance(have, GatherCapacity):
            cap = allocate_gather(clouds.x, clouds.h, clouds.active, support)
            return dataclasses.replace(model, capacity=GatherCapacity(
                max(cap.candidates, have.candidates), max(cap.per_cloud, have.per_cloud),
                max(stencil_room(cap.stencil, model.dim), have.stencil)))
        cap = allocate_cells(clouds.x, clouds.h, clouds.active, support, model.opts.kernel_h,
                             model.box)
        return dataclasses.replace(model, capacity=CellCapacity(
            max(cap.per_cell, have.per_cell), max(cap.per_cloud, have.per_cloud)))
    cap = allocate(clouds.x, clouds.h, clouds.active, model.k_half,
                   get_kernel(model.opts.kernel).support, model.opts.kernel_h,
                   minimum=model.n_extra)
    return dataclasses.replace(model, n_extra=cap.n_extra)


def overflow_text(model, rep, realloc) -> str:
    """What an overflow report adds: the pairs needed against the capacity."""
    need = int(rep.get("value", 0))
    if isinstance(model, ModelND):
        why = ("more than the memory bounds" if not model.reallocated(0).fits()
               else f"after {realloc} reallocations")
        what = ("pairs in all" if isinstance(model.capacity, PairCapacity)
                else "neighbours of one cloud")
        return (f": the step needs {need} {what}; capacity {model.capacity} "
                f"({why})")
    why = (f"more than the memory bound of {MAX_EXTRA}" if model.capacity.grown(need).n_extra
           > MAX_EXTRA else f"after {realloc} reallocations")
    return (f": the step needs {need} pairs beyond the window of k_half = {model.k_half}, "
            f"capacity {model.n_extra} ({why})")


def run(setup, *, snapshot_every: int | None = None, chunk_steps: int | None = None,
        block: int = 50,
        max_steps: int | None = None, progress: bool | None = None, on_error: str = "raise",
        max_reallocations: int = 8, allocate: bool = True) -> Result:
    """Run ``setup`` to its t_end.

    **Arguments:**

    - ``snapshot_every``: save the state every k steps (``Result.snapshots``), else only the end.
    - ``chunk_steps``: steps per jitted call; the progress bar advances between calls, and a
      call refused for neighbour overflow is rerun from its start with the grown capacity
      (default 500 in 1D, 50 for a d-dimensional model, whose compressing flows grow it more
      often).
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
        raise InputError(f"on_error must be 'raise' or 'return', got {on_error!r}")
    if chunk_steps is None:
        chunk_steps = 50 if isinstance(setup.model, ModelND) else 500
    if snapshot_every is not None and snapshot_every < 1:
        raise InputError(f"snapshot_every must be >= 1, got {snapshot_every}")
    for key, val, lo in (("chunk_steps", chunk_steps, 1), ("block", block, 1),
                         ("max_steps", max_steps, 1), ("max_reallocations", max_reallocations, 0)):
        if val is None and key == "max_steps":
            continue
        if isinstance(val, bool) or not isinstance(val, int) or val < lo:
            raise InputError(f"{key} must be an integer >= {lo}, got {val!r}")
    max_steps = max_steps or 100 * estimate_steps(setup) + 100
    if snapshot_every:
        block = snapshot_every
    model = initial_capacity(setup.model, setup.clouds) if allocate else setup.model
    method = model.opts.method
    snaps = [(setup.clouds, 0.0, 0)] if snapshot_every else None

    def keep(carry, out):         # the state after every block that advanced
        steps_arr = np.asarray(out[2])
        for b in range(steps_arr.shape[0]):
            if steps_arr[b] > snaps[-1][2]:
                snaps.append((jax.tree_util.tree_map(lambda a: a[b], out[0]),
                              float(out[1][b]), int(steps_arr[b])))

    bar = progress_bar(1.0, f"{setup.scene.name}/{method}", progress, bar_format=BY_FRACTION)
    d = drive(init_carry(setup.clouds), model, setup.params, limit=max_steps,
              chunk_steps=chunk_steps, block=block, save=bool(snapshot_every),
              max_reallocations=max_reallocations, bar=bar,
              on_chunk=keep if snaps is not None else None)
    bar.close()
    carry, model = d.carry, d.model
    t, steps = float(carry.t), int(carry.step)
    rep = final_report(carry.status, carry.clouds, model, t=t, t_end=float(model.t_end),
                       steps=steps, limit=max_steps, reallocations=d.reallocations,
                       method=method)
    snapshot_dict = None
    if snaps is not None:
        snapshot_dict = {
            "t": np.asarray([s[1] for s in snaps]), "step": np.asarray([s[2] for s in snaps])}
        for k in ("x", "v", "rho", "e", "h"):
            snapshot_dict[k] = np.stack([np.asarray(getattr(s[0], k)) for s in snaps])
    res = Result(setup=dataclasses.replace(setup, model=model), clouds=carry.clouds, t=t,
                 steps=steps, status=rep, wall_time=d.wall_time, compile_time=d.compile_time,
                 snapshots=snapshot_dict, k_half=getattr(model, "k_half", 0),
                 n_extra=getattr(model, "n_extra", 0),
                 reallocations=d.reallocations, fallback_steps=int(carry.fallback_steps),
                 fallback_max=int(carry.fallback_max), need_max=int(carry.need_max))
    if rep["code"] != Code.OK and on_error == "raise":
        raise SimulationError(describe(rep), rep)
    return res
