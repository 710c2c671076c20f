"""Reproduce the paper: Figures 1–5, the error table, the run summary and (optionally) animations.

:func:`reproduce` runs every case with PECM and RKPM at the parameters of the scene files
(Table III for Models 1–5), and writes into ``out_dir``:

- ``<case>.png``: one figure per case in the paper's layout — four panels ρ, v, p, e against x,
  one column per method (PECM | RKPM), the exact solution as a black line, clouds coloured by
  district (left blue, right red), log scale on a panel whose exact values span more than three
  decades (Model 4 density and pressure). A run that stopped shows its last good state, and the
  column title says where and why it stopped.
- ``errors.md`` / ``errors.csv``: normalised L1 and L∞ errors (:mod:`pecm_jax.metrics`) per case ×
  method × field × district, with the run status; breakdowns are listed under the table.
- ``summary.md`` / ``summary.csv`` / ``summary.json``: steps, wall time, compile time, clouds,
  domain and district lengths, status, and interface diagnostics (gap between the districts,
  wall heating of the clouds next to the interface, maximum relative error).
- ``<case>.gif``, or ``<case>.mp4`` where ffmpeg is installed (``animate=True``): the run from
  snapshots, both methods overlaid.

Cases: the paper's ``model1`` … ``model5`` at ``dx``; ``sod`` and ``noh`` at their scene spacing
scaled by dx / 1 mm (so halving dx halves theirs too); ``sod720``: Sod with 720 clouds on
[−0.5, 0.5] (dx = 1/720, independent of ``dx``). A run that breaks down never stops the command:
runs use ``on_error='return'`` and the breakdown is reported.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .progress import bar as progress_bar
from .progress import write

__all__ = ["PAPER_MODELS", "CASES", "DEFAULT_CASES", "Case", "CaseRun", "Reproduction",
           "reproduce", "case_setup", "run_case", "plot_case", "animate_case", "animation_suffix",
           "error_rows",
           "errors_markdown", "summary_rows", "summary_markdown", "interface_diagnostics",
           "max_relative_error", "convergence_markdown", "PINNED_DX", "pinned_table",
           "write_pinned_table"]

PAPER_MODELS = ("model1", "model2", "model3", "model4", "model5")
MATERIAL_CASES = ("copper_impact", "al_steel_impact", "jwl_copper")
DEFAULT_CASES = PAPER_MODELS + ("sod", "sod720", "noh") + MATERIAL_CASES
_FLOOR = " (no-tension floor p ≥ 0 in run and exact solution)"
FIELDS = (("rho", "ρ [kg/m³]"), ("v", "v [m/s]"), ("p", "p [Pa]"), ("e", "e [J/kg]"))
FIELD_SYMBOL = {"rho": "ρ", "v": "v", "p": "p", "e": "e"}
DISTRICT_COLORS = ("tab:blue", "tab:red")
METHOD_MARKERS = {"pecm": "o", "rkpm": "x"}
REFERENCE_DX = 1.0e-3
TARGET_L1 = 0.02
PINNED_DX = 2.0e-3         # the resolution of the pinned error tables (tests/data/)
PINNED_COMMAND = ("python -c \"from pecm_jax.paper import write_pinned_table; "
                  "write_pinned_table('tests/data/paper_errors_2mm.json')\"")


@dataclass(frozen=True)
class Case:
    """One reproduction case: a shipped scene and how its spacing follows ``dx``.

    ``dx_rule``: ``'paper'`` (spacing = dx), ``'scaled'`` (scene spacing × dx / 1 mm) or
    ``'fixed'`` (``fixed_dx``).
    """

    name: str
    scene: str
    dx_rule: str = "paper"
    fixed_dx: float | None = None
    title: str = ""

    def spacing(self, scene, dx: float) -> float:
        if self.dx_rule == "paper":
            return dx
        if self.dx_rule == "scaled":
            return scene.dx * dx / REFERENCE_DX
        return float(self.fixed_dx)


CASES = {
    "model1": Case("model1", "model1", title="Figure 1 — Model 1: symmetric impact" + _FLOOR),
    "model2": Case("model2", "model2", title="Figure 2 — Model 2: dynamic equilibrium" + _FLOOR),
    "model3": Case("model3", "model3",
                   title="Figure 3 — Model 3: explosive against heavy metal" + _FLOOR),
    "model4": Case("model4", "model4", title="Figure 4 — Model 4: heavy metal into thin gas" + _FLOOR),
    "model5": Case("model5", "model5", title="Figure 5 — Model 5: separation and vacuum" + _FLOOR),
    "sod": Case("sod", "sod", "scaled", title="Sod shock tube"),
    "sod720": Case("sod720", "sod", "fixed", 1.0 / 720.0, title="Sod shock tube, 720 clouds"),
    "noh": Case("noh", "noh", "scaled", title="Planar Noh problem"),
    "blastwave": Case("blastwave", "blastwave", "fixed", 1.0 / 400.0,
                      title="PySPH's blast wave, 400 clouds"),
    "copper_impact": Case("copper_impact", "copper_impact",
                          title="Copper–copper plate impact, Mie–Grüneisen" + _FLOOR),
    "al_steel_impact": Case("al_steel_impact", "al_steel_impact",
                            title="Aluminium flyer onto steel, Mie–Grüneisen" + _FLOOR),
    "jwl_copper": Case("jwl_copper", "jwl_copper",
                       title="PBX-9404 products (JWL) against copper (metal: no-tension floor)"),
}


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

def _status_dict(st: dict) -> dict:
    return {k: st.get(k) for k in ("code", "name", "step", "time", "cloud", "district", "x",
                                   "quantity", "value")}


def status_text(st: dict) -> str:
    """Short human-readable run status: 'ok' or where, when and why a run stopped."""
    if st.get("code", 0) == 0:
        return "ok"
    s = f"stopped at step {st.get('step')} (t = {st.get('time', float('nan')):.4g} s): {st.get('name')}"
    if st.get("cloud", -1) is not None and st.get("cloud", -1) >= 0:
        s += (f"; cloud {st['cloud']} (district {st.get('district')}, x = {st.get('x', 0.0):.4g} m), "
              f"{st.get('quantity')} = {st.get('value', float('nan')):.4g}")
    elif st.get("quantity"):
        s += f"; {st.get('quantity')} = {st.get('value', float('nan')):.4g}"
    return s


def case_setup(case: Case | str, method: str, dx: float = REFERENCE_DX, params: dict | None = None,
               precision: str = "f64", options: dict | None = None, preset: str | None = None):
    """Build the :class:`~pecm_jax.scene.Setup` of ``case`` with ``method`` at paper spacing ``dx``
    (``preset``: :mod:`pecm_jax.presets`; it applies to PECM, RKPM keeps the baseline)."""
    from .scene import build, load_scene
    case = CASES[case] if isinstance(case, str) else case
    scene = load_scene(case.scene)
    if case.name != case.scene:
        scene = scene.replace(name=case.name)
    spacing = case.spacing(scene, dx)
    if scene.domain is None:
        scene = scene.replace(domain=fixed_domain(scene, spacing, case.spacing(scene, REFERENCE_DX)))
    from .presets import get_preset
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
    from .scene import build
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
    from .metrics import errors_against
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
    from .driver import estimate_steps, run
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
# tables

def error_rows(runs) -> list[dict]:
    """Flat rows (case, dx, method, field, district, L1_norm, Linf_norm, L1, Linf, ...)."""
    rows = []
    for cr in runs:
        if not cr.errors:
            rows.append({"case": cr.case.name, "dx": _case_dx(cr), "method": cr.method,
                         "field": "", "district": "", "L1_norm": "", "Linf_norm": "", "L1": "",
                         "Linf": "", "district_length": "", "t": "", "status": cr.status_text})
            continue
        for k, _ in FIELDS:
            for d in ("d0", "d1", "all"):
                e = cr.errors[k][d]
                rows.append({"case": cr.case.name, "dx": _case_dx(cr), "method": cr.method,
                             "field": k, "district": d, "L1_norm": e["L1_norm"],
                             "Linf_norm": e["Linf_norm"], "L1": e["L1"], "Linf": e["Linf"],
                             "district_length": (cr.errors["_length"].get(d) if d != "all" else
                                                 sum(cr.errors["_length"].values())),
                             "t": cr.result.t, "status": cr.status_text})
    return rows


def _case_dx(cr) -> float:
    return float(cr.setup.scene.dx) if cr.setup is not None else float("nan")


def _pct(v, bold_above=None) -> str:
    if v is None or v == "":
        return ""
    if not np.isfinite(v):
        return "**non-finite**"
    if v == 0.0:
        s = "0"
    elif abs(v) < 1e-4:
        s = f"{100 * v:.1e}"
    elif abs(v) >= 10:
        s = f"{100 * v:.3g}"
    else:
        s = f"{100 * v:.2f}"
    if bold_above is not None and v > bold_above:
        s = f"**{s}**"
    return s


def errors_markdown(runs, target: float | None = TARGET_L1) -> str:
    """The error table in Markdown: per case, method and district the normalised L1 and L∞ errors
    of ρ, v, p, e in percent. PECM L1 values of the paper's models above ``target`` are bold.
    Breakdowns are listed under the table."""
    head = ("| case | ΔX [mm] | method | district | L_d [mm] | " +
            " | ".join(f"L1 {FIELD_SYMBOL[k]}" for k, _ in FIELDS) + " | " +
            " | ".join(f"L∞ {FIELD_SYMBOL[k]}" for k, _ in FIELDS) + " | status |")
    lines = [head, "|" + "---|" * 5 + "---:|" * 8 + "---|"]
    notes = []
    for cr in runs:
        dxmm = f"{1e3 * _case_dx(cr):.4g}"
        if not cr.errors:
            lines.append(f"| {cr.case.name} | {dxmm} | {cr.method.upper()} | – | – |" +
                         " – |" * 8 + f" {cr.status_text} |")
            notes.append(f"- **{cr.case.name} / {cr.method.upper()}**: {cr.status_text}")
            continue
        bold = target if (cr.method == "pecm" and cr.case.name in PAPER_MODELS) else None
        st = "ok" if cr.ok else "**stopped** (last good state)"
        for d in ("d0", "d1"):
            e = cr.errors
            cells = [_pct(e[k][d]["L1_norm"], bold) for k, _ in FIELDS]
            cells += [_pct(e[k][d]["Linf_norm"]) for k, _ in FIELDS]
            dname = "left" if d == "d0" else "right"
            lines.append(f"| {cr.case.name} | {dxmm} | {cr.method.upper()} | {dname} | "
                         f"{1e3 * e['_length'][d]:.4g} | " + " | ".join(cells) + f" | {st} |")
        if not cr.ok:
            notes.append(f"- **{cr.case.name} / {cr.method.upper()}**: {cr.status_text}. "
                         f"Errors are those of the last good state (t = {cr.result.t:.4g} s, "
                         f"{cr.result.steps} steps) against the exact solution at that time.")
    out = "\n".join(lines)
    out += ("\n\nErrors in percent: L1 = Σ b_i |f_i − f_exact| / (L_d · max|f_exact|) over the "
            "district's clouds (L_d = Σ b_i, the district's current length), L∞ = max |f_i − "
            "f_exact| / max|f_exact|.")
    if target is not None:
        out += f" Bold: PECM L1 above the {100 * target:g} % target on the paper's models."
    if notes:
        out += "\n\nRuns that stopped:\n\n" + "\n".join(notes)
    return out + "\n"


def summary_rows(runs) -> list[dict]:
    rows = []
    for cr in runs:
        s, r, dg = cr.setup, cr.result, cr.diagnostics
        row = {"case": cr.case.name, "method": cr.method, "dx": _case_dx(cr)}
        if s is not None:
            row.update(n_left=s.n_left, n_right=s.n_right, n_ghost_per_side=s.n_ghost,
                       x_min=s.extent[0], x_max=s.extent[1],
                       length_left=s.n_left * s.scene.dx, length_right=s.n_right * s.scene.dx_right,
                       t_end=float(s.scene.t_end))
        if r is not None:
            row.update(t=r.t, steps=r.steps, wall_time=r.wall_time, compile_time=r.compile_time,
                       k_half=r.k_half, ok=r.ok)
        row["status"] = cr.status_text
        if r is not None:
            row["status_detail"] = json.dumps(_status_dict(r.status))
        for k in ("max_rel", "gap_dx", "gap_exact", "overlap", "x_contact", "x_contact_exact",
                  "e_rel_L", "e_rel_R", "rho_rel_L", "rho_rel_R"):
            if k in dg:
                row[k] = dg[k]
        rows.append(row)
    return rows


def _g(v, fmt=".3g"):
    if v is None or v == "":
        return "–"
    if isinstance(v, float) and not np.isfinite(v):
        return "nan" if np.isnan(v) else "inf"
    return format(v, fmt)


def summary_markdown(runs) -> str:
    """Run summary (steps, times, clouds, domain, status) and the interface diagnostics."""
    lines = ["| case | method | ΔX [mm] | clouds (L+R) | domain [mm] | steps | t [s] | wall [s] | "
             "compile [s] | status |", "|---|---|---:|---:|---|---:|---:|---:|---:|---|"]
    for row in summary_rows(runs):
        if "n_left" not in row:
            lines.append(f"| {row['case']} | {row['method'].upper()} | – | – | – | – | – | – | – | "
                         f"{row['status']} |")
            continue
        lines.append(
            f"| {row['case']} | {row['method'].upper()} | {1e3 * row['dx']:.4g} | "
            f"{row['n_left']}+{row['n_right']} | [{1e3 * row['x_min']:.4g}, {1e3 * row['x_max']:.4g}] | "
            f"{row.get('steps', '–')} | {_g(row.get('t'), '.4g')} | {_g(row.get('wall_time'), '.2f')} | "
            f"{_g(row.get('compile_time'), '.1f')} | {row['status']} |")
    lines += ["", "Interface diagnostics (at the time shown): gap between the last left and the "
              "first right cloud over ΔX (1 = lattice spacing; the exact vacuum width for Model 5 in "
              "brackets, over ΔX), contact position against u*·t, relative error of e and ρ of the "
              "cloud of each district next to the interface (wall heating: e high, ρ low), and the "
              "maximum relative error over all clouds and fields.", "",
              "| case | method | gap/ΔX | x_c [mm] | exact x_c [mm] | e err L | e err R | ρ err L | "
              "ρ err R | max rel. err |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in summary_rows(runs):
        if "max_rel" not in row:
            continue
        gap = _g(row["gap_dx"], ".3g")
        if row.get("gap_exact"):
            gap += f" ({row['gap_exact'] / row['dx']:.3g})"
        if row.get("overlap"):
            gap += f", {row['overlap']} crossed"
        pc = lambda v: "–" if v is None or not np.isfinite(v) else f"{100 * v:+.2f} %"
        lines.append(f"| {row['case']} | {row['method'].upper()} | {gap} | "
                     f"{1e3 * row['x_contact']:.4g} | {1e3 * row['x_contact_exact']:.4g} | "
                     f"{pc(row['e_rel_L'])} | {pc(row['e_rel_R'])} | {pc(row['rho_rel_L'])} | "
                     f"{pc(row['rho_rel_R'])} | {_g(row['max_rel'], '.3g')} |")
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, rows: list[dict]):
    keys = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def convergence_markdown(csv_a, csv_b, method: str = "pecm") -> str:
    """Compare two ``errors.csv`` (e.g. ΔX = 1 mm and 0.5 mm) per case, field and district:
    the normalised L1 at a and b, and two ratios a/b (> 1: the error falls with resolution):
    of the normalised L1, and of L1 / max|f_exact| (not divided by the district length, which
    shrinks with ΔX when the domain is auto-sized, so this ratio isolates the error itself)."""
    def load(p):
        out = {}
        with open(p) as fh:
            for r in csv.DictReader(fh):
                if r["method"] == method and r["field"] and r["district"] in ("d0", "d1"):
                    out[(r["case"], r["field"], r["district"])] = (
                        float(r["L1_norm"]), float(r["L1_norm"]) * float(r["district_length"]))
        return out
    a, b = load(csv_a), load(csv_b)
    cases = []
    for k in a:
        if k[0] not in cases:
            cases.append(k[0])
    lines = ["| case | district | " + " | ".join(
        f"L1 {FIELD_SYMBOL[k]} [%]: a → b (ratio; ratio of L1/max)" for k, _ in FIELDS) + " |",
        "|---|---|" + "---:|" * 4]
    for c in cases:
        for d in ("d0", "d1"):
            cells = []
            for k, _ in FIELDS:
                if (c, k, d) in a and (c, k, d) in b:
                    (va, la), (vb, lb) = a[(c, k, d)], b[(c, k, d)]
                    r1 = f"{va / vb:.2g}" if vb > 0 else "–"
                    r2 = f"{la / lb:.2g}" if lb > 0 else "–"
                    cells.append(f"{_pct(va)} → {_pct(vb)} ({r1}; {r2})")
                else:
                    cells.append("–")
            lines.append(f"| {c} | {'left' if d == 'd0' else 'right'} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def pinned_table(dx: float = PINNED_DX, models=PAPER_MODELS, methods=("pecm", "rkpm")) -> dict:
    """The error tables of ``models`` × ``methods`` at paper spacing ``dx`` as a JSON-able dict:
    for each run its status (``ok``, ``steps``, the status text) and the normalised L1 of ρ, v,
    p, e per district (the cells of :func:`errors_markdown`, as fractions, not percent).

    ``tests/test_paper_pinned.py`` holds the scheme to the table stored in
    ``tests/data/paper_errors_2mm.json``; :func:`write_pinned_table` regenerates it."""
    import jax
    runs = [run_case(name, method, dx, progress=False) for name in models for method in methods]
    out = {"dx": dx, "jax": jax.__version__, "command": PINNED_COMMAND, "runs": []}
    for cr in runs:
        if cr.failure:
            raise RuntimeError(f"{cr.case.name} / {cr.method}: {cr.failure}")
        l1 = {k: {d: cr.errors[k][d]["L1_norm"] for d in ("d0", "d1")} for k, _ in FIELDS}
        out["runs"].append({"case": cr.case.name, "method": cr.method, "ok": cr.ok,
                            "steps": cr.result.steps, "status": cr.status_text, "L1_norm": l1})
    return out


def write_pinned_table(path, dx: float = PINNED_DX, **kw) -> Path:
    """Write :func:`pinned_table` to ``path`` (JSON); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(pinned_table(dx, **kw), indent=1) + "\n")
    return path


# ---------------------------------------------------------------------------------------------
# figures

def _use_log(exact_vals) -> bool:
    v = np.asarray(exact_vals, float)
    v = v[np.isfinite(v)]
    return v.size > 0 and np.all(v > 0) and v.max() / v.min() > 1e3


def _panel(ax, key, f, xs, ex, method, log, ms=3.0):
    if ex is not None:
        ax.plot(xs, ex[key], "k-", lw=1.0, zorder=1, label="exact")
    y = np.asarray(f[key], float)
    below = np.zeros_like(y, bool)
    if log:
        floor = 0.3 * np.nanmin(ex[key][np.isfinite(ex[key])]) if ex is not None else None
        below = ~(y > 0)
        if floor is not None and below.any():
            y = np.where(below, floor, y)
    for d in (0, 1):
        sel = (f["district"] == d) & ~below
        ax.plot(f["x"][sel], y[sel], METHOD_MARKERS.get(method, "o"), ms=ms, mfc="none",
                mew=0.8, color=DISTRICT_COLORS[d], zorder=2,
                label="left district" if d == 0 else "right district")
        selb = (f["district"] == d) & below
        if selb.any():
            ax.plot(f["x"][selb], y[selb], "v", ms=ms + 1, color=DISTRICT_COLORS[d], zorder=3,
                    label=f"{int(selb.sum())} clouds ≤ 0 (drawn at floor)")
    if log:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)


def plot_case(case_runs, path=None, *, dpi: int = 80, n_exact: int = 1500, title: str | None = None):
    """One figure for one case: rows ρ, v, p, e; one column per method (e.g. PECM | RKPM). The
    exact solution is the black line; clouds are coloured by district. A run that stopped is
    drawn in its last good state and its column title says so. Returns the figure."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    runs = [cr for cr in case_runs if cr.result is not None]
    ncol = max(1, len(runs))
    fig, axes = plt.subplots(4, ncol, figsize=(4.6 * ncol + 0.6, 9.0), squeeze=False,
                             constrained_layout=True)
    case = case_runs[0].case
    for ci, cr in enumerate(runs):
        res = cr.result
        f = res.fields()
        sol = res.setup.scene.exact()
        lo, hi = float(np.min(f["x"])), float(np.max(f["x"]))
        xs = np.linspace(lo, hi, n_exact)
        ex = {k: np.asarray(v, float) for k, v in sol.sample(xs, res.t).items()} if res.t > 0 else None
        if ex is None:
            ex0 = {k: np.asarray(v, float) for k, v in sol.sample(xs, 1e-300).items()}
        for ri, (key, lab) in enumerate(FIELDS):
            ax = axes[ri, ci]
            exk = ex if ex is not None else ex0
            _panel(ax, key, f, xs, ex, cr.method, _use_log(exk[key]))
            if ci == 0:
                ax.set_ylabel(lab)
            if ri == 3:
                ax.set_xlabel("x [m]")
        head = f"{cr.method.upper()}  t = {res.t:.4g} s, {res.steps} steps"
        color = "black"
        if not res.ok:
            st = res.status
            head = (f"{cr.method.upper()}: STOPPED at step {st.get('step')}, t = {st.get('time', 0):.3g} s\n"
                    f"{st.get('name')}" + (f" ({st.get('quantity')}, cloud {st.get('cloud')}, "
                                           f"district {st.get('district')})"
                                           if st.get('cloud', -1) >= 0 else "") +
                    f"\nshown: last good state, t = {res.t:.3g} s")
            color = "darkred"
        axes[0, ci].set_title(head, fontsize=8.5, color=color)
    for cr in case_runs:
        if cr.result is None:
            fig.text(0.5, 0.01, f"{cr.method.upper()}: {cr.status_text}", ha="center", color="darkred")
    if runs:
        axes[0, 0].legend(fontsize=7, loc="best")
    sc = runs[0].setup.scene if runs else None
    fig.suptitle((title or case.title or case.name) +
                 (f"  (ΔX = {1e3 * sc.dx:.3g} mm)" if sc is not None else ""), fontsize=11)
    if path:
        fig.savefig(path, dpi=dpi)
    return fig


def animation_suffix() -> str:
    """The animation format :func:`reproduce` writes: ``'.mp4'`` where ffmpeg is on the PATH,
    else ``'.gif'``."""
    return ".mp4" if shutil.which("ffmpeg") else ".gif"


def animate_case(case_runs, path, *, fps: int = 8, dpi: int = 60, max_frames: int = 40) -> Path:
    """An animation of one case from the runs' snapshots (:class:`matplotlib.animation.FuncAnimation`):
    panels ρ, v, p, e, the methods overlaid (PECM circles, RKPM crosses), the exact solution at
    each frame's time as a line. One frame per snapshot time of the runs, at most
    ``max_frames`` (evenly chosen), ``fps`` frames per second. A run that stopped keeps its last
    frame. Axis limits are fixed from the exact solution and the PECM run.

    The format follows ``path``'s suffix: ``.gif`` is written with Pillow, ``.mp4`` with ffmpeg
    (a ``ValueError`` where ffmpeg is not on the PATH)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from .scheme import eos
    import equinox as eqx
    import jax.numpy as jnp

    path = Path(path)
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"{path}: an animation is a .gif or an .mp4")
    if path.suffix == ".mp4" and not shutil.which("ffmpeg"):
        raise ValueError(f"{path}: an MP4 needs ffmpeg on the PATH; write a .gif instead")
    runs = [cr for cr in case_runs if cr.result is not None and cr.result.snapshots is not None]
    if not runs:
        raise ValueError("no snapshots: run with snapshot_every")
    frames_by_run = []
    for cr in runs:
        sn = cr.result.snapshots
        setup = cr.result.setup
        real = np.asarray(setup.clouds.real)
        dist = np.asarray(setup.clouds.district)[real]
        frs = []
        for i in range(len(sn["t"])):
            cl = eqx.tree_at(lambda c: (c.rho, c.e), setup.clouds,
                             (jnp.asarray(sn["rho"][i]), jnp.asarray(sn["e"][i])))
            p, _ = eos(cl, setup.model.mats)
            frs.append({"t": float(sn["t"][i]), "x": sn["x"][i][real], "rho": sn["rho"][i][real],
                        "v": sn["v"][i][real], "e": sn["e"][i][real], "p": np.asarray(p)[real],
                        "district": dist})
        frames_by_run.append(frs)
    t_all = sorted({fr["t"] for frs in frames_by_run for fr in frs})
    if len(t_all) > max_frames:
        t_all = [t_all[i] for i in np.linspace(0, len(t_all) - 1, max_frames).round().astype(int)]
    sol = runs[0].result.setup.scene.exact()
    x_lo = min(float(np.min(fr["x"])) for fr in frames_by_run[0])
    x_hi = max(float(np.max(fr["x"])) for fr in frames_by_run[0])
    xs = np.linspace(x_lo, x_hi, 800)
    t_end = max(t_all)
    ex_all = [{k: np.asarray(v, float) for k, v in sol.sample(xs, max(t, 1e-300)).items()}
              for t in np.linspace(0, t_end, 6)]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6))
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=0.92, wspace=0.28, hspace=0.3)
    axes = axes.ravel()
    limits, logs = {}, {}
    for key, _ in FIELDS:
        vals = np.concatenate([e[key] for e in ex_all] + [fr[key] for fr in frames_by_run[0]])
        vals = vals[np.isfinite(vals)]
        logs[key] = _use_log(np.concatenate([e[key] for e in ex_all]))
        if logs[key]:
            v = vals[vals > 0]
            limits[key] = (v.min() / 3, v.max() * 3)
        else:
            lo, hi = vals.min(), vals.max()
            pad = 0.08 * (hi - lo if hi > lo else max(abs(hi), 1.0))
            limits[key] = (lo - pad, hi + pad)

    def pick(frs, t):
        best = frs[0]
        for fr in frs:
            if fr["t"] <= t + 1e-15 * max(1.0, abs(t)):
                best = fr
        return best

    lines = {}
    for ax, (key, lab) in zip(axes, FIELDS):
        lines[(key, "exact")], = ax.plot([], [], "k-", lw=1.0, label="exact")
        for cr in runs:
            for d in (0, 1):
                lines[(key, cr.method, d)], = ax.plot(
                    [], [], METHOD_MARKERS.get(cr.method, "o"), ms=3, mfc="none", mew=0.8,
                    color=DISTRICT_COLORS[d],
                    label=f"{cr.method.upper()} {'left' if d == 0 else 'right'}")
        if logs[key]:
            ax.set_yscale("log")
        ax.set_ylim(*limits[key])
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylabel(lab)
        ax.set_xlabel("x [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, loc="best")
    title = fig.suptitle("", fontsize=10)

    def draw(k):
        t = t_all[k]
        ex = {kk: np.asarray(v, float) for kk, v in sol.sample(xs, max(t, 1e-300)).items()}
        for key, _ in FIELDS:
            lines[(key, "exact")].set_data(xs, ex[key])
            for cr, frs in zip(runs, frames_by_run):
                fr = pick(frs, t)
                for d in (0, 1):
                    sel = fr["district"] == d
                    lines[(key, cr.method, d)].set_data(fr["x"][sel], fr[key][sel])
        stopped = [f"{cr.method.upper()} stopped at t = {cr.result.t:.3g} s"
                   for cr, frs in zip(runs, frames_by_run) if not cr.result.ok and t > frs[-1]["t"]]
        title.set_text(f"{runs[0].case.name}: t = {t:.4g} s" +
                       (("   [" + "; ".join(stopped) + "]") if stopped else ""))
        return list(lines.values()) + [title]

    writer = FFMpegWriter(fps=fps) if path.suffix == ".mp4" else PillowWriter(fps=fps)
    # no blitting: saving draws every frame whole, and a blitted figure title is not drawn
    anim = FuncAnimation(fig, draw, frames=len(t_all), repeat=False)
    anim.save(path, writer=writer, dpi=dpi)
    plt.close(fig)
    return path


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
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if isinstance(methods, str):
        methods = tuple(m for m in methods.split(",") if m)
    if isinstance(models, str):
        models = tuple(m for m in models.split(",") if m)
    unknown = [m for m in models if m not in CASES]
    if unknown:
        raise ValueError(f"unknown case(s) {unknown}; known: {list(CASES)}")
    bad = [m for m in methods if m not in ("pecm", "rkpm")]
    if bad:
        raise ValueError(f"unknown method(s) {bad}; choose from pecm, rkpm")
    # refuse bad parameters and options before any run (a run's own failure never stops the
    # command, so they would otherwise show only as a failure of every run)
    from .io import _checked_options, _checked_params
    params = _checked_params(params, "params") if params else params
    options = _checked_options(options, "options") if options else options
    from .presets import get_preset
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
    _write_csv(out / "errors.csv", error_rows(run_list))
    (out / "summary.md").write_text(f"# Run summary at ΔX = {1e3 * dx:.4g} mm\n\n"
                                    + summary_markdown(run_list))
    srows = summary_rows(run_list)
    _write_csv(out / "summary.csv", srows)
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
