"""Wall time of one calibration recipe, each run a cold process, several code trees in turns.

    python benchmarks/calibrate_cost.py [--trees . /path/to/other/checkout] [--turns 2]
        [--recipe "model1 model4 model5 noh --names alpha,beta,delta,theta,g1,g2,eps,eta --steps 40"]

For each turn and each tree (in that order, so that the machine's drift falls on every tree
alike): ``python -m pecm_jax calibrate RECIPE --quiet`` in a fresh process with the tree first
on ``PYTHONPATH``, once with an empty persistent compilation cache (``cold``) and once again
with the cache that run wrote (``warm``). Prints, per run, the process's wall time and the
calibration's own figures (its wall and compile time, the loss) and each failed optimiser step
as the command reports it (the scene, its status and the parameter that took the run out of
its stable range; a tree whose command does not report them prints none),
then a table of the medians per tree. A tree is any checkout of pecm-jax (a ``git worktree``
of an older commit beside this one).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RECIPE = "model1 model4 model5 noh --names alpha,beta,delta,theta,g1,g2,eps,eta --steps 40"


def one(tree: Path, recipe: str, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), PECM_JAX_CACHE_DIR=str(cache))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "pecm_jax", "calibrate", *recipe.split(), "--quiet"]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    out = p.stdout + p.stderr
    m = re.search(r"wall (\d+) s \(compile (\d+) s\)", out)
    loss = re.search(r"loss ([0-9.e+-]+) -> ([0-9.e+-]+)", out)
    fails = re.findall(r"^  step \d+ failed: .*$", out, re.M)
    return {"rc": p.returncode, "process_s": wall, "failures": fails,
            "wall_s": float(m.group(1)) if m else float("nan"),
            "compile_s": float(m.group(2)) if m else float("nan"),
            "loss": f"{loss.group(1)} -> {loss.group(2)}" if loss else "?",
            "tail": out.strip().splitlines()[-12:] if p.returncode else [], "n_failed": len(fails)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trees", nargs="+", default=["."])
    ap.add_argument("--turns", type=int, default=1)
    ap.add_argument("--recipe", default=RECIPE)
    ap.add_argument("--no-warm", action="store_true", help="cold runs only")
    args = ap.parse_args(argv)
    trees = [Path(t).resolve() for t in args.trees]
    rows = {t: {"cold": [], "warm": []} for t in trees}
    for turn in range(args.turns):
        for tree in trees:
            cache = Path(tempfile.mkdtemp(prefix="pecm-cal-cache-"))
            try:
                for kind in ("cold",) + (() if args.no_warm else ("warm",)):
                    r = one(tree, args.recipe, cache)
                    rows[tree][kind].append(r)
                    print(f"turn {turn + 1} {tree.name:12s} {kind}: process {r['process_s']:6.1f} s, "
                          f"calibration wall {r['wall_s']:.0f} s (compile {r['compile_s']:.0f} s), "
                          f"loss {r['loss']}, rc {r['rc']}", flush=True)
                    for line in r["tail"] + r["failures"]:
                        print("    " + line.strip())
            finally:
                shutil.rmtree(cache, ignore_errors=True)
    print("\n| tree | kind | process s (median) | calibration wall s | compile s |")
    print("|---|---|---|---|---|")
    for tree, kinds in rows.items():
        for kind, rs in kinds.items():
            if rs:
                med = lambda k: statistics.median(r[k] for r in rs)
                print(f"| {tree.name} | {kind} | {med('process_s'):.1f} | {med('wall_s'):.0f} | "
                      f"{med('compile_s'):.0f} |")


if __name__ == "__main__":
    main()
