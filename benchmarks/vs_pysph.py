"""pecm-jax against PySPH on PySPH's own Sod tube (720 particles, t = 0.15), in one sitting.

    python benchmarks/vs_pysph.py [--venv DIR] [--schemes adke magma2] [--repeats 3]
        [--options JSON] [--presets '' accurate]

Runs ``../shared/peers/pysph/sod.sh`` (after ``setup.sh``; PySPH single core, its own run time
and L1_vol(ρ)), then ``pecm-jax run sod --dx 1/720`` as whole processes: once with an empty
compilation cache (cold) and ``--repeats`` times with it filled (warm). Prints a Markdown table
with each code's run time (compile excluded), compile time, whole process time and
L1_vol(ρ) = Σ_i b_i |ρ_i − ρ_exact(x_i)| (for Sod's unit length and density this is the
normalised L1 that pecm-jax prints). Best of the repeats for every time.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PEERS = HERE.parent.parent / "shared" / "peers" / "pysph"
DX = "0.001388888888888889"


def pysph(venv, schemes, repeats):
    rows = []
    for s in schemes:
        best = None
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = subprocess.run(["bash", str(PEERS / "sod.sh"), venv, s], capture_output=True,
                                 text=True, check=True).stdout
            proc = time.perf_counter() - t0
            run = float(re.search(r"Run took: ([0-9.]+)", out).group(1))
            l1 = float(re.search(r"L1_vol\(m/rho\) ([0-9.e+-]+)", out).group(1))
            best = (run, proc, l1) if best is None else (min(best[0], run), min(best[1], proc), l1)
        rows.append((f"PySPH {s}, single core", 1500, best[0], None, best[1], best[2]))
    return rows


def ours(repeats, options, cache, preset=None):
    cmd = [sys.executable, "-m", "pecm_jax", "run", "sod", "--dx", DX]
    if options:
        cmd += ["--options", options]
    if preset:
        cmd += ["--preset", preset]
    env = dict(os.environ, PECM_JAX_CACHE_DIR=cache)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    rows = []
    for label, n in (("cold cache", 1), ("warm cache", repeats)):
        best = None
        for _ in range(n):
            t0 = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout
            proc = time.perf_counter() - t0
            m = re.search(r"steps=(\d+) .*wall=([0-9.]+)s compile=([0-9.]+)s", out)
            l1 = float(re.search(r"rho=([0-9.e+-]+)", out).group(1))
            row = (int(m.group(1)), float(m.group(2)), float(m.group(3)), proc, l1)
            best = row if best is None else (row[0],) + tuple(min(a, b) for a, b in
                                                               zip(best[1:4], row[1:4])) + (l1,)
        name = " ".join(x for x in (f"--preset {preset}" if preset else "", options) if x)
        rows.append((f"pecm-jax {name or 'defaults'}, {label}",) + best)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", default=str(Path.home() / ".cache/pecm-peers/pysph-venv"))
    ap.add_argument("--schemes", nargs="*", default=["adke", "magma2"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--options", default="")
    ap.add_argument("--presets", nargs="*", default=[""],
                    help="pecm-jax presets to run ('' = defaults), e.g. --presets '' accurate")
    args = ap.parse_args()
    rows = []
    if args.schemes:
        if not Path(args.venv, "bin", "pysph").exists():
            sys.exit(f"PySPH is not built in {args.venv}: run {PEERS / 'setup.sh'} first")
        rows += pysph(args.venv, args.schemes, args.repeats)
    with tempfile.TemporaryDirectory() as cache:
        for preset in args.presets:
            rows += ours(args.repeats, args.options, cache, preset or None)
    from pecm_jax.tables import markdown
    print(markdown(([name, steps, f"{run:.2f}", "—" if comp is None else f"{comp:.2f}",
                     f"{proc:.2f}", f"{l1:.3g}"] for name, steps, run, comp, proc, l1 in rows),
                   ["code", "steps", "run s", "compile s", "process s", "L1_vol(ρ)"], "lrrrrr"))
    if args.schemes:
        adke = next(r for r in rows if "adke" in r[0])
        for r in rows:
            if r[0].startswith("pecm-jax"):
                print(f"{r[0]}: run {r[2] / adke[2]:.2f}x adke's, process {r[4] / adke[4]:.2f}x")


if __name__ == "__main__":
    main()
