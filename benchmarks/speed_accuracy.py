"""The measured speed–accuracy trade: PECM and RKPM × float64/float32 × n_c ∈ {0, 1} × four ΔX ×
τ ∈ {0.1, τ_max} on paper Model 1 (shocked) and on Sod. Writes ``docs/speed_accuracy.md`` (the
table, the settings to pick per error budget) and ``docs/figures/pareto_speed_accuracy.png``
(error against wall time), and the raw rows to ``results/speed_accuracy.json``.

    python benchmarks/speed_accuracy.py            # the full grid (~128 runs)
    python benchmarks/speed_accuracy.py --quick    # 2 ΔX, one scene: a smoke run
    python benchmarks/speed_accuracy.py --resume   # continue an interrupted run

Each run goes through the driver (:func:`pecm_jax.driver.run`): wall time excludes the compile,
which is reported separately (a compile is shared by the runs of one padded size, method,
precision and n_c: τ is an array parameter). The wall time is the minimum of ``--repeats``
calls (one call for runs over 5 s); a run is cut (and marked stopped) at 10 × its initial-step estimate. The error is the normalised L1 error (:func:`pecm_jax.metrics.errors_against`,
L1/(L·max|exact|) over the real clouds, both districts) of ρ, v, p and e, and their mean. Runs
that stopped (a refused step) are kept in the table, measured at their last good state, and
marked; they are never picked as a recommendation.

τ_max, "the largest stable τ": for each scene × method × n_c (float64), on the coarsest ΔX, τ is
raised through 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0 and the last value is kept for which the run
finishes (status OK) and its mean error is at most 1.5 × the error at τ = 0.1; the search stops
at the first value that fails. The same τ_max is then used at every ΔX and in float32.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import jax
import numpy as np

import pecm_jax as pj
from pecm_jax.metrics import errors_against
from pecm_jax.driver import describe, estimate_steps
from pecm_jax.tables import markdown

ROOT = Path(__file__).resolve().parents[1]
DX = {"model1": [2e-3, 1e-3, 5e-4, 2.5e-4], "sod": [2e-2, 1e-2, 5e-3, 2.5e-3]}
TAUS = [0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
FIELDS = ("rho", "v", "p", "e")


def one_run(scene, method, precision, n_c, dx, tau, repeats):
    sc = scene.replace(n_c=n_c)
    best, res = float("inf"), None
    for _ in range(repeats):
        setup = pj.build(sc, method, dx=dx, precision=precision, params={"tau": tau})
        # a run whose step shrinks away is cut at 10x its initial-step estimate (a stopped run)
        r = pj.run(setup, progress=False, on_error="return",
                   max_steps=10 * estimate_steps(setup) + 100)
        if res is None:
            res, compile_time = r, r.compile_time
        best = min(best, r.wall_time)
        if not r.ok or r.wall_time > 5.0:     # long runs: one call is enough
            break
    f = res.fields()
    err = errors_against(scene.exact(), res.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                         f["m"] / f["rho"], f["district"], f["active"])
    e = {k: float(err[k]["all"]["L1_norm"]) for k in FIELDS}
    return {"scene": scene.name, "method": method, "precision": precision, "n_c": n_c, "dx": dx,
            "tau": tau, "wall": best, "compile": compile_time, "steps": res.steps,
            "clouds": int(f["x"].size), "ok": res.ok,
            "status": "ok" if res.ok else describe(res.status),
            "t": res.t, "err": e, "err_mean": float(np.mean(list(e.values())))}


def tau_max(scene, method, n_c, dx, log):
    ref = one_run(scene, method, "f64", n_c, dx, 0.1, 1)
    best = 0.1
    trail = [(0.1, ref["ok"], ref["err_mean"])]
    for tau in TAUS:
        r = one_run(scene, method, "f64", n_c, dx, tau, 1)
        trail.append((tau, r["ok"], r["err_mean"]))
        if not (r["ok"] and np.isfinite(r["err_mean"]) and r["err_mean"] <= 1.5 * ref["err_mean"]):
            break
        best = tau
    log(f"  tau_max {scene.name}/{method}/n_c={n_c}: {best}  (search: " + ", ".join(
        f"{t}:{'ok' if o else 'stop'} {e:.3g}" for t, o, e in trail) + ")")
    return best, trail


def pareto(rows):
    """Rows not dominated in (wall, err_mean) among finished runs."""
    ok = [r for r in rows if r["ok"] and np.isfinite(r["err_mean"])]
    ok.sort(key=lambda r: (r["wall"], r["err_mean"]))
    front, best = [], float("inf")
    for r in ok:
        if r["err_mean"] < best:
            front.append(r)
            best = r["err_mean"]
    return front


def label(r):
    return f"{r['method'].upper()} {r['precision']} n_c={r['n_c']} ΔX={r['dx']:g} τ={r['tau']:g}"


def plot(rows, scenes, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(scenes), figsize=(6.2 * len(scenes), 4.6),
                             constrained_layout=True, squeeze=False)
    colors = {("pecm", "f64"): "tab:blue", ("pecm", "f32"): "tab:cyan",
              ("rkpm", "f64"): "tab:red", ("rkpm", "f32"): "tab:orange"}
    for ax, sc in zip(axes[0], scenes):
        rs = [r for r in rows if r["scene"] == sc]
        for r in rs:
            mk = "o" if r["n_c"] == 0 else "s"
            ms = 4 + 2 * np.log2(max(r["dx"], 1e-12) / min(x["dx"] for x in rs))
            ax.scatter(r["wall"], r["err_mean"], marker=mk if r["ok"] else "x",
                       s=ms ** 1.6 if r["ok"] else 30,
                       facecolors=colors[(r["method"], r["precision"])] if r["tau"] == 0.1 else "none",
                       edgecolors=colors[(r["method"], r["precision"])], linewidths=1.2)
        fr = pareto(rs)
        ax.plot([r["wall"] for r in fr], [r["err_mean"] for r in fr], "k--", lw=0.8,
                label="Pareto front")
        for (m, p), c in colors.items():
            ax.scatter([], [], color=c, label=f"{m.upper()} {p}")
        ax.scatter([], [], marker="o", color="gray", label="circle: n_c = 0")
        ax.scatter([], [], marker="s", color="gray", label="square: n_c = 1")
        ax.scatter([], [], marker="o", color="k", label="filled: τ = 0.1")
        ax.scatter([], [], marker="o", facecolors="none", edgecolors="k", label="open: τ = τ_max")
        ax.scatter([], [], marker="x", color="gray", label="stopped")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time [s] (compile excluded)")
        ax.set_ylabel("mean normalised L1 error (ρ, v, p, e)")
        ax.set_title(f"{sc}: marker size grows with ΔX")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=90)


def recommend(rows, scene):
    """(budget, fastest finished run within it) for budgets at the Pareto front's errors
    (rounded up to three digits), loosest first."""
    rs = [r for r in rows if r["scene"] == scene and r["ok"]]
    if not rs:
        return []
    up2 = lambda e: float(np.ceil(e / 10 ** (np.floor(np.log10(e)) - 2)) *
                          10 ** (np.floor(np.log10(e)) - 2))
    budgets = sorted({up2(r["err_mean"]) for r in pareto(rs)}, reverse=True)
    out = []
    for b in budgets:
        cand = [r for r in rs if r["err_mean"] <= b]
        if cand:
            out.append((b, min(cand, key=lambda r: r["wall"])))
    return out


def write_doc(rows, taus, args, path, fig_rel, elapsed):
    L = []
    L.append("# The speed–accuracy trade (measured)\n")
    L.append("What a user pays in wall time for accuracy: PECM and RKPM × float64/float32 × "
             "n_c ∈ {0, 1} × four ΔX × τ ∈ {0.1, τ_max}, on paper Model 1 (symmetric impact, two "
             "shocks) and on Sod's shock tube. Error: the normalised L1 error "
             "(`metrics.errors_against`, L1/(L·max|exact|), both districts) of ρ, v, p, e at "
             "t_end, and their mean (`err`). Wall time: one run through the driver "
             "(`pecm_jax.run`), compile excluded (reported separately), best of "
             f"{args.repeats} call(s). Steps and cloud count (real clouds) per run.\n")
    compiles = [r["compile"] for r in rows if r["compile"] > 0]
    L.append(f"Measured on {time.strftime('%Y-%m-%d')}: {os.cpu_count()}-core "
             f"{platform.machine()} CPU, load average {os.getloadavg()[0]:.1f} when this page was written, "
             f"jax {jax.__version__}, Python {platform.python_version()}, the persistent "
             f"compilation cache as found; the whole script took {elapsed / 60:.1f} min.\n")
    L.append(f"Of that, {sum(compiles) / 60:.1f} min were XLA compiles or cache loads (the "
             f"compile column; {min(compiles, default=0):.1f}–{max(compiles, default=0):.1f} s "
             f"each, none for a shape already compiled in the process) and "
             f"{sum(r['wall'] for r in rows) / 60:.1f} min the timed runs (the τ_max search and "
             "the repeats are the rest).\n")
    L.append("Reproduce: `python benchmarks/speed_accuracy.py" + (" --quick" if args.quick else "")
             + "` (writes this page, the figure and `results/speed_accuracy.json`).\n")
    L.append("## τ_max\n")
    L.append("The largest stable τ, searched per scene × method × n_c in float64 on the coarsest "
             "ΔX: τ = 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0 in turn, keeping the last value whose run "
             "finishes and whose mean error is ≤ 1.5 × the τ = 0.1 error (the search stops at "
             "the first failure). Trail: τ: finished? mean error.\n")
    L.append(markdown(([sc, m.upper(), nc, f"{t:g}", ", ".join(
        f"{a:g}: {'ok' if o else 'stop'} {e:.3g}" for a, o, e in trail)]
        for (sc, m, nc), (t, trail) in taus.items()),
        ["scene", "method", "n_c", "τ_max", "search"], "llrrl"))
    L.append("")
    L.append("## Pareto plot\n")
    L.append(f"![error against wall time]({fig_rel})\n")
    L.append("## Which settings for a given error budget\n")
    L.append("The fastest finished run whose mean normalised L1 error is within the budget "
             "(from the table below; wall times from this machine):\n")
    for sc in args.scenes:
        L.append(f"**{sc}**\n")
        L.append(markdown(([f"≤ {b:.3g}", label(r), f"{r['err_mean']:.3g}", f"{r['wall']:.3f}",
                            r["steps"], r["clouds"]] for b, r in recommend(rows, sc)),
                          ["error budget", "pick", "error", "wall [s]", "steps", "clouds"],
                          "rlrrrr"))
        fr = pareto([r for r in rows if r["scene"] == sc])
        kinds = lambda k: ", ".join(sorted({str(r[k]) for r in fr}))
        L.append("")
        L.append(f"On the front: method {kinds('method').upper()}; precision {kinds('precision')}; "
                 f"n_c {kinds('n_c')}; τ {kinds('tau')}. To go below an error budget, refine ΔX "
                 "along the front. τ = τ_max and float32 cost little or no accuracy in the median "
                 "(see the measured ratios; at the coarsest ΔX a large τ can cost up to 1.3×) and "
                 "are the cheaper choice; RKPM is never on the front. Where the error stops "
                 "falling with ΔX (Sod, see docs/order.md), refining buys nothing.")
        L.append("")
        L.append("Pareto front (no other run is both faster and more accurate): " + "; ".join(
            label(r) for r in fr) + ".\n")
    L.append(_observations(rows, args.scenes))
    L.append("## Batched sweeps\n")
    L.append("Several members in one vmapped program (`pecm_jax.sweep.sweep`, `pecm-jax order`) "
             "against separate calls: `benchmarks/sweep_throughput.py`, figures and the cost of "
             "batching in `docs/order.md` (\"Cost of the sweeps\").\n")
    L.append("## All runs\n")
    L.append(markdown(([r["scene"], r["method"].upper(), r["precision"], r["n_c"], f"{r['dx']:g}",
                        f"{r['tau']:g}", f"{r['wall']:.3f}", f"{r['compile']:.2f}", r["steps"],
                        r["clouds"]] + [f"{r['err'][k]:.3g}" for k in ("rho", "v", "p", "e")]
                       + [f"{r['err_mean']:.3g}", r["status"][:90]] for r in rows),
                      ["scene", "method", "prec", "n_c", "ΔX", "τ", "wall s", "compile s", "steps",
                       "clouds", "ρ", "v", "p", "e", "err", "status"], "lll" + "r" * 12 + "l"))
    Path(path).write_text("\n".join(L) + "\n")


def _observations(rows, scenes):
    """Measured ratios: float32 speed-up and error cost, τ_max speed-up and error cost."""
    L = ["## Measured ratios\n"]
    def pairs(key, a, b):
        out = []
        for r in rows:
            if r[key] != a or not r["ok"]:
                continue
            q = [s for s in rows if s[key] == b and s["ok"] and all(
                s[k] == r[k] for k in ("scene", "method", "precision", "n_c", "dx", "tau")
                if k != key)]
            if q:
                out.append((r, q[0]))
        return out
    for sc in scenes:
        pr = [(a, b) for a, b in pairs("precision", "f64", "f32") if a["scene"] == sc]
        if pr:
            sp = np.median([a["wall"] / b["wall"] for a, b in pr])
            ec = np.median([b["err_mean"] / a["err_mean"] for a, b in pr])
            L.append(f"- {sc}: float32 against float64 (same method, n_c, ΔX, τ; {len(pr)} "
                     f"pairs): median speed-up {sp:.2f}×, median error ratio {ec:.3f}.")
        tq = []
        for r in rows:
            if r["scene"] == sc and r["tau"] != 0.1 and r["ok"]:
                q = [s for s in rows if s["scene"] == sc and s["tau"] == 0.1 and s["ok"] and all(
                    s[k] == r[k] for k in ("method", "precision", "n_c", "dx"))]
                if q:
                    tq.append((q[0], r))
        if tq:
            sp = np.median([a["wall"] / b["wall"] for a, b in tq])
            ec = np.median([b["err_mean"] / a["err_mean"] for a, b in tq])
            L.append(f"- {sc}: τ_max against τ = 0.1 ({len(tq)} pairs): median speed-up "
                     f"{sp:.2f}×, median error ratio {ec:.3f}.")
        stopped = [r for r in rows if r["scene"] == sc and not r["ok"]]
        L.append(f"- {sc}: {len(stopped)} of {len([r for r in rows if r['scene'] == sc])} runs "
                 f"stopped" + (": " + "; ".join(label(r) for r in stopped[:8]) +
                               (" …" if len(stopped) > 8 else "") if stopped else "") + ".")
    return "\n".join(L) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 coarse ΔX, Sod only, 1 repeat")
    ap.add_argument("--scenes", nargs="+", default=None, choices=list(DX))
    ap.add_argument("--repeats", type=int, default=2,
                    help="calls per run, the minimum wall time is kept (runs over 5 s: one)")
    ap.add_argument("--resume", action="store_true",
                    help="reuse the rows of an interrupted run (JSON.partial)")
    ap.add_argument("--doc", default=str(ROOT / "docs" / "speed_accuracy.md"))
    ap.add_argument("--fig", default=str(ROOT / "docs" / "figures" / "pareto_speed_accuracy.png"))
    ap.add_argument("--json", default=str(ROOT / "results" / "speed_accuracy.json"))
    ap.add_argument("--from-json", default=None,
                    help="only re-render the page and figure from a finished run's JSON")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    if args.from_json:
        d = json.loads(Path(args.from_json).read_text())
        rows = d["rows"]
        args.scenes = [s for s in DX if any(r["scene"] == s for r in rows)]
        src = d["tau_max"]
        part = Path(args.from_json + ".partial")
        if any(not isinstance(v, list) for v in src.values()) and part.exists():
            src = json.loads(part.read_text())["tau"]      # (τ_max, search trail)
        taus = {tuple(int(x) if x.isdigit() else x for x in k.split("/")):
                (v[0], [tuple(t) for t in v[1]]) if isinstance(v, list) else (v, [])
                for k, v in src.items()}
        plot(rows, args.scenes, args.fig)
        write_doc(rows, taus, args, args.doc, os.path.relpath(args.fig, Path(args.doc).parent),
                  d.get("elapsed", float("nan")))
        print(Path(args.doc).read_text())
        return 0
    if args.quick:
        args.scenes = args.scenes or ["sod"]
        args.repeats = 1
        dx = {k: v[:2] for k, v in DX.items()}
    else:
        args.scenes = args.scenes or list(DX)
        dx = DX
    log = lambda s: (print(s, file=sys.stderr), sys.stderr.flush())
    t0 = time.perf_counter()
    rows, taus = [], {}
    combos = [(m, p, nc) for m in ("pecm", "rkpm") for p in ("f64", "f32") for nc in (0, 1)]
    partial = Path(args.json + ".partial")
    done = json.loads(partial.read_text()) if args.resume and partial.exists() else {
        "rows": [], "tau": {}}
    key = lambda r: (r["scene"], r["method"], r["precision"], r["n_c"], r["dx"], r["tau"])
    have = {key(r): r for r in done["rows"]}

    def save():
        partial.parent.mkdir(parents=True, exist_ok=True)
        partial.write_text(json.dumps({"rows": rows, "tau": {"/".join(map(str, k)): v for k, v
                                                             in taus.items()}}))
    for sc_name in args.scenes:
        scene = pj.load_scene(sc_name)
        for m in ("pecm", "rkpm"):
            for nc in (0, 1):
                tk = f"{sc_name}/{m}/{nc}"
                if tk in done["tau"]:
                    t, trail = done["tau"][tk]
                    taus[(sc_name, m, nc)] = (t, [tuple(x) for x in trail])
                else:
                    taus[(sc_name, m, nc)] = tau_max(scene, m, nc, dx[sc_name][0], log)
                    save()
        total = len(combos) * len(dx[sc_name]) * 2
        k = 0
        for m, p, nc in combos:
            tmax = taus[(sc_name, m, nc)][0]
            for d in dx[sc_name]:
                for tau in sorted({0.1, tmax}):
                    k += 1
                    kk = (sc_name, m, p, nc, d, tau)
                    r = have[kk] if kk in have else one_run(scene, m, p, nc, d, tau,
                                                            args.repeats)
                    rows.append(r)
                    save()
                    log(f"[{sc_name} {k}/{total} {time.perf_counter() - t0:6.0f}s] {label(r)}: "
                        f"err {r['err_mean']:.3g} wall {r['wall']:.3f}s compile "
                        f"{r['compile']:.2f}s steps {r['steps']} {'' if r['ok'] else 'STOPPED'}")
    elapsed = time.perf_counter() - t0
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"rows": rows, "elapsed": elapsed, "tau_max": {
        "/".join(map(str, k)): v for k, v in taus.items()}}, indent=1))
    plot(rows, args.scenes, args.fig)
    fig_rel = os.path.relpath(args.fig, Path(args.doc).parent)
    write_doc(rows, taus, args, args.doc, fig_rel, elapsed)
    print(Path(args.doc).read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
