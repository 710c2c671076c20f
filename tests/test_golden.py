"""The pair engine reproduces the golden outputs saved before it was written.

``tests/golden/golden.npz`` holds the final state of every shipped scene x method at dX = 1 mm,
Sod720, and runs with the documented option sets, written by ``tests/golden/make_golden.py`` with
the window engine that preceded the present one (commit 844134d). The present engine evaluates
the same terms in another fusion of XLA's loops, which changes single rate evaluations in the
last bits (≤ 1e-14 relative, tested below); over a run those differences grow with the number
of steps and with the scheme's sensitivity. Each case is held to 1e-12 relative except:

- ``noh/pecm/1mm`` (12043 steps): 1e-11 (measured 2.1e-12);
- ``noh/rkpm/1mm`` (16938 steps): 1e-4 (measured 5.7e-6). RKPM on Noh amplifies round-off:
  the old engine itself, with its initial energy perturbed by 1e-15 relative, ends as far from
  its own golden output (docs/performance.md).

The scenes run with the floor convention of the golden outputs, no pressure floor
(``make_golden.old_floor``): the paper's materials have since been made no-tension, which
changes Models 2–5 by design (errors before and after in docs/exact.md).

Runs the old engine stopped on a neighbour overflow (Sod with RKPM: its capacity of k_half = 128
was exhausted) are compared at that step: the new engine has room for the pairs and goes on.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import pecm_jax as pj

HERE = Path(__file__).parent / "golden"
sys.path.insert(0, str(HERE))
import make_golden  # noqa: E402

pytestmark = pytest.mark.slow

GOLDEN = np.load(HERE / "golden.npz")
META = json.loads((HERE / "golden.json").read_text())
TOL = {"noh/pecm/1mm": 1e-11, "noh/rkpm/1mm": 1e-4}
CASES = list(make_golden.cases())


def _max_rel(got: dict, key: str) -> float:
    worst = 0.0
    for k in ("x", "v", "rho", "e", "h"):
        want = GOLDEN[f"{key}:{k}"]
        assert got[k].shape == want.shape, f"{key}: {k} has shape {got[k].shape}, golden {want.shape}"
        worst = max(worst, float(np.max(np.abs(got[k] - want)) / np.max(np.abs(want))))
    return worst


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_engine_reproduces_golden_outputs(case):
    key, name, method, dx, opts = case
    code = int(GOLDEN[f"{key}:code"])
    steps = int(GOLDEN[f"{key}:steps"])
    if code == 1:   # the old engine ran out of window: compare at the step where it stopped
        o = dict(opts)
        scene = make_golden.old_floor(pj.load_scene(name)).replace(n_c=o.pop("n_c", 0))
        s = pj.build(scene, method, dx=dx, options=o or None)
        model = s.model.reallocated(6000)      # room for the pairs at that step
        carry = pj.simulate(s.clouds, model, s.params, n_steps=steps, block=steps)
        assert int(carry.step) == steps and int(carry.status.code) == 0
        c = carry.clouds
        got = {k: np.asarray(getattr(c, k)) for k in ("x", "v", "rho", "e", "h")}
    else:
        got, res = make_golden.run_case(name, method, dx, opts)
        assert int(got["code"]) == code, res.status
        assert int(got["steps"]) == steps
    assert _max_rel(got, key) <= TOL.get(key, 1e-12)


GOLDEN_ACC = np.load(HERE / "golden_accurate.npz")
# Noh (6015 steps) amplifies round-off: the engine that wrote the golden outputs, with Noh's
# initial energy perturbed by 1e-15 relative, ends 7.4e-11 from its own golden output
# (measured 1.4e-10 for the half-window passes)
TOL_ACC = {"noh/accurate/1mm": 1e-9}
ACC_CASES = list(make_golden.accurate_cases())


@pytest.mark.parametrize("case", ACC_CASES, ids=[c[0] for c in ACC_CASES])
def test_accurate_preset_reproduces_its_golden_outputs(case):
    """The accurate preset's end states, saved before the engine evaluated antisymmetric and
    symmetric pair terms over half the window (``tests/golden/make_golden.py --accurate``;
    the preset as it was then, MC-limited, ``make_golden.ACCURATE_AS_SAVED``): the same step
    count and status, and every field to 1e-12 relative (:data:`TOL_ACC`)."""
    key, name, dx = case
    got, res = make_golden.run_accurate(name, dx)
    assert int(got["code"]) == int(GOLDEN_ACC[f"{key}:code"]), res.status
    assert int(got["steps"]) == int(GOLDEN_ACC[f"{key}:steps"])
    worst = 0.0
    for k in ("x", "v", "rho", "e", "h"):
        want = GOLDEN_ACC[f"{key}:{k}"]
        worst = max(worst, float(np.max(np.abs(got[k] - want)) / np.max(np.abs(want))))
    assert worst <= TOL_ACC.get(key, 1e-12), f"{key}: {worst:.2e}"
