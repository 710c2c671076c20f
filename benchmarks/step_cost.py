"""Cloud-steps per second of one full two-stage step (predictor + corrector, both neighbour
updates and both rate evaluations), for PECM and RKPM at N = 1e3, 1e4, 1e5 clouds in float64
and float32. Compile time is reported separately. Prints a Markdown table.

    python benchmarks/step_cost.py [--sizes 1000 10000 100000] [--steps 40] [--repeats 5]
        [--methods pecm rkpm] [--precisions f64 f32] [--k-half K] [--no-check] [--options JSON]
        [--preset NAME [--ablate KEY=VALUE ...]] [--compare-presets '' accurate]

``--ablate`` measures what one ingredient of a preset costs: the run uses the preset's options,
numerics (n_c, h0_over_dx) and parameters with each KEY=VALUE put in place of the preset's (a
variant the preset itself refuses, for measurement only), e.g. ``--preset accurate --ablate
reconstruct=off`` or ``--ablate n_c=0``.

``--compare-presets`` times several presets in turns in one process, so that the machine's drift
between sittings (up to 1.6× here, docs/log.md) falls on each alike, and prints their ratio.

The scene is paper Model 1 (shocked, two districts) laid out over a fixed 0.1 m domain so that N
is set exactly; the run is far from t_end, so every step is a real step. The figure is the best
of ``--repeats`` timed calls (this machine is shared: the minimum is the least disturbed).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import jax

jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.integrate import advance, init_carry
from pecm_jax.tables import markdown_header, markdown_row


def ablated(scene, preset, ablate, options=None):
    """(scene, options, params) of ``preset`` with the ``ablate`` items in place of its own,
    to be built without the preset."""
    pre = pj.get_preset(preset)
    numerics = {k: type(v)(ablate.get(k, v)) for k, v in pre.numerics.items()}
    opts = {**pre.options, **(options or {}),
            **{k: v for k, v in ablate.items() if k not in pre.numerics}}
    return scene.replace(**numerics), opts, dict(pre.params)


def prepare(n, method, precision, steps, check=True, k_half=None, options=None, preset=None,
            ablate=None):
    """The compiled chunk of ``steps`` steps and its inputs: (call, n_all, steps, compile s)."""
    warnings.simplefilter("ignore")
    sc = pj.load_scene("model1").replace(domain=(-0.05, 0.05))
    params = None
    if ablate:
        sc, options, params = ablated(sc, preset, ablate, options)
        preset = None
    s = pj.build(sc, method, dx=0.1 / n, precision=precision, t_end=1.0, check=check,
                 k_half=k_half, options=options, preset=preset, params=params)
    carry = init_carry(s.clouds)
    block = 10
    nb = max(1, steps // block)
    f = jax.jit(advance, static_argnames=("n_blocks", "block", "save"))
    t0 = time.perf_counter()
    comp = f.lower(carry, s.model, s.params, nb, block).compile()
    t_compile = time.perf_counter() - t0
    state = {"carry": jax.block_until_ready(comp(carry, s.model, s.params)[0])}

    def call():
        t0 = time.perf_counter()
        out, _ = comp(state["carry"], s.model, s.params)
        jax.block_until_ready(out)
        dt = time.perf_counter() - t0
        assert int(out.status.code) == 0, f"run stopped: status {int(out.status.code)}"
        state["carry"] = out
        return dt

    return call, s.clouds.n, nb * block, t_compile


def measure(n, method, precision, steps, repeats, check=True, k_half=None, options=None,
            preset=None, ablate=None):
    call, n_all, n_steps, t_compile = prepare(n, method, precision, steps, check, k_half,
                                              options, preset, ablate)
    best = min(call() for _ in range(repeats))
    return n_all, n_all * n_steps / best, t_compile, best / n_steps


def compare(n, method, precision, steps, repeats, presets, check=True):
    """Best ms/step of each preset, timed in turns in one process (a sitting's drift then
    falls on every preset alike): {preset: (n_all, ms/step, compile s)}."""
    calls = {p: prepare(n, method, precision, steps, check, preset=p or None) for p in presets}
    best = {p: float("inf") for p in presets}
    for _ in range(repeats):
        for p, (call, _, n_steps, _) in calls.items():
            best[p] = min(best[p], call() / n_steps)
    return {p: (calls[p][1], best[p] * 1e3, calls[p][3]) for p in presets}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--methods", nargs="+", default=["pecm", "rkpm"])
    ap.add_argument("--precisions", nargs="+", default=["f64", "f32"])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-check", action="store_true", help="runtime diagnostics off")
    ap.add_argument("--k-half", type=int, default=None,
                    help="neighbour window half-width (default: the scene's capacity, 3 here)")
    ap.add_argument("--options", default=None,
                    help='scheme options as JSON, e.g. \'{"kernel_h": "h_ij"}\'')
    ap.add_argument("--preset", default=None, help="a scheme preset (pecm_jax.presets)")
    ap.add_argument("--ablate", nargs="+", default=[], metavar="KEY=VALUE",
                    help="with --preset: the preset with these options/numerics in place of "
                         "its own (e.g. reconstruct=off n_c=0)")
    ap.add_argument("--compare-presets", nargs="+", default=None, metavar="PRESET",
                    help="time these presets ('' for the default) in turns in one process and "
                         "print each one's ms/step and its ratio to the first")
    args = ap.parse_args(argv)
    if args.compare_presets:
        print(f"# step cost, presets in turns: jax {jax.__version__}, {os.cpu_count()} cores, "
              f"diagnostics {'off' if args.no_check else 'on'}, best of {args.repeats}")
        names = [p or "default" for p in args.compare_presets]
        print(markdown_header(["N (incl. ghosts)", "method", "precision"]
                              + [f"{q} ms/step" for q in names] + [f"{q} / {names[0]}"
                                                                    for q in names[1:]],
                              "rll" + "r" * (2 * len(names) - 1)))
        for n in args.sizes:
            steps = args.steps if n <= 20000 else max(10, args.steps // 4)
            for method in args.methods:
                for prec in args.precisions:
                    r = compare(n, method, prec, steps, args.repeats, args.compare_presets,
                                check=not args.no_check)
                    ms = [r[p][1] for p in args.compare_presets]
                    print(markdown_row([r[args.compare_presets[0]][0], method, prec]
                                       + [f"{m:.3f}" for m in ms]
                                       + [f"{m / ms[0]:.2f}" for m in ms[1:]]), flush=True)
        return
    import json
    options = json.loads(args.options) if args.options else None
    if args.ablate and not args.preset:
        ap.error("--ablate needs --preset")
    ablate = dict(a.split("=", 1) for a in args.ablate)
    print(f"# step cost: jax {jax.__version__}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, devices {jax.devices()}, diagnostics "
          f"{'off' if args.no_check else 'on'}, k_half {args.k_half or 'default'}, options "
          f"{options or 'default'}, preset {args.preset or 'default'}"
          + (f", ablated {ablate}" if ablate else ""))
    print(markdown_header(["N (incl. ghosts)", "method", "precision", "M cloud-steps/s",
                           "ms/step", "compile s"], "rllrrr"))
    for n in args.sizes:
        steps = args.steps if n <= 20000 else max(10, args.steps // 4)
        for method in args.methods:
            for prec in args.precisions:
                n_all, rate, tc, per = measure(n, method, prec, steps, args.repeats,
                                               check=not args.no_check, k_half=args.k_half,
                                               options=options, preset=args.preset,
                                               ablate=ablate)
                print(markdown_row([n_all, method, prec, f"{rate / 1e6:.2f}", f"{per * 1e3:.3f}",
                                    f"{tc:.2f}"]), flush=True)


if __name__ == "__main__":
    main()
