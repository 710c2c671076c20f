"""Markdown tables of the d-dimensional verification runs (the JSON of verify_2d.py).

    python benchmarks/verify_2d_table.py docs/data/verify_2d.json

One table per scene: method (and the lattice where hexagonal), rotation, Courant number τ, ΔX, clouds, steps, run and compile seconds, L1 of ρ
(Σ V |ρ − ρ_exact|) and its volume-weighted mean, L1 of the radial/normal/azimuthal velocity
and of p, the observed order of L1(ρ) against the next coarser spacing of the same method and
rotation, the problem's own figures, and the relative change of the total energy over the run
(rows measured since it was recorded).
"""

from __future__ import annotations

import json
import math
import sys
from collections import defaultdict

from pecm_jax.verify_nd import successive_order

#: the Courant number of a row that sets none (the paper's Table III)
TABLE_III_TAU = 0.1


def main(path):
    data = json.loads(open(path).read())
    by_scene = defaultdict(list)
    for row in data.values():
        by_scene[row["scene"]].append(row)
    for scene, rows in sorted(by_scene.items()):
        tau = lambda r: r.get("params", {}).get("tau", TABLE_III_TAU)
        hexa = lambda r: r.get("lattice") == "hexagonal"
        rows.sort(key=lambda r: (r["method"], hexa(r), r["rotation"], tau(r), -r["dx"]))
        vkey = next(k for k in ("v_r", "v_n", "v_phi") if k in rows[0]["errors"])
        extra = [k for k in ("plateau", "shock_radius", "peak_density") if k in rows[0]]
        print(f"\n**{scene}**\n")
        head = ["method", "rot.", "τ", "ΔX", "clouds", "steps", "run s", "compile s", "L1 ρ",
                "mean abs(Δρ)", f"L1 {vkey}", "L1 p", "order ρ"] + extra + ["ΔE/E", "status"]
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        prev = {}
        for r in rows:
            k = (r["method"], hexa(r), r["rotation"], r["precision"], tau(r))
            order = ""
            if k in prev:
                p = prev[k]
                q = successive_order(p, r)
                order = "" if math.isnan(q) else f"{q:.2f}"
            if r["status"] == "ok":
                prev[k] = r
            cells = [r["method"] + (" (hex.)" if hexa(r) else ""), f"{r['rotation']:g}°", f"{tau(r):g}", f"{r['dx']:g}", str(r["n"]),
                     str(r["steps"]), f"{r['run_s']:.1f}", f"{r['compile_s']:.1f}",
                     f"{r['errors']['rho']['L1']:.3e}",
                     f"{r['errors']['rho']['L1_mean']:.3e}" if "L1_mean" in r["errors"]["rho"]
                     else "", f"{r['errors'][vkey]['L1']:.3e}",
                     f"{r['errors']['p']['L1']:.3e}", order]
            de = f"{100 * r['energy_change']:+.2f} %" if "energy_change" in r else ""
            cells += [f"{r[e]:.4g}" for e in extra] + [de, r["status"]]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/data/verify_2d.json")
