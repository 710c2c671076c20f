"""Command line: ``pecm-jax scenes | presets | run | exact | paper | order | calibrate | cache``
(also ``python -m pecm_jax``).

The command line owns its process: before any command it turns on JAX's 64-bit mode (float64
is the default precision) and the persistent compilation cache (:mod:`pecm_jax.cache`), which
importing the package does not do.

Exit codes: 0 done; 2 the user's input could not be used (a bad scene, argument, parameter or
option file: :class:`pecm_jax.exceptions.InputError`, or a missing file), with a one-line message;
3 a ``run`` that stopped on a runtime diagnostic; 1 a ``paper`` case that raised, or any
internal error, whose traceback is shown.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from . import cache
from .calibrate import DEFAULT_NAMES, OPTIONAL_NAMES, calibrate, parse_scene, save_params
from .calibrate_nd import calibrate_nd, prepare_nd
from .distributed import init_distributed
from .driver import describe, run
from .exceptions import InputError
from .io import read_json_table, save_result
from .metrics import errors_against
from .order import member_errors, observed_order, order_table, resolution_setups
from .paper import CASES, reproduce
from .plotting import plot_order, plot_result
from .presets import PRESETS, describe_presets, get_preset
from .plotting_nd import field_figure, order_figure
from .scene import build, list_scenes, load_scene
from .scene_nd import build_nd, list_scenes_nd, load_scene_nd
from .smooth import get_smooth, is_smooth
from .sweep import sweep
from .verify_nd import resolution_sweep, score
from .vtk import write_series

__all__ = ["main", "make_parser", "add_preset_arg", "EXIT_INPUT", "EXIT_STOPPED",
           "EXIT_FAILED"]

EXIT_FAILED = 1     # a paper case raised (or an internal error: Python's own exit status 1)
EXIT_INPUT = 2      # the user's input could not be used
EXIT_STOPPED = 3    # a run stopped on a runtime diagnostic


def add_preset_arg(parser):
    """The ``--preset NAME`` argument every scheme command takes."""
    parser.add_argument("--preset", default=None, metavar="NAME",
                        help=f"scheme preset ({', '.join(PRESETS)}; default: the scene's, "
                             "'paper'); see `pecm-jax presets`")


def _methods(text: str, cmd: str) -> tuple:
    methods = tuple(m.strip() for m in text.split(",") if m.strip())
    bad = [m for m in methods if m not in ("pecm", "rkpm")]
    if bad or not methods:
        raise InputError(f"{cmd}: unknown method(s) {bad or [text]}; choose from pecm, rkpm")
    return methods


# ---------------------------------------------------------------------------------------------
# scenes, presets, run, exact

def _cmd_scenes(args):
    for name in list_scenes():
        sc = load_scene(name)
        print(f"{name:10s} t_end={sc.t_end:<8.3g} dx={sc.dx:<8.3g} {sc.description}")
    for name in list_scenes_nd():
        sc = load_scene_nd(name)
        print(f"{name:10s} t_end={sc.t_end:<8.3g} dx={sc.dx:<8.3g} [{sc.dim}D] {sc.description}")
    return 0


def _cmd_presets(args):
    print(describe_presets())
    return 0


def _is_nd(scene: str) -> bool:
    """A shipped d-dimensional scene's name, or a .toml file with ``dim`` at its top."""
    if scene in list_scenes_nd():
        return True
    path = Path(scene)
    if path.suffix == ".toml" and path.exists():
        try:
            return "dim" in tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError:
            return False
    return False


def _cmd_run_nd(args):
    sc = load_scene_nd(args.scene)
    params = read_json_table(args.params, "params", "--params")
    if params:
        sc = sc.replace(params=params)
    if args.t_end is not None:
        sc = sc.replace(t_end=args.t_end)
    if args.preset not in (None, "paper"):
        raise InputError(f"pecm-jax run: preset {args.preset!r} is one-dimensional; a "
                         f"{sc.dim}D scene runs the paper's PECM or RKPM")
    setup = build_nd(sc, args.method, dx=args.dx, check=not args.no_check,
                     dtype=jnp.float64 if args.precision == "f64" else jnp.float32,
                     options=read_json_table(args.options, "options", "--options"))
    print(f"{sc.name}: {args.method.upper()} in {sc.dim}D, {setup.n_real} clouds "
          f"(+{setup.n_ghost} ghosts), {sc.lattice} lattice dx={setup.scene.dx:.4g}, "
          f"t_end={sc.t_end:.4g}, {args.precision}")
    res = run(setup, snapshot_every=args.snapshot_every, progress=not args.quiet,
              on_error="return")
    cap = res.setup.model.capacity
    print(f"steps={res.steps} t={res.t:.6g} wall={res.wall_time:.3f}s compile={res.compile_time:.2f}s "
          f"capacity={cap} (reallocations {res.reallocations}) status={describe(res.status)}")
    if res.fallback_steps:
        print(f"n_c = 1 fell back to n_c = 0 (a singular moment matrix) in {res.fallback_steps} "
              f"steps, at most {res.fallback_max} clouds at once")
    f = res.fields()
    if sc.exact is not None:
        s = score(sc, f["x"], f["v"], f["rho"], f["p"], f["e"], f["m"], res.t)
        print("volume-weighted L1 error: " + "  ".join(
            f"{k}={v['L1']:.3e}" for k, v in s["errors"].items()))
        extra = {k: s[k] for k in ("plateau", "plateau_exact", "shock_radius",
                                   "shock_radius_exact", "peak_density") if k in s}
        if extra:
            print("  ".join(f"{k}={v:.4g}" for k, v in extra.items()))
    if args.out:
        np.savez(args.out, **f)
        print(f"wrote {args.out}")
    if args.plot:
        field_figure(sc, f["x"], f["rho"], f["p"], res.t, args.plot,
                     f"{sc.name}, {args.method.upper()}, {setup.n_real} clouds, t = {res.t:.3g}")
        print(f"wrote {args.plot}")
    if args.vtk:
        frames = [(res.t, f["x"], {k: f[k] for k in ("rho", "p", "e", "h", "v")})]
        if res.snapshots is not None:
            sn = res.snapshots
            frames = [(float(sn["t"][k]), sn["x"][k], {q: sn[q][k] for q in ("rho", "e", "h", "v")})
                      for k in range(len(sn["t"]))]
        print(f"wrote {write_series(args.vtk, frames, sc.name)}")
    return 0 if res.ok else EXIT_STOPPED


def _cmd_run(args):
    if _is_nd(args.scene):
        return _cmd_run_nd(args)
    if args.vtk:
        raise InputError("pecm-jax run: --vtk writes the point data of a 2D or 3D scene")
    sc = load_scene(args.scene)
    setup = build(sc, args.method, dx=args.dx, t_end=args.t_end, precision=args.precision,
                  params=read_json_table(args.params, "params", "--params"),
                  options=read_json_table(args.options, "options", "--options"),
                  check=not args.no_check, preset=args.preset)
    print(f"{sc.name}: {args.method.upper()} ({setup.scene.preset}), {setup.n_left}+{setup.n_right} clouds "
          f"(+{setup.n_ghost} ghosts per side) on [{setup.extent[0]:.4g}, {setup.extent[1]:.4g}] m, "
          f"dx={setup.scene.dx:.4g}, t_end={setup.scene.t_end:.4g}, {args.precision}")
    res = run(setup, snapshot_every=args.snapshot_every, progress=not args.quiet,
              on_error="return")
    print(f"steps={res.steps} t={res.t:.6g} wall={res.wall_time:.3f}s compile={res.compile_time:.2f}s "
          f"status={describe(res.status)}")
    if res.fallback_steps:
        print(f"n_c = 1 fell back to n_c = 0 (a singular moment matrix) in {res.fallback_steps} "
              f"steps, at most {res.fallback_max} clouds at once")
    f = res.fields()
    err = errors_against(sc.exact(), res.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                         f["m"] / f["rho"], f["district"], f["active"])
    print("normalised L1 error: " + "  ".join(
        f"{k}={float(err[k]['all']['L1_norm']):.3e}" for k in ("rho", "v", "p", "e")))
    if args.out:
        side = save_result(res, args.out)
        print(f"wrote {args.out} and {side}")
    if args.plot:
        plot_result(res, args.plot)
        print(f"wrote {args.plot}")
    return 0 if res.ok else EXIT_STOPPED


def _cmd_exact(args):
    print(load_scene(args.scene).exact().table())
    return 0


# ---------------------------------------------------------------------------------------------
# paper

def _cmd_paper(args):
    methods = _methods(args.methods, "pecm-jax paper")
    models = tuple(m.strip() for m in args.models.split(",") if m.strip()) if args.models else None
    for m in models or ():
        if m not in CASES:
            raise InputError(f"pecm-jax paper: unknown model {m!r}; choose from {', '.join(CASES)}")
    kw = {} if models is None else {"models": models}
    rep = reproduce(dx=args.dx, out_dir=args.out_dir, methods=methods, animate=args.animate,
                    params=read_json_table(args.params, "params", "--params"),
                    options=read_json_table(args.options, "options", "--options"),
                    progress=not args.quiet, preset=args.preset, **kw)
    print((rep.out_dir / "errors.md").read_text())
    print((rep.out_dir / "summary.md").read_text())
    print("wrote " + ", ".join(str(p) for kind in rep.files.values() for p in kind))
    failed = [cr for cr in rep.runs.values() if cr.failure]
    stopped = [cr for cr in rep.runs.values() if not cr.failure and not cr.ok]
    if stopped:
        print(f"{len(stopped)} run(s) stopped with a named status (a result, in the tables): "
              + ", ".join(f"{cr.case.name}/{cr.method}" for cr in stopped))
    if failed:
        print(f"pecm-jax paper: {len(failed)} of {len(rep.runs)} case(s) raised:", file=sys.stderr)
        for cr in failed:
            print(f"  {cr.case.name}/{cr.method}: {cr.failure}", file=sys.stderr)
        return EXIT_FAILED
    return 0


# ---------------------------------------------------------------------------------------------
# order

def _cmd_order_nd(args):
    """``pecm-jax order`` on a d-dimensional scene: runs one after another (each spacing its own
    capacity), the L1 errors, the orders between successive spacings and the least-squares
    order, a json and a figure."""
    sc = load_scene_nd(args.scene)
    if args.n_c is not None:
        sc = sc.replace(n_c=args.n_c)
    if args.preset not in (None, "paper"):
        raise InputError(f"pecm-jax order: preset {args.preset!r} is one-dimensional; a "
                         f"{sc.dim}D scene runs the paper's PECM or RKPM")
    dxs = sorted(args.dx or [4 * sc.dx, 2 * sc.dx, sc.dx], reverse=True)
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"order_{sc.name}" + (f"_{args.tag}" if args.tag else "")
    rows = {}
    for m in _methods(args.methods, "pecm-jax order"):
        rows[m] = resolution_sweep(sc, m, dxs, precision=args.precision,
                                   progress=not args.quiet)
        print(f"{sc.name} {m.upper()} ({sc.dim}D, {args.precision}):")
        for r in rows[m]:
            errs = "  ".join(f"{k}={v['L1']:.3e}" for k, v in r["errors"].items())
            q = f"  order(rho)={r['order_rho']:.2f}" if "order_rho" in r else ""
            print(f"  dx={r['dx']:.4g} clouds={r['n']} steps={r['steps']} run={r['run_s']:.1f}s"
                  f" {errs}{q} [{r['status']}]")
        fit = observed_order(dxs, [{f: {"all": v} for f, v in r["errors"].items()}
                                   for r in rows[m]])
        print("  least-squares order: " + "  ".join(
            f"{f}={d['all']['order']:.2f}" for f, d in fit.items()))
    (out_dir / f"{stem}.json").write_text(json.dumps({"scene": sc.name, "dx": dxs,
                                                      "runs": rows}, indent=1))
    fig = Path(args.plot) if args.plot else out_dir / f"{stem}.png"
    order_figure({m.upper(): r for m, r in rows.items()}, fig,
                 f"{sc.name}: L1 against ΔX ({sc.dim}D)")
    print(f"wrote {out_dir / (stem + '.json')} and {fig}")
    bad = [r for rs in rows.values() for r in rs if r["status"] != "ok"]
    return 1 if bad else 0


def _cmd_order(args):
    if _is_nd(args.scene):
        return _cmd_order_nd(args)
    if args.coordinator:
        # before any JAX work: every process runs this same command with its own --process-id
        init_distributed(args.coordinator, args.num_processes, args.process_id,
                         local_devices=args.local_devices)
    lead = jax.process_index() == 0       # only process 0 prints and writes
    methods = _methods(args.methods, "pecm-jax order")
    dxs = sorted(args.dx or [2e-3, 1e-3, 5e-4, 2.5e-4], reverse=True)
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kw = {"precision": args.precision, "params": read_json_table(args.params, "params", "--params"),
          "options": read_json_table(args.options, "options", "--options")}
    if args.preset is not None:
        kw["preset"] = args.preset
    scene = get_smooth(args.scene) if is_smooth(args.scene) else load_scene(args.scene)
    if args.h0_over_dx is not None:
        scene = dataclasses.replace(scene, h0_over_dx=args.h0_over_dx)
    if args.n_c is not None:
        if is_smooth(args.scene):
            kw["n_c"] = args.n_c
        else:
            scene = scene.replace(n_c=args.n_c)
    name = scene.name
    h0 = scene.h0_over_dx
    runs, fits = {}, {}
    summary = {"scene": name, "dx": dxs, "h0_over_dx": h0, "params": kw["params"] or {},
               "options": kw["options"] or {},
               "precision": args.precision, "metric": args.metric, "runs": {}}
    stem = f"order_{name}" + (f"_{args.tag}" if args.tag else "")
    for m in methods:
        mkw = dict(kw)
        if m not in get_preset(kw.get("preset")).methods:
            mkw.pop("preset", None)           # a PECM preset: RKPM keeps the baseline
        setups = resolution_setups(scene, m, dxs, **mkw)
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
        fig = plot_order(dxs, runs, fig_path, args.metric,
                         title=f"{name}: observed order, h0 = {h0:g} ΔX, {prm}, {args.precision}")
        plt.close(fig)
    if lead:
        print(f"wrote {js} and {fig_path}")
    return 0


# ---------------------------------------------------------------------------------------------
# calibrate

def _cmd_calibrate_nd(args, names, init) -> int:
    """``calibrate`` on a d-dimensional scene (:mod:`pecm_jax.calibrate_nd`)."""
    if len(args.scene) != 1:
        raise InputError("a d-dimensional calibration takes one scene, got "
                         f"{len(args.scene)}: {args.scene}")
    for flag, val in (("--options", args.options), ("--preset", args.preset)):
        if val not in (None, "paper"):
            raise InputError(f"{flag} is not taken by a d-dimensional calibration")
    spec = parse_scene(args.scene[0])
    prep = prepare_nd(spec.scene, args.method, dx=spec.dx, t_end=args.t_end, params=init)
    res = calibrate_nd(prep, steps=args.steps, lr=args.lr, names=names,
                       progress=not args.quiet)
    print(f"calibrated on {res.label} ({prep.n_steps} steps a run): loss "
          f"{res.initial_loss:.5g} -> {res.best_loss:.5g} ({100 * res.reduction:.1f} % lower, "
          f"best step {res.best_step}); wall {res.wall_time:.0f} s (compile "
          f"{res.compile_time:.0f} s)")
    for k, v in res.params.items():
        print(f"  {k:6s} {res.initial_params[k]:.6g} -> {v:.6g}")
    for tag, sc in (("initial", res.score_initial), ("best", res.score_best)):
        l1 = {f: e["L1"] for f, e in sc["errors"].items()}
        extra = "".join(f", {k} {sc[k]:.4g}" for k in ("plateau", "shock_radius") if k in sc)
        print(f"  {tag:7s} L1 " + ", ".join(f"{f} {v:.4g}" for f, v in l1.items()) + extra)
    for h in res.history:
        if not h["accepted"]:
            print(f"  step {h['step']} failed: {h.get('failure')}")
    if args.out:
        out = dict(scene=res.label, params=res.params, initial_params=res.initial_params,
                   initial_loss=res.initial_loss, best_loss=res.best_loss,
                   best_step=res.best_step, history=res.history,
                   score_initial=res.score_initial, score_best=res.score_best,
                   wall_time=res.wall_time, compile_time=res.compile_time)
        Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


def _cmd_calibrate(args) -> int:
    names = tuple(n.strip() for n in args.names.split(",") if n.strip())
    init = read_json_table(args.params, "params", "--params") or {}
    if any(_is_nd(s.partition("@")[0]) for s in args.scene):
        return _cmd_calibrate_nd(args, names, init)
    for flag, val in (("--t-end", args.t_end), ("--method", args.method != "pecm" or None)):
        if val is not None:
            raise InputError(f"{flag} is for a d-dimensional calibration; a 1D training "
                             "scene's method and t_end come from the scene")
    res = calibrate(args.scene, steps=args.steps, lr=args.lr, names=names, init=init,
                    patience=args.patience, progress=not args.quiet,
                    options=read_json_table(args.options, "options", "--options"),
                    preset=args.preset)
    print(f"calibrated on {', '.join(s['label'] for s in res.scenes)}: loss "
          f"{res.initial_loss:.5g} -> {res.best_loss:.5g} ({100 * res.reduction:.1f} % lower, "
          f"best step {res.best_step}; {res.stop_reason}); wall {res.wall_time:.0f} s "
          f"(compile {res.compile_time:.0f} s)")
    for k, v in res.params.items():
        print(f"  {k:6s} {res.initial_params[k]:.6g} -> {v:.6g}")
    for h in res.history:
        if not h["accepted"] and h.get("failure"):
            print(f"  step {h['step']} failed: {h['failure']}")
    if args.out:
        save_params(args.out, res)
        more = f" --options {args.out}" if args.options else ""
        print(f"wrote {args.out} (use: pecm-jax run SCENE --params {args.out}{more})")
    return 0


# ---------------------------------------------------------------------------------------------
# cache

def _cmd_cache(args):
    info = cache.compilation_cache_info()
    where = info["dir"]
    if where is None:
        print("the persistent compilation cache is switched off (PECM_JAX_CACHE_DIR=off)")
        return 0
    if args.clear:
        n = cache.clear_compilation_cache()
        print(f"cleared {n} compiled programs from {where}")
        info = cache.compilation_cache_info()
    print(f"location: {where}\nprograms: {info['entries']}\nsize: {info['bytes'] / 1e6:.1f} MB "
          f"(bound {info['max_size'] / 1e6:.0f} MB, least recently used evicted beyond it)")
    return 0


# ---------------------------------------------------------------------------------------------
# the parser

def make_parser():
    ap = argparse.ArgumentParser(prog="pecm-jax", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("scenes", help="list the shipped scenes").set_defaults(fn=_cmd_scenes)
    sub.add_parser("presets", help="list the scheme presets and what each sets"
                   ).set_defaults(fn=_cmd_presets)
    r = sub.add_parser("run", help="run one scene")
    r.add_argument("scene", help="a shipped scene name or a .toml path")
    r.add_argument("--method", choices=("pecm", "rkpm"), default="pecm")
    r.add_argument("--dx", type=float, default=None, help="initial spacing [m] (left district)")
    r.add_argument("--t-end", type=float, default=None, help="end time [s]")
    r.add_argument("--precision", choices=("f64", "f32"), default="f64")
    r.add_argument("--params", default=None, help="scheme parameters, a JSON file (e.g. from "
                   "calibrate --out) or inline JSON (e.g. '{\"alpha\": 2}')")
    r.add_argument("--options", default=None, help="scheme options, inline JSON or a JSON file "
                   "(e.g. '{\"kernel_h\": \"h_ij\"}'; see pecm_jax.Options)")
    add_preset_arg(r)
    r.add_argument("--snapshot-every", type=int, default=None, help="save the state every k steps")
    r.add_argument("--out", default=None, help="write the result .npz (+ .json sidecar)")
    r.add_argument("--plot", default=None, help="write a figure (.png)")
    r.add_argument("--vtk", default=None, help="(2D/3D scenes) write ParaView point data "
                   "(.vtu, a .pvd series with --snapshot-every) to this directory")
    r.add_argument("--no-check", action="store_true", help="switch runtime diagnostics off")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(fn=_cmd_run)
    e = sub.add_parser("exact", help="print the exact star state and wave table of a scene")
    e.add_argument("scene")
    e.set_defaults(fn=_cmd_exact)
    pp = sub.add_parser("paper", help="reproduce the paper: figures 1-5, error table, summary "
                        "(and animations)")
    pp.add_argument("--dx", type=float, default=1e-3,
                    help="initial spacing of the paper's models [m] (default 1e-3 = Table III); "
                         "Sod and Noh are scaled by dx/1 mm, sod720 stays at 1/720")
    pp.add_argument("--out-dir", default="results", help="output directory (default results/)")
    pp.add_argument("--animate", action="store_true", help="also write an animation per case (an MP4 where "
                    "ffmpeg is installed, else a GIF)")
    pp.add_argument("--params", default=None, help="scheme parameters overriding Table III, a "
                    "JSON file or inline JSON")
    pp.add_argument("--options", default=None, help="scheme options overriding the scenes', "
                    "inline JSON or a JSON file (e.g. '{\"kernel_h\": \"h_ij\"}')")
    add_preset_arg(pp)
    pp.add_argument("--methods", default="pecm,rkpm", help="comma-separated (default pecm,rkpm)")
    pp.add_argument("--models", default=None, help="comma-separated cases (default: model1,...,"
                    "model5,sod,sod720,noh)")
    pp.add_argument("--quiet", action="store_true", help="no progress output")
    pp.set_defaults(fn=_cmd_paper)

    o = sub.add_parser("order", help="observed order of accuracy from a vmapped resolution sweep")
    o.add_argument("scene", help="a shipped scene, a .toml path, or a smooth scene "
                   "(simple_wave, acoustic_pulse)")
    o.add_argument("--dx", type=float, nargs="+", default=None,
                   help="initial spacings [m] (default 2e-3 1e-3 5e-4 2.5e-4; a 2D or 3D "
                   "scene: 4, 2 and 1 × its own ΔX)")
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
    add_preset_arg(o)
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

    c = sub.add_parser("calibrate", help="calibrate alpha, beta, delta, theta by gradient descent "
                       "against the exact solutions")
    c.add_argument("scene", nargs="+", help="training scenes: a shipped name or .toml path, "
                   "optionally @dx in metres (default: twice the scene's dx, 4x on a fixed "
                   "domain: model1 -> 2 mm, sod -> 0.01), e.g. model1 sod; or one "
                   "d-dimensional scene with an exact solution in jax (noh2d, noh3d, sod2d), "
                   "e.g. noh2d@0.1 (default: the scene's dx)")
    c.add_argument("--steps", type=int, default=40, help="optimiser steps (default 40)")
    c.add_argument("--lr", type=float, default=0.1, help="Adam learning rate in log space "
                   "(default 0.1)")
    c.add_argument("--names", default=",".join(DEFAULT_NAMES), help="comma-separated parameters "
                   f"(default {','.join(DEFAULT_NAMES)}; also {','.join(OPTIONAL_NAMES)})")
    c.add_argument("--params", default=None, help="JSON file of starting parameters")
    c.add_argument("--options", default=None, help="scheme options for every scene, inline JSON "
                   "or a JSON file (e.g. '{\"kernel_h\": \"h_ij\"}'); saved in --out")
    add_preset_arg(c)
    c.add_argument("--patience", type=int, default=8, help="early stop after this many steps "
                   "without improvement")
    c.add_argument("--out", default=None, help="write the calibrated parameters (JSON)")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.add_argument("--method", default="pecm", choices=["pecm", "rkpm"],
                   help="a d-dimensional scene's scheme (default pecm)")
    c.add_argument("--t-end", type=float, default=None,
                   help="a d-dimensional scene's end time (default the scene's)")
    c.set_defaults(fn=_cmd_calibrate)

    k = sub.add_parser("cache", help="show where the persistent compilation cache is and how "
                       "big (and clear it)")
    k.add_argument("--clear", action="store_true", help="delete its compiled programs")
    k.set_defaults(fn=_cmd_cache)
    return ap


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    if args.cmd != "cache":
        cache.enable_compilation_cache()
    try:
        return args.fn(args)
    except (InputError, FileNotFoundError) as err:  # the user's input: a message, exit 2
        print(f"pecm-jax: error: {err}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
