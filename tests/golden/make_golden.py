"""Write the golden outputs the engine is tested against (``tests/test_golden.py``).

    python tests/golden/make_golden.py [--out tests/golden/golden.npz]
    python tests/golden/make_golden.py --accurate     # tests/golden/golden_accurate.npz

Every shipped scene x method at dX = 1 mm, plus Sod720 (dX = 1/720) and the option sets the
docs quote (kernel_h = 'h_ij' + same_material, and + reconstruct), each run to its t_end (or to
its refused step). Stored: the final x, v, rho, e, h of every cloud, the step count and the
status code, so a changed engine must reproduce the whole trajectory's end state. Scenes run
with no pressure floor (:func:`old_floor`), the convention of the solver when they were made.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import pecm_jax as pj

EXT = {"kernel_h": "h_ij", "heat_pairs": "same_material"}
EXTR = {**EXT, "reconstruct": "van_leer"}


# the scenes shipped when the golden outputs were made (scenes added since are not in them)
SCENES = ("model1", "model2", "model3", "model4", "model5", "noh", "sod")


def cases():
    for name in SCENES:
        for method in ("pecm", "rkpm"):
            yield f"{name}/{method}/1mm", name, method, 1e-3, {}
    yield "sod/pecm/720", "sod", "pecm", 1.0 / 720, {}
    yield "sod/rkpm/720", "sod", "rkpm", 1.0 / 720, {}
    yield "sod/pecm/720/ext", "sod", "pecm", 1.0 / 720, EXT
    yield "noh/pecm/1mm/ext", "noh", "pecm", 1e-3, EXT
    yield "model4/pecm/1mm/extr", "model4", "pecm", 1e-3, EXTR
    yield "model3/pecm/1mm/n_c1", "model3", "pecm", 1e-3, {"n_c": 1}
    yield "model1/rkpm/1mm/n_c1", "model1", "rkpm", 1e-3, {"n_c": 1}


# the accurate preset (docs/accurate_scheme.md), saved on 2026-12-18 (commit af047dc) before the
# engine's half-window passes: each shipped scene at its own floor convention
ACCURATE_SCENES = ("model1", "model2", "model3", "model4", "model5", "noh", "sod", "blastwave",
                   "al_steel_impact", "copper_impact", "jwl_copper")


def accurate_cases():
    for name in ACCURATE_SCENES:
        own = name in ("sod", "blastwave")          # at the scene's own ΔX
        yield f"{name}/accurate/{'scene' if own else '1mm'}", name, None if own else 1e-3
    yield "sod/accurate/720", "sod", 1.0 / 720


# the accurate preset as it was when its golden outputs were saved (MC-limited midpoint states;
# the preset has since moved to superbee), spelled out as options
ACCURATE_AS_SAVED = dict(
    options={"terms": "godunov", "kernel_h": "h_ij", "reconstruct": "van_leer",
             "gradient": "renormalised"},
    numerics={"n_c": 1, "h0_over_dx": 1.2}, params={"alpha": 1.0, "beta": 2.0, "tau": 0.25})


def run_accurate(name, dx):
    """One run of the accurate preset as saved (:data:`ACCURATE_AS_SAVED`) to t_end (``dx``
    None: the scene's own ΔX)."""
    a = ACCURATE_AS_SAVED
    scene = pj.load_scene(name).replace(**a["numerics"])
    setup = pj.build(scene, "pecm", dx=dx, options=a["options"], params=a["params"])
    res = pj.run(setup, on_error="return", progress=False)
    c = res.clouds
    return dict(x=np.asarray(c.x), v=np.asarray(c.v), rho=np.asarray(c.rho), e=np.asarray(c.e),
                h=np.asarray(c.h), steps=np.asarray(res.steps), code=np.asarray(res.status["code"]),
                t=np.asarray(res.t)), res


def old_floor(scene):
    """``scene`` with the pressure-floor convention the golden outputs were made with: no
    material floored (the scene files then had no ``no_tension`` key; since then the paper's
    materials are floored, docs/exact.md)."""
    import dataclasses
    unfloor = lambda d: dataclasses.replace(
        d, material=dataclasses.replace(d.material, no_tension=False))
    return scene.replace(left=unfloor(scene.left), right=unfloor(scene.right))


def run_case(name, method, dx, opts):
    opts = dict(opts)
    n_c = opts.pop("n_c", 0)
    scene = old_floor(pj.load_scene(name))
    if n_c:
        scene = scene.replace(n_c=n_c)
    setup = pj.build(scene, method, dx=dx, options=opts or None)
    res = pj.run(setup, on_error="return", progress=False)
    c = res.clouds
    return dict(x=np.asarray(c.x), v=np.asarray(c.v), rho=np.asarray(c.rho), e=np.asarray(c.e),
                h=np.asarray(c.h), steps=np.asarray(res.steps), code=np.asarray(res.status["code"]),
                t=np.asarray(res.t)), res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(Path(__file__).with_name("golden.npz")))
    ap.add_argument("--accurate", action="store_true",
                    help="the accurate preset's cases (golden_accurate.npz)")
    args = ap.parse_args()
    data, meta = {}, {}
    if args.accurate:
        out = Path(args.out).with_name("golden_accurate.npz")
        for key, name, dx in accurate_cases():
            t0 = time.perf_counter()
            arrays, res = run_accurate(name, dx)
            data.update({f"{key}:{k}": a for k, a in arrays.items()})
            meta[key] = dict(scene=name, dx=dx, steps=res.steps, status=res.status["name"],
                             n=int(arrays["x"].size))
            print(f"{key:28s} N={arrays['x'].size:5d} steps={res.steps:5d} "
                  f"{res.status['name']:>12s} {time.perf_counter() - t0:6.1f} s", flush=True)
        np.savez_compressed(out, **data)
        out.with_suffix(".json").write_text(json.dumps(meta, indent=1))
        return
    for key, name, method, dx, opts in cases():
        t0 = time.perf_counter()
        arrays, res = run_case(name, method, dx, opts)
        for k, a in arrays.items():
            data[f"{key}:{k}"] = a
        meta[key] = dict(scene=name, method=method, dx=dx, options=opts, steps=res.steps,
                         status=res.status["name"], k_half=res.k_half, n=int(arrays["x"].size))
        print(f"{key:28s} N={arrays['x'].size:5d} steps={res.steps:5d} {res.status['name']:>24s} "
              f"k_half={res.k_half:3d} {time.perf_counter() - t0:6.1f} s", flush=True)
    np.savez_compressed(args.out, **data)
    Path(args.out).with_suffix(".json").write_text(json.dumps(meta, indent=1))


if __name__ == "__main__":
    main()
