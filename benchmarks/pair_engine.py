"""The neighbour layouts of the pair engine, measured on the real scheme.

    python benchmarks/pair_engine.py [--sizes 1000 10000] [--steps 40] [--repeats 5]

Part 1, uniform benchmark (Model 1 on a fixed 0.1 m domain, as benchmarks/step_cost.py): the
cost of one full PECM step (two stages) with
- the hybrid: a window of k_half = 3 (the lattice neighbours at h = 1.5 dX) plus the extra-pair
  list (the engine's layout);
- windows of k_half = 4, 8, 16 and no extra list (the widest window sets the cost; the engine
  before the hybrid had k_half = 4 here and doubled it on overflow);
- a pure padded pair list: k_half = 0 (only the self pair in the window) and every pair in the
  extra list, summed by segment sums.
Part 2, real runs (``--runs``): Sod720, Model 4 and Noh with PECM, Model 3 with RKPM (whose
smoothing lengths grow), each as `run` makes it (hybrid) against the widest window the run
needs with no extra list. Prints Markdown tables; best of ``--repeats``.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import jax

jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.integrate import advance, init_carry
from pecm_jax.tables import markdown_header, markdown_row

warnings.simplefilter("ignore")
_ADV = jax.jit(advance, static_argnames=("n_blocks", "block", "save"))


def time_steps(setup, model, steps, repeats, block=10):
    """Best wall time per step of ``steps`` steps of ``setup`` with ``model`` (one compiled
    call), or None if the capacity overflows."""
    carry = init_carry(setup.clouds)
    nb = max(1, -(-steps // block))
    comp = _ADV.lower(carry, model, setup.params, nb, block).compile()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out, _ = comp(carry, model, setup.params)
        jax.block_until_ready(out)
        best = min(best, time.perf_counter() - t0)
    if int(out.status.code) == 1:
        return None
    assert int(out.status.code) == 0, out.status
    return best / (nb * block)


def uniform(sizes, steps, repeats):
    print(markdown_header(["N", "layout", "ms/step", "M cloud-steps/s"], "rlrr"))
    for n in sizes:
        sc = pj.load_scene("model1").replace(domain=(-0.05, 0.05))
        s = pj.build(sc, "pecm", dx=0.1 / n, t_end=1.0, check=False)
        layouts = [("hybrid: window 3 + extra list", dataclasses.replace(s.model, k_half=3, n_extra=64))]
        layouts += [(f"window {k}, no extra list", dataclasses.replace(s.model, k_half=k, n_extra=0))
                    for k in (4, 8, 16)]
        layouts.append(("pair list (window 0 + extra list)",
                        dataclasses.replace(s.model, k_half=0, n_extra=8 * s.clouds.n)))
        for name, model in layouts:
            dt = time_steps(s, model, steps, repeats)
            print(markdown_row([s.clouds.n, name, f"{1e3 * dt:.3f}", f"{s.clouds.n / dt / 1e6:.2f}"]),
                  flush=True)


def real_runs(repeats):
    cases = [("sod", "pecm", 1 / 720), ("model4", "pecm", 1e-3), ("noh", "pecm", 1e-3),
             ("model3", "rkpm", 1e-3)]
    print(markdown_header(["run", "layout", "steps", "run s", "µs/step", "capacity"], "llrrrl"))
    for name, method, dx in cases:
        s = pj.build(pj.load_scene(name), method, dx=dx, check=False)
        res = pj.run(s, progress=False)
        m = res.setup.model
        per = time_steps(s, m, res.steps, repeats, block=50)
        print(markdown_row([f"{name}/{method}", "hybrid", res.steps, f"{per * res.steps:.3f}",
                            f"{1e6 * per:.1f}", f"k_half {m.k_half} + {m.n_extra} extra"]),
              flush=True)
        k = m.k_half            # the widest window the run needs, with no extra list
        while (per := time_steps(s, dataclasses.replace(m, k_half=k, n_extra=0), res.steps,
                                 repeats, block=50)) is None:
            k *= 2
        print(f"| {name}/{method} | window only | {res.steps} | {per * res.steps:.3f} | "
              f"{1e6 * per:.1f} | k_half {k} |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--runs", action="store_true", help="also the real runs (part 2)")
    ap.add_argument("--no-uniform", action="store_true")
    args = ap.parse_args()
    print(f"jax {jax.__version__}, {jax.devices()[0].platform}, float64, checks off\n")
    if not args.no_uniform:
        uniform(args.sizes, args.steps, args.repeats)
    if args.runs:
        print()
        real_runs(args.repeats)


if __name__ == "__main__":
    main()
