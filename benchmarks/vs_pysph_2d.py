"""PySPH's 2D Noh and Sedov particles scored by this project's exact solutions.

    bash ../shared/peers/pysph/run2d.sh VENV noh adke OUT/noh_adke     (and the other schemes)
    python benchmarks/vs_pysph_2d.py --scene noh2d --runs-log OUT/runs.log \
        adke=OUT/noh_adke/final.npz psph=OUT/noh_psph/final.npz ...

Each ``name=path`` is a ``final.npz`` of run2d.sh (x, y, u, v, rho, p, e, m, t). Its errors are
computed by :func:`pecm_jax.verify_nd.score` with the scene's exact solution, over the same
region as this project's runs (Noh: r < 0.5; Sedov: r < 1.2 r_s), volumes m/ρ. A scheme whose
output holds no mass (PySPH's psph and tsph write m = 0) is given its constant initial mass
(``--mass``: 4e-4 for Noh's 100 × 100 on [−1, 1]², 1e-4 for Sedov's 104 × 104). The run time
of each is read from run2d.sh's lines in ``--runs-log`` when given. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import re

import numpy as np

from pecm_jax.scene_nd import load_scene_nd
from pecm_jax.verify_nd import score


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--mass", type=float, default=None)
    ap.add_argument("--runs-log", default=None)
    ap.add_argument("runs", nargs="+", help="scheme=path/to/final.npz")
    a = ap.parse_args(argv)
    sc = load_scene_nd(a.scene)
    times = {}
    if a.runs_log:
        example = "noh" if sc.name.startswith("noh") else "sedov"
        for line in open(a.runs_log):
            m = re.match(rf"PySPH {example} (\w+): run ([0-9.]+) s, process ([0-9.]+) s, "
                         r"steps (\d+)", line)
            if m:
                times[m.group(1)] = (float(m.group(2)), float(m.group(3)), int(m.group(4)))
    print("| PySPH scheme | particles | steps | run s | process s | L1 ρ | L1 v_r | L1 p | "
          "shock radius | plateau or peak |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for spec in a.runs:
        name, path = spec.split("=", 1)
        f = np.load(path)
        x = np.stack([f["x"], f["y"]], 1)
        v = np.stack([f["u"], f["v"]], 1)
        m = np.asarray(f["m"], np.float64)
        if not np.all(m > 0):
            if a.mass is None:
                raise SystemExit(f"{name}: its output has no mass; give --mass")
            m = np.full_like(m, a.mass)
        s = score(sc, x, v, f["rho"], f["p"], f["e"], m, float(f["t"]))
        e = s["errors"]
        run_s, proc_s, steps = times.get(name, (float("nan"),) * 2 + (-1,))
        extra = s.get("plateau", s.get("peak_density", float("nan")))
        print(f"| {name} | {len(m)} | {steps} | {run_s:.1f} | {proc_s:.1f} | "
              f"{e['rho']['L1']:.4f} | {e['v_r']['L1']:.4f} | {e['p']['L1']:.4f} | "
              f"{s['shock_radius']:.4f} (exact {s['shock_radius_exact']:.4f}) | {extra:.3f} |")


if __name__ == "__main__":
    main()
