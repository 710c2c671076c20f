"""Batched runs: one scene at several resolutions (or parameter sets) in one compiled program.

:func:`sweep` has two layouts, both run by the driver's loop (:func:`pecm_jax.driver.drive`).

``'vmap'`` stacks the members' clouds (padded to the largest count with inactive clouds, which
take no part in any sum), models (``t_end`` and the material table per member) and parameters,
and advances them together under ``jax.vmap``. Every member computes its own Δt from its own
state and is frozen once it reaches its own t_end (or is refused a step), so one shared loop
serves members of different step counts; neighbour overflow in any member grows the shared
(static) extra-pair capacity and reruns the chunk, so pairs are never dropped. The members run
in lock-step: each chunk costs as much as the largest member for as long as the longest runs.
The predicates of the step's ``lax.cond`` s are made uniform over the batch
(:func:`pecm_jax.neighbours.uniform`), so they stay branches under the vmap.

``'sequence'`` keeps the members as they are, each at its own size and with its own capacity,
and one compiled chunk advances them one after another: a member costs what its own run costs.
``'auto'`` picks it for members of different sizes or step counts (a resolution sweep), and
``'vmap'`` for an ensemble of one size. ``benchmarks/sweep_throughput.py`` measures both
against separate runs.

Several devices and hosts: with ``shard=True`` (default: when more than one device is visible)
the batch axis is split over all devices (:mod:`pecm_jax.distributed`).
"""

from __future__ import annotations

import dataclasses
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .exceptions import InputError
from .cells import largest_capacity
from .integrate import ModelND, init_carry
from .progress import BY_FRACTION
from .progress import bar as progress_bar
from .cache import signature
from .distributed import mesh_sharding, put
from .driver import Result, drive, estimate_steps, fetch, final_report, initial_capacity

__all__ = ["sweep", "SweepResult", "stack_setups", "program_key"]


@dataclasses.dataclass
class SweepResult:
    """Per-member :class:`~pecm_jax.driver.Result` (unpadded), and the batch's costs.

    ``wall_time`` (s, compile excluded) and ``compile_time`` are for the whole batch;
    ``steps_run`` is the number of lock-step steps the batch executed; ``n_devices`` the devices
    the batch axis was split over; ``k_half`` the final shared neighbour capacity. ``groups``:
    the member indices of each compiled program (one group unless members could not share one;
    then the costs are summed over the groups, and ``k_half`` is the largest). ``layout``:
    ``'vmap'`` or ``'sequence'`` (:func:`sweep`); with ``'sequence'`` ``steps_run`` is the
    longest member's executed steps."""

    results: list
    wall_time: float
    compile_time: float
    steps_run: int
    n_devices: int
    k_half: int
    reallocations: int
    groups: list = dataclasses.field(default_factory=list)
    layout: str = "vmap"

    def __len__(self):
        return len(self.results)

    def __getitem__(self, i) -> Result:
        return self.results[i]

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.results)


#: the static model fields a batch shares (each member gets the largest): the 1D window and
#: extra pairs; a d-dimensional model's pair capacity, cloud count and mirror slots
SHARED = ("k_half", "n_extra", "capacity", "n_clouds", "mirrors")


def _count(clouds) -> int:
    """The clouds of one (unbatched) member: positions (N,) in 1D, (N, d) in d dimensions."""
    return int(clouds.x.shape[0])


def _pad_nd(clouds, n: int):
    """A d-dimensional member padded with inactive clouds to ``n`` (safe values: ρ = m = h = 1,
    beyond the clouds along every axis; inactive clouds take part in no search or sum)."""
    extra = n - _count(clouds)
    if extra <= 0:
        return clouds
    dt, d = clouds.x.dtype, clouds.x.shape[1]
    far = jnp.max(clouds.x) + 1.0 + jnp.arange(1, extra + 1, dtype=dt)
    pad = lambda a, val: jnp.concatenate([a, jnp.full((extra,) + a.shape[1:], val, a.dtype)])
    return dataclasses.replace(
        clouds, x=jnp.concatenate([clouds.x, jnp.broadcast_to(far[:, None], (extra, d))]),
        v=pad(clouds.v, 0.0), rho=pad(clouds.rho, 1.0), e=pad(clouds.e, 0.0),
        h=pad(clouds.h, 1.0), m=pad(clouds.m, 1.0), material=pad(clouds.material, 0),
        district=pad(clouds.district, 0), ghost=pad(clouds.ghost, False),
        active=pad(clouds.active, False))


def program_key(setup) -> tuple:
    """What members of one vmapped program must share: every static field of the model but
    its neighbour capacity (which the batch shares: the largest), i.e. the scheme options, the
    scheme and its flags, ``check``, the pair loops and stages; the precision; and the
    material table's structure and size."""
    m = setup.model
    static = tuple((f.name, getattr(m, f.name)) for f in dataclasses.fields(m)
                   if f.metadata.get("static") and f.name not in SHARED)
    return static + (("dtype", jnp.dtype(setup.dtype).name),
                     ("materials", signature(m.mats)))


def _describe_key(key) -> str:
    d = dict(key)
    opts = d["opts"]
    n_mats = d["materials"][1][0][0]          # the first leaf's shape: (materials,)
    return (f"{opts.method}, {d['dtype']}, check={d['check']}, "
            f"{n_mats[0] if n_mats else 1} materials, {opts}")


def _check_compatible(setups):
    s0 = setups[0]
    for i, s in enumerate(setups[1:], 1):
        if s.model.opts != s0.model.opts:
            raise InputError(f"sweep: member {i} has scheme options {s.model.opts}, member 0 "
                             f"{s0.model.opts}; a batch shares its (static) options")
        if s.model.check != s0.model.check:
            raise InputError("sweep: members differ in check= (runtime diagnostics)")
        if s.dtype != s0.dtype:
            raise InputError(f"sweep: member {i} is {jnp.dtype(s.dtype).name}, member 0 "
                             f"{jnp.dtype(s0.dtype).name}; a batch has one precision")
        if s.model.mats.gamma.shape != s0.model.mats.gamma.shape:
            raise InputError("sweep: members have material tables of different sizes")


def stack_setups(setups, pad_to: int | None = None, k_half: int | None = None,
                 allocate: bool = True):
    """Stacked ``(clouds, model, params)`` of ``setups`` (leading batch axis), every member padded
    with inactive clouds to ``pad_to`` (default: the largest count) and given the shared capacity:
    window ``k_half`` (default: the largest) and room for the extra pairs of every member's
    initial state (with ``allocate``; else the largest ``model.n_extra``)."""
    setups = list(setups)
    if not setups:
        raise InputError("sweep: no members")
    _check_compatible(setups)
    nd = isinstance(setups[0].model, ModelND)
    n = max(_count(s.clouds) for s in setups)
    if pad_to is not None:
        if pad_to < n:
            raise InputError(f"sweep: pad_to={pad_to} is smaller than the largest member ({n})")
        n = pad_to
    stack = lambda *a: jnp.stack(a)
    if nd:
        clouds = [_pad_nd(s.clouds, n) for s in setups]
        models = [initial_capacity(s.model, s.clouds) if allocate else s.model for s in setups]
        cap = largest_capacity([m.capacity for m in models])
        mirrors = max(m.mirrors for m in models)
        models = [dataclasses.replace(m, capacity=cap, n_clouds=n, mirrors=mirrors)
                  for m in models]
        return (jax.tree_util.tree_map(stack, *clouds), jax.tree_util.tree_map(stack, *models),
                jax.tree_util.tree_map(stack, *[s.params for s in setups]))
    kh = k_half if k_half is not None else max(s.model.k_half for s in setups)
    clouds = [s.clouds.pad_to(n) for s in setups]
    models = [dataclasses.replace(s.model, k_half=kh) for s in setups]
    n_extra = max((initial_capacity(m, c) if allocate else m).n_extra
                  for m, c in zip(models, clouds))
    models = [dataclasses.replace(m, n_extra=n_extra) for m in models]
    return (jax.tree_util.tree_map(stack, *clouds), jax.tree_util.tree_map(stack, *models),
            jax.tree_util.tree_map(stack, *[s.params for s in setups]))


def sweep(setups, *, chunk_steps: int = 500, block: int = 50, shard: bool | None = None,
          max_steps: int | None = None, progress: bool | None = None, max_reallocations: int = 8,
          label: str = "sweep", allocate: bool = True, layout: str = "auto") -> SweepResult:
    """Run the :class:`~pecm_jax.scene.Setup` s in ``setups`` together in one compiled program.

    ``layout``: ``'vmap'`` stacks the members along a batch axis (padded to the largest, in
    lock-step, one shared capacity; split over devices with ``shard``); ``'sequence'`` runs
    them one after another inside one compiled chunk, each at its own size and with its own
    capacity, so a member costs what its own run costs (one device). ``'auto'``: ``'vmap'``
    when the members have one (padded) cloud count and step estimates within 25 % of each
    other (an ensemble of parameter sets), or the batch is sharded; else ``'sequence'`` (a
    resolution sweep, and any d-dimensional batch: measured slower under vmap than one by
    one on the CPU, ``benchmarks/sweep_nd.py``).

    Members may differ in cloud count, ΔX, t_end, materials and scheme parameters. Members
    that cannot share one program (another method or scheme options, ``check``, precision or
    number of materials: :func:`program_key`) are split into groups, one program each, with a
    warning that lists the grouping (``SweepResult.groups``). Returns a
    :class:`SweepResult` whose ``results[i]`` is member i's :class:`~pecm_jax.driver.Result` with its
    own clouds (the batch padding removed), t, steps and status (a refused step is reported
    there, as with ``run(..., on_error='return')``; ``.ok`` says whether it finished).

    ``shard``: split the batch axis over all devices (default: if more than one is visible).
    ``max_steps``: per-member step limit (default 100 × its initial-step estimate + 100).
    ``progress``: a bar of the slowest member's fraction of its t_end (process 0 only;
    :func:`pecm_jax.progress.bar`: on a terminal, never with ``False``).
    ``allocate``: size the shared extra-pair capacity from the members' initial states (else
    the members' own ``model.n_extra``, the largest, is used as it is).
    """
    setups = list(setups)
    nm = len(setups)
    if nm == 0:
        raise InputError("sweep: no members")
    groups: dict = {}
    for i, s in enumerate(setups):
        groups.setdefault(program_key(s), []).append(i)
    if len(groups) > 1:
        warnings.warn(f"sweep: the {nm} members cannot share one program; run as {len(groups)} "
                      "groups: " + "; ".join(f"members {idx} ({_describe_key(k)})"
                                            for k, idx in groups.items()), stacklevel=2)
        kw = dict(chunk_steps=chunk_steps, block=block, shard=shard, max_steps=max_steps,
                  progress=progress, max_reallocations=max_reallocations, label=label,
                  allocate=allocate, layout=layout)
        parts = [(idx, sweep([setups[i] for i in idx], **kw)) for idx in groups.values()]
        results = [None] * nm
        for idx, part in parts:
            for i, r in zip(idx, part.results):
                results[i] = r
        return SweepResult(
            results=results, wall_time=sum(p.wall_time for _, p in parts),
            compile_time=sum(p.compile_time for _, p in parts),
            steps_run=sum(p.steps_run for _, p in parts), n_devices=parts[0][1].n_devices,
            k_half=max(p.k_half for _, p in parts),
            reallocations=sum(p.reallocations for _, p in parts),
            groups=[idx for idx, _ in parts])
    progress = progress is not False and jax.process_index() == 0   # one bar, process 0's
    n_dev_avail = len(jax.devices())
    if shard is None:
        shard = n_dev_avail > 1
    if not shard and jax.process_count() > 1:
        raise InputError("sweep: shard=False in a multi-process run (jax.distributed); every "
                         "process must take part in the sharded batch")
    if layout not in ("auto", "vmap", "sequence"):
        raise InputError(f"layout must be 'auto', 'vmap' or 'sequence', got {layout!r}")
    if layout == "sequence" and shard:
        raise InputError("sweep: layout='sequence' runs on one device; use shard=False")
    est = [estimate_steps(s) for s in setups]
    if layout == "auto":
        alike = len({_count(s.clouds) for s in setups}) == 1 and max(est) <= 1.25 * min(est)
        # a d-dimensional batch under vmap ran 4.5x slower than its members one by one
        # (benchmarks/sweep_nd.py; likely the pair passes' conds turned selects and the
        # batched gathers and segment sums), so it is vmapped only when asked or sharded
        nd = isinstance(setups[0].model, ModelND)
        layout = "vmap" if shard or (alike and not nd) else "sequence"
    limit = max_steps or (100 * max(est) + 100)
    if layout == "sequence":
        return _sequence(setups, limit=limit, chunk_steps=chunk_steps, block=block,
                         progress=progress, max_reallocations=max_reallocations, label=label,
                         allocate=allocate)
    n_dev = n_dev_avail if shard else 1
    n_batch = -(-nm // n_dev) * n_dev
    members = setups + [setups[-1]] * (n_batch - nm)     # copies, dropped at the end
    clouds, model, params = stack_setups(members, allocate=allocate)
    n_orig = [int(np.asarray(s.clouds.active).sum()) for s in setups]
    nd = isinstance(model, ModelND)
    shared = lambda m: ({"capacity": m.capacity, "mirrors": m.mirrors} if nd else
                        {"k_half": m.k_half, "n_extra": m.n_extra})
    carry = jax.vmap(init_carry)(clouds)
    sharding = mesh_sharding(n_dev) if shard else None
    if sharding is not None:
        carry, model, params = (put(a, sharding) for a in (carry, model, params))
    bar = progress_bar(1.0, f"{label}/{model.opts.method} x{nm}", progress,
                       bar_format=BY_FRACTION)
    d = drive(carry, model, params, limit=limit, chunk_steps=chunk_steps, block=block,
              layout="vmap", max_reallocations=max_reallocations, bar=bar)
    bar.close()
    model, realloc = d.model, d.reallocations
    wall, compile_time = d.wall_time, d.compile_time
    host = fetch(d.carry)
    results = []
    for i, s in enumerate(setups):
        take = lambda a: a[i]
        cl = jax.tree_util.tree_map(lambda a: jnp.asarray(a[i][: n_orig[i]]), host.clouds)
        st = jax.tree_util.tree_map(take, host.status)
        ti, si = float(host.t[i]), int(host.step[i])
        rep = final_report(st, cl, model, t=ti, t_end=float(s.model.t_end), steps=si,
                           limit=limit, reallocations=realloc, method=s.model.opts.method)
        msetup = dataclasses.replace(s, model=dataclasses.replace(s.model, **shared(model)))
        results.append(Result(setup=msetup, clouds=cl, t=ti, steps=si, status=rep,
                              wall_time=wall, compile_time=compile_time,
                              k_half=getattr(model, "k_half", 0),
                              n_extra=getattr(model, "n_extra", 0), reallocations=realloc,
                              fallback_steps=int(host.fallback_steps[i]),
                              fallback_max=int(host.fallback_max[i])))
    return SweepResult(results=results, wall_time=wall, compile_time=compile_time,
                       steps_run=d.steps_run, n_devices=n_dev, k_half=getattr(model, "k_half", 0),
                       reallocations=realloc, groups=[list(range(nm))])


def _sequence(setups, *, limit, chunk_steps, block, progress, max_reallocations, label,
              allocate) -> SweepResult:
    """:func:`sweep` with ``layout='sequence'``: the members as tuples, each at its own size
    and capacity, advanced one after another in one compiled chunk (:func:`pecm_jax.driver.drive`)."""
    models = tuple(initial_capacity(s.model, s.clouds) if allocate else s.model for s in setups)
    carry = tuple(init_carry(s.clouds) for s in setups)
    params = tuple(s.params for s in setups)
    method = setups[0].model.opts.method
    bar = progress_bar(1.0, f"{label}/{method} x{len(setups)}", progress, bar_format=BY_FRACTION)
    d = drive(carry, models, params, limit=limit, chunk_steps=chunk_steps, block=block,
              layout="sequence", max_reallocations=max_reallocations, bar=bar)
    bar.close()
    results = []
    for s, c, m in zip(setups, d.carry, d.model):
        t, steps = float(c.t), int(c.step)
        n = int(np.asarray(s.clouds.active).sum())        # as the vmap layout: no padding
        cl = jax.tree_util.tree_map(lambda a: a[:n], c.clouds)
        rep = final_report(c.status, cl, m, t=t, t_end=float(s.model.t_end), steps=steps,
                           limit=limit, reallocations=d.reallocations, method=method)
        results.append(Result(setup=dataclasses.replace(s, model=m), clouds=cl, t=t,
                              steps=steps, status=rep, wall_time=d.wall_time,
                              compile_time=d.compile_time, k_half=getattr(m, "k_half", 0),
                              n_extra=getattr(m, "n_extra", 0),
                              reallocations=d.reallocations, fallback_steps=int(c.fallback_steps),
                              fallback_max=int(c.fallback_max)))
    return SweepResult(results=results, wall_time=d.wall_time, compile_time=d.compile_time,
                       steps_run=d.steps_run, n_devices=1,
                       k_half=max(getattr(m, "k_half", 0) for m in d.model),
                       reallocations=d.reallocations, groups=[list(range(len(setups)))],
                       layout="sequence")
