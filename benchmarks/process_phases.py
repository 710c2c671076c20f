"""Where the time of one ``pecm-jax run sod --dx 1/720`` process goes, phase by phase.

    python benchmarks/process_phases.py [--preset NAME] [--cache-dir DIR | --no-cache]

Run as its own process (the first phase is importing jax and the package). Prints a Markdown
table of the phases of what the CLI does: import, build the scene (its exact solution
included), allocate the neighbour capacity, trace (``jit(...).lower``) and compile the driver's
chunk, the run itself (:func:`pecm_jax.run`, compile excluded), and, separately, what
``find_pairs`` alone and the rates alone take to compile at the same shape (one pass each,
outside the step). ``--no-cache`` switches the persistent compilation cache off (a cold compile
every time); with the cache warm, "compile" is the cache's load.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

T0 = time.perf_counter()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default=None)
    ap.add_argument("--cache-dir", default=None, help="PECM_JAX_CACHE_DIR for this process")
    ap.add_argument("--no-cache", action="store_true", help="no persistent compilation cache")
    args = ap.parse_args(argv)
    if args.no_cache:
        os.environ["PECM_JAX_CACHE_DIR"] = "off"
    elif args.cache_dir:
        os.environ["PECM_JAX_CACHE_DIR"] = args.cache_dir
    rows = []

    def phase(name, t):
        rows.append((name, time.perf_counter() - t))
        return time.perf_counter()

    t = T0
    import jax

    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    import pecm_jax as pj
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.driver import advance_chunk, initial_capacity
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.engine import rates
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.integrate import init_carry
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.kernels import get_kernel
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.neighbours import find_pairs
    jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
    from pecm_jax.tables import markdown
    t = phase("import jax and pecm_jax", t)
    setup = pj.build(pj.load_scene("sod"), "pecm", dx=1 / 720, preset=args.preset)
    t = phase("build the scene (exact solution included)", t)
    model = initial_capacity(setup.model, setup.clouds)
    carry = init_carry(setup.clouds)
    t = phase("allocate the neighbour capacity", t)
    lowered = advance_chunk.lower(carry, model, setup.params, 10, 50, False)
    t = phase("trace the chunk (500 steps)", t)
    lowered.compile()
    t = phase("compile the chunk" + (" (cache off)" if args.no_cache else ""), t)
    res = pj.run(dataclasses.replace(setup, model=model), progress=False)
    rows.append((f"run, {res.steps} steps (compile excluded)", res.wall_time))
    t = time.perf_counter()

    c, opts = setup.clouds, model.opts
    support = get_kernel(opts.kernel).support
    fp = jax.jit(find_pairs, static_argnames=("capacity", "support", "kernel_h"))
    low = fp.lower(c.x, c.h, c.active, model.capacity, support, opts.kernel_h)
    t1 = time.perf_counter()
    low.compile()
    rows.append(("compile find_pairs alone", time.perf_counter() - t1))
    pairs = fp(c.x, c.h, c.active, model.capacity, support, opts.kernel_h)
    rt = jax.jit(rates, static_argnames=("opts", "loop"))
    low = rt.lower(c, pairs, model.mats, setup.params, opts, model.pair_loop)
    t1 = time.perf_counter()
    low.compile()
    rows.append(("compile the rates alone", time.perf_counter() - t1))

    print(f"# process phases: Sod720, preset {args.preset or 'paper'}, jax {jax.__version__}, "
          f"{os.cpu_count()} cores, cache "
          f"{'off' if args.no_cache else os.environ.get('PECM_JAX_CACHE_DIR', 'default')}")
    rows.append(("whole process so far", time.perf_counter() - T0))
    print(markdown([(name, f"{s:.2f}") for name, s in rows], ["phase", "s"], "lr"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
