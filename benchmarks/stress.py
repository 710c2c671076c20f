"""The stress matrix (issue 7): extreme Riemann problems, each run classified as
completed-accurate, completed-inaccurate, stopped-with-diagnostic or silent (a NaN or ρ ≤ 0
that nothing refused).

    python benchmarks/stress.py run [--quick] [--methods pecm rkpm] [--tag base]
                                    [--check on off] [--option heat_density=mean ...]
                                    [--preset accurate]
    python benchmarks/stress.py report [--tags base ...]     # writes the tables and heat maps
    python benchmarks/stress.py overhead [--sizes 256 10000]  # cost of the runtime diagnostics
    python benchmarks/stress.py compact [--tags base ...]     # per-case rows into docs/data/

``run`` sweeps density ratio {1, 1e1, …, 1e8} × pressure ratio {1, 1e2, …, 1e10, ∞} ×
velocity jump {0, ±1, ±5, ±20 km/s} × {ideal gas, stiffened metal | gas} for each method (the
case design is in :mod:`pecm_jax.stress` and docs/stability.md) and writes one JSON file per
method and diagnostics setting to ``results/stress/<tag>_<method>.json`` (runtime diagnostics
on, the default of a run) and ``results/stress/<tag>_<method>_nocheck.json`` (diagnostics off,
``check=False``: what the scheme itself produces, so a NaN or ρ ≤ 0 is counted as silent
instead of being refused). ``--quick`` runs a reduced matrix (density
{1, 1e2, 1e5, 1e8} × pressure {1, 1e4, 1e10, ∞} × jump {0, +5, −20 km/s}). ``report`` reads
those files and prints Markdown tables (counts per class, density ratio ≤ 1e5 and beyond, the
worst cases) and draws ``docs/figures/stability_<tag>_<method>.png`` heat maps. ``compact``
writes every case's class, error (3 digits), status and steps to
``docs/data/stress_<tag>_<method>[_nocheck].json``, small enough to commit, so that the counts
in docs/stability.md can be checked.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "stress"
FIG = ROOT / "docs" / "figures"
DATA = ROOT / "docs" / "data"
CLASSES = ("accurate", "inaccurate", "stopped", "silent")    # pecm_jax.stress.CLASSES
SUFFIX = {"on": "", "off": "_nocheck"}                      # file name per diagnostics setting


def _value(text):
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def cmd_run(args):
    import jax
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax import stress as S
    if args.quick:
        cases = S.matrix(density_ratios=(1.0, 1e2, 1e5, 1e8),
                         pressure_ratios=(1.0, 1e4, 1e10, math.inf),
                         velocity_jumps=(0.0, 5e3, -2e4), materials=args.materials)
    else:
        cases = S.matrix(materials=args.materials)
    options = dict(kv.split("=", 1) for kv in args.option)
    options = {k: _value(v) for k, v in options.items()}
    OUT.mkdir(parents=True, exist_ok=True)
    for method, check in ((m, c) for m in args.methods for c in args.check):
        t0 = time.perf_counter()
        outs = S.run_cases(cases, method, n_per_district=args.n, options=options,
                           progress=True, max_reallocations=args.max_reallocations,
                           step_factor=args.step_factor, check=check == "on",
                           preset=args.preset)
        wall = time.perf_counter() - t0
        rows = [dict(material=o.case.material, density_ratio=o.case.density_ratio,
                     pressure_ratio=("inf" if math.isinf(o.case.pressure_ratio)
                                     else o.case.pressure_ratio),
                     dv=o.case.dv, cls=o.cls, error=None if math.isnan(o.error) else o.error,
                     error_at_x=None if math.isnan(o.error_at_x) else o.error_at_x,
                     errors=o.errors, status=o.status, steps=o.steps, t=o.t, t_end=o.t_end,
                     wall=o.wall) for o in outs]
        meta = dict(tag=args.tag, method=method, options=options, preset=args.preset,
                    n_per_district=args.n,
                    max_reallocations=args.max_reallocations, step_factor=args.step_factor,
                    quick=args.quick, bound=S.BOUND, wall=wall, jax=jax.__version__,
                    cases=len(cases), check=check == "on")
        path = OUT / f"{args.tag}_{method}{SUFFIX[check]}.json"
        path.write_text(json.dumps(dict(meta=meta, rows=rows), indent=1))
        c = S.summarise(outs)
        c5 = S.summarise(outs, max_density_ratio=1e5)
        print(f"{method} [{args.tag}, diagnostics {check}]: {c} | density ratio <= 1e5: {c5} | "
              f"{wall:.0f} s -> {path}", flush=True)
    return 0


def _load(tag, method, check="on"):
    path = OUT / f"{tag}_{method}{SUFFIX[check]}.json"
    if not path.exists():
        return None
    d = json.loads(path.read_text())
    for r in d["rows"]:
        r["pressure_ratio"] = math.inf if r["pressure_ratio"] == "inf" else r["pressure_ratio"]
    return d


def _counts(rows, pred=lambda r: True):
    sel = [r for r in rows if pred(r)]
    c = {k: sum(r["cls"] == k for r in sel) for k in CLASSES}
    c["total"] = len(sel)
    c["completed"] = c["accurate"] + c["inaccurate"]
    return c


def _pct(a, b):
    return f"{100.0 * a / b:.1f} %" if b else "–"


def _heatmap(d, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import ListedColormap
    rows = d["rows"]
    mats = sorted({r["material"] for r in rows})
    dvs = sorted({r["dv"] for r in rows})
    drs = sorted({r["density_ratio"] for r in rows})
    prs = sorted({r["pressure_ratio"] for r in rows})
    code = {"accurate": 0, "inaccurate": 1, "stopped": 2, "silent": 3}
    cmap = ListedColormap(["#3a9a48", "#f2c14e", "#d0453b", "#000000"])
    fig, axes = plt.subplots(len(mats), len(dvs), figsize=(2.0 * len(dvs) + 1.2,
                                                            2.3 * len(mats) + 0.8),
                             squeeze=False, sharex=True, sharey=True)
    for i, m in enumerate(mats):
        for j, dv in enumerate(dvs):
            grid = np.full((len(drs), len(prs)), np.nan)
            for r in rows:
                if r["material"] == m and r["dv"] == dv:
                    grid[drs.index(r["density_ratio"]), prs.index(r["pressure_ratio"])] = \
                        code[r["cls"]]
            ax = axes[i, j]
            ax.imshow(grid, cmap=cmap, vmin=-0.5, vmax=3.5, origin="lower", aspect="auto")
            ax.set_title(f"{m}, Δv={dv / 1e3:+g} km/s", fontsize=7)
            ax.set_xticks(range(len(prs)))
            ax.set_xticklabels(["∞" if math.isinf(p) else f"{math.log10(p):.0f}" for p in prs],
                               fontsize=6)
            ax.set_yticks(range(len(drs)))
            ax.set_yticklabels([f"{math.log10(x):.0f}" for x in drs], fontsize=6)
            if j == 0:
                ax.set_ylabel("log10 density ratio", fontsize=7)
            if i == len(mats) - 1:
                ax.set_xlabel("log10 pressure ratio", fontsize=7)
    from matplotlib.patches import Patch
    fig.legend(handles=[Patch(color=cmap(k), label=n) for n, k in code.items()],
               loc="lower center", ncol=4, fontsize=7)
    meta = d["meta"]
    opt = ", ".join(f"{k}={v}" for k, v in meta["options"].items()) or "default options"
    if not meta.get("check", True):
        opt += "; diagnostics off"
    fig.suptitle(f"stress matrix: {meta['method'].upper()} ({opt})", fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 0.95))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _label(r):
    pr = "∞" if math.isinf(r["pressure_ratio"]) else f"{r['pressure_ratio']:.0e}"
    return (f"{r['material']}, ρ-ratio {r['density_ratio']:.0e}, p-ratio {pr}, "
            f"Δv {r['dv'] / 1e3:+g} km/s")


def cmd_report(args):
    from pecm_jax.tables import markdown_header, markdown_row
    lines = []
    for tag in args.tags:
        for method, check in ((m, c) for m in ("pecm", "rkpm") for c in ("on", "off")):
            d = _load(tag, method, check)
            if d is None:
                continue
            rows, meta = d["rows"], d["meta"]
            opt = ", ".join(f"{k}={v}" for k, v in meta["options"].items()) or "defaults"
            lines.append(f"### {method.upper()}, `{tag}`, diagnostics {check} ({opt}; "
                         f"{meta['cases']} cases, {meta['wall']:.0f} s)\n")
            lines.append(markdown_header(["subset", "cases", "accurate", "inaccurate",
                                          "stopped (diagnostic)",
                                          "silent (NaN, ρ ≤ 0, e outside EOS)", "completed"],
                                         "l" + "r" * 6))
            subsets = [("all", lambda r: True),
                       ("density ratio ≤ 1e5", lambda r: r["density_ratio"] <= 1e5)]
            for dr in sorted({r["density_ratio"] for r in rows}):
                if dr > 1e5:
                    subsets.append((f"density ratio = {dr:.0e}",
                                    lambda r, dr=dr: r["density_ratio"] == dr))
            for mat in sorted({r["material"] for r in rows}):
                subsets.append((f"{mat}", lambda r, m=mat: r["material"] == m))
            for name, pred in subsets:
                c = _counts(rows, pred)
                lines.append(markdown_row([name, c["total"], c["accurate"], c["inaccurate"],
                                           c["stopped"], c["silent"],
                                           f"{c['completed']} ({_pct(c['completed'], c['total'])})"]))
            lines.append("")
            stopped = [r for r in rows if r["cls"] == "stopped"]
            if stopped:
                why = {}
                for r in stopped:
                    key = r["status"]["name"].split(" (")[0]
                    if key.startswith("step limit"):
                        key = "step limit"
                    why[key] = why.get(key, 0) + 1
                lines.append("Stopped by: " + ", ".join(f"{k} ({v})" for k, v in
                                                         sorted(why.items())) + ".\n")
            worst = sorted([r for r in rows if r["error"] is not None],
                           key=lambda r: -r["error"])[:args.worst]
            if worst:
                lines.append("Largest errors among completed runs:\n")
                lines.append(markdown_header(["case", "error", "worst field/district", "steps"],
                                             "lrlr"))
                for r in worst:
                    fd = max(((f, dd, v) for f, per in r["errors"].items()
                              for dd, v in per.items()), key=lambda t: t[2])
                    lines.append(markdown_row([_label(r), f"{r['error']:.3g}", f"{fd[0]} {fd[1]}",
                                               r["steps"]]))
                lines.append("")
            if stopped:
                lines.append("Stopped runs (first few):\n")
                lines.append(markdown_header(["case", "diagnostic", "step", "district",
                                              "quantity"], "llrrl"))
                for r in stopped[:args.worst]:
                    st = r["status"]
                    lines.append(markdown_row([_label(r), st["name"], st.get("step"),
                                               st.get("district", "–"), st.get("quantity")]))
                lines.append("")
            fig = FIG / f"stability_{tag}_{method}{SUFFIX[check]}.png"
            _heatmap(d, fig)
            lines.append(f"![{method} {tag}{SUFFIX[check]}](figures/{fig.name})\n")
    text = "\n".join(lines)
    print(text)
    return 0


def cmd_overhead(args):
    """Cost of the runtime diagnostics: the same chunk compiled with check=True and
    check=False, timed alternately (so both see the same machine load); minimum of repeats."""
    import warnings
    import jax
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    import pecm_jax as pj
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.integrate import advance, init_carry
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.tables import markdown_header, markdown_row
    warnings.simplefilter("ignore")
    print(markdown_header(["N (incl. ghosts)", "method", "ms/step check on", "ms/step check off",
                           "overhead"], "rlrrr"))
    f = jax.jit(advance, static_argnames=("n_blocks", "block", "save"))
    for n in args.sizes:
        for method in args.methods:
            sc = pj.load_scene("model1").replace(domain=(-0.05, 0.05))
            comp, state = {}, {}
            for check in (True, False):
                s = pj.build(sc, method, dx=0.1 / n, t_end=1.0, check=check)
                c0 = init_carry(s.clouds)
                comp[check] = f.lower(c0, s.model, s.params, args.steps // 10, 10).compile()
                out, _ = comp[check](c0, s.model, s.params)
                jax.block_until_ready(out)
                state[check] = (out, s)
            best = {True: math.inf, False: math.inf}
            for _ in range(args.repeats):
                for check in (True, False):
                    out, s = state[check]
                    t0 = time.perf_counter()
                    new, _ = comp[check](out, s.model, s.params)
                    jax.block_until_ready(new)
                    best[check] = min(best[check], time.perf_counter() - t0)
                    assert int(new.status.code) == 0
            on, off = (best[k] / args.steps * 1e3 for k in (True, False))
            print(markdown_row([state[True][1].clouds.n, method, f"{on:.3f}", f"{off:.3f}",
                                f"{100 * (on / off - 1):+.1f} %"]), flush=True)
    return 0


def cmd_compact(args):
    cols = ("material", "density_ratio", "pressure_ratio", "dv", "cls", "error", "status",
            "steps")
    three = lambda v: float(f"{v:.3g}") if v is not None and math.isfinite(v) else None
    for tag in args.tags:
        for method in ("pecm", "rkpm"):
            for check in ("on", "off"):
                d = _load(tag, method, check)
                if d is None:
                    continue
                rows = [[r["material"], r["density_ratio"],
                         "inf" if r["pressure_ratio"] == math.inf else r["pressure_ratio"],
                         r["dv"], r["cls"], three(r["error"]),
                         r["status"]["name"].split(":")[0].split(" (")[0], r["steps"]]
                        for r in d["rows"]]
                out = DATA / f"stress_{tag}_{method}{SUFFIX[check]}.json"
                out.write_text(json.dumps({"meta": d["meta"], "columns": cols, "rows": rows},
                                          separators=(",", ":")) + "\n")
                counts = _counts(d["rows"])
                print(f"wrote {out.relative_to(ROOT)} ({out.stat().st_size // 1024} KB): {counts}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--quick", action="store_true")
    r.add_argument("--methods", nargs="+", default=["pecm", "rkpm"])
    r.add_argument("--materials", nargs="+", default=["ideal", "stiffened"])
    r.add_argument("--n", type=int, default=60,
                   help="clouds per district (60: 2 x (60 + 4 ghosts) = 128 slots, no padding)")
    r.add_argument("--max-reallocations", type=int, default=3,
                   help="neighbour-capacity doublings from k_half = 4 (3: up to 32)")
    r.add_argument("--step-factor", type=int, default=20,
                   help="step limit: this many times the initial-step estimate (+100)")
    r.add_argument("--tag", default="base")
    r.add_argument("--preset", default=None, help="a scheme preset (pecm_jax.presets)")
    r.add_argument("--check", nargs="+", choices=("on", "off"), default=["on", "off"],
                   help="runtime diagnostics on (refused steps are 'stopped'), off (a NaN or "
                        "rho <= 0 is counted as 'silent'), or both (default)")
    r.add_argument("--option", action="append", default=[],
                   help="scheme Options override key=value (repeatable)")
    r.set_defaults(fn=cmd_run)
    p = sub.add_parser("report")
    p.add_argument("--tags", nargs="+", default=["base"])
    p.add_argument("--worst", type=int, default=8)
    p.set_defaults(fn=cmd_report)
    c = sub.add_parser("compact", help="per-case rows of finished runs into docs/data/")
    c.add_argument("--tags", nargs="+", default=["base"])
    c.set_defaults(fn=cmd_compact)
    o = sub.add_parser("overhead", help="cost of the runtime diagnostics (check on vs off)")
    o.add_argument("--sizes", type=int, nargs="+", default=[256, 10000])
    o.add_argument("--methods", nargs="+", default=["pecm", "rkpm"])
    o.add_argument("--steps", type=int, default=40)
    o.add_argument("--repeats", type=int, default=15)
    o.set_defaults(fn=cmd_overhead)
    args = ap.parse_args(argv)
    return args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
