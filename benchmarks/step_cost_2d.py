"""The cost of one step in 2D: the neighbour search and the rates, per neighbour layout.

    python benchmarks/step_cost_2d.py --scene noh2d --sizes 10000 100000 --precision f64 f32
    python benchmarks/step_cost_2d.py --scene noh2d --sizes 2500 --at 0.6   # a deformed state

For each size (clouds ≈ N: the scene at ΔX scaled to N), on the scene's initial state or, with
``--at T``, on its state at time T (run there first, on the pair list), and for each layout
(``list``: the gather search's pair list, :func:`pecm_jax.cells.find_pair_list`, what free-space
runs use; ``table``: the same search into a padded table, :func:`~pecm_jax.cells.find_gather`;
``cells``: the cell list of the largest reach, :func:`~pecm_jax.cells.find_neighbours`) it
times, best of ``--repeats``, the compiled search of a stage, the rates over its pairs
(:func:`pecm_jax.engine_nd.evaluate_rates_nd`), a whole step (two stages,
:func:`pecm_jax.integrate.step`) as one call, and a step of ten taken in one ``lax.scan``
(``scan ms``: how a run takes them; a single call also pays for its buffers' first use), and
prints the pairs (the self pair included), the slots the layout pays for, cloud-steps per
second (of the scan), pairs per second of the rates and the step's compile time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="noh2d")
    ap.add_argument("--sizes", nargs="+", type=int, default=[10000])
    ap.add_argument("--precision", nargs="+", default=["f64"])
    ap.add_argument("--method", default="pecm")
    ap.add_argument("--layouts", nargs="+", default=["list", "table"],
                    choices=["list", "table", "cells"])
    ap.add_argument("--at", type=float, default=0.0, help="measure on the state at this time")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    import jax
    print(f"{'scene':8s} {'t':>5s} {'prec':4s} {'layout':6s} {'N':>7s} {'pairs':>9s} "
          f"{'slots':>9s} {'search ms':>9s} {'rates ms':>9s} {'step ms':>8s} "
          f"{'scan ms':>8s} {'cloud-steps/s':>13s} {'M pairs/s':>9s} {'compile s':>9s}")
    for prec in a.precision:
        jax.config.update("jax_enable_x64", prec == "f64")
        import jax.numpy as jnp
        from pecm_jax.cells import (CellCapacity, PairCapacity, allocate_cells, allocate_gather,
                                    allocate_pair_list, find_gather, find_neighbours,
                                    find_pair_list)
        from pecm_jax.driver import initial_capacity, run
        from pecm_jax.engine_nd import evaluate_rates_nd
        from pecm_jax.integrate import advance, init_carry, step
        from pecm_jax.kernels import get_kernel
        from pecm_jax.scene_nd import build_nd, load_scene_nd
        sc = load_scene_nd(a.scene)
        lo, hi = sc.domain
        area = math.prod(h - l_ for l_, h in zip(lo, hi))
        for n in a.sizes:
            dx = (area / n) ** (1.0 / sc.dim)
            su = build_nd(sc, a.method, dx=dx, dtype=jnp.float64 if prec == "f64" else jnp.float32)
            cl = su.clouds
            if a.at > 0.0:
                su = dataclasses.replace(su, model=dataclasses.replace(
                    su.model, t_end=jnp.asarray(a.at, cl.x.dtype)))
                cl = run(su, progress=False).clouds
            m0 = initial_capacity(su.model, cl)
            sup = get_kernel(m0.opts.kernel).support
            for layout in a.layouts:
                if layout == "list":
                    cap = allocate_pair_list(cl.x, cl.h, cl.active, sup)
                    search = jax.jit(lambda c: find_pair_list(c.x, c.h, c.active, cap, sup))
                    slots = cap.pairs
                elif layout == "table":
                    cap = allocate_gather(cl.x, cl.h, cl.active, sup)
                    search = jax.jit(lambda c: find_gather(c.x, c.h, c.active, cap, sup)[0])
                    slots = cap.per_cloud * cl.x.shape[0]
                else:
                    cap = allocate_cells(cl.x, cl.h, cl.active, sup, m0.opts.kernel_h, m0.box)
                    search = jax.jit(lambda c: find_neighbours(c.x, c.h, c.active, cap, sup,
                                                               m0.opts.kernel_h, m0.box))
                    slots = cap.per_cloud * cl.x.shape[0]
                if layout == "table":     # the model runs the list or the cell list
                    m = m0
                else:
                    m = dataclasses.replace(m0, capacity=cap if isinstance(
                        cap, (PairCapacity, CellCapacity)) else m0.capacity)
                rates = jax.jit(lambda c, t: evaluate_rates_nd(c, t, m.mats, su.params, m.opts,
                                                               m.scheme, m.box))
                t0 = time.perf_counter()
                one = jax.jit(lambda cc: step(cc, m, su.params)).lower(init_carry(cl)).compile()
                comp = time.perf_counter() - t0
                # ten steps in one lax.scan, as a run takes them (its buffers allocated once)
                ten = jax.jit(lambda cc: advance(cc, m, su.params, 1, 10)[0]).lower(
                    init_carry(cl)).compile() if layout != "table" else None

                def best(f, *args):
                    out = f(*args)
                    jax.block_until_ready(out)
                    ts = []
                    for _ in range(a.repeats):
                        t1 = time.perf_counter()
                        jax.block_until_ready(f(*args))
                        ts.append(time.perf_counter() - t1)
                    return min(ts), out

                ts, found = best(search, cl)
                tr, _ = best(rates, cl, found)
                tstep = best(one, init_carry(cl))[0] if layout != "table" else float("nan")
                tscan = (best(ten, init_carry(cl))[0] / 10.0 if ten is not None
                         else float("nan"))
                pairs = int(jnp.sum(found.mask if layout == "list" else found.sees))
                n_real = int(jnp.sum(cl.active & ~cl.ghost))
                print(f"{sc.name:8s} {a.at:5.2f} {prec:4s} {layout:6s} {n_real:7d} {pairs:9d} "
                      f"{slots:9d} {1e3 * ts:9.1f} {1e3 * tr:9.1f} {1e3 * tstep:8.1f} "
                      f"{1e3 * tscan:8.1f} {n_real / tscan:13.3g} {pairs / tr / 1e6:9.2f} "
                      f"{comp:9.1f}", flush=True)


if __name__ == "__main__":
    main()
