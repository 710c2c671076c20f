"""Resolution sweeps and the observed order of accuracy.

Order of accuracy: :func:`observed_order` fits log(error) = q log(ΔX) + c by least squares per
field and district and gives q with its standard error; :func:`plot_order` draws the log–log
figure. ``pecm-jax order SCENE --dx 2e-3 1e-3 5e-4 2.5e-4`` does both (``docs/order.md``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import jax
import numpy as np

from .distributed import init_distributed
from .driver import Result
from .metrics import FIELDS, errors
from .sweep import sweep
from .tables import markdown

__all__ = ["resolution_setups", "exact_of", "member_errors", "observed_order", "order_table",
           "plot_order", "add_cli"]


def resolution_setups(scene, method: str, dxs: Sequence[float], **build_kw):
    """One :class:`~pecm_jax.scene.Setup` per ΔX of ``scene`` (a shipped scene name, a
    :class:`~pecm_jax.scene.Scene`, or a smooth scene of :mod:`pecm_jax.smooth`)."""
    from .scene import Scene, build, load_scene
    from .smooth import SimpleWave, get_smooth, is_smooth
    if isinstance(scene, str):
        scene = get_smooth(scene) if is_smooth(scene) else load_scene(scene)
    dxs = [float(d) for d in dxs]
    if not dxs or any(not (d > 0 and math.isfinite(d)) for d in dxs):
        raise ValueError(f"dx values must be finite and > 0, got {dxs}")
    if isinstance(scene, SimpleWave):
        return [scene.build(method, dx=d, **build_kw) for d in dxs]
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a name, a Scene or a SimpleWave, got {type(scene).__name__}")
    return [build(scene, method, dx=d, **build_kw) for d in dxs]


def exact_of(setup):
    """The exact solution of a setup's scene: an object with ``.sample(x, t)``."""
    return setup.smooth if setup.smooth is not None else setup.scene.exact()


def member_errors(result: Result, exact=None) -> dict:
    """:func:`pecm_jax.metrics.errors` of one result against ``exact`` (default: its scene's exact
    solution), over the real clouds (no ghosts, no padding). A stopped run is measured at its
    last good state and time."""
    exact = exact if exact is not None else exact_of(result.setup)
    f = result.fields()
    t = result.t
    if not t > 0:
        raise ValueError("member_errors: the run did not advance (t = 0)")
    ex = {k: np.asarray(v) for k, v in exact.sample(f["x"], t).items()}
    err = errors(f["x"], f["rho"], f["v"], f["p"], f["e"], f["m"] / f["rho"], f["district"],
                 np.ones_like(f["x"], bool), ex)
    return jax.tree_util.tree_map(float, err)


def observed_order(dxs, errs, metric: str = "L1") -> dict:
    """Least-squares slope of log(error) against log(ΔX) per field and district.

    ``errs[k]`` is an :func:`pecm_jax.metrics.errors` dict of the run at ``dxs[k]``. Returns
    ``{field: {district: {'order', 'stderr', 'intercept', 'n'}}}``: ``order`` the slope q of
    log e = q log ΔX + c, ``stderr`` its standard error (√(SSR/(n−2)/Σ(log ΔX − mean)²), NaN for
    two points). Non-positive or non-finite errors are left out (n counts the points used)."""
    dxs = np.asarray(dxs, dtype=float)
    if len(errs) != len(dxs):
        raise ValueError(f"observed_order: {len(dxs)} dx values but {len(errs)} error sets")
    if len(dxs) < 2 or np.unique(dxs).size < 2:
        raise ValueError("observed_order: need at least two different dx values")
    out = {}
    for fld in errs[0]:
        out[fld] = {}
        for dk in errs[0][fld]:
            e = np.asarray([float(er[fld][dk][metric]) for er in errs])
            ok = np.isfinite(e) & (e > 0)
            X, Y = np.log(dxs[ok]), np.log(e[ok])
            n = int(ok.sum())
            if n < 2 or np.unique(X).size < 2:
                out[fld][dk] = {"order": math.nan, "stderr": math.nan, "intercept": math.nan,
                                "n": n}
                continue
            q, c = np.polyfit(X, Y, 1)
            if n > 2:
                ssr = float(np.sum((Y - (q * X + c)) ** 2))
                se = math.sqrt(ssr / (n - 2) / float(np.sum((X - X.mean()) ** 2)))
            else:
                se = math.nan
            out[fld][dk] = {"order": float(q), "stderr": se, "intercept": float(c), "n": n}
    return out


def order_table(fits: dict, title: str = "") -> str:
    """Markdown table of :func:`observed_order` results (one row per field)."""
    dks = list(next(iter(fits.values())))
    cell = lambda r: f"{r['order']:.2f}" + (
        f" ± {r['stderr']:.2f}" if math.isfinite(r["stderr"]) else "")
    rows = [[fld] + [cell(per[dk]) for dk in dks] for fld, per in fits.items()]
    head = f"**{title}**\n\n" if title else ""
    return head + markdown(rows, ["field", *dks], "l" + "r" * len(dks))


def plot_order(dxs, runs: dict, path=None, metric: str = "L1", district: str = "all",
               title: str = ""):
    """Log–log figure of error against ΔX, one panel per field; ``runs`` maps a label (e.g. the
    method) to its list of error dicts (one per ΔX). Dashed lines: slopes 1 and 2."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401
    dxs = np.asarray(dxs, dtype=float)
    fig, axes = plt.subplots(1, len(FIELDS), figsize=(13, 3.6), constrained_layout=True)
    for ax, fld in zip(axes, FIELDS):
        for (lab, errs), mk in zip(runs.items(), "osd^v"):
            e = np.asarray([er[fld][district][metric] for er in errs])
            q = observed_order(dxs, errs, metric)[fld][district]["order"]
            ax.loglog(dxs, e, mk + "-", label=f"{lab}: q = {q:.2f}")
        ref = np.asarray([er[fld][district][metric] for er in next(iter(runs.values()))])
        if np.all(np.isfinite(ref)) and np.all(ref > 0):
            for p, ls in ((1, ":"), (2, "--")):
                ax.loglog(dxs, ref[0] * (dxs / dxs[0]) ** p, "k" + ls, lw=0.8,
                          label=f"slope {p}")
        ax.set_xticks(dxs, [f"{d:.3g}" for d in dxs], minor=False)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.tick_params(axis="x", labelrotation=30, labelsize=7)
        ax.set_xlabel("ΔX [m]")
        ax.set_title(fld)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0].set_ylabel(f"{metric} ({district})")
    if title:
        fig.suptitle(title)
    if path:
        fig.savefig(path, dpi=100)
    return fig


def _cmd_order(args):
    if args.coordinator:
        # before any JAX work: every process runs this same command with its own --process-id
        init_distributed(args.coordinator, args.num_processes, args.process_id,
                         local_devices=args.local_devices)
    lead = jax.process_index() == 0       # only process 0 prints and writes
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in ("pecm", "rkpm"):
            print(f"pecm-jax order: error: unknown method {m!r}", file=sys.stderr)
            return 2
    dxs = sorted(args.dx, reverse=True)
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    from .io import read_json_table
    kw = {"precision": args.precision, "params": read_json_table(args.params, "params", "--params"),
          "options": read_json_table(args.options, "options", "--options")}
    if args.preset is not None:
        kw["preset"] = args.preset
    from .scene import load_scene
    from .smooth import get_smooth, is_smooth
    scene = get_smooth(args.scene) if is_smooth(args.scene) else load_scene(args.scene)
    if args.h0_over_dx is not None:
        scene = dataclasses.replace(scene, h0_over_dx=args.h0_over_dx)
    if args.n_c is not None:
        if is_smooth(args.scene):
            kw["n_c"] = args.n_c
        else:
            scene = scene.replace(n_c=args.n_c)
    args.scene = scene
    name = scene.name
    h0 = scene.h0_over_dx
    runs, fits = {}, {}
    summary = {"scene": name, "dx": dxs, "h0_over_dx": h0, "params": kw["params"] or {},
               "options": kw["options"] or {},
               "precision": args.precision, "metric": args.metric, "runs": {}}
    stem = f"order_{name}" + (f"_{args.tag}" if args.tag else "")
    for m in methods:
        from .presets import get_preset
        mkw = dict(kw)
        if m not in get_preset(kw.get("preset")).methods:
            mkw.pop("preset", None)           # a PECM preset: RKPM keeps the baseline
        setups = resolution_setups(args.scene, m, dxs, **mkw)
        res = sweep(setups, progress=not args.quiet, label=name)
        if not lead:
            continue
        errs = [member_errors(r) for r in res]
        runs[m.upper()] = errs
        fits[m] = observed_order(dxs, errs, args.metric)
        print(f"{name} / {m.upper()}: batch of {len(setups)} in {res.wall_time:.2f} s "
              f"(+{res.compile_time:.2f} s compile); " + ", ".join(
                  f"dx={d:g}: {r.steps} steps, {r.fields()['x'].size} clouds"
                  f"{'' if r.ok else ' STOPPED: ' + r.status['name']}" for d, r in zip(dxs, res)))
        print(order_table(fits[m], f"{name} / {m.upper()}: observed order of {args.metric}"))
        print()
        summary["runs"][m] = {"errors": errs, "order": fits[m], "ok": [r.ok for r in res],
                              "steps": [r.steps for r in res], "wall_time": res.wall_time,
                              "compile_time": res.compile_time}
        # written after every method, so a long second method does not lose the first
        js = out_dir / f"{stem}.json"
        js.write_text(json.dumps(summary, indent=1))
        fig_path = Path(args.plot) if args.plot else out_dir / f"{stem}.png"
        prm = ", ".join(f"{k}={v:g}" for k, v in (kw["params"] or {}).items()) or "Table III"
        plot_order(dxs, runs, fig_path, args.metric,
                   title=f"{name}: observed order, h0 = {h0:g} ΔX, {prm}, {args.precision}")
        import matplotlib.pyplot as plt
        plt.close("all")
    if lead:
        print(f"wrote {js} and {fig_path}")
    return 0


def add_cli(sub):
    """``pecm-jax order SCENE --dx ...``: a vmapped resolution sweep, fitted orders, figure."""
    o = sub.add_parser("order", help="observed order of accuracy from a vmapped resolution sweep")
    o.add_argument("scene", help="a shipped scene, a .toml path, or a smooth scene "
                   "(simple_wave, acoustic_pulse)")
    o.add_argument("--dx", type=float, nargs="+", default=[2e-3, 1e-3, 5e-4, 2.5e-4],
                   help="initial spacings [m] (default 2e-3 1e-3 5e-4 2.5e-4)")
    o.add_argument("--methods", default="pecm,rkpm", help="comma-separated (default pecm,rkpm)")
    o.add_argument("--precision", choices=("f64", "f32"), default="f64")
    o.add_argument("--n-c", type=int, choices=(0, 1), default=None,
                   help="correction order (default: the scene's; simple_wave: 1)")
    o.add_argument("--h0-over-dx", type=float, default=None,
                   help="h0/ΔX (default: the scene's, 1.5 as in Table III)")
    o.add_argument("--params", default=None, help="scheme parameters overriding Table III, "
                   "inline JSON or a JSON file (e.g. '{\"alpha\": 0, \"delta\": 0}')")
    o.add_argument("--options", default=None, help="scheme options, inline JSON or a JSON file "
                   "(e.g. '{\"kernel_h\": \"h_ij\"}')")
    from .cli import _add_preset_arg
    _add_preset_arg(o)
    o.add_argument("--metric", default="L1", choices=("L1", "L1_norm", "Linf", "Linf_norm"))
    o.add_argument("--out-dir", default="results", help="where the json and figure go")
    o.add_argument("--plot", default=None, help="figure path (default OUT_DIR/order_SCENE.png)")
    o.add_argument("--tag", default="", help="suffix of the output file names")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    d = o.add_argument_group("several processes (jax.distributed): run the same command in "
                             "every process, each with its own --process-id")
    d.add_argument("--coordinator", default=None, help="host:port of process 0")
    d.add_argument("--num-processes", type=int, default=1)
    d.add_argument("--process-id", type=int, default=0)
    d.add_argument("--local-devices", type=int, default=None,
                   help="CPU devices per process (default: the platform's)")
    o.set_defaults(fn=_cmd_order)
