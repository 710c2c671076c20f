"""What ships is held to its golden outputs: every case of ``pecm-jax paper`` with the paper's
PECM, RKPM and the accurate preset, built and run exactly as they ship
(``tests/golden/make_shipped.py``: :func:`pecm_jax.paper.case_setup` and :func:`pecm_jax.run`,
the scenes' own floors and numerics, the preset's superbee limiter and n_c = 1).

- ``small`` (default tier): ΔX = 4 mm, every case whose spacing follows ΔX; ``full`` (slow
  tier): the paper's ΔX = 1 mm, every case.
- Each ``.npz`` has a manifest beside it (the commit of the code that wrote it, the command, the
  versions): the file must hash to the manifest's sha256, so a golden file cannot change
  without its manifest saying which code wrote it.
- Each case must end with the same status and step count, and every field bit for bit on the
  platform that wrote the file (the same CPU model and instruction set, the same JAX: the
  manifest's ``platform``); elsewhere XLA may compile to other instructions, and every field
  must be within :data:`TOL` relative (max |got − golden| / max |golden| over the clouds):
  round-off only. Noh amplifies round-off (the accurate preset's Noh, its initial energy
  perturbed by 1e-15 relative, ends 7.4e-11 from its own output; docs/performance.md), so its
  cases get :data:`TOL_NOH` there.
"""
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent / "golden"
sys.path.insert(0, str(HERE))
import make_shipped  # noqa: E402

TOL = 1e-12
TOL_NOH = 1e-9


def _load(tier):
    path = HERE / f"golden_shipped_{tier}.npz"
    manifest = json.loads(path.with_suffix(".manifest.json").read_text())
    return path, manifest, np.load(path)


def _tol(key, manifest):
    if manifest.get("platform") == make_shipped.machine():
        return 0.0                          # the platform that wrote it: bit for bit
    return TOL_NOH if key.startswith("noh/") else TOL


@pytest.mark.parametrize("tier", ["small", "full"])
def test_golden_files_match_their_manifests(tier):
    """sha256 of each golden file = its manifest's; the manifest names the commit, the command
    and the versions, and lists exactly the cases the generator makes."""
    path, manifest, data = _load(tier)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == manifest["sha256"], (
        f"{path.name} does not hash to its manifest: rewrite both with {manifest['command']}")
    assert len(manifest["commit"]) == 40 and manifest["command"].endswith(f"--tier {tier}")
    assert manifest["jax"] and manifest["numpy"]
    keys = [c[0] for c in make_shipped.cases(tier)]
    assert sorted(manifest["cases"]) == sorted(keys)
    assert {k.rsplit(":", 1)[0] for k in data.files} == set(keys)


def _check(key, got, golden, res, manifest):
    assert int(got["code"]) == int(golden[f"{key}:code"]), (key, res.status)
    assert int(got["steps"]) == int(golden[f"{key}:steps"]), key
    worst = 0.0
    for k in make_shipped.FIELDS:
        want = golden[f"{key}:{k}"]
        assert got[k].shape == want.shape, (key, k)
        diff = float(np.max(np.abs(got[k] - want)))
        scale = float(np.max(np.abs(want)))
        # a field that is zero throughout (v of a case at rest) is held exactly: 0/0 would be
        # NaN, which max() would pass over
        rel = diff / scale if scale > 0.0 else (0.0 if diff == 0.0 else np.inf)
        assert np.isfinite(diff), (key, k)
        worst = max(worst, rel)
    tol = _tol(key, manifest)
    assert worst <= tol, f"{key}: {worst:.3e} relative (tolerance {tol:.0e})"
    return worst


SMALL = list(make_shipped.cases("small"))
FULL = list(make_shipped.cases("full"))


# the material scenes' small cases (JWL, aluminium–steel, copper) in the slow tier with the full
# ones: the default tier keeps the paper models, Sod and Noh for every scheme
SLOW_SMALL = ("jwl_copper/", "al_steel_impact/", "copper_impact/")


@pytest.mark.parametrize("case", [c if not c[0].startswith(SLOW_SMALL)
                                  else pytest.param(c, marks=pytest.mark.slow) for c in SMALL],
                         ids=[c[0] for c in SMALL])
def test_shipped_schemes_reproduce_their_golden_outputs_small(case):
    key, name, method, preset, dx = case
    _, manifest, golden = _load("small")
    got, res = make_shipped.run_case(name, method, preset, dx)
    _check(key, got, golden, res, manifest)


@pytest.mark.slow
@pytest.mark.parametrize("case", FULL, ids=[c[0] for c in FULL])
def test_shipped_schemes_reproduce_their_golden_outputs_full(case):
    key, name, method, preset, dx = case
    _, manifest, golden = _load("full")
    got, res = make_shipped.run_case(name, method, preset, dx)
    _check(key, got, golden, res, manifest)
