"""Where a Sod run's density error sits: Σ_i b_i |ρ_i − ρ_exact(x_i)| split by x-interval
(docs/calibration.md, "Where Sod720's density error sits"). Prints one Markdown table row.

    python benchmarks/error_split.py [--options JSON] [--params JSON] [--label TEXT]
        [--scene sod] [--dx 0.001388888888888889] [--no-header]

- ``--options`` / ``--params``: scheme options and parameters, inline JSON or a JSON file (as
  ``pecm-jax run`` takes them; a ``pecm-jax calibrate --out`` file works for both). Default:
  the scene's own (Table III, paper options).
- Default run: Sod720 (PySPH's Sod tube, 720 clouds at ΔX = 1/720 on [−0.5, 0.5], t = 0.15).
- b = m/ρ (the cloud length), over the real clouds (active, not ghost); the exact solution is
  the scene's (``scene.exact().sample(x, t)``). The intervals are Sod720's at t = 0.15: fan
  [−0.20, −0.01), fan tail/plateau [−0.01, 0.10), contact [0.10, 0.18) (contact at x ≈ 0.139),
  plateau [0.18, 0.24), shock [0.24, 0.29) (shock at x ≈ 0.263); "total" is every real cloud.

Examples (EXT and EXT+R at Table III):

    python benchmarks/error_split.py --label "EXT, Table III" \\
        --options '{"kernel_h": "h_ij", "heat_pairs": "same_material"}'
    python benchmarks/error_split.py --label "EXT+R, Table III" --no-header \\
        --options '{"kernel_h": "h_ij", "heat_pairs": "same_material", "gradient": "renormalised"}'
"""

from __future__ import annotations

import argparse

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.io import read_json_table

INTERVALS = {
    "fan": (-0.20, -0.01),
    "fan tail/plateau": (-0.01, 0.10),
    "contact": (0.10, 0.18),
    "plateau": (0.18, 0.24),
    "shock": (0.24, 0.29),
}


def split(scene="sod", dx=1 / 720, options=None, params=None) -> dict:
    """Run ``scene`` with PECM and return Σ b|ρ − ρ_exact| per interval and in total, with the
    run's status (``ok``, ``steps``)."""
    sc = pj.load_scene(scene)
    setup = pj.build(sc, "pecm", dx=dx, options=options, params=params)
    r = pj.run(setup, progress=False, on_error="return")
    f = r.fields()
    real = f["active"] & ~f["ghost"]
    x = f["x"][real]
    b = (f["m"] / f["rho"])[real]
    ex = np.asarray(setup.scene.exact().sample(x, r.t)["rho"])
    err = b * np.abs(f["rho"][real] - ex)
    out = {k: float(np.sum(err[(x >= lo) & (x < hi)])) for k, (lo, hi) in INTERVALS.items()}
    out["total"] = float(np.sum(err))
    out.update(ok=bool(r.ok), steps=int(r.steps))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="sod")
    ap.add_argument("--dx", type=float, default=1 / 720)
    ap.add_argument("--options", default=None, help="inline JSON or a JSON file")
    ap.add_argument("--params", default=None, help="inline JSON or a JSON file")
    ap.add_argument("--label", default=None, help="the row's name (default: the options)")
    ap.add_argument("--no-header", action="store_true", help="print the row only")
    a = ap.parse_args(argv)
    options = read_json_table(a.options, "options", "--options")
    params = read_json_table(a.params, "params", "--params")
    s = split(a.scene, a.dx, options, params)
    cols = [*INTERVALS, "total"]
    if not a.no_header:
        print("| | " + " | ".join(cols) + " | ok | steps |")
        print("|---|" + "---:|" * (len(cols) + 2))
    label = a.label or (", ".join(f"{k}={v}" for k, v in (options or {}).items()) or "default")
    print(f"| {label} | " + " | ".join(f"{s[c]:.2e}" for c in cols)
          + f" | {s['ok']} | {s['steps']} |")
    return 0 if s["ok"] else 3


if __name__ == "__main__":
    raise SystemExit(main())
