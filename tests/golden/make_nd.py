"""Write the golden outputs of the d-dimensional engine (``tests/test_golden_nd.py``).

    python tests/golden/make_nd.py            # tests/golden/golden_nd.npz and its manifest

Short runs of shipped 2D and 3D scenes at coarse spacings, as :func:`pecm_jax.run` runs them
(the pair list, its capacity grown by the driver): Noh 2D with PECM and RKPM, Sod 2D turned by
30°, Gresho's vortex (periodic), the copper plate onto steel (Mie–Grüneisen, free edges) and
Noh 3D. Stored per case: the final x, v, rho, e, h of every cloud, the step count, the time and
the status code; beside the ``.npz`` a manifest (the commit, the command, the versions, the
file's sha256). Written before a change to the engine's arithmetic, so that the change is tested
to reproduce today's outputs (to 1e-12).
"""
from __future__ import annotations

import datetime
import hashlib
import json
import platform
import subprocess
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import pecm_jax as pj  # noqa: E402
from pecm_jax.scene_nd import build_nd, load_scene_nd  # noqa: E402

HERE = Path(__file__).resolve().parent
OUT = HERE / "golden_nd.npz"
#: (label, scene, method, ΔX, t_end, scene changes)
CASES = (
    ("noh2d_pecm", "noh2d", "pecm", 0.1, 0.3, {}),
    ("noh2d_rkpm", "noh2d", "rkpm", 0.1, 0.3, {}),
    ("sod2d_rot30_pecm", "sod2d", "pecm", 0.05, 0.05, {"rotation": 30.0}),
    ("gresho_pecm", "gresho", "pecm", 0.0625, 0.05, {}),
    ("plate_impact2d_pecm", "plate_impact2d", "pecm", 4e-4, 4e-7, {}),
    ("noh3d_pecm", "noh3d", "pecm", 0.4, 0.2, {}),
)
FIELDS = ("x", "v", "rho", "e", "h")


def setup(scene, method, dx, t_end, changes):
    sc = load_scene_nd(scene).replace(t_end=t_end, **changes)
    return build_nd(sc, method, dx=dx)


def main():
    data = {}
    for label, scene, method, dx, t_end, changes in CASES:
        res = pj.run(setup(scene, method, dx, t_end, changes), progress=False)
        for k in FIELDS:
            data[f"{label}/{k}"] = np.asarray(getattr(res.clouds, k))
        data[f"{label}/steps"] = np.asarray(res.steps)
        data[f"{label}/t"] = np.asarray(res.t)
        data[f"{label}/code"] = np.asarray(int(res.status["code"]))
        print(f"{label}: {res.steps} steps to t = {res.t:.6g}, N = {res.clouds.x.shape[0]}",
              flush=True)
    np.savez_compressed(OUT, **data)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip()
    manifest = dict(commit=commit, command="python tests/golden/make_nd.py",
                    written=datetime.datetime.now(datetime.timezone.utc).isoformat(),
                    jax=jax.__version__, numpy=np.__version__, python=sys.version.split()[0],
                    platform=platform.platform(), processor=platform.processor(),
                    cases=[c[0] for c in CASES],
                    sha256=hashlib.sha256(OUT.read_bytes()).hexdigest())
    OUT.with_suffix(".manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")


if __name__ == "__main__":
    main()
