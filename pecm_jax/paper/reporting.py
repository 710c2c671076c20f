"""The reproduction's tables: error and summary rows, their Markdown tables (percent cells, PECM
L1 above the target in bold on the paper's models, breakdowns listed under the table, interface
diagnostics), the convergence comparison of two ``errors.csv``, and the pinned error table of
``tests/data/paper_errors_2mm.json``. Markdown and CSV go through :mod:`pecm_jax.tables`.
"""

from __future__ import annotations

import csv
import json

import numpy as np

from ..plotting import FIELD_SYMBOL
from ..plotting import PANEL_FIELDS as FIELDS
from ..tables import markdown
from .cases import PAPER_MODELS

__all__ = ["error_rows", "errors_markdown", "summary_rows", "summary_markdown",
           "convergence_markdown", "TARGET_L1"]

TARGET_L1 = 0.02


def _status_dict(st: dict) -> dict:
    return {k: st.get(k) for k in ("code", "name", "step", "time", "cloud", "district", "x",
                                   "quantity", "value")}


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
    headers = (["case", "ΔX [mm]", "method", "district", "L_d [mm]"]
               + [f"L1 {FIELD_SYMBOL[k]}" for k, _ in FIELDS]
               + [f"L∞ {FIELD_SYMBOL[k]}" for k, _ in FIELDS] + ["status"])
    rows, notes = [], []
    for cr in runs:
        dxmm = f"{1e3 * _case_dx(cr):.4g}"
        if not cr.errors:
            rows.append([cr.case.name, dxmm, cr.method.upper(), "–", "–"] + ["–"] * 8
                        + [cr.status_text])
            notes.append(f"- **{cr.case.name} / {cr.method.upper()}**: {cr.status_text}")
            continue
        bold = target if (cr.method == "pecm" and cr.case.name in PAPER_MODELS) else None
        st = "ok" if cr.ok else "**stopped** (last good state)"
        for d in ("d0", "d1"):
            e = cr.errors
            cells = [_pct(e[k][d]["L1_norm"], bold) for k, _ in FIELDS]
            cells += [_pct(e[k][d]["Linf_norm"]) for k, _ in FIELDS]
            dname = "left" if d == "d0" else "right"
            rows.append([cr.case.name, dxmm, cr.method.upper(), dname,
                         f"{1e3 * e['_length'][d]:.4g}"] + cells + [st])
        if not cr.ok:
            notes.append(f"- **{cr.case.name} / {cr.method.upper()}**: {cr.status_text}. "
                         f"Errors are those of the last good state (t = {cr.result.t:.4g} s, "
                         f"{cr.result.steps} steps) against the exact solution at that time.")
    out = markdown(rows, headers, "l" * 5 + "r" * 8 + "l")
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
                       k_half=r.k_half, ok=r.ok, n_c_fallback_steps=r.fallback_steps,
                       n_c_fallback_max=r.fallback_max)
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
    rows = []
    for row in summary_rows(runs):
        if "n_left" not in row:
            rows.append([row["case"], row["method"].upper()] + ["–"] * 8 + [row["status"]])
            continue
        fb = row.get("n_c_fallback_steps", 0)
        fallback = f"{fb} ({row.get('n_c_fallback_max', 0)})" if fb else "0"
        rows.append([row["case"], row["method"].upper(), f"{1e3 * row['dx']:.4g}",
                     f"{row['n_left']}+{row['n_right']}",
                     f"[{1e3 * row['x_min']:.4g}, {1e3 * row['x_max']:.4g}]",
                     row.get("steps", "–"), _g(row.get("t"), ".4g"),
                     _g(row.get("wall_time"), ".2f"), _g(row.get("compile_time"), ".1f"),
                     fallback, row["status"]])
    runs_table = markdown(rows, ["case", "method", "ΔX [mm]", "clouds (L+R)", "domain [mm]",
                                 "steps", "t [s]", "wall [s]", "compile [s]",
                                 "n_c fallback steps (most clouds)", "status"],
                          "llrrlrrrrrl")
    pc = lambda v: "–" if v is None or not np.isfinite(v) else f"{100 * v:+.2f} %"
    rows = []
    for row in summary_rows(runs):
        if "max_rel" not in row:
            continue
        gap = _g(row["gap_dx"], ".3g")
        if row.get("gap_exact"):
            gap += f" ({row['gap_exact'] / row['dx']:.3g})"
        if row.get("overlap"):
            gap += f", {row['overlap']} crossed"
        rows.append([row["case"], row["method"].upper(), gap, f"{1e3 * row['x_contact']:.4g}",
                     f"{1e3 * row['x_contact_exact']:.4g}", pc(row["e_rel_L"]),
                     pc(row["e_rel_R"]), pc(row["rho_rel_L"]), pc(row["rho_rel_R"]),
                     _g(row["max_rel"], ".3g")])
    diag_table = markdown(rows, ["case", "method", "gap/ΔX", "x_c [mm]", "exact x_c [mm]",
                                 "e err L", "e err R", "ρ err L", "ρ err R", "max rel. err"],
                          "ll" + "r" * 8)
    lines = [runs_table, "", "Interface diagnostics (at the time shown): gap between the last "
             "left and the first right cloud over ΔX (1 = lattice spacing; the exact vacuum width "
             "for Model 5 in brackets, over ΔX), contact position against u*·t, relative error of "
             "e and ρ of the cloud of each district next to the interface (wall heating: e high, "
             "ρ low), and the maximum relative error over all clouds and fields.", "", diag_table]
    return "\n".join(lines) + "\n"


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
    rows = []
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
            rows.append([c, "left" if d == "d0" else "right"] + cells)
    headers = ["case", "district"] + [f"L1 {FIELD_SYMBOL[k]} [%]: a → b (ratio; ratio of L1/max)"
                                      for k, _ in FIELDS]
    return markdown(rows, headers, "llrrrr") + "\n"
