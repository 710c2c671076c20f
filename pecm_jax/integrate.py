"""Time stepping (eqs. 4–5) inside ``lax.scan``, and the runtime status of a step.

One step: Δt = τ min_i h_i/(c_i + |v_i|) over active clouds (shortened so the last step lands
exactly on t_end), then the predictor ψ^{n+½} = ψ^n + ½Δt ψ̇^n (eq. 4) and the corrector
ψ^{n+1} = ψ^n + Δt ψ̇^{n+½} (eq. 5) for ψ = (ρ, e, v, x, h). Neighbour pairs are rebuilt at both
stages. Ghost clouds keep their state and move with their (far-field) velocity; padding clouds
never change.

A run is a ``lax.scan`` over blocks of steps, each block a ``jax.checkpoint``-ed inner scan, so
reverse-mode memory grows with the number of blocks, not of steps. Members past t_end, or whose
status is not OK, are frozen (the update is selected away), so a fixed step count can be
differentiated and batched.

Status: a run carries a :class:`Status`. A step that would overflow the neighbour capacity,
leave a cloud with a non-finite x or h (which would take it out of every pair; tested whatever
``check`` says), or (with ``check=True``) produce any non-finite value, ρ ≤ 0, a state outside
its EOS domain (e < 0 in an ideal gas), or a time step below 1e-6 of the first, is not taken: the state stays as it was before that step and the status
names the step, the time, the cloud and the quantity. The driver (:mod:`pecm_jax.driver`) turns it
into an exception or a returned report.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array

from .cells import (MAX_CANDIDATES, MAX_TABLE, STENCIL_MAX, CellCapacity, GatherCapacity,
                    PairCapacity, allocate_cells, allocate_gather, allocate_pair_list, compact,
                    find_gather, find_neighbours, find_pair_list, stencil_room)
from .engine import PAIR_ADJOINTS, PAIR_LOOPS, evaluate_rates
from .engine_nd import check_options_nd, evaluate_rates_nd
from .exceptions import InputError
from .kernels import get_kernel
from .neighbours import Capacity, find_pairs, uniform
from .registry import scheme_for
from .scheme import Options, Params, eos
from .schemes import Scheme
from .state import Clouds, MaterialTable
from .status import Code, Quantity

__all__ = ["Model", "ModelND", "Status", "Carry", "step", "advance", "simulate", "init_carry"]

OK, OVERFLOW, NONFINITE, RHO_NONPOS, E_NEG, DT_COLLAPSE, WALL_CROSSED = (
    Code.OK, Code.OVERFLOW, Code.NONFINITE, Code.RHO_NONPOS, Code.E_NEG, Code.DT_COLLAPSE,
    Code.WALL_CROSSED)


class Model(eqx.Module):
    """What a run needs besides the clouds and the parameters.

    ``mats`` and ``t_end`` are arrays (``t_end`` may differ per batch member); ``opts``,
    ``k_half`` and ``n_extra`` (neighbour capacity: the window half-width and the slots for
    pairs beyond it, :class:`~pecm_jax.neighbours.Capacity`), ``check`` (runtime diagnostics)
    and ``pair_loop`` (how the engine loops over the window, :func:`pecm_jax.engine.rates`)
    are static. ``batch_axis`` (static): the axis name of the ``jax.vmap`` a batch of models
    runs under, or None (:func:`pecm_jax.neighbours.uniform`).
    ``unroll_stages`` (static) traces the two stages of a step one after the other instead of
    through a two-trip loop: the same values and a larger program, without the loop's
    checkpointed trips in reverse mode (costs in docs/calibration.md: with frozen steps
    skipped, calibration's reverse mode is faster through the loop).
    ``pair_adjoint`` (static): how reverse mode differentiates each pair pass —
    ``'autodiff'`` (JAX transposes the traced pass; forward mode works too) or ``'pass'``
    (:func:`pecm_jax.engine.adjoint_pass`, a ``custom_vjp`` per pass: the same gradient, and
    ``jax.jvp``/``jax.jacfwd`` raise JAX's error for forward mode of a ``custom_vjp``).
    ``scheme`` (static): the term set and its trace-time flags
    (:class:`~pecm_jax.schemes.Scheme`); by default, and whenever the given one is for another
    method or terms than ``opts``, the registry's scheme of ``opts``
    (:func:`pecm_jax.registry.scheme_for`). Being static, it is part of every key under which
    a compiled program is kept: a variant (``dataclasses.replace(model.scheme, ...)``) compiles
    a program of its own.
    """

    mats: MaterialTable
    t_end: Array
    opts: Options = eqx.field(static=True)
    k_half: int = eqx.field(static=True)
    check: bool = eqx.field(static=True, default=True)
    unroll_stages: bool = eqx.field(static=True, default=False)
    n_extra: int = eqx.field(static=True, default=64)
    pair_loop: str = eqx.field(static=True, default="auto")
    pair_adjoint: str = eqx.field(static=True, default="autodiff")
    batch_axis: str | None = eqx.field(static=True, default=None)
    scheme: Scheme | None = eqx.field(static=True, default=None)

    def __post_init__(self):
        if not isinstance(self.opts, Options):
            raise TypeError(f"Model.opts must be a pecm_jax.Options, got {type(self.opts).__name__}")
        sch = self.scheme
        if sch is not None and not isinstance(sch, Scheme):
            raise TypeError(f"Model.scheme must be a pecm_jax.schemes.Scheme, got {sch!r}")
        if sch is None or (sch.method, sch.terms) != (self.opts.method, self.opts.terms):
            self.scheme = scheme_for(self.opts)

    def __check_init__(self):
        Capacity(self.k_half, self.n_extra)
        if self.pair_loop not in PAIR_LOOPS:
            raise ValueError(f"pair_loop must be one of {PAIR_LOOPS}, got {self.pair_loop!r}")
        if self.pair_adjoint not in PAIR_ADJOINTS:
            raise ValueError(f"pair_adjoint must be one of {PAIR_ADJOINTS}, "
                             f"got {self.pair_adjoint!r}")

    @property
    def capacity(self) -> Capacity:
        return Capacity(self.k_half, self.n_extra)

    def reallocated(self, need: int) -> "Model":
        """This model with room for ``need`` extra pairs (and headroom)."""
        return dataclasses.replace(self, n_extra=self.capacity.grown(need).n_extra)

    def faults(self, new: Clouds):
        """The boundary faults of a proposed state (:meth:`ModelND.faults`): none in 1D."""
        return []

    def stage_rates(self, at: Clouds, params: Params):
        """The neighbour pairs of ``at`` and the rates over them: (rates, overflow, the first
        cloud that overflowed, the count needed)."""
        pairs = find_pairs(at.x, at.h, at.active, self.capacity,
                           get_kernel(self.opts.kernel).support, self.opts.kernel_h,
                           self.batch_axis)
        r = evaluate_rates(at, pairs, self.mats, params, self.opts, self.pair_loop,
                           self.pair_adjoint, self.scheme)
        return r, pairs.overflow, pairs.first_overflow, pairs.need


#: when a step is refused for overflow (:meth:`ModelND.regrown`), a pair-list count whose
#: need is above FULL of its capacity grows to 1.5 × the need, and one whose capacity is
#: more than LOOSE × the need shrinks to 1.5 × the need (the new program is compiled anyway)
FULL = 0.85
LOOSE = 2.0


class ModelND(eqx.Module):
    """What a run in d = 1, 2, 3 dimensions needs besides the clouds (positions and velocities
    (N, d)) and the parameters: the materials and t_end (arrays), and, static, the options,
    the neighbour capacity (:class:`~pecm_jax.cells.PairCapacity`: the gather search's pair
    list, :func:`~pecm_jax.cells.find_pair_list`, free space and ``kernel_h='h_i'``, what
    free-space scenes use; :class:`~pecm_jax.cells.GatherCapacity`: the same search into a
    padded table, :func:`~pecm_jax.cells.find_gather`; or
    :class:`~pecm_jax.cells.CellCapacity`: the cell list of
    :func:`~pecm_jax.cells.find_neighbours`), the periodic axes ``box``
    (per axis None or (lo, hi), as :func:`pecm_jax.cells.find_neighbours` takes it), the number
    of clouds (for the memory bound), the diagnostics switch and the scheme. Runs through the
    same :func:`step`, :func:`advance` and driver as :class:`Model`; the pair engine is
    :func:`pecm_jax.engine_nd.evaluate_rates_nd` over the list or table."""

    mats: MaterialTable
    t_end: Array
    opts: Options = eqx.field(static=True)
    capacity: CellCapacity | GatherCapacity | PairCapacity = eqx.field(static=True)
    n_clouds: int = eqx.field(static=True)
    dim: int = eqx.field(static=True, default=2)
    box: tuple | None = eqx.field(static=True, default=None)
    check: bool = eqx.field(static=True, default=True)
    unroll_stages: bool = eqx.field(static=True, default=False)
    batch_axis: str | None = eqx.field(static=True, default=None)
    scheme: Scheme | None = eqx.field(static=True, default=None)
    walls: tuple = eqx.field(static=True, default=())
    mirrors: int = eqx.field(static=True, default=1)

    def __post_init__(self):
        if not isinstance(self.opts, Options):
            raise TypeError(f"ModelND.opts must be a pecm_jax.Options, got "
                            f"{type(self.opts).__name__}")
        if not isinstance(self.capacity, (CellCapacity, GatherCapacity, PairCapacity)):
            raise TypeError(f"ModelND.capacity must be a pecm_jax.cells.CellCapacity, "
                            f"GatherCapacity or PairCapacity, got {self.capacity!r}")
        sch = self.scheme
        if sch is not None and not isinstance(sch, Scheme):
            raise TypeError(f"ModelND.scheme must be a pecm_jax.schemes.Scheme, got {sch!r}")
        if sch is None or (sch.method, sch.terms) != (self.opts.method, self.opts.terms):
            self.scheme = scheme_for(self.opts)
        if self.dim not in (1, 2, 3):
            raise InputError(f"ModelND.dim must be 1, 2 or 3, got {self.dim!r}")
        if self.box is not None:
            if len(self.box) != self.dim:
                raise InputError(f"ModelND.box needs one entry per axis (d = {self.dim}), got "
                                 f"{self.box!r}")
            self.box = tuple(None if b is None else (float(b[0]), float(b[1]))
                             for b in self.box)
        check_options_nd(self.opts, self.dim)
        walls = []
        for wall in self.walls:
            if len(wall) != 3 or wall[0] not in range(self.dim) or wall[1] not in (0, 1):
                raise InputError(f"ModelND.walls: each wall is (axis < {self.dim}, side 0 or 1, "
                                 f"position), got {wall!r}")
            if self.box is not None and self.box[wall[0]] is not None:
                raise InputError(f"ModelND.walls: axis {wall[0]} is periodic and has a wall")
            walls.append((int(wall[0]), int(wall[1]), float(wall[2])))
        self.walls = tuple(walls)
        if isinstance(self.mirrors, bool) or not isinstance(self.mirrors, int) or self.mirrors < 1:
            raise InputError(f"ModelND.mirrors must be an integer >= 1, got {self.mirrors!r}")
        if isinstance(self.capacity, (GatherCapacity, PairCapacity)) and (
                self.opts.kernel_h != "h_i" or any(b is not None for b in self.box or ())):
            raise InputError(f"the gather search ({type(self.capacity).__name__}) finds the "
                             "pairs of kernel_h='h_i' in free space; a periodic box or "
                             "kernel_h='h_ij' takes the cell list (CellCapacity)")

    def reallocated(self, need) -> "ModelND":
        """This model with twice the capacity (the driver grows it from the state instead,
        :meth:`regrown`)."""
        cap = self.capacity
        if isinstance(cap, PairCapacity):
            cap = PairCapacity(2 * cap.candidates, 2 * cap.pairs, min(STENCIL_MAX, 2 * cap.stencil))
        elif isinstance(cap, GatherCapacity):
            cap = GatherCapacity(2 * cap.candidates, 2 * cap.per_cloud,
                                 min(STENCIL_MAX, 2 * cap.stencil))
        else:
            cap = CellCapacity(2 * cap.per_cell, 2 * cap.per_cloud)
        return dataclasses.replace(self, capacity=cap,
                                   mirrors=2 * self.mirrors if self.walls else self.mirrors)

    def regrown(self, clouds: Clouds, need_pairs: int = 0) -> "ModelND":
        """This model with room for the neighbours of ``clouds`` (the state before a refused
        step) with 1.5 × their needs (more than a first allocation's 1.25: a compressing flow
        keeps filling its cells, and each capacity is a compile of its own); on the cell list
        and the gather table never less than it has. On the pair list only what is full grows:
        the candidates and the pairs whose need (the state's, or for the pairs the refused
        step's ``need_pairs``) is above :data:`FULL` of their capacity, and the stencil, to
        :func:`~pecm_jax.cells.stencil_room` of the state's need, when the state fills it (the
        refused stage may reach one further; a stencil cell is cheap, where growing the lists
        for it would slow every later pass); a list more than
        :data:`LOOSE` × its need shrinks to 1.5 × it (a wider stencil has fewer candidates).
        Where nothing would grow, twice the capacity."""
        support = get_kernel(self.opts.kernel).support
        grown = self.with_room_for_mirrors(clouds, 1.5)
        clouds = grown.with_mirrors(clouds)[0]
        cap = self.capacity
        if isinstance(cap, PairCapacity):
            now = allocate_pair_list(clouds.x, clouds.h, clouds.active, support, headroom=1.0)

            def fit(need, have):
                sized = int(math.ceil(1.5 * need / 64.0)) * 64
                if need > FULL * have:
                    return max(have, sized)
                return sized if have > LOOSE * need else have
            new = PairCapacity(fit(now.candidates, cap.candidates),
                               fit(max(now.pairs, int(need_pairs)), cap.pairs),
                               max(cap.stencil, stencil_room(now.stencil, self.dim))
                               if now.stencil >= cap.stencil else cap.stencil)
        elif isinstance(cap, GatherCapacity):
            new = allocate_gather(clouds.x, clouds.h, clouds.active, support, headroom=1.5)
            new = GatherCapacity(max(new.candidates, cap.candidates),
                                 max(new.per_cloud, cap.per_cloud),
                                 min(STENCIL_MAX, max(cap.stencil + 1,
                                                      stencil_room(new.stencil, self.dim))))
        else:
            new = allocate_cells(clouds.x, clouds.h, clouds.active, support,
                                 self.opts.kernel_h, self.box, headroom=1.5)
            new = CellCapacity(max(new.per_cell, cap.per_cell), max(new.per_cloud, cap.per_cloud))
        if new == cap and grown.mirrors == self.mirrors:
            return self.reallocated(0)
        return dataclasses.replace(grown, capacity=new)

    def mirror_need(self, clouds: Clouds) -> int:
        """The most mirror clouds any wall of this model needs for ``clouds`` (outside jit)."""
        if not self.walls:
            return 0
        big = dataclasses.replace(self, mirrors=max(1, int(clouds.x.shape[0]) * 4))
        return int(big.with_mirrors(clouds)[2])

    def with_room_for_mirrors(self, clouds: Clouds, headroom: float = 1.25) -> "ModelND":
        """This model with mirror slots for ``clouds`` (``headroom`` × the need; never fewer
        than it has)."""
        if not self.walls:
            return self
        need = self.mirror_need(clouds)
        return dataclasses.replace(self, mirrors=max(self.mirrors,
                                                     int(math.ceil(headroom * max(need, 1)))))

    def with_mirrors(self, at: Clouds):
        """``at`` and, after it, the mirror images of the clouds within a reach (support ·
        the largest h) of each wall, taken wall after wall (so a corner's clouds get the image
        through both walls): a mirror is its cloud reflected through the wall's plane, its
        normal velocity reversed, every other field the same, a ghost (it sees and is seen,
        and is never advanced). Each wall has ``mirrors`` slots (static); the unused ones are
        inactive. Returns (clouds, overflow, the most slots a wall needed)."""
        if not self.walls:
            return at, jnp.asarray(False), jnp.asarray(0, jnp.int32)
        support = get_kernel(self.opts.kernel).support
        big = jnp.asarray(jnp.finfo(at.x.dtype).max, at.x.dtype)
        reach = jnp.max(jnp.where(at.active, support * at.h, -big))
        m = self.mirrors
        ext, over, need = at, jnp.asarray(False), jnp.asarray(0, jnp.int32)
        for axis, side, pos in self.walls:
            dist = (ext.x[:, axis] - pos) if side == 0 else (pos - ext.x[:, axis])
            src, used, n_sel, _ = compact(ext.active & (dist < reach), m)
            img = jax.tree_util.tree_map(lambda a: a[src], ext)
            normal = (jnp.arange(self.dim) == axis)[None, :]
            img = eqx.tree_at(lambda c: (c.x, c.v, c.ghost, c.active), img,
                              (jnp.where(normal, 2.0 * pos - img.x, img.x),
                               jnp.where(normal, -img.v, img.v),
                               jnp.ones((m,), bool), used))
            ext = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), ext, img)
            over = over | (n_sel > m)
            need = jnp.maximum(need, n_sel.astype(jnp.int32))
        return ext, over, need

    def faults(self, new: Clouds):
        """The boundary faults of a proposed state, as :func:`_diagnose` takes them: a real
        cloud on the far side of a wall (status ``WALL_CROSSED``, the cloud and its x)."""
        out = []
        real = new.active & ~new.ghost
        for axis, side, pos in self.walls:
            dist = (new.x[:, axis] - pos) if side == 0 else (pos - new.x[:, axis])
            out.append((WALL_CROSSED, Quantity.X, real & (dist < 0.0), new.x[:, axis]))
        return out

    def fits(self) -> bool:
        """The table (and the gather search's candidate list) within the memory bounds
        (:data:`pecm_jax.cells.MAX_TABLE`, :data:`pecm_jax.cells.MAX_CANDIDATES`)."""
        cap = self.capacity
        if isinstance(cap, PairCapacity):
            return cap.fits()
        if isinstance(cap, GatherCapacity):
            return (self.n_clouds * cap.per_cloud <= MAX_TABLE
                    and cap.candidates <= MAX_CANDIDATES)
        return cap.entries(self.n_clouds) <= MAX_TABLE

    def stage_rates(self, at: Clouds, params: Params):
        """The neighbour table of ``at`` and the rates over it: (rates, overflow, the first
        cloud that overflowed, the counts needed packed as in :meth:`reallocated`)."""
        if at.x.ndim != 2 or at.x.shape[1] != self.dim:
            raise InputError(f"the model is {self.dim}-dimensional and the clouds' positions "
                             f"have shape {tuple(at.x.shape)}")
        support = get_kernel(self.opts.kernel).support
        if self.walls:
            n = at.x.shape[0]
            ext, over_m, need_m = self.with_mirrors(at)
            r, over, first, need = dataclasses.replace(self, walls=()).stage_rates(ext, params)
            r = jax.tree_util.tree_map(lambda a: a[:n] if a.ndim >= 1 else a, r)
            r = self._refused_if(over_m, r)
            return (r, over | over_m, jnp.where(over_m, -1, first).astype(jnp.int32),
                    jnp.where(over_m, need_m, need).astype(jnp.int32))
        if isinstance(self.capacity, PairCapacity):
            pl = find_pair_list(at.x, at.h, at.active, self.capacity, support)
            r = evaluate_rates_nd(at, pl, self.mats, params, self.opts, self.scheme, self.box,
                                  self.batch_axis)
            return self._refused_if(pl.overflow, r), pl.overflow, pl.first_overflow, pl.need_pairs
        if isinstance(self.capacity, GatherCapacity):
            t, _ = find_gather(at.x, at.h, at.active, self.capacity, support)
        else:
            t = find_neighbours(at.x, at.h, at.active, self.capacity, support,
                                self.opts.kernel_h, self.box)
        r = evaluate_rates_nd(at, t, self.mats, params, self.opts, self.scheme, self.box,
                              self.batch_axis)
        return self._refused_if(t.overflow, r), t.overflow, t.first_overflow, t.need_cloud

    @staticmethod
    def _refused_if(overflow, r):
        """Rates over a list or table that overflowed miss pairs: they are not applied (zero),
        so that the step is refused as an overflow, which the driver reallocates, and not for
        the state those rates would make."""
        return jax.tree_util.tree_map(
            lambda a: jnp.where(overflow, jnp.zeros_like(a), a)
            if jnp.issubdtype(a.dtype, jnp.floating) else a, r)


class Status(eqx.Module):
    code: Array       # int32, a pecm_jax.status.Code (0 = OK)
    step: Array       # int32, the step that was refused
    time: Array       # time at the start of that step
    cloud: Array      # int32, the offending cloud (-1 if none)
    quantity: Array   # int32, a pecm_jax.status.Quantity (-1 if none)
    value: Array      # the offending value

    @classmethod
    def ok(cls, dtype):
        i = lambda v: jnp.asarray(v, jnp.int32)
        return cls(i(0), i(-1), jnp.asarray(0, dtype), i(-1), i(-1), jnp.asarray(0, dtype))


class Carry(eqx.Module):
    """The state a run carries from step to step. ``fallback_steps``: the steps taken in which
    the n_c = 1 correction of some real cloud fell back to n_c = 0 (a singular moment matrix,
    :func:`pecm_jax.scheme.singular_moments`); ``fallback_max``: the most clouds that did so in
    one rate evaluation. ``need_max``: the most neighbour pairs beyond the window any accepted
    stage needed (0 when the window held every pair)."""

    clouds: Clouds
    t: Array
    step: Array      # steps taken
    dt0: Array       # first time step (for the collapse test)
    status: Status
    fallback_steps: Array
    fallback_max: Array
    need_max: Array


def init_carry(clouds: Clouds, t0: float = 0.0) -> Carry:
    dt = clouds.x.dtype
    i0 = jnp.asarray(0, jnp.int32)
    return Carry(clouds, jnp.asarray(t0, dt), i0, jnp.asarray(0, dt), Status.ok(dt), i0, i0, i0)


def speed(v):
    """|v| of every cloud: v of shape (N,) (1D) or (N, d) (a guarded norm: its gradient is
    finite at v = 0)."""
    if v.ndim == 1:
        return jnp.abs(v)
    v2 = jnp.sum(v * v, axis=-1)
    pos = v2 > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, v2, 1.0)), 0.0)


def _rows(mask, a):
    """A per-cloud mask broadcast against a per-cloud field (a vector field has shape (N, d))."""
    return mask if a.ndim == 1 else mask[:, None]


def _vdot(a, b):
    """a · b per cloud (the product in 1D)."""
    return a * b if a.ndim == 1 else jnp.sum(a * b, axis=-1)


def stable_dt(clouds: Clouds, c, tau):
    """Δt = τ min_i h_i/(c_i + |v_i|) over active clouds (text under eq. 5)."""
    big = jnp.asarray(jnp.finfo(clouds.x.dtype).max, clouds.x.dtype)
    local = clouds.h / (c + speed(clouds.v))
    return tau * jnp.min(jnp.where(clouds.active, local, big))


def _apply(c0: Clouds, r, dt) -> Clouds:
    """ψ = ψ0 + dt ψ̇ for movable clouds; ghosts only move (x += dt v); padding stays.

    For a scheme that evolves the total energy (``r.E`` given), E = e + v²/2 is updated,
    E = E0 + dt Ė, and e = E − v²/2 with the updated v: then Σ m E changes by dt Σ m Ė (zero
    for a conservative scheme) up to round-off, at both stages.

    For a scheme that evolves the volumes (``r.V`` given), V = m/ρ is updated, V = V0 + dt V̇,
    then ρ = m/V and h = h0 V/V0 (in 1D h ∝ V, the exact solution of dh/dt = −(h/ρ) dρ/dt):
    Σ V changes by dt Σ V̇ exactly. (A linear update of ρ itself would not keep Σ V: over a
    shock it leaves a density error that depends on Δt, not on ΔX, e.g. Noh's plateau 1.3 %
    light at τ = 0.25; docs/accurate_scheme.md.)"""
    mov = c0.active & ~c0.ghost
    upd = lambda a, da: a + jnp.where(_rows(mov, a), dt * da, 0.0)
    x = c0.x + jnp.where(_rows(c0.active, c0.x), dt * r.x, 0.0)
    v = upd(c0.v, r.v)
    if r.V is None:
        rho, h = upd(c0.rho, r.rho), upd(c0.h, r.h)
    else:
        pos = mov & (c0.rho > 0.0)
        vol0 = c0.m / jnp.where(pos, c0.rho, 1.0)
        vol = vol0 + dt * r.V
        ok = pos & (vol > 0.0)
        # a volume that would not stay positive gives ρ ≤ 0: the step is refused (RHO_NONPOS)
        rho = jnp.where(ok, c0.m / jnp.where(ok, vol, 1.0),
                        jnp.where(pos, -jnp.abs(c0.rho), c0.rho))
        h = jnp.where(ok, c0.h * vol / vol0, c0.h)
    if r.E is None:
        e = upd(c0.e, r.e)
    else:
        # e = E − v²/2 written as e0 + (dt Ė − ½(v − v0)(v + v0)): the change of e without the
        # cancellation of E against v²/2 (a cold gas moving at km/s keeps e = 0 exactly)
        kin = (0.5 * (v - c0.v) * (v + c0.v) if v.ndim == 1          # the 1D arithmetic
               else 0.5 * _vdot(v - c0.v, v + c0.v))
        de = dt * r.E - kin
        e_new = c0.e + de
        # a round-off sign flip of an e that starts ≥ 0 (ideal gas at e ≈ 0) is set to 0: at
        # most 64 ulp of the cloud's energy scale, the only departure from exact conservation
        tiny = 64.0 * jnp.finfo(e_new.dtype).eps * (jnp.abs(c0.e)
                                                    + 0.5 * (_vdot(c0.v, c0.v) + _vdot(v, v)))
        e_new = jnp.where((e_new < 0.0) & (e_new > -tiny) & (c0.e >= 0.0), 0.0, e_new)
        e = jnp.where(mov, e_new, c0.e)
    return eqx.tree_at(lambda c: (c.x, c.v, c.rho, c.e, c.h), c0, (x, v, rho, e, h))


def _first_bad(bad, values):
    """(any, index, value) of the first True in ``bad``."""
    k = jnp.argmax(bad).astype(jnp.int32)
    return jnp.any(bad), k, values[k]


def _diagnose(new: Clouds, mats: MaterialTable, dt_cfl, dt0, overflow, first_over, need,
              check: bool, batch_axis: str | None = None, faults=()):
    """Status code, cloud, quantity and value of the first problem with the proposed step (for
    a neighbour overflow the value is the number of extra pairs needed)."""
    dtype = new.x.dtype
    code = jnp.where(overflow, OVERFLOW, OK).astype(jnp.int32)
    cloud = jnp.where(overflow, first_over, -1).astype(jnp.int32)
    qty = jnp.where(overflow, Quantity.PAIRS, -1).astype(jnp.int32)
    val = jnp.where(overflow, need, 0).astype(dtype)
    real = new.active & ~new.ghost
    cands = []
    # a non-finite x or h takes the cloud out of every pair (pecm_jax.neighbours.find_pairs):
    # tested even without the diagnostics, so that such a run never ends as "ok"
    quantities = ((Quantity.X, Quantity.V, Quantity.RHO, Quantity.E, Quantity.H) if check
                  else (Quantity.X, Quantity.H))
    for q in quantities:
        a = getattr(new, q.label)
        if a.ndim == 2:        # a vector (N, d): non-finite where any component is
            a = jnp.sum(a, axis=-1)
        cands.append((NONFINITE, q, real & ~jnp.isfinite(a), a))
    if check:
        cands.append((RHO_NONPOS, Quantity.RHO, real & (new.rho <= 0.0), new.rho))
        outside = mats.inadmissible(new.rho, new.e, new.material)   # outside its EOS domain
        cands.append((E_NEG, Quantity.E, real & outside, new.e))
    cands.extend(faults)        # the model's boundary faults (a wall crossed), tested always

    def locate(found):
        code, cloud, qty, val = found
        for c_code, qi, bad, a in reversed(cands):     # the first listed wins
            anyb, k, v = _first_bad(bad, a)
            code = jnp.where(anyb, c_code, code)
            cloud = jnp.where(anyb, k, cloud)
            qty = jnp.where(anyb, qi, qty)
            val = jnp.where(anyb, v, val)
        return code, cloud, qty, val

    # One fused test of every condition; the offending cloud is located only when one fails
    # (a normal step pays a single reduction, not one argmax per condition).
    any_bad = uniform(jnp.any(functools.reduce(jnp.logical_or, [c[2] for c in cands])),
                      batch_axis)
    # a refused value wins over an overflow: a non-finite state is not a reason to reallocate
    code, cloud, qty, val = jax.lax.cond(any_bad, locate, lambda f: f, (code, cloud, qty, val))
    if not check:
        return code, cloud, qty, val
    collapse = (dt0 > 0) & (dt_cfl < 1e-6 * dt0) & (code == OK)
    code = jnp.where(collapse, DT_COLLAPSE, code)
    qty = jnp.where(collapse, Quantity.DT, qty)
    val = jnp.where(collapse, dt_cfl, val)
    return code, cloud, qty, val


def step(carry: Carry, model: Model, params: Params) -> Carry:
    """One predictor–corrector step (eqs. 4–5); frozen when done or after a refused step."""
    cl = carry.clouds
    done = (carry.t >= model.t_end) | (carry.status.code != OK)
    _, c = eos(cl, model.mats)
    dt_cfl = stable_dt(cl, c, params.tau)
    remaining = model.t_end - carry.t
    last = dt_cfl >= remaining
    dt = jnp.where(last, remaining, dt_cfl)

    # Both stages run through one traced body (a two-trip loop), so the rates are compiled once:
    # stage 0 evaluates at ψ^n and gives ψ^{n+½} = ψ^n + ½Δt ψ̇^n (eq. 4); stage 1 evaluates at
    # ψ^{n+½} and gives ψ^{n+1} = ψ^n + Δt ψ̇^{n+½} (eq. 5).
    def stage(k, state):
        at, over, first, need, fb = state
        r, s_over, s_first, s_need = model.stage_rates(at, params)
        frac = jnp.where(k == 0, 0.5, 1.0).astype(dt.dtype)
        nxt = _apply(cl, r, frac * dt)
        first = jnp.where(over, first, s_first)
        return (nxt, over | s_over, first, jnp.maximum(need, s_need),
                jnp.maximum(fb, r.fallback))

    i0 = jnp.asarray(0, jnp.int32)
    init = (cl, jnp.asarray(False), jnp.asarray(-1, jnp.int32), i0, i0)
    if model.unroll_stages:
        new, overflow, first_over, need, fallback = stage(1, stage(0, init))
    else:
        # each trip checkpointed: reverse mode then stacks one state per trip, not every
        # intermediate of the rates (forward runs unaffected)
        new, overflow, first_over, need, fallback = jax.lax.fori_loop(
            0, 2, jax.checkpoint(stage), init)

    dt0 = jnp.where(carry.step == 0, dt_cfl, carry.dt0)
    code, cloud, qty, val = _diagnose(new, model.mats, dt_cfl, dt0, overflow, first_over,
                                      need, model.check, model.batch_axis, model.faults(new))
    ok = code == OK
    adv = ~done & ok
    clouds = jax.tree_util.tree_map(lambda a, b: jnp.where(adv, a, b), new, cl)
    fail = ~done & ~ok
    st = carry.status
    status = Status(code=jnp.where(fail, code, st.code), step=jnp.where(fail, carry.step, st.step),
                    time=jnp.where(fail, carry.t, st.time), cloud=jnp.where(fail, cloud, st.cloud),
                    quantity=jnp.where(fail, qty, st.quantity), value=jnp.where(fail, val, st.value))
    t = jnp.where(adv, jnp.where(last, model.t_end, carry.t + dt), carry.t)
    fell = adv & (fallback > 0)
    return Carry(clouds=clouds, t=t, step=carry.step + adv.astype(jnp.int32),
                 dt0=jnp.where(adv, dt0, carry.dt0), status=status,
                 fallback_steps=carry.fallback_steps + fell.astype(jnp.int32),
                 fallback_max=jnp.where(fell, jnp.maximum(carry.fallback_max, fallback),
                                        carry.fallback_max),
                 need_max=jnp.where(adv, jnp.maximum(carry.need_max, need), carry.need_max))


def advance(carry: Carry, model: Model, params: Params, n_blocks: int, block: int,
            save: bool = False, early_exit: bool = False, skip_done: bool = False):
    """``n_blocks × block`` steps: an outer ``lax.scan`` over ``jax.checkpoint``-ed inner scans.

    Returns ``(carry, snapshots)``; with ``save`` the snapshots are the carry's clouds and time
    after every block (leading axis ``n_blocks``), else ``None``.

    ``early_exit`` (forward only, without ``save``): the outer loop is a ``lax.while_loop`` that
    stops after the first block at whose end the run is done (t_end reached or a step refused),
    so the frozen steps of the chunk's remaining blocks are not executed; the state is the same.
    Returns ``(carry, blocks run)``. Not reverse-differentiable (a while loop).

    ``skip_done``: each step is a ``lax.cond`` that skips the work of a frozen step (the run
    done, or a step refused) instead of computing it and selecting it away: the same state,
    and a fixed step count larger than the run needs costs little more than the run, in the
    forward and in reverse mode (calibration). Under ``jax.vmap`` the cond becomes a select,
    which computes both sides.
    """

    # Each step is checkpointed too: reverse mode then keeps one carry per step of the block
    # being differentiated instead of every intermediate of every step (forward runs are
    # unaffected).
    one = jax.checkpoint(lambda cc: step(cc, model, params))
    if skip_done:
        take = one
        # under a vmap: skipped when every member is frozen (a frozen member's step leaves
        # it as it is, so the branches agree and the cond stays a branch)
        frozen = lambda cc: uniform((cc.t >= model.t_end) | (cc.status.code != OK),
                                    model.batch_axis, every=True)
        one = lambda cc: jax.lax.cond(frozen(cc), lambda c: c, take, cc)

    @jax.checkpoint
    def inner(c):
        c, _ = jax.lax.scan(lambda cc, _: (one(cc), None), c, None, length=block)
        return c

    if early_exit:
        if save:
            raise ValueError("advance: early_exit cannot save the state after every block")

        def more(state):
            i, c = state
            # not done as step() reads it (a NaN time is not done: it keeps stepping)
            return (i < n_blocks) & ~(c.t >= model.t_end) & (c.status.code == OK)

        n_run, carry = jax.lax.while_loop(more, lambda s: (s[0] + 1, inner(s[1])),
                                          (jnp.asarray(0, jnp.int32), carry))
        return carry, n_run

    def outer(c, _):
        c = inner(c)
        out = (c.clouds, c.t, c.step) if save else None
        return c, out

    return jax.lax.scan(outer, carry, None, length=n_blocks)


def simulate(clouds: Clouds, model: Model, params: Params, n_steps: int, block: int = 50,
             skip_done: bool = False) -> Carry:
    """A whole run as one pure, jittable, differentiable function: at most ``n_steps`` steps
    (rounded up to whole blocks); steps after t_end are frozen no-ops. Check
    ``carry.t == model.t_end`` and ``carry.status.code == 0`` on the result.

    ``skip_done``: frozen steps are skipped by a ``lax.cond`` (:func:`advance`), so a step
    count larger than the run needs costs little.

    For reverse mode, trace it as :mod:`pecm_jax.calibrate` does: ``model`` with
    ``pair_loop='vmapped'`` and ``skip_done=True`` (costs in docs/calibration.md)."""
    n_blocks = max(1, -(-int(n_steps) // int(block)))
    carry, _ = advance(init_carry(clouds), model, params, n_blocks, block, skip_done=skip_done)
    return carry
