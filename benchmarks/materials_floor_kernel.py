"""Measurements of docs/materials.md, docs/exact.md (the floor) and docs/kernels.md.

    python benchmarks/materials_floor_kernel.py new      # the three material scenes, two resolutions
    python benchmarks/materials_floor_kernel.py floor    # Models 2-5 with and without the floor
    python benchmarks/materials_floor_kernel.py kernel   # Wendland C2 against the cubic spline

Prints one JSON line per run (normalised L1 errors in %, over both districts).
"""
import argparse
import dataclasses
import json
import time

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.metrics import errors_against

def err_of(res, sol):
    f = res.fields()
    e = errors_against(sol, res.t, f["x"], f["rho"], f["v"], f["p"], f["e"], f["m"]/f["rho"], f["district"], f["active"])
    return {k: 100*float(e[k]["all"]["L1_norm"]) for k in ("rho","v","p","e")}
def floor(sc, on):
    fl = lambda d: dataclasses.replace(d, material=dataclasses.replace(d.material, no_tension=on))
    return sc.replace(left=fl(sc.left), right=fl(sc.right))
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("what", choices=("new", "floor", "kernel"))
what = ap.parse_args().what
if what == "new":
    for n in ("copper_impact", "al_steel_impact", "jwl_copper"):
        sc = pj.load_scene(n); sol = sc.exact()
        for m, dxs in (("pecm", (1e-3, 5e-4)), ("rkpm", (1e-3,))):
            for dx in dxs:
                t = time.time(); r = pj.run(pj.build(sc, m, dx=dx), progress=False, on_error="return")
                row = dict(scene=n, method=m, dx=dx, steps=r.steps, status=r.status["name"], wall=time.time()-t, **err_of(r, sol))
                print(json.dumps(row), flush=True)
elif what == "floor":
    for n in ("model2", "model3", "model4", "model5"):
        sc = pj.load_scene(n); sol = sc.exact()   # floored exact (files: no_tension = true)
        sol_t = floor(sc, False).exact()           # exact with tension allowed
        for m in ("pecm", "rkpm"):
            for on in (False, True):
                r = pj.run(pj.build(floor(sc, on), m, dx=1e-3), progress=False, on_error="return")
                row = dict(scene=n, method=m, floor=on, steps=r.steps, status=r.status["name"], vs_floored_exact=err_of(r, sol))
                if n == "model5": row["vs_tension_exact"] = err_of(r, sol_t)
                f = r.fields(); row["p_min"] = float(np.min(f["p"][f["active"] & ~f["ghost"]]))
                print(json.dumps(row), flush=True)
elif what == "kernel":
    for n in ("model1", "model3"):
        sc = pj.load_scene(n); sol = sc.exact()
        for kern in ("cubic_spline", "wendland_c2"):
            for dx in (1e-3, 5e-4):
                s = pj.build(sc, "pecm", dx=dx, options={"kernel": kern})
                pj.run(s, progress=False)
                t = time.time(); r = pj.run(s, progress=False); wall = time.time() - t
                print(json.dumps(dict(scene=n, kernel=kern, dx=dx, steps=r.steps, wall=wall, us_per_cloud_step=1e6*wall/(r.steps*s.n_real), **err_of(r, sol))), flush=True)
