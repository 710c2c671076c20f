"""The d-dimensional engine is held to its golden outputs (``tests/golden/make_nd.py``): short
runs of shipped 2D and 3D scenes (Noh with PECM and RKPM, Sod turned by 30°, Gresho's periodic
vortex, the copper plate onto steel, Noh 3D) as :func:`pecm_jax.run` runs them. Each case must
end with the same status and step count, and every field within :data:`TOL` relative (max
|got − golden| / max |golden| over the clouds) of the file; the file must hash to its
manifest. Noh 2D with PECM runs in the default tier, the rest in the slow tier."""
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent / "golden"
sys.path.insert(0, str(HERE))
import make_nd  # noqa: E402

TOL = 1e-12
PATH = make_nd.OUT


def test_golden_nd_file_matches_its_manifest():
    manifest = json.loads(PATH.with_suffix(".manifest.json").read_text())
    assert hashlib.sha256(PATH.read_bytes()).hexdigest() == manifest["sha256"], (
        f"{PATH.name} does not hash to its manifest: rewrite both with {manifest['command']}")
    assert manifest["cases"] == [c[0] for c in make_nd.CASES]
    assert {k.split("/")[0] for k in np.load(PATH).files} == set(manifest["cases"])


@pytest.mark.parametrize("case", [c if c[0] == "noh2d_pecm" else
                                  pytest.param(c, marks=pytest.mark.slow)
                                  for c in make_nd.CASES], ids=[c[0] for c in make_nd.CASES])
def test_nd_engine_reproduces_its_golden_outputs(case):
    import pecm_jax as pj
    label, scene, method, dx, t_end, changes = case
    golden = np.load(PATH)
    res = pj.run(make_nd.setup(scene, method, dx, t_end, changes), progress=False)
    assert int(res.status["code"]) == int(golden[f"{label}/code"]), res.status
    assert res.steps == int(golden[f"{label}/steps"])
    worst = {}
    for k in make_nd.FIELDS:
        got, want = np.asarray(getattr(res.clouds, k)), golden[f"{label}/{k}"]
        assert got.shape == want.shape, k
        diff = float(np.max(np.abs(got - want)))
        assert np.isfinite(diff), k
        scale = float(np.max(np.abs(want)))
        worst[k] = diff / scale if scale > 0.0 else (0.0 if diff == 0.0 else np.inf)
    assert max(worst.values()) <= TOL, f"{label}: {worst}"
