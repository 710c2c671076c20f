"""The ``accurate`` preset's figures (docs/accurate_scheme.md): accuracy on the shock tubes,
conservation, Model 2, and what each ingredient buys. Prints Markdown tables and writes the raw
numbers to ``docs/data/accurate_preset.json``.

    python benchmarks/accurate_preset.py [--out docs/data/accurate_preset.json] [--no-ablation]
        [--calibrated docs/params_accurate.json]

- Sod720 (PySPH's Sod tube, 720 clouds at ΔX = 1/720, t = 0.15) and PySPH's blast wave
  (400 clouds, t = 0.0075): L1_vol(ρ) = Σ_i b_i |ρ_i − ρ_exact(x_i)| over the real clouds, as
  ``../shared/peers/pysph/l1_density.py`` computes it for PySPH; run time (compile excluded)
  and steps.
- Noh at its 5 mm spacing: normalised L1 of ρ and e, the plateau density; and the relative
  change of Σ m (e + v²/2) in an isolated Noh (``boundary = 'free'``, no ghost clouds).
- Model 2 at 1 mm: max relative deviation of ρ, v, p from the initial state.
- With ``--calibrated FILE`` (written by ``pecm-jax calibrate ... --preset accurate --out
  FILE``): the held-back problems (Sod720, the blast wave, Noh, Models 3–5 at 1 mm) with the
  uncalibrated and the calibrated parameters.
- Ablation: the preset with one ingredient switched back (the MC limiter, reconstruction off,
  frozen gradient, n_c = 0, gather kernel h_i) on Sod720 and Noh; a run that stopped says so.
PySPH's own figures come from ``../shared/peers/pysph/sod.sh`` (``benchmarks/vs_pysph.py`` runs
both codes in one sitting).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.metrics import errors_against
from pecm_jax.tables import markdown_header, markdown_row

ABLATION = {
    "accurate preset": {},
    "MC limiter (van_leer) in place of superbee": {"reconstruct": "van_leer"},
    "reconstruction off (first order)": {"reconstruct": "off"},
    "frozen gradient": {"gradient": "frozen"},
    "n_c = 0": {"n_c": 0},
    "gather kernel h_i": {"kernel_h": "h_i"},
}


def setup(scene, dx=None, preset="accurate", change=None, boundary=None, params=None):
    sc = pj.load_scene(scene)
    if boundary:
        sc = dataclasses.replace(sc, boundary=boundary)
    s = pj.build(sc, "pecm", dx=dx, preset=preset, params=params)
    if change:
        opts = {**dict(s.scene.options), **{k: v for k, v in change.items() if k != "n_c"}}
        sc2 = dataclasses.replace(s.scene, preset="paper", options=tuple(sorted(opts.items())),
                                  n_c=change.get("n_c", s.scene.n_c))
        s = pj.build(sc2, "pecm")
    return sc, s


def measure(scene, dx=None, preset="accurate", change=None, params=None):
    sc, s = setup(scene, dx, preset, change, params=params)
    r = pj.run(s, progress=False, on_error="return")
    f = r.fields()
    real = f["active"] & ~f["ghost"]
    ex = sc.exact().sample(f["x"][real], r.t)
    b = (f["m"] / f["rho"])[real]
    err = errors_against(sc.exact(), r.t, f["x"], f["rho"], f["v"], f["p"], f["e"],
                         f["m"] / f["rho"], f["district"], f["active"])
    out = {"ok": bool(r.ok), "steps": int(r.steps), "run_s": round(r.wall_time, 3),
           "l1_vol_rho": float(np.sum(b * np.abs(f["rho"][real] - np.asarray(ex["rho"])))),
           **{f"l1_norm_{k}": float(err[k]["all"]["L1_norm"]) for k in ("rho", "v", "p", "e")}}
    if scene == "noh":
        x = f["x"][real]
        plateau = (np.abs(x) > 0.05) & (np.abs(x) < 0.15)
        out["plateau_rho"] = float(np.mean(f["rho"][real][plateau]))
    return out


def energy_drift(scene, precision="f64"):
    sc = dataclasses.replace(pj.load_scene(scene), boundary="free")
    s = pj.build(sc, "pecm", preset="accurate", precision=precision)

    def tot(c):
        m, v, e, a = (np.asarray(getattr(c, k), np.float64) for k in ("m", "v", "e", "active"))
        return np.sum(m * a * (e + 0.5 * v * v)), np.sum(m * a * v)

    e0, p0 = tot(s.clouds)
    r = pj.run(s, progress=False)
    e1, p1 = tot(r.clouds)
    return {"steps": int(r.steps), "energy_rel_change": float(e1 / e0 - 1.0),
            "momentum_change": float(p1 - p0)}


def model2():
    sc = pj.load_scene("model2")
    s = pj.build(sc, "pecm", preset="accurate")
    r = pj.run(s, progress=False)
    f = r.fields()
    rho0 = np.asarray(s.clouds.rho)[np.asarray(s.clouds.real)]
    return {"max_rel_rho": float(np.max(np.abs(f["rho"] / rho0 - 1))),
            "max_rel_v": float(np.max(np.abs(f["v"] / 2000.0 - 1))),
            "max_rel_p": float(np.max(np.abs(f["p"] / 2e10 - 1)))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/data/accurate_preset.json")
    ap.add_argument("--no-ablation", action="store_true")
    ap.add_argument("--calibrated", default=None, help="a params file of the accurate preset")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    res = {"tubes": {}, "conservation": {}, "ablation": {}}
    for label, scene, dx in (("Sod720", "sod", 1 / 720), ("blast wave", "blastwave", None),
                             ("Noh", "noh", None)):
        for preset in ("accurate", "paper"):
            res["tubes"][f"{label} / {preset}"] = measure(scene, dx, preset)
    print(markdown_header(["problem / preset", "steps", "run [s]", "L1_vol(ρ)", "L1 ρ", "L1 v",
                           "L1 p", "L1 e"], "l" + "r" * 7))
    for k, m in res["tubes"].items():
        cells = [k, m["steps"], f"{m['run_s']:.2f}", f"{m['l1_vol_rho']:.3e}"]
        cells += [f"{100 * m[f'l1_norm_{q}']:.2f} %" for q in ("rho", "v", "p", "e")]
        if "plateau_rho" in m:
            cells[-1] += f" (plateau ρ {m['plateau_rho']:.3f})"
        print(markdown_row(cells))
    for scene in ("noh", "sod"):
        for prec in ("f64", "f32"):
            res["conservation"][f"{scene} {prec}"] = energy_drift(scene, prec)
    res["model2"] = model2()
    print("\n" + markdown_header(["isolated run", "steps", "Σ m(e + v²/2) relative change",
                                  "Σ m v change"], "lrrr"))
    for k, m in res["conservation"].items():
        print(markdown_row([k, m["steps"], f"{m['energy_rel_change']:.2e}",
                            f"{m['momentum_change']:.2e}"]))
    print(f"\nModel 2 (1 mm): max relative deviation ρ {res['model2']['max_rel_rho']:.1e}, "
          f"v {res['model2']['max_rel_v']:.1e}, p {res['model2']['max_rel_p']:.1e}")
    if args.calibrated:
        cal = json.loads(Path(args.calibrated).read_text())["params"]
        res["calibrated"] = {"params": cal, "held_back": {}}
        print("\n" + markdown_header(["held back", "uncalibrated L1_vol(ρ)", f"calibrated {cal}",
                                      "max field L1, uncal.", "max field L1, cal."], "lrrrr"))
        for label, scene, dx in (("Sod720", "sod", 1 / 720), ("blast wave", "blastwave", None),
                                 ("Noh", "noh", None), ("Model 3", "model3", None),
                                 ("Model 4", "model4", None), ("Model 5", "model5", None)):
            a, b = measure(scene, dx), measure(scene, dx, params=cal)
            res["calibrated"]["held_back"][label] = {"uncalibrated": a, "calibrated": b}
            worst = lambda m: max(m[f"l1_norm_{q}"] for q in ("rho", "v", "p", "e"))
            print(markdown_row([label, f"{a['l1_vol_rho']:.4g}", f"{b['l1_vol_rho']:.4g}",
                                f"{100 * worst(a):.2f} %", f"{100 * worst(b):.2f} %"]), flush=True)
    if not args.no_ablation:
        print("\n" + markdown_header(["variant", "Sod720 L1_vol(ρ)", "Noh L1 ρ", "Noh plateau ρ"],
                                     "lrrr"))
        for label, change in ABLATION.items():
            a = measure("sod", 1 / 720, change=change)
            b = measure("noh", change=change)
            res["ablation"][label] = {"sod720": a, "noh": b}
            note = lambda m: "" if m["ok"] else f" (stopped at step {m['steps']})"
            print(markdown_row([label, f"{a['l1_vol_rho']:.3e}{note(a)}",
                                f"{100 * b['l1_norm_rho']:.2f} %{note(b)}",
                                f"{b['plateau_rho']:.3f}"]), flush=True)
    res["wall_s"] = round(time.perf_counter() - t0, 1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"\nwrote {out} ({res['wall_s']} s)")


if __name__ == "__main__":
    main()
