"""The measured speed–accuracy trade of what ships: the paper's PECM and RKPM × float64/float32 ×
n_c ∈ {0, 1}, and the accurate preset (``--preset accurate``, n_c = 1) × float64/float32, × four
ΔX × τ ∈ {the scheme's own τ, τ_max} on paper Model 1 (shocked) and on Sod. Writes ``docs/speed_accuracy.md`` (the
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

τ_max, "the largest stable τ": for each scene × scheme × n_c (float64), on the coarsest ΔX, τ is
raised through the values of :data:`TAUS` above the scheme's own τ (Table III's 0.1 for the
paper's schemes, the preset's 0.25) and the last value is kept for which the run finishes
(status OK) and its mean error is at most 1.5 × the error at the scheme's own τ; the search
stops at the first value that fails. The same τ_max is then used at every ΔX and in float32.

The page states the conditions of the measurement (machine, jax version) and no date: the
script prints the date and the load average for the dated log (docs/log.md).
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

jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.metrics import errors_against
from pecm_jax.driver import describe, estimate_steps
from pecm_jax.tables import markdown

ROOT = Path(__file__).resolve().parents[1]
DX = {"model1": [2e-3, 1e-3, 5e-4, 2.5e-4], "sod": [2e-2, 1e-2, 5e-3, 2.5e-3]}
TAUS = [0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
FIELDS = ("rho", "v", "p", "e")


#: the shipped schemes: (method, preset, the scheme's own τ, its n_c values)
SCHEMES = (("pecm", "paper", 0.1, (0, 1)), ("rkpm", "paper", 0.1, (0, 1)),
           ("pecm", "accurate", 0.25, (1,)))
OWN_TAU = {(m, pr): t for m, pr, t, _ in SCHEMES}


def one_run(scene, method, precision, n_c, dx, tau, repeats, preset="paper"):
    sc = scene.replace(n_c=n_c)
    best, res = float("inf"), None
    for _ in range(repeats):
        setup = pj.build(sc, method, dx=dx, precision=precision, params={"tau": tau},
                         preset=preset)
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
    return {"scene": scene.name, "method": method, "preset": preset, "precision": precision,
            "n_c": n_c, "dx": dx,
            "tau": tau, "wall": best, "compile": compile_time, "steps": res.steps,
            "clouds": int(f["x"].size), "ok": res.ok,
            "status": "ok" if res.ok else describe(res.status),
            "t": res.t, "err": e, "err_mean": float(np.mean(list(e.values())))}


def tau_max(scene, method, n_c, dx, log, preset="paper"):
    own = OWN_TAU[(method, preset)]
    ref = one_run(scene, method, "f64", n_c, dx, own, 1, preset)
    best = own
    trail = [(own, ref["ok"], ref["err_mean"])]
    for tau in [t for t in TAUS if t > own]:
        r = one_run(scene, method, "f64", n_c, dx, tau, 1, preset)
        trail.append((tau, r["ok"], r["err_mean"]))
        if not (r["ok"] and np.isfinite(r["err_mean"]) and r["err_mean"] <= 1.5 * ref["err_mean"]):
            break
        best = tau
    log(f"  tau_max {scene.name}/{method}/{preset}/n_c={n_c}: {best}  (search: " + ", ".join(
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


def scheme_name(r):
    return "PECM accurate" if r.get("preset", "paper") == "accurate" else r["method"].upper()


def label(r):
    return f"{scheme_name(r)} {r['precision']} n_c={r['n_c']} ΔX={r['dx']:g} τ={r['tau']:g}"


def plot(rows, scenes, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(scenes), figsize=(6.2 * len(scenes), 4.6),
                             constrained_layout=True, squeeze=False)
    colors = {("PECM", "f64"): "tab:blue", ("PECM", "f32"): "tab:cyan",
              ("RKPM", "f64"): "tab:red", ("RKPM", "f32"): "tab:orange",
              ("PECM accurate", "f64"): "tab:green", ("PECM accurate", "f32"): "yellowgreen"}
    for ax, sc in zip(axes[0], scenes):
        rs = [r for r in rows if r["scene"] == sc]
        for r in rs:
            mk = "o" if r["n_c"] == 0 else "s"
            ms = 4 + 2 * np.log2(max(r["dx"], 1e-12) / min(x["dx"] for x in rs))
            ax.scatter(r["wall"], r["err_mean"], marker=mk if r["ok"] else "x",
                       s=ms ** 1.6 if r["ok"] else 30,
                       facecolors=colors[(scheme_name(r), r["precision"])]
                       if r["tau"] == OWN_TAU[(r["method"], r.get("preset", "paper"))] else "none",
                       edgecolors=colors[(scheme_name(r), r["precision"])], linewidths=1.2)
        fr = pareto(rs)
        ax.plot([r["wall"] for r in fr], [r["err_mean"] for r in fr], "k--", lw=0.8,
                label="Pareto front")
        for (m, p), c in colors.items():
            ax.scatter([], [], color=c, label=f"{m} {p}")
        ax.scatter([], [], marker="o", color="gray", label="circle: n_c = 0")
        ax.scatter([], [], marker="s", color="gray", label="square: n_c = 1")
        ax.scatter([], [], marker="o", color="k", label="filled: the scheme's own τ")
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
    L.append("What a user pays in wall time for accuracy, for what ships: the paper's PECM and "
             "RKPM × float64/float32 × n_c ∈ {0, 1}, and the accurate preset (`--preset "
             "accurate`: n_c = 1, h0 = 1.2 ΔX) × float64/float32, × four ΔX × τ ∈ {the "
             "scheme's own τ (Table III's 0.1; the preset's 0.25), τ_max}, on paper Model 1 "
             "(symmetric impact, two shocks) and on Sod's shock tube, on the same axes. Error: "
             "the normalised L1 error "
             "(`metrics.errors_against`, L1/(L·max|exact|), both districts) of ρ, v, p, e at "
             "t_end, and their mean (`err`). Wall time: one run through the driver "
             "(`pecm_jax.run`), compile excluded (reported separately), best of "
             f"{args.repeats} call(s). Steps and cloud count (real clouds) per run.\n")
    compiles = [r["compile"] for r in rows if r["compile"] > 0]
    L.append(f"Measured on this project's {os.cpu_count()}-core {platform.machine()} CPU, "
             f"jax {jax.__version__}, Python {platform.python_version()}, the persistent "
             f"compilation cache as found; the whole script took {elapsed / 60:.1f} min (the "
             "date and the machine's load: docs/log.md).\n")
    L.append(f"Of that, {sum(compiles) / 60:.1f} min were XLA compiles or cache loads (the "
             f"compile column; {min(compiles, default=0):.1f}–{max(compiles, default=0):.1f} s "
             f"each, none for a shape already compiled in the process) and "
             f"{sum(r['wall'] for r in rows) / 60:.1f} min the timed runs (the τ_max search and "
             "the repeats are the rest).\n")
    L.append("Reproduce: `python benchmarks/speed_accuracy.py" + (" --quick" if args.quick else "")
             + "` (writes this page, the figure and `results/speed_accuracy.json`).\n")
    L.append("## τ_max\n")
    L.append("The largest stable τ, searched per scene × scheme × n_c in float64 on the coarsest "
             "ΔX: τ = 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0 above the scheme's own τ in turn, "
             "keeping the last value whose run finishes and whose mean error is ≤ 1.5 × the "
             "error at its own τ (the search stops at the first failure). Trail: τ: finished? "
             "mean error.\n")
    L.append(markdown(([sc, scheme_name({"method": m, "preset": pr}), nc, f"{t:g}", ", ".join(
        f"{a:g}: {'ok' if o else 'stop'} {e:.3g}" for a, o, e in trail)]
        for (sc, m, pr, nc), (t, trail) in taus.items()),
        ["scene", "scheme", "n_c", "τ_max", "search"], "llrrl"))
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
        schemes = ", ".join(sorted({scheme_name(r) for r in fr}))
        L.append(f"On the front: {schemes}; precision {kinds('precision')}; n_c {kinds('n_c')}; "
                 f"τ {kinds('tau')}. To go below an error budget, refine ΔX along the front "
                 "(the measured ratios below say what float32 and τ_max cost).")
        L.append("")
        L.append("Pareto front (no other run is both faster and more accurate): " + "; ".join(
            label(r) for r in fr) + ".\n")
    L.append(_observations(rows, args.scenes))
    L.append("## Batched sweeps\n")
    L.append("Several members in one vmapped program (`pecm_jax.sweep.sweep`, `pecm-jax order`) "
             "against separate calls: `benchmarks/sweep_throughput.py`, figures and the cost of "
             "batching in `docs/order.md` (\"Cost of the sweeps\").\n")
    L.append("## All runs\n")
    L.append(markdown(([r["scene"], scheme_name(r), r["precision"], r["n_c"], f"{r['dx']:g}",
                        f"{r['tau']:g}", f"{r['wall']:.3f}", f"{r['compile']:.2f}", r["steps"],
                        r["clouds"]] + [f"{r['err'][k]:.3g}" for k in ("rho", "v", "p", "e")]
                       + [f"{r['err_mean']:.3g}", r["status"][:90]] for r in rows),
                      ["scene", "scheme", "prec", "n_c", "ΔX", "τ", "wall s", "compile s", "steps",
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
                s.get(k) == r.get(k) for k in ("scene", "method", "preset", "precision", "n_c",
                                               "dx", "tau") if k != key)]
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
        own = lambda r: OWN_TAU[(r["method"], r.get("preset", "paper"))]
        for r in rows:
            if r["scene"] == sc and r["tau"] != own(r) and r["ok"]:
                q = [s for s in rows if s["scene"] == sc and s["tau"] == own(s) and s["ok"]
                     and all(s.get(k) == r.get(k) for k in ("method", "preset", "precision",
                                                            "n_c", "dx"))]
                if q:
                    tq.append((q[0], r))
        if tq:
            sp = np.median([a["wall"] / b["wall"] for a, b in tq])
            ec = np.median([b["err_mean"] / a["err_mean"] for a, b in tq])
            L.append(f"- {sc}: τ_max against the scheme's own τ ({len(tq)} pairs): median "
                     f"speed-up {sp:.2f}×, median error ratio {ec:.3f}.")
        acc = [r for r in rows if r["scene"] == sc and r.get("preset") == "accurate" and r["ok"]]
        pap = [r for r in rows if r["scene"] == sc and r.get("preset", "paper") == "paper"
               and r["method"] == "pecm" and r["ok"]]
        pairs_ap = [(a, b) for a in acc for b in pap if (a["precision"], a["dx"], a["tau"] == own(a))
                    == (b["precision"], b["dx"], b["tau"] == own(b)) and b["n_c"] == 1]
        if pairs_ap:
            ec = np.median([a["err_mean"] / b["err_mean"] for a, b in pairs_ap])
            sp = np.median([a["wall"] / b["wall"] for a, b in pairs_ap])
            L.append(f"- {sc}: the accurate preset against the paper's PECM with n_c = 1 (same "
                     f"precision, ΔX, own τ or τ_max; {len(pairs_ap)} pairs): median error ratio "
                     f"{ec:.3f}, median wall-time ratio {sp:.2f}×.")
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
    combos = [(m, pr, p, nc) for m, pr, _, ncs in SCHEMES for p in ("f64", "f32") for nc in ncs]
    partial = Path(args.json + ".partial")
    done = json.loads(partial.read_text()) if args.resume and partial.exists() else {
        "rows": [], "tau": {}}
    key = lambda r: (r["scene"], r["method"], r.get("preset", "paper"), r["precision"],
                     r["n_c"], r["dx"], r["tau"])
    have = {key(r): r for r in done["rows"]}

    def save():
        partial.parent.mkdir(parents=True, exist_ok=True)
        partial.write_text(json.dumps({"rows": rows, "tau": {"/".join(map(str, k)): v for k, v
                                                             in taus.items()}}))
    for sc_name in args.scenes:
        scene = pj.load_scene(sc_name)
        for m, pr, _, ncs in SCHEMES:
            for nc in ncs:
                tk = f"{sc_name}/{m}/{pr}/{nc}"
                if tk in done["tau"]:
                    t, trail = done["tau"][tk]
                    taus[(sc_name, m, pr, nc)] = (t, [tuple(x) for x in trail])
                else:
                    taus[(sc_name, m, pr, nc)] = tau_max(scene, m, nc, dx[sc_name][0], log, pr)
                    save()
        total = len(combos) * len(dx[sc_name]) * 2
        k = 0
        for m, pr, p, nc in combos:
            tmax = taus[(sc_name, m, pr, nc)][0]
            for d in dx[sc_name]:
                for tau in sorted({OWN_TAU[(m, pr)], tmax}):
                    k += 1
                    kk = (sc_name, m, pr, p, nc, d, tau)
                    r = have[kk] if kk in have else one_run(scene, m, p, nc, d, tau,
                                                            args.repeats, pr)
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
    print(f"(for docs/log.md: measured {time.strftime('%Y-%m-%d %H:%M')}, load average "
          f"{os.getloadavg()[0]:.2f} at the end, {elapsed / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
