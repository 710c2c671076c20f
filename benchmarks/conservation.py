"""Conservation and wave positions of one run against the exact Riemann solution
(docs/interpretation.md, docs/paper_reproduction.md). Prints a Markdown table.

    python benchmarks/conservation.py SCENE [--method pecm|rkpm] [--dx DX] [--options JSON]
        [--params JSON] [--preset NAME] [--star LO HI] [--symmetric]

Over the real clouds (active, not ghost), a fixed set of masses:

- momentum: Σ m v at t_end minus at t = 0, against the exact (p_L − p_R) t (the far-field
  pressures on the ghost clouds at the two ends; valid while no wave reaches the ends);
- total energy: Σ m (e + v²/2) at t_end against the exact E(0) + (p_L u_L − p_R u_R) t (the work
  of those pressures), as a relative difference;
- contact: the midpoint of the last left and the first right cloud, against x0 + u* t;
- interface clouds (last left, first right): e and ρ against the exact star state on their side
  of the contact (e*_L, ρ*_L; e*_R, ρ*_R), as ratios;
- with ``--star LO HI``: over the clouds with LO ≤ x < HI (``--symmetric``: LO ≤ |x| < HI), the
  mean of ρ, v, e, p of the run and of the exact solution at the same clouds, and the relative
  difference of the means.

Examples:

    python benchmarks/conservation.py sod --dx 0.005 --star 0.14 0.22
    python benchmarks/conservation.py sod --dx 0.005 --options '{"kernel_h": "h_ij"}'
    python benchmarks/conservation.py model1 --method rkpm --star 0.004 0.020 --symmetric
"""

from __future__ import annotations

import argparse

import numpy as np

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
import pecm_jax as pj
from pecm_jax.io import read_json_table


def measure(scene, method="pecm", dx=None, options=None, params=None, preset=None, star=None,
            symmetric=False) -> list[tuple[str, float, float, str]]:
    """Rows (quantity, run, exact, comparison) of one run of ``scene``."""
    sc = pj.load_scene(scene)
    setup = pj.build(sc, method, dx=dx, options=options, params=params, preset=preset)
    r = pj.run(setup, progress=False, on_error="return")
    ex = setup.scene.exact()
    t = r.t
    d0 = setup.clouds.to_numpy()
    i0 = d0["active"] & ~d0["ghost"]
    f = r.fields()                                 # real clouds only

    def energy(m, v, e):
        return float(np.sum(m * (e + 0.5 * v ** 2)))

    mom0 = float(np.sum(d0["m"][i0] * d0["v"][i0]))
    mom = float(np.sum(f["m"] * f["v"])) - mom0
    mom_ex = (ex.p_L - ex.p_R) * t
    e0 = energy(d0["m"][i0], d0["v"][i0], d0["e"][i0])
    e_run = energy(f["m"], f["v"], f["e"])
    e_ex = e0 + (ex.p_L * ex.u_L - ex.p_R * ex.u_R) * t
    rows = [("status", float(r.ok), 1.0, f"{pj.describe(r.status)}, {r.steps} steps, t = {t:.6g}"),
            ("momentum gained Σ m v(t) − Σ m v(0)", mom, mom_ex, f"{mom / mom_ex - 1:+.1%}"
             if mom_ex else f"{mom:+.3g}"),
            ("total energy Σ m (e + v²/2)", e_run, e_ex, f"{e_run / e_ex - 1:+.2%}")]
    left = np.flatnonzero(f["district"] == 0)
    right = np.flatnonzero(f["district"] == 1)
    if len(left) and len(right):
        il, ir = left[np.argmax(f["x"][left])], right[np.argmin(f["x"][right])]
        xc = 0.5 * (f["x"][il] + f["x"][ir])
        rows.append(("contact position", float(xc), ex.x0 + ex.u_star * t,
                     f"{xc - ex.x0 - ex.u_star * t:+.3g}"))
        for name, i, rho_s, e_s in (("last left cloud", il, ex.rho_star_L, ex.e_star_L),
                                    ("first right cloud", ir, ex.rho_star_R, ex.e_star_R)):
            rows.append((f"{name}: e / e*", float(f["e"][i]), e_s, f"× {f['e'][i] / e_s:.3g}"))
            rows.append((f"{name}: ρ / ρ*", float(f["rho"][i]), rho_s,
                         f"× {f['rho'][i] / rho_s:.4g}"))
    if star is not None:
        lo, hi = star
        xs = np.abs(f["x"]) if symmetric else f["x"]
        sel = (xs >= lo) & (xs < hi)
        exs = ex.sample(f["x"][sel], t)
        where = f"{lo:g} ≤ {'|x|' if symmetric else 'x'} < {hi:g}, {int(sel.sum())} clouds"
        for k in ("rho", "v", "e", "p"):
            a, b = float(np.mean(f[k][sel])), float(np.mean(np.asarray(exs[k])))
            rows.append((f"mean {k} over {where}", a, b, f"{a / b - 1:+.2%}" if b else ""))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--method", default="pecm", choices=("pecm", "rkpm"))
    ap.add_argument("--dx", type=float, default=None)
    ap.add_argument("--options", default=None, help="inline JSON or a JSON file")
    ap.add_argument("--params", default=None, help="inline JSON or a JSON file")
    ap.add_argument("--preset", default=None)
    ap.add_argument("--star", type=float, nargs=2, default=None, metavar=("LO", "HI"))
    ap.add_argument("--symmetric", action="store_true", help="--star interval in |x|")
    a = ap.parse_args(argv)
    rows = measure(a.scene, a.method, a.dx, read_json_table(a.options, "options", "--options"),
                   read_json_table(a.params, "params", "--params"), a.preset, a.star, a.symmetric)
    print(f"**{a.scene}, {a.method.upper()}, dx = {a.dx}, options {a.options or 'default'}, "
          f"params {a.params or 'default'}**\n")
    print("| quantity | run | exact | run against exact |\n|---|---:|---:|---:|")
    for q, run, exact, cmp in rows:
        print(f"| {q} | {run:.6g} | {exact:.6g} | {cmp} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
