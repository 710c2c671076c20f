"""The cost of one step in 2D: the neighbour search and the rates, on a scene's initial state.

    python benchmarks/step_cost_2d.py --scene noh2d --sizes 10000 100000 --precision f64 f32

For each size (clouds ≈ N: the scene at ΔX scaled to N) it times, best of ``--repeats``, the
compiled neighbour search of a stage (the gather search in free space, the cell list in a
periodic box), the rates over its table (:func:`pecm_jax.engine_nd.evaluate_rates_nd`) and a
whole step (two stages, :func:`pecm_jax.integrate.step`), and prints cloud-steps per second and
pairs per second (the table's pairs, the self pair included), with the compile time of the step.
"""

from __future__ import annotations

import argparse
import math
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="noh2d")
    ap.add_argument("--sizes", nargs="+", type=int, default=[10000])
    ap.add_argument("--precision", nargs="+", default=["f64"])
    ap.add_argument("--method", default="pecm")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    import jax
    print(f"{'scene':8s} {'prec':4s} {'N':>7s} {'pairs':>9s} {'search ms':>9s} {'rates ms':>9s} "
          f"{'step ms':>8s} {'cloud-steps/s':>13s} {'M pairs/s (rates)':>17s} {'compile s':>9s}")
    for prec in a.precision:
        jax.config.update("jax_enable_x64", prec == "f64")
        import jax.numpy as jnp
        from pecm_jax.cells import GatherCapacity, find_gather, find_neighbours
        from pecm_jax.driver import initial_capacity
        from pecm_jax.engine_nd import evaluate_rates_nd
        from pecm_jax.integrate import init_carry, step
        from pecm_jax.kernels import get_kernel
        from pecm_jax.scene_nd import build_nd, load_scene_nd
        sc = load_scene_nd(a.scene)
        lo, hi = sc.domain
        area = math.prod(h - l_ for l_, h in zip(lo, hi))
        for n in a.sizes:
            dx = (area / n) ** (1.0 / sc.dim)
            su = build_nd(sc, a.method, dx=dx, dtype=jnp.float64 if prec == "f64" else jnp.float32)
            m = initial_capacity(su.model, su.clouds)
            cl = su.clouds
            sup = get_kernel(m.opts.kernel).support
            if isinstance(m.capacity, GatherCapacity):
                search = jax.jit(lambda c: find_gather(c.x, c.h, c.active, m.capacity, sup)[0])
            else:
                search = jax.jit(lambda c: find_neighbours(c.x, c.h, c.active, m.capacity, sup,
                                                           m.opts.kernel_h, m.box))
            rates = jax.jit(lambda c, t: evaluate_rates_nd(c, t, m.mats, su.params, m.opts,
                                                           m.scheme, m.box))
            t0 = time.perf_counter()
            one = jax.jit(lambda cc: step(cc, m, su.params)).lower(init_carry(cl)).compile()
            comp = time.perf_counter() - t0

            def best(f, *args):
                out = f(*args)
                jax.block_until_ready(out)
                ts = []
                for _ in range(a.repeats):
                    t1 = time.perf_counter()
                    jax.block_until_ready(f(*args))
                    ts.append(time.perf_counter() - t1)
                return min(ts), out

            ts, table = best(search, cl)
            tr, _ = best(rates, cl, table)
            tstep, _ = best(one, init_carry(cl))
            pairs = int(jnp.sum(table.sees))
            print(f"{sc.name:8s} {prec:4s} {su.n_real:7d} {pairs:9d} {1e3 * ts:9.1f} "
                  f"{1e3 * tr:9.1f} {1e3 * tstep:8.1f} {su.n_real / tstep:13.3g} "
                  f"{pairs / tr / 1e6:17.2f} {comp:9.1f}", flush=True)


if __name__ == "__main__":
    main()
