"""Liquid–gas shock tubes (stiffened gas) at ΔX and ΔX/2, paper scheme against the accurate
preset: the normalised L1 error of ρ, v, p, e in each district, whether each falls when ΔX is
halved, and whether each is ≤ 5 % at the finer ΔX. Prints Markdown; writes the raw numbers to
``docs/data/liquid_gas.json``.

    python benchmarks/liquid_gas.py [--scenes water_air air_water water_impact] [--dx 2e-3]
        [--presets paper accurate] [--out docs/data/liquid_gas.json]

The scenes are ``benchmarks/scenes/*.toml`` (a development set; the issue keeps others for
review): Saurel & Abgrall's water–air tube, compressed air driving a shock into water, and
water at 100 m/s hitting air.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.metrics import errors_against
from pecm_jax.tables import markdown_header, markdown_row

HERE = Path(__file__).resolve().parent
FIELDS = ("rho", "v", "p", "e")


def errors(scene, dx, preset):
    sc = pj.load_scene(HERE / "scenes" / f"{scene}.toml")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = pj.build(sc, "pecm", dx=dx, preset=preset)
    for w in caught:      # a wave leaving the domain: the exact solution no longer applies
        if "boundary" in str(w.message):
            raise SystemExit(f"{scene}: {w.message}; widen its [domain]")
    r = pj.run(setup, progress=False, on_error="return")
    f = r.fields()
    err = errors_against(sc.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                         f["m"] / f["rho"], f["district"], f["active"])
    return {"ok": bool(r.ok), "steps": int(r.steps),
            **{f"{q}/{d}": float(err[q][d]["L1_norm"]) for q in FIELDS for d in ("d0", "d1")}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["water_air", "air_water", "water_impact"])
    ap.add_argument("--dx", type=float, default=2e-3)
    ap.add_argument("--presets", nargs="+", default=["paper", "accurate"])
    ap.add_argument("--out", default="docs/data/liquid_gas.json")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    res = {}
    print(markdown_header(["scene", "preset", "district", "field", "L1 at ΔX", "L1 at ΔX/2",
                           "falls", "≤ 5 %"], "llllrrll"))
    for scene in args.scenes:
        for preset in args.presets:
            a, b = errors(scene, args.dx, preset), errors(scene, args.dx / 2, preset)
            res[f"{scene}/{preset}"] = {"dx": args.dx, "coarse": a, "fine": b}
            n_ok = 0
            for d, dname in (("d0", "left"), ("d1", "right")):
                for q in FIELDS:
                    k = f"{q}/{d}"
                    falls, small = b[k] < a[k], b[k] <= 0.05
                    n_ok += falls and small
                    print(markdown_row([scene, preset, dname, q, f"{100 * a[k]:.2f} %",
                                        f"{100 * b[k]:.2f} %", "yes" if falls else "**no**",
                                        "yes" if small else "**no**"]), flush=True)
            res[f"{scene}/{preset}"]["cells_ok"] = n_ok
            if not (a["ok"] and b["ok"]):
                print(f"| {scene} | {preset} | run stopped | | | | | |")
    for k, v in res.items():
        print(f"{k}: {v['cells_ok']} of 8 cells fall and end ≤ 5 %")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
