"""Calibrated parameters against Table III on the training and held-back scenes.

    python benchmarks/held_back.py --params docs/params_B3.json [--options JSON-or-file]
        [--scenes model1@2e-3 ... sod@0.001388888888888889] [--json out.json]

For each scene, :func:`pecm_jax.calibrate.evaluate` runs it (plain driver, no gradient) at
Table III and at ``--params``, under the same scheme options (default: the options saved in
the params file), and prints a Markdown table of the smooth loss at both, its change, and ρ's
unnormalised L1 error Σ b_i |ρ_i − ρ_exact| at both. Scenes in the params file's training set
are starred. ``--json`` also writes the rows.
"""
from __future__ import annotations

import argparse
import json
import sys

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
from pecm_jax import calibrate as C
from pecm_jax.io import read_json_table
from pecm_jax.tables import markdown_header, markdown_row

DEFAULT_SCENES = [f"model{k}@2e-3" for k in range(1, 6)] + [
    "sod@0.01", "noh", "sod@0.001388888888888889"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", required=True, help="a params file written by calibrate --out")
    ap.add_argument("--options", default=None, help="scheme options (default: the file's)")
    ap.add_argument("--scenes", nargs="+", default=DEFAULT_SCENES)
    ap.add_argument("--json", default=None, help="also write the rows here")
    args = ap.parse_args(argv)
    saved = json.loads(open(args.params).read())
    params = C.load_params(args.params)
    options = (read_json_table(args.options, "options") if args.options
               else saved.get("options") or None)
    trained = {s["label"] for s in saved.get("calibration", {}).get("scenes", [])}
    rows = []
    print(f"# held back: {args.params}, options {options}")
    print(markdown_header(["scene", "loss, Table III", "loss, calibrated", "change",
                           "ρ L1, Table III", "ρ L1, calibrated"], "lrrrrr"))
    for s in args.scenes:
        b, a = (C.evaluate([s], q, options=options)[0] for q in (None, params))
        change = a["loss"] / b["loss"] - 1 if b["loss"] else 0.0
        label = b["scene"] + ("*" if b["scene"] in trained else "")
        rows.append({"scene": b["scene"], "trained": b["scene"] in trained,
                     "loss_table3": b["loss"], "loss_calibrated": a["loss"], "change": change,
                     "rho_L1_table3": b["rho_L1"], "rho_L1_calibrated": a["rho_L1"],
                     "ok": bool(a["ok"] and b["ok"])})
        ok = "" if rows[-1]["ok"] else " (a run stopped)"
        print(markdown_row([label + ok, f"{b['loss']:.5f}", f"{a['loss']:.5f}",
                            f"{100 * change:+.1f} %", f"{b['rho_L1']:.3g}",
                            f"{a['rho_L1']:.3g}"]), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
