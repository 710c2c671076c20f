"""A d-dimensional sweep in one program (:func:`pecm_jax.sweep.sweep`) against its members run
one by one (:func:`pecm_jax.driver.run`), compile excluded (reported beside). Prints a table.

    python benchmarks/sweep_nd.py [--scene noh2d] [--dx 0.05] [--t-end 0.3] [--members 4]

Two batches of the scene:

- ``params``: one ΔX, ``--members`` values of α (and β = 2α) from 0.5 to 1.5 of Table III's,
  under ``jax.vmap`` (one size: the case a batch is made for);
- ``resolutions``: ΔX, 2ΔX, 4ΔX under ``layout='sequence'`` (what ``'auto'`` picks for members
  of different sizes: one compiled chunk advances each at its own size and capacity) and under
  ``'vmap'`` (padded to the largest, in lock-step).

Each batch is run twice and timed on the second (its programs compiled by the first); the
separate runs likewise. On a 2-core CPU the batch pays off in compile time (one program in
place of one per member and per capacity) more than in run time.
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="noh2d")
    ap.add_argument("--dx", type=float, default=0.05)
    ap.add_argument("--t-end", type=float, default=0.3)
    ap.add_argument("--members", type=int, default=4)
    a = ap.parse_args(argv)
    import jax.numpy as jnp
    import numpy as np
    from pecm_jax.driver import run
    from pecm_jax.scene_nd import build_nd, load_scene_nd
    from pecm_jax.sweep import sweep
    sc = load_scene_nd(a.scene).replace(t_end=a.t_end)
    base = build_nd(sc, "pecm", dx=a.dx)
    alphas = np.linspace(0.5, 1.5, a.members) * float(base.params.alpha)
    batches = {
        "params (vmap)": ([dataclasses.replace(base, params=dataclasses.replace(
            base.params, alpha=jnp.asarray(al), beta=jnp.asarray(2.0 * al)))
            for al in alphas], "vmap"),
        "resolutions (sequence)": ([build_nd(sc, "pecm", dx=f * a.dx) for f in (4, 2, 1)],
                                   "sequence"),
        "resolutions (vmap)": ([build_nd(sc, "pecm", dx=f * a.dx) for f in (4, 2, 1)], "vmap"),
    }
    print(f"{a.scene} to t = {a.t_end}, ΔX = {a.dx}: one program against separate runs "
          "(second call of each; compile of the first)")
    print("| batch | members | clouds | batch run s | batch compile s | separate run s | "
          "separate compile s | run ratio | max rel. diff |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, (setups, layout) in batches.items():
        first = sweep(setups, layout=layout, progress=False)
        c_batch = first.compile_time
        res = sweep(setups, layout=layout, progress=False)
        t_batch = res.wall_time
        sep, c_sep, t_sep = [], 0.0, 0.0
        for s in setups:
            r0 = run(s, progress=False)
            c_sep += r0.compile_time
            r = run(s, progress=False)
            t_sep += r.wall_time
            sep.append(r)
        diff = max(float(np.max(np.abs(np.asarray(x.clouds.rho) - np.asarray(y.clouds.rho))
                                / np.max(np.abs(np.asarray(y.clouds.rho)))))
                   for x, y in zip(res.results, sep))
        n = "/".join(str(int(s.n_real)) for s in setups)
        print(f"| {name} | {len(setups)} | {n} | {t_batch:.1f} | {c_batch:.1f} | {t_sep:.1f} | "
              f"{c_sep:.1f} | {t_batch / t_sep:.2f} | {diff:.1e} |", flush=True)


if __name__ == "__main__":
    main()
