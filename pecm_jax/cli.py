"""Command line: ``pecm-jax scenes | run | exact | paper`` (also ``python -m pecm_jax``)."""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def _cmd_scenes(args):
    from .scene import list_scenes, load_scene
    for name in list_scenes():
        sc = load_scene(name)
        print(f"{name:10s} t_end={sc.t_end:<8.3g} dx={sc.dx:<8.3g} {sc.description}")
    return 0


def _cmd_presets(args):
    from .presets import describe_presets
    print(describe_presets())
    return 0


def _add_preset_arg(parser):
    from .presets import PRESETS
    parser.add_argument("--preset", default=None, metavar="NAME",
                        help=f"scheme preset ({', '.join(PRESETS)}; default: the scene's, "
                             "'paper'); see `pecm-jax presets`")


def _cmd_run(args):
    from .io import read_json_table, save_result
    from .driver import describe, run
    from .scene import build, load_scene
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
    try:
        from .metrics import errors_against
        f = res.fields()
        err = errors_against(sc.exact(), res.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                             f["m"] / f["rho"], f["district"], f["active"])
        print("normalised L1 error: " + "  ".join(
            f"{k}={float(err[k]['all']['L1_norm']):.3e}" for k in ("rho", "v", "p", "e")))
    except Exception as exc:  # exact comparison is informative only
        print(f"(no comparison with the exact solution: {exc})")
    if args.out:
        side = save_result(res, args.out)
        print(f"wrote {args.out} and {side}")
    if args.plot:
        from .plotting import plot_result
        plot_result(res, args.plot)
        print(f"wrote {args.plot}")
    return 0 if res.ok else 3


def _cmd_exact(args):
    from .scene import load_scene
    sc = load_scene(args.scene)
    print(sc.exact().table())
    return 0


def _cmd_paper(args):
    from .io import read_json_table
    from .paper import CASES, reproduce
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    models = tuple(m.strip() for m in args.models.split(",") if m.strip()) if args.models else None
    for m in methods:
        if m not in ("pecm", "rkpm"):
            print(f"pecm-jax paper: error: unknown method {m!r}; choose from pecm, rkpm",
                  file=sys.stderr)
            return 2
    for m in models or ():
        if m not in CASES:
            print(f"pecm-jax paper: error: unknown model {m!r}; choose from {', '.join(CASES)}",
                  file=sys.stderr)
            return 2
    kw = {} if models is None else {"models": models}
    rep = reproduce(dx=args.dx, out_dir=args.out_dir, methods=methods, animate=args.animate,
                    params=read_json_table(args.params, "params", "--params"),
                    options=read_json_table(args.options, "options", "--options"),
                    progress=not args.quiet, preset=args.preset, **kw)
    print((rep.out_dir / "errors.md").read_text())
    print((rep.out_dir / "summary.md").read_text())
    print("wrote " + ", ".join(str(p) for kind in rep.files.values() for p in kind))
    return 0


# Modules that add their own subcommand: each defines ``add_cli(subparsers)`` which adds a parser
# and sets ``fn`` (a function of the parsed args returning an exit code).
_PLUGINS: tuple[str, ...] = ("order", "calibrate")


def make_parser():
    ap = argparse.ArgumentParser(prog="pecm-jax", description=__doc__)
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
    _add_preset_arg(r)
    r.add_argument("--snapshot-every", type=int, default=None, help="save the state every k steps")
    r.add_argument("--out", default=None, help="write the result .npz (+ .json sidecar)")
    r.add_argument("--plot", default=None, help="write a figure (.png)")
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
    _add_preset_arg(pp)
    pp.add_argument("--methods", default="pecm,rkpm", help="comma-separated (default pecm,rkpm)")
    pp.add_argument("--models", default=None, help="comma-separated cases (default: model1,...,"
                    "model5,sod,sod720,noh)")
    pp.add_argument("--quiet", action="store_true", help="no progress output")
    pp.set_defaults(fn=_cmd_paper)
    for modname in _PLUGINS:
        import importlib
        importlib.import_module(f"pecm_jax.{modname}").add_cli(sub)
    return ap


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    from .scene import SceneError
    try:
        return args.fn(args)
    except (SceneError, ValueError, FileNotFoundError) as err:  # bad input: a message, no traceback
        print(f"pecm-jax: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
