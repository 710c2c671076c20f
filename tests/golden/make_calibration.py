"""Write the golden values of the calibration loss and its gradient (``tests/test_calibrate.py``).

    python tests/golden/make_calibration.py      # tests/golden/golden_calibration.json

Each case is a training scene of :mod:`pecm_jax.calibrate` prepared as ``pecm-jax calibrate``
prepares it, the loss and its gradient (``value_and_grad`` of :func:`pecm_jax.calibrate.make_loss`
in log space) at the scene's own parameters. Saved before the calibration program was
rebuilt, so the rebuilt one can be held to the same numbers.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import pecm_jax as pj  # noqa: E402,F401
from pecm_jax import calibrate as C  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_shipped import _git  # noqa: E402

HERE = Path(__file__).resolve().parent
ALL = ("alpha", "beta", "delta", "theta", "g1", "g2", "eps", "eta")
#: (key, training scene, preset, names)
CASES = (
    ("model1@6e-3/paper/all", "model1@6e-3", None, ALL),
    ("model4@4e-3/paper/default", "model4@4e-3", None, C.DEFAULT_NAMES),
    ("sod@0.02/accurate/alpha,beta", "sod@0.02", "accurate", ("alpha", "beta")),
)


def value_and_grad(scene, preset, names):
    prep = C.prepare(C.with_options(C.parse_scene(scene), None, preset))
    lp = C.log_params(prep.setup.params, names)
    (val, aux), g = C.compile_value_and_grad(prep, lp)(lp)
    return {"loss": float(val), "grad": {k: float(v) for k, v in g.items()},
            "ok": bool(aux["ok"]), "n_steps": prep.n_steps, "n_extra": prep.model.n_extra}


def main():
    out = {"commit": _git("rev-parse", "HEAD"), "jax": jax.__version__,
           "command": "python tests/golden/make_calibration.py", "cases": {}}
    for key, scene, preset, names in CASES:
        out["cases"][key] = dict(scene=scene, preset=preset, names=list(names),
                                 **value_and_grad(scene, preset, names))
        print(key, out["cases"][key], flush=True)
    (HERE / "golden_calibration.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
