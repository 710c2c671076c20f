"""Throughput of a batched sweep (one vmapped program, :func:`pecm_jax.sweep.sweep`) against the
same 8 members run as separate calls (:func:`pecm_jax.driver.run`), compile excluded (reported
separately). Prints a Markdown table.

    python benchmarks/sweep_throughput.py [--dx 1e-3] [--repeats 2] [--scene model1]

Two batches of 8 members of paper Model 1:

- ``params``: one ΔX, 8 parameter sets (α from 0.5 to 1.5): same cloud count, nearly the same
  step count, the case batching is made for;
- ``resolutions``: 8 ΔX from 8·ΔX down to ΔX (geometric): the members run in lock-step, so each
  costs as much as the largest one for as many steps as the longest one;
- ``order`` (not by default; ``--scene`` and ``--dx`` do not apply): the four members of
  ``pecm-jax order acoustic_pulse --methods pecm`` (ΔX = 2, 1, 0.5, 0.25 mm).

"Useful cloud-steps" counts each member's real clouds (with ghosts) times its own steps; the
batched program also executes padding clouds and frozen steps. Wall times are the minimum of
``--repeats`` calls on a shared 2-core CPU.
"""

from __future__ import annotations

import argparse
import platform
import warnings

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.sweep import sweep
from pecm_jax.tables import markdown_header, markdown_row


def members(kind, scene, dx):
    if kind == "order":
        from pecm_jax.order import resolution_setups
        return resolution_setups("acoustic_pulse", "pecm", [2e-3, 1e-3, 5e-4, 2.5e-4])
    if kind == "params":
        return [pj.build(scene, "pecm", dx=dx, params={"alpha": a})
                for a in np.linspace(0.5, 1.5, 8)]
    return [pj.build(scene, "pecm", dx=d) for d in dx * np.geomspace(8.0, 1.0, 8)]


def measure(kind, scene, dx, repeats):
    sep_wall, sep_compile, useful = [], 0.0, 0
    for s in members(kind, scene, dx):
        best = float("inf")
        for _ in range(repeats):
            r = pj.run(s, progress=False)
            best = min(best, r.wall_time)
            sep_compile += r.compile_time
        sep_wall.append(best)
        useful += int(np.asarray(s.clouds.active).sum()) * r.steps
    bw, bc = float("inf"), 0.0
    for _ in range(repeats):
        res = sweep(members(kind, scene, dx), progress=False, shard=False)
        assert res.ok, [r.status for r in res]
        bw = min(bw, res.wall_time)
        bc += res.compile_time
    n_pad = res.results[0].clouds.n
    ms = members(kind, scene, dx)
    if res.layout == "vmap":       # every member padded to the largest, for the longest run
        executed = max(s.clouds.n for s in ms) * len(ms) * res.steps_run
    else:                          # each member at its size, in whole blocks of 50 steps
        executed = sum(int(np.asarray(s.clouds.active).sum()) * -(-r.steps // 50) * 50
                       for s, r in zip(ms, res))
    return dict(kind=kind, layout=res.layout, sep=sum(sep_wall), sep_compile=sep_compile,
                batch=bw, batch_compile=bc,
                useful=useful, executed=executed, steps=[r.steps for r in res],
                steps_run=res.steps_run, n_pad=n_pad)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="model1")
    ap.add_argument("--dx", type=float, default=1e-3)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--kinds", nargs="+", default=["params", "resolutions"],
                    choices=["params", "resolutions", "order"])
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    sc = pj.load_scene(args.scene)
    print(f"{args.scene}, ΔX = {args.dx:g}, 8 members, PECM f64; jax {jax.__version__} on "
          f"{platform.machine()} CPU ({jax.device_count()} device), shared 2-core machine, best "
          f"of {args.repeats}\n")
    print(markdown_header(["batch", "separate: wall s", "batched: wall s", "speed-up",
                           "separate compile s", "batched compile s",
                           "useful M cloud-steps/s separate / batched", "executed / useful",
                           "steps per member"], "lrrrrrrrl"))
    for kind in args.kinds:
        m = measure(kind, sc, args.dx, args.repeats)
        print(markdown_row([
            f"{kind} ({m['layout']})", f"{m['sep']:.3f}", f"{m['batch']:.3f}", f"{m['sep'] / m['batch']:.2f}×",
            f"{m['sep_compile']:.1f}", f"{m['batch_compile']:.1f}",
            f"{m['useful'] / m['sep'] / 1e6:.2f} / {m['useful'] / m['batch'] / 1e6:.2f}",
            f"{m['executed'] / m['useful']:.2f}",
            f"{min(m['steps'])}–{max(m['steps'])} (lock-step {m['steps_run']})"]), flush=True)


if __name__ == "__main__":
    main()
