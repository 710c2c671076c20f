"""The stress matrix: extreme two-district Riemann problems, run in batches and classified.

Shared by ``benchmarks/stress.py`` (the full matrix, ``docs/stability.md``) and the reduced
matrix of ``tests/test_stability.py``.

Case design (documented in ``docs/stability.md``):

- The left district is the *heavy* one, ρ_H = 2·10⁴ kg/m³ (Model 4's metal); the right
  (light) district has ρ_L = ρ_H / density_ratio (density_ratio = 10⁵ is Model 4's 0.2 kg/m³).
- The heavy side carries the high pressure p_H = 2·10¹⁰ Pa (Model 4's); the light side has
  p_L = p_H / pressure_ratio, or p_L = 0 for ``pressure_ratio = inf``.
- Velocity jump Δv = v_left − v_right (> 0: impact, < 0: separation), v_left = +Δv/2,
  v_right = −Δv/2.
- ``material = 'ideal'``: both districts are ideal gases, γ = 1.4 (heavy) and 1.4 (light).
  ``material = 'stiffened'``: the heavy district is Model 4's metal (γ = 5, c0² = 2.5·10⁷ m²/s²,
  ρ0 = ρ_H, no tension: p ≥ 0, as in the exact solver), the light one Model 4's gas (γ = 1.5).
- Layout: equal spacing ΔX = 1 mm in both districts (as in the paper; equal-mass spacing would
  need ΔX_light = ΔX · density_ratio), ``n_per_district`` clouds each on a fixed domain
  [−nΔX, nΔX], h0 = 1.5 ΔX, so every case of a matrix has the same array shape and can be
  batched with ``jax.vmap``.
- t_end: the fastest wave travels ``reach`` (default 0.5) of a district length into the
  material (relative to the material's initial velocity), measured from the exact solution, so
  every case resolves the same number of smoothing lengths of its fastest wave and no wave
  reaches the boundary ghosts.

Classification of a run, in this order:

- ``silent``: a state the scheme produced has a non-finite x, v, ρ, e or h in a real cloud,
  ρ ≤ 0, or a non-finite time (at the end of a chunk of steps or of the run), or the final
  state is outside its EOS domain, and no diagnostic refused it (:func:`silent_state`);
- ``stopped``: a step was refused (status code ≠ 0), or the step limit was reached;
- ``accurate``: completed, and the error ≤ ``bound``; else ``inaccurate``.

With the runtime diagnostics on (``check=True``) a step that would produce a silent state is
refused, so a run ends silent only if a diagnostic misses it. With them off (``check=False``)
only the neighbour-overflow refusal remains, the classes are what the scheme itself produces,
and :func:`run_one` ends a run at the first chunk that ends non-finite or with ρ ≤ 0.

The error is the largest
over f ∈ {ρ, v, p} and both districts d of L1_{f,d} / (L_d · S_{f,d}): L1_{f,d} = Σ_i b_i
|f_i − f_exact,i| over the real clouds of district d (:func:`pecm_jax.metrics.errors`; the
exact solution's vacuum, v = e = NaN, is masked), L_d = Σ_i b_i, and S the largest exact |f| at
t_end over the clouds' extent — per district for ρ, over both for v and p, which are continuous
across the contact (:func:`error_scales`). f_exact,i is the exact state of cloud i's own
material nearest to x_i (:func:`own_material_positions`); the same measure sampled at x_i
itself is kept as ``error_at_x``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
import warnings

import numpy as np

from .exceptions import InputError
from .integrate import init_carry
from .materials import Material
from .metrics import errors_against
from .progress import bar as progress_bar
from .scene import District, Scene, build
from .scheme import eos
from .status import Code
from .driver import drive, final_report, initial_capacity
from .driver import estimate_steps

__all__ = ["Case", "DENSITY_RATIOS", "PRESSURE_RATIOS", "VELOCITY_JUMPS", "MATERIALS",
           "METHODS", "BOUND", "CLASSES", "matrix", "scene_of", "run_one", "run_setup",
           "run_cases", "summarise", "silent_state"]

DENSITY_RATIOS = tuple(10.0 ** k for k in range(9))                 # 1 … 1e8
PRESSURE_RATIOS = tuple(10.0 ** k for k in range(0, 11, 2)) + (math.inf,)   # 1 … 1e10, inf
VELOCITY_JUMPS = (0.0, 1e3, -1e3, 5e3, -5e3, 2e4, -2e4)             # m/s
MATERIALS = ("ideal", "stiffened")
METHODS = ("pecm", "rkpm")
BOUND = 0.1     # accuracy bound on the largest normalised L1 error (see docs/stability.md)
CLASSES = ("accurate", "inaccurate", "stopped", "silent")

RHO_HEAVY = 2.0e4
P_HIGH = 2.0e10
DX = 1.0e-3


@dataclasses.dataclass(frozen=True)
class Case:
    material: str
    density_ratio: float
    pressure_ratio: float
    dv: float

    @property
    def label(self) -> str:
        pr = "inf" if math.isinf(self.pressure_ratio) else f"{self.pressure_ratio:.0e}"
        return (f"{self.material}/rho{self.density_ratio:.0e}/p{pr}/dv{self.dv / 1e3:+g}km/s")


def matrix(density_ratios=DENSITY_RATIOS, pressure_ratios=PRESSURE_RATIOS,
           velocity_jumps=VELOCITY_JUMPS, materials=MATERIALS) -> list[Case]:
    return [Case(m, float(d), float(p), float(v)) for m, d, p, v in
            itertools.product(materials, density_ratios, pressure_ratios, velocity_jumps)]


def _materials(kind: str):
    if kind == "ideal":
        return Material(gamma=1.4, name="heavy gas"), Material(gamma=1.4, name="light gas")
    if kind == "stiffened":
        return (Material(gamma=5.0, c0sq=2.5e7, rho0=RHO_HEAVY, no_tension=True, name="metal"),
                Material(gamma=1.5, name="gas"))
    raise InputError(f"stress material must be one of {MATERIALS}, got {kind!r}")


def scene_of(case: Case, n_per_district: int = 100, reach: float = 0.5,
             options: tuple = ()) -> Scene:
    """The :class:`~pecm_jax.scene.Scene` of a stress case (see the module docstring)."""
    mh, ml = _materials(case.material)
    rho_l = RHO_HEAVY / case.density_ratio
    p_l = 0.0 if math.isinf(case.pressure_ratio) else P_HIGH / case.pressure_ratio
    left = District.make(mh, RHO_HEAVY, 0.5 * case.dv, p=P_HIGH, where=f"{case.label} heavy")
    right = District.make(ml, rho_l, -0.5 * case.dv, p=p_l, where=f"{case.label} light")
    length = n_per_district * DX
    probe = Scene(name=case.label, left=left, right=right, t_end=1.0, dx=DX,
                  domain=(-length, length), options=options)
    sol = probe.exact()
    need = max(left.v - sol.min_speed(), sol.max_speed() - right.v, 1e-300)
    return probe.replace(t_end=reach * length / need)


@dataclasses.dataclass
class Outcome:
    case: Case
    method: str
    cls: str            # accurate | inaccurate | stopped | silent
    error: float        # largest normalised L1 (nan unless completed)
    errors: dict        # per field and district
    status: dict
    steps: int
    t: float
    t_end: float
    wall: float = 0.0
    error_at_x: float = math.nan   # the same measure with the exact solution sampled at x_i
    check: bool = True             # the runtime diagnostics were on


def own_material_positions(sol, t, x, district):
    """Where each cloud meets the exact solution of *its own* material: its position, clamped
    to its material's side of the exact contact (or free surface) at time t. A cloud that lags
    or leads the exact contact by δ is then compared with its own material's state there, not
    with the other material's (which, across a density jump of 10^8, would count ρ_heavy·δ as
    an error of the light district)."""
    edge_l = sol.x0 + sol.u_star_L * t
    edge_r = sol.x0 + sol.u_star_R * t
    left = np.minimum(x, np.nextafter(edge_l, -np.inf))
    right = np.maximum(x, edge_r)
    return np.where(np.asarray(district) == 0, left, right)


def error_scales(sol, t, x_lo, x_hi, n=4001) -> dict:
    """Normalisers S[f][d] of the accuracy measure: the largest exact |f| at time t on
    [x_lo, x_hi] — per district for ρ (discontinuous at the contact), over both districts for
    v and p (continuous there); 1 where that is 0 (a field identically zero)."""
    ex = sol.sample(np.linspace(x_lo, x_hi, n), t)
    left = ex["region"] <= 2
    right = ex["region"] >= 4
    amax = lambda a, m: float(np.max(np.abs(a[m & np.isfinite(a)]), initial=0.0)) or 1.0
    everywhere = np.ones_like(left)
    return {"rho": (amax(ex["rho"], left), amax(ex["rho"], right)),
            "v": (amax(ex["v"], everywhere),) * 2, "p": (amax(ex["p"], everywhere),) * 2}


def silent_state(clouds, t, mats=None) -> bool:
    """Whether a state is one the diagnostics exist to refuse: a non-finite x, v, ρ, e or h in
    a real cloud, ρ ≤ 0 there, or a non-finite time (a NaN time step); with ``mats`` (a
    :class:`~pecm_jax.state.MaterialTable`) also a state outside its EOS domain (e < 0 in an
    ideal gas)."""
    real = np.asarray(clouds.real)
    fin = all(np.all(np.isfinite(np.asarray(getattr(clouds, k))[real]))
              for k in ("x", "v", "rho", "e", "h"))
    if not (fin and math.isfinite(t) and np.all(np.asarray(clouds.rho)[real] > 0)):
        return True
    return mats is not None and bool(np.any(np.asarray(
        mats.inadmissible(clouds.rho, clouds.e, clouds.material))[real]))


def _evaluate(case, method, setup, clouds, t, steps, status_rep, bound):
    t_end = float(setup.model.t_end)
    check = setup.model.check
    if silent_state(clouds, t, setup.model.mats):
        return Outcome(case, method, "silent", math.nan, {}, status_rep, steps, t, t_end,
                       check=check)
    done = status_rep["code"] == Code.OK and t >= t_end
    if not done:
        return Outcome(case, method, "stopped", math.nan, {}, status_rep, steps, t, t_end,
                       check=check)
    mats = setup.model.mats
    p, _ = eos(clouds, mats)
    real = np.asarray(clouds.real)
    sol = setup.scene.exact()
    x, b, dist = np.asarray(clouds.x), np.asarray(clouds.b), np.asarray(clouds.district)
    fields = (np.asarray(clouds.rho), np.asarray(clouds.v), np.asarray(p), np.asarray(clouds.e))
    scale = error_scales(sol, t_end, x[real].min(), x[real].max())
    per, per_x = ({f: {} for f in ("rho", "v", "p")} for _ in range(2))
    for target, xs in ((per, own_material_positions(sol, t_end, x, dist)), (per_x, x)):
        err = errors_against(sol, t_end, xs, *fields, b, dist, real)
        for f in target:
            for d in (0, 1):
                length = float(np.sum(b[real & (dist == d)]))
                target[f][f"d{d}"] = float(err[f][f"d{d}"]["L1"]) / (length * scale[f][d])
    worst = max(v for d in per.values() for v in d.values())
    worst_x = max(v for d in per_x.values() for v in d.values())
    cls = "accurate" if worst <= bound else "inaccurate"
    return Outcome(case, method, cls, worst, per, status_rep, steps, t, t_end,
                   error_at_x=worst_x, check=check)


def run_one(setup, max_steps: int, chunk_steps: int = 100, block: int = 25,
            max_reallocations: int = 4):
    """Advance ``setup`` to t_end through the driver's loop (:func:`pecm_jax.driver.drive`:
    chunks, overflow reallocation, status; cases of one shape share one compiled chunk).
    With the diagnostics off (``setup.model.check`` False) a chunk that ends in a
    :func:`silent_state` ends the run there (nothing would refuse it; a NaN time never reaches
    t_end). Returns (clouds, t, steps, status report)."""
    model = initial_capacity(setup.model, setup.clouds)
    halt = None if model.check else (lambda c: silent_state(c.clouds, float(c.t)))
    d = drive(init_carry(setup.clouds), model, setup.params, limit=max_steps,
              chunk_steps=chunk_steps, block=block, max_reallocations=max_reallocations,
              halt=halt)
    carry, model = d.carry, d.model
    t, steps = float(carry.t), int(carry.step)
    rep = final_report(carry.status, carry.clouds, model, t=t,
                       t_end=t if d.halted else float(model.t_end), steps=steps,
                       limit=max_steps, reallocations=d.reallocations,
                       method=model.opts.method)
    rep["k_half"], rep["n_extra"] = model.k_half, model.n_extra
    return carry.clouds, t, steps, rep


def run_setup(case: Case, setup, *, step_factor: int = 20, bound: float = BOUND,
              chunk_steps: int = 100, max_reallocations: int = 4) -> Outcome:
    """Run the built ``setup`` of ``case`` (:func:`run_one`) and classify it (:class:`Outcome`).
    A run that has not reached t_end after ``step_factor`` × its initial-step estimate is
    stopped (step limit)."""
    cap = step_factor * estimate_steps(setup) + 100
    tc = time.perf_counter()
    clouds, t, steps, rep = run_one(setup, cap, chunk_steps=chunk_steps,
                                    max_reallocations=max_reallocations)
    wall = time.perf_counter() - tc
    return dataclasses.replace(_evaluate(case, setup.model.opts.method, setup, clouds, t, steps,
                                         rep, bound), wall=wall)


def run_cases(cases, method: str, *, n_per_district: int = 100, step_factor: int = 20,
              k_half: int | None = None, options: dict | None = None, check: bool = True,
              bound: float = BOUND, progress: bool = True, reach: float = 0.5,
              chunk_steps: int = 100, max_reallocations: int = 4,
              preset: str | None = None) -> list[Outcome]:
    """Run ``cases`` with ``method`` one after another and classify each (:class:`Outcome`),
    with the runtime diagnostics on (``check=True``) or off (what the scheme itself produces).

    All cases of a matrix have one padded shape, so they share one compiled chunk; they run
    one after another (batching them with ``jax.vmap`` is not used: docs/stability.md). ``progress``: a bar of the cases (:func:`pecm_jax.progress.bar`: on a
    terminal, never with ``False``)."""
    opts = tuple(sorted((options or {}).items()))
    out = []
    bar = progress_bar(len(cases), method, progress, unit="case")
    for c in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = build(scene_of(c, n_per_district, reach=reach, options=opts), method,
                      k_half=k_half, check=check, preset=preset)
        out.append(run_setup(c, s, step_factor=step_factor, bound=bound,
                             chunk_steps=chunk_steps, max_reallocations=max_reallocations))
        bar.update(1)
    bar.close()
    return out


def summarise(outcomes, max_density_ratio: float = math.inf) -> dict:
    """Counts per class (cases with density_ratio ≤ ``max_density_ratio``)."""
    sel = [o for o in outcomes if o.case.density_ratio <= max_density_ratio]
    counts = {k: sum(o.cls == k for o in sel) for k in CLASSES}
    counts["total"] = len(sel)
    counts["completed"] = counts["accurate"] + counts["inaccurate"]
    return counts


def status_name(code: int) -> str:
    """The words of a status code (:class:`pecm_jax.status.Code`)."""
    return Code(code).text
