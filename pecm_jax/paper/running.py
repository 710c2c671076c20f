"""Running the reproduction: the setups and runs of the cases, their errors and interface
diagnostics, and :func:`reproduce`, the ``pecm-jax paper`` command.

:func:`reproduce` runs every case with PECM and RKPM at the parameters of the scene files
(Table III for Models 1–5), and writes into ``out_dir``:

- ``<case>.png``: one figure per case in the paper's layout (:func:`~pecm_jax.paper.plot_case`) —
  four panels ρ, v, p, e against x, one column per method (PECM | RKPM), the exact solution as a
  black line, clouds coloured by district (left blue, right red), log scale on a panel whose
  exact values span more than three decades (Model 4 density and pressure). A run that stopped
  shows its last good state, and the column title says where and why it stopped.
- ``errors.md`` / ``errors.csv``: normalised L1 and L∞ errors (:mod:`pecm_jax.metrics`) per case ×
  method × field × district, with the run status; breakdowns are listed under the table.
- ``summary.md`` / ``summary.csv`` / ``summary.json``: steps, wall time, compile time, clouds,
  domain and district lengths, status, and interface diagnostics (gap between the districts,
  wall heating of the clouds next to the interface, maximum relative error).
- ``<case>.gif``, or ``<case>.mp4`` where ffmpeg is installed (``animate=True``): the run from
  snapshots, both methods overlaid (:func:`~pecm_jax.paper.animate_case`).

Cases (:mod:`pecm_jax.paper.cases`): the paper's ``model1`` … ``model5`` at ``dx``; ``sod`` and
``noh`` at their scene spacing scaled by dx / 1 mm (so halving dx halves theirs too); ``sod720``:
Sod with 720 clouds on [−0.5, 0.5] (dx = 1/720, independent of ``dx``). A run that breaks down
never stops the command: runs use ``on_error='return'`` and the breakdown is reported.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..exceptions import InputError
from ..plotting import PANEL_FIELDS as FIELDS
from ..progress import bar as progress_bar
from ..progress import write
from ..status import describe
from ..tables import write_csv
from .animation import animate_case, animation_suffix
from .cases import CASES, DEFAULT_CASES, REFERENCE_DX, Case
from .figures import plot_case
from .reporting import errors_markdown, error_rows, summary_markdown, summary_rows
from ..scene import build, load_scene
from ..presets import get_preset
from ..metrics import errors_against
from ..driver import estimate_steps, run
from ..io import _checked_options, _checked_params

__all__ = ["CaseRun", "Reproduction", "reproduce", "case_setup", "run_case", "status_text",
           "fixed_domain", "interface_diagnostics", "max_relative_error"]


@dataclass
class CaseRun:
    """One case × method: the setup, the :class:`~pecm_jax.driver.Result`, errors, diagnostics."""

    case: Case
    method: str
    dx: float
    setup: object = None
    result: object = None
    errors: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    failure: str = ""          # a Python exception (the command never crashes), else ""

    @property
    def ok(self) -> bool:
        return self.result is not None and self.result.ok and not self.failure

    @property
    def status_text(self) -> str:
        if self.failure:
            return f"error: {self.failure}"
        if self.result is None:
            return "not run"
        return status_text(self.result.status)


@dataclass
class Reproduction:
    """What :func:`reproduce` returns: the runs and the files written."""

    dx: float
    out_dir: Path
    runs: dict                 # (case, method) -> CaseRun
    files: dict                # kind -> list of Paths
    wall_time: float = 0.0

    def run(self, case: str, method: str) -> CaseRun:
        return self.runs[(case, method)]


# ---------------------------------------------------------------------------------------------
# running

def status_text(st: dict) -> str:
    """Short run status for tables and figures: 'ok' or where, when and why a run stopped
    (:func:`pecm_jax.status.describe` to 4 digits, without the method)."""
    return describe(st, digits=4, method=False)


def case_setup(case: Case | str, method: str, dx: float = REFERENCE_DX, params: dict | None = None,
               precision: str = "f64", options: dict | None = None, preset: str | None = None):
    """Build the :class:`~pecm_jax.scene.Setup` of ``case`` with ``method`` at paper spacing ``dx``
    (``preset``: :mod:`pecm_jax.presets`; it applies to PECM, RKPM keeps the baseline)."""
    case = CASES[case] if isinstance(case, str) else case
    scene = load_scene(case.scene)
    if scene.name != case.name:       # sod720; a scene file named otherwise inside
        scene = scene.replace(name=case.name)
    spacing = case.spacing(scene, dx)
    if scene.domain is None:
        scene = scene.replace(domain=fixed_domain(scene, spacing, case.spacing(scene, REFERENCE_DX)))
    if preset is not None and method not in get_preset(preset).methods:
        preset = None
    return build(scene, method, dx=spacing, params=params, precision=precision, options=options,
                 preset=preset)


def fixed_domain(scene, spacing: float, reference_spacing: float) -> tuple[float, float]:
    """The domain of a refinement study: the union of the scene's auto-sized domains at
    ``spacing`` and at ``reference_spacing`` (ΔX = 1 mm).

    An auto-sized domain is the disturbed length plus 6 kernel supports, so it shrinks with ΔX;
    the normalised L1 divides by the district length, and an error of fixed width (a smeared
    shock) would then look larger on a finer run. On one domain for every ΔX ≤ 1 mm the
    normalised errors of two resolutions compare like for like."""
    exts = [build(scene, "pecm", dx=d, pad_multiple=1).extent for d in (spacing, reference_spacing)]
    lo = min(e[0] for e in exts)
    hi = max(e[1] for e in exts)
    # whole cells of the finer spacing on both sides of the interface
    x0, d_l, d_r = scene.interface, spacing, scene.replace(dx=spacing).dx_right
    lo = x0 - math.ceil((x0 - lo) / d_l - 1e-9) * d_l
    hi = x0 + math.ceil((hi - x0) / d_r - 1e-9) * d_r
    return (lo, hi)


def max_relative_error(fields: dict, exact: dict) -> float:
    """max over clouds and ρ, v, p, e of |f − f_exact| / |f_exact| where f_exact ≠ 0 is finite
    (for a field that is zero everywhere, the absolute error)."""
    worst = 0.0
    for k, _ in FIELDS:
        fx = np.asarray(exact[k], float)
        f = np.asarray(fields[k], float)
        ok = np.isfinite(fx) & (fx != 0.0)
        if ok.any():
            worst = max(worst, float(np.max(np.abs(f[ok] - fx[ok]) / np.abs(fx[ok]))))
        zero = np.isfinite(fx) & (fx == 0.0)
        if zero.any() and not ok.any():
            worst = max(worst, float(np.max(np.abs(f[zero]))))
        if not np.all(np.isfinite(f)):
            return float("inf")
    return worst


def interface_diagnostics(result) -> dict:
    """Quantities the paper's claims are about, measured at the material interface.

    - ``gap``: distance between the last left cloud and the first right cloud, and ``gap_dx`` that
      distance over the initial spacing (1 = initial lattice; the clouds are ordered in x unless
      a run went wrong, then ``overlap`` > 0 counts the right clouds left of the last left cloud);
      ``gap_exact``: the exact vacuum width (Model 5), else 0.
    - ``x_contact`` (mean of the two interface clouds) against ``x_contact_exact`` (u*·t, or the
      midpoint of the vacuum).
    - ``e_rel_L/R``, ``rho_rel_L/R``: relative error of e and ρ of the cloud of each district next
      to the interface (wall heating shows as e too high and ρ too low there).
    - ``max_rel``: :func:`max_relative_error` over all real clouds.
    """
    f = result.fields()
    sc = result.setup.scene
    sol = sc.exact()
    t = result.t
    ex = {k: np.asarray(v) for k, v in sol.sample(f["x"], t).items()}
    d = f["district"]
    xl, xr = f["x"][d == 0], f["x"][d == 1]
    il = np.flatnonzero(d == 0)[np.argmax(xl)]
    ir = np.flatnonzero(d == 1)[np.argmin(xr)]
    gap = float(f["x"][ir] - f["x"][il])
    if sol.vacuum:
        w = sol.waves[1]
        x_c = sc.interface + 0.5 * (w.speed + w.tail_speed) * t
        gap_exact = (w.tail_speed - w.speed) * t
    else:
        x_c = sc.interface + sol.u_star * t
        gap_exact = 0.0

    # the exact value just inside each district at the interface (sampled on the own side)
    x_in_l = min(f["x"][il], x_c - 1e-12 * max(1.0, abs(x_c)))
    x_in_r = max(f["x"][ir], x_c + 1e-12 * max(1.0, abs(x_c)))
    exl = {k: float(np.asarray(v)[0]) for k, v in sol.sample(np.asarray([x_in_l]), t).items()}
    exr = {k: float(np.asarray(v)[0]) for k, v in sol.sample(np.asarray([x_in_r]), t).items()}

    def rel_side(k, i, exs):
        fx = exs[k]
        if not np.isfinite(fx) or fx == 0.0:
            return float("nan")
        return float((f[k][i] - fx) / abs(fx))

    return {
        "gap": gap, "gap_dx": gap / sc.dx, "gap_exact": float(gap_exact),
        "overlap": int(np.sum(xr < f["x"][il])),
        "x_contact": float(0.5 * (f["x"][il] + f["x"][ir])), "x_contact_exact": float(x_c),
        "e_rel_L": rel_side("e", il, exl), "e_rel_R": rel_side("e", ir, exr),
        "rho_rel_L": rel_side("rho", il, exl), "rho_rel_R": rel_side("rho", ir, exr),
        "rho_edge_L": float(f["rho"][il]), "rho_edge_R": float(f["rho"][ir]),
        "max_rel": max_relative_error(f, ex),
    }


def _errors(result) -> dict:
    f = result.fields()
    err = errors_against(result.setup.scene.exact(), result.t, f["x"], f["rho"], f["v"], f["p"],
                         f["e"], f["m"] / f["rho"], f["district"], f["active"])
    out = {}
    for k, per in err.items():
        out[k] = {d: {m: float(np.asarray(v)) for m, v in vals.items()} for d, vals in per.items()}
    b = f["m"] / f["rho"]
    out["_length"] = {f"d{d}": float(np.sum(b[f["district"] == d])) for d in (0, 1)}
    return out


def run_case(case: Case | str, method: str, dx: float = REFERENCE_DX, *, params: dict | None = None,
             options: dict | None = None, snapshot_every: int | None = None, n_frames: int = 0, progress: bool = True,
             preset: str | None = None) -> CaseRun:
    """Build and run one case with ``method``; never raises for a run that breaks down.

    When a run stops, :func:`pecm_jax.driver.run` returns the state just before the refused step.
    """
    case = CASES[case] if isinstance(case, str) else case
    cr = CaseRun(case=case, method=method, dx=dx)
    try:
        setup = case_setup(case, method, dx, params, options=options, preset=preset)
        cr.setup = setup
        if n_frames and not snapshot_every:
            snapshot_every = max(1, estimate_steps(setup) // n_frames)
        res = run(setup, snapshot_every=snapshot_every, progress=progress, on_error="return")
        cr.result = res
        cr.errors = _errors(res)
        cr.diagnostics = interface_diagnostics(res)
    except Exception as exc:  # the command must never crash on one case
        cr.failure = f"{type(exc).__name__}: {exc}"
    return cr


# ---------------------------------------------------------------------------------------------
# the command

def reproduce(dx: float = REFERENCE_DX, out_dir="results", methods=("pecm", "rkpm"),
              models=DEFAULT_CASES, animate: bool = False, params: dict | None = None,
              options: dict | None = None, progress: bool = True, dpi: int = 80, n_frames: int = 40,
              preset: str | None = None) -> Reproduction:
    """Run ``models`` × ``methods`` at paper spacing ``dx`` and write figures, tables, summary.

    - ``models``: case names of :data:`CASES` (``model1`` … ``model5``, ``sod``, ``sod720``,
      ``noh``).
    - ``params``: scheme parameters overriding the scenes' (Table III), e.g. ``{'delta': 0.2}``.
    - ``options``: scheme :class:`~pecm_jax.scheme.Options` overriding the scenes', e.g.
      ``{'kernel_h': 'h_ij', 'heat_pairs': 'same_material'}`` (see docs/paper_reproduction.md).
    - ``preset``: a scheme preset for the PECM runs (:mod:`pecm_jax.presets`, e.g.
      ``'accurate'``); RKPM runs keep the paper's baseline.
    - ``animate``: also an animation per case (:func:`animate_case`; runs keep ~``n_frames``
      snapshots): ``<case>.mp4`` where ffmpeg is on the PATH, else ``<case>.gif``.
    - ``progress``: a bar of the runs and each run's own (:func:`pecm_jax.progress.bar`: on a
      terminal), and a line per run with its size, cost and status (stderr); none with
      ``False``.

    Never raises for a run that breaks down or fails; see the tables. Returns a
    :class:`Reproduction`.
    """

    if isinstance(methods, str):
        methods = tuple(m for m in methods.split(",") if m)
    if isinstance(models, str):
        models = tuple(m for m in models.split(",") if m)
    unknown = [m for m in models if m not in CASES]
    if unknown:
        raise InputError(f"unknown case(s) {unknown}; known: {list(CASES)}")
    bad = [m for m in methods if m not in ("pecm", "rkpm")]
    if bad:
        raise InputError(f"unknown method(s) {bad}; choose from pecm, rkpm")
    # refuse bad parameters and options before any run (a run's own failure never stops the
    # command, so they would otherwise show only as a failure of every run)
    params = _checked_params(params, "params") if params else params
    options = _checked_options(options, "options") if options else options
    # an unknown preset lists the known ones, a clash with the options names both: before any run
    get_preset(preset).resolve("pecm", options or {}, {}, {}, where="--options")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"figures": [], "animations": [], "tables": []}
    runs = {}
    t0 = time.perf_counter()
    log = write if progress else (lambda s: None)
    log(f"pecm-jax paper: {len(models)} cases × {len(methods)} methods at ΔX = {1e3 * dx:.4g} mm "
        f"-> {out}")
    bar = progress_bar(len(models) * len(methods), "paper", progress, unit="run")
    for name in models:
        case = CASES[name]
        case_runs = []
        for method in methods:
            bar.set_description(f"paper {name} {method.upper()}")
            cr = run_case(case, method, dx, params=params, options=options, n_frames=n_frames if animate else 0,
                          progress=progress, preset=preset)
            bar.update(1)
            runs[(name, method)] = cr
            case_runs.append(cr)
            if cr.result is not None:
                r = cr.result
                log(f"{name} {method.upper()}: {cr.setup.n_left}+{cr.setup.n_right} clouds, "
                    f"{r.steps} steps, wall {r.wall_time:.2f} s, compile {r.compile_time:.1f} s — "
                    f"{cr.status_text}")
            else:
                log(f"{name} {method.upper()}: {cr.status_text}")
        try:
            fig = plot_case(case_runs, out / f"{name}.png", dpi=dpi)
            plt.close(fig)
            files["figures"].append(out / f"{name}.png")
        except Exception as exc:  # pragma: no cover - a figure must not stop the command
            log(f"  figure for {name} failed: {type(exc).__name__}: {exc}")
        if animate:
            try:
                files["animations"].append(animate_case(case_runs,
                                                        out / f"{name}{animation_suffix()}"))
            except Exception as exc:  # pragma: no cover
                log(f"  animation for {name} failed: {type(exc).__name__}: {exc}")
    bar.close()
    run_list = list(runs.values())
    (out / "errors.md").write_text(f"# Normalised errors at ΔX = {1e3 * dx:.4g} mm\n\n"
                                   + errors_markdown(run_list))
    write_csv(out / "errors.csv", error_rows(run_list))
    (out / "summary.md").write_text(f"# Run summary at ΔX = {1e3 * dx:.4g} mm\n\n"
                                    + summary_markdown(run_list))
    srows = summary_rows(run_list)
    write_csv(out / "summary.csv", srows)
    meta = {"dx": dx, "methods": list(methods), "models": list(models), "params": params or {},
            "options": options or {}, "runs": srows}
    (out / "summary.json").write_text(json.dumps(meta, indent=2, default=_json_default))
    files["tables"] = [out / n for n in ("errors.md", "errors.csv", "summary.md", "summary.csv",
                                          "summary.json")]
    wall = time.perf_counter() - t0
    log(f"pecm-jax paper: done in {wall:.1f} s; wrote {len(files['figures'])} figures"
        + (f", {len(files['animations'])} animations" if animate else "")
        + f", tables in {out}")
    return Reproduction(dx=dx, out_dir=out, runs=runs, files=files, wall_time=wall)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    return str(o)
