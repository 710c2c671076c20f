"""Runs of the d-dimensional scenes at several spacings, scored against their exact solutions.

    python benchmarks/verify_2d.py --scene noh2d --methods pecm rkpm --dx 0.08 0.04 0.02 \
        --json docs/data/verify_2d.json --figures docs/figures

Prints one row per run (clouds, steps, run and compile seconds, L1 of ρ, the radial or normal
velocity and p, and the problem's own figures: Noh's plateau and shock radius, Sedov's shock
radius and peak) and the observed order of L1(ρ) between successive spacings; merges the rows
into ``--json`` (keyed by scene, method, ΔX, rotation) and writes a figure per run
(:func:`pecm_jax.plotting_nd.field_figure`) to ``--figures``. ``--rotation`` turns a tube
scene (sod2d). ``--precision f32`` runs in float32.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--methods", nargs="+", default=["pecm", "rkpm"])
    ap.add_argument("--dx", nargs="+", type=float, default=None)
    ap.add_argument("--rotation", nargs="+", type=float, default=[None])
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--n-c", type=int, default=None)
    ap.add_argument("--precision", choices=("f64", "f32"), default="f64")
    ap.add_argument("--lattice", choices=("square", "hexagonal", "cubic"), default=None,
                    help="the lattice instead of the scene's")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a scheme parameter over the scene's (e.g. tau=0.2); repeatable")
    ap.add_argument("--json", default=None)
    ap.add_argument("--figures", default=None)
    a = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", a.precision == "f64")
    from pecm_jax.scene_nd import load_scene_nd
    from pecm_jax.verify_nd import successive_order, run_scored

    base = load_scene_nd(a.scene)
    if a.t_end is not None:
        base = base.replace(t_end=a.t_end)
    if a.n_c is not None:
        base = base.replace(n_c=a.n_c)
    if a.lattice is not None:
        base = base.replace(lattice=a.lattice)
    if a.param:
        pairs = [kv.split("=", 1) for kv in a.param]
        if any(len(kv) != 2 for kv in pairs):
            ap.error(f"--param takes NAME=VALUE, got {a.param}")
        base = base.replace(params={k: float(v) for k, v in pairs})
    rows = []
    dxs = a.dx or [base.dx]
    print(f"{'scene':8s} {'method':6s} {'rot':>4s} {'dx':>8s} {'N':>7s} {'steps':>6s} "
          f"{'run s':>8s} {'comp s':>7s} {'L1 rho':>9s} {'L1 v':>9s} {'L1 p':>9s}  extra")
    for rot in a.rotation:
        for method in a.methods:
            prev = None
            for dx in dxs:
                sc = base if rot is None else base.replace(rotation=rot)
                tag = f"{sc.name}_{method}_dx{dx:g}" + (f"_rot{sc.rotation:g}"
                                                        if sc.rotation else "")
                tag += "".join(f"_{k}{v:g}" for k, v in sorted(dict(sc.params).items()))
                tag += "_hex" if sc.lattice == "hexagonal" else ""

                def save(res, tag=tag):   # the final state first: a failure below keeps it
                    if a.figures:
                        Path(a.figures).mkdir(parents=True, exist_ok=True)
                        np.savez(Path(a.figures) / f"{tag}.npz", **res.fields())

                row, res, f = run_scored(sc, method, dx, precision=a.precision, save=save)
                err = row["errors"]
                vkey = next(k for k in ("v_r", "v_n", "v_phi") if k in err)
                # an order needs two completed runs (a refused run's L1 is of where it stopped)
                if prev is not None and row["status"] == "ok":
                    row["order_rho"] = successive_order(prev, row)
                extra = " ".join(f"{k}={row[k]:.4g}" for k in (
                    "plateau", "shock_radius", "peak_density", "order_rho") if k in row)
                print(f"{sc.name:8s} {method:6s} {sc.rotation:4.0f} {dx:8.4g} {row['n']:7d} "
                      f"{row['steps']:6d} {row['run_s']:8.2f} {row['compile_s']:7.2f} "
                      f"{err['rho']['L1']:9.3e} {err[vkey]['L1']:9.3e} "
                      f"{err['p']['L1']:9.3e}  {extra} [{row['status']}]", flush=True)
                rows.append(row)
                prev = row if row["status"] == "ok" else None
                if a.figures:
                    from pecm_jax.plotting_nd import field_figure
                    field_figure(sc, f["x"], f["rho"], f["p"], res.t,
                                 Path(a.figures) / f"{tag}.png",
                                 f"{sc.name}, {method.upper()}, ΔX = {dx:g}, "
                                 f"{row['n']} clouds, t = {res.t:.3g}")
    if a.json:
        path = Path(a.json)
        data = json.loads(path.read_text()) if path.exists() else {}
        for r in rows:
            key = f"{r['scene']}/{r['method']}/dx={r['dx']:g}/rot={r['rotation']:g}/{r['precision']}"
            key += "".join(f"/{k}={v:g}" for k, v in sorted(r.get("params", {}).items()))
            key += "/hexagonal" if r.get("lattice") == "hexagonal" else ""
            data[key] = r
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
