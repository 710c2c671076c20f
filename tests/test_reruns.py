"""Runs are bit-identical across processes: one process compiling every program fresh (an empty
persistent cache) and another loading them all from the cache the first wrote give the same
bits as each other and as this process; a perturbation of one ulp does not (the comparison can
fail)."""
import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pecm_jax as pj

ROOT = Path(__file__).resolve().parents[1]
CASES = [("model1", "pecm", None, 4e-3), ("model4", "rkpm", None, 4e-3),
         ("sod", "pecm", "accurate", 1 / 100)]

SCRIPT = textwrap.dedent("""
    import dataclasses, hashlib, json, sys
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import pecm_jax as pj
    from pecm_jax import cache
    cache.enable_compilation_cache(sys.argv[1])
    cases, perturb = json.loads(sys.argv[2]), sys.argv[3] == "1"
    out = {}
    for name, method, preset, dx in cases:
        s = pj.build(pj.load_scene(name), method, dx=dx, preset=preset)
        if perturb:
            e = np.asarray(s.clouds.e).copy()
            e[5] = np.nextafter(e[5], np.inf)
            s = dataclasses.replace(s, clouds=dataclasses.replace(s.clouds,
                                                                  e=jax.numpy.asarray(e)))
        r = pj.run(s, progress=False, on_error="return")
        c = r.clouds
        digest = hashlib.sha256(b"".join(np.asarray(getattr(c, k)).tobytes()
                                         for k in ("x", "v", "rho", "e", "h"))).hexdigest()
        out[name + "/" + method] = {"digest": digest, "steps": r.steps,
                                    "compile": r.compile_time}
    out["entries"] = cache.compilation_cache_info(sys.argv[1])["entries"]
    print(json.dumps(out))
""")


def _process(cache_dir, perturb=False):
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(cache_dir), json.dumps(CASES),
                        "1" if perturb else "0"], capture_output=True, text=True, cwd=ROOT,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _here():
    out = {}
    for name, method, preset, dx in CASES:
        r = pj.run(pj.build(pj.load_scene(name), method, dx=dx, preset=preset),
                   progress=False, on_error="return")
        c = r.clouds
        out[name + "/" + method] = hashlib.sha256(b"".join(
            np.asarray(getattr(c, k)).tobytes() for k in ("x", "v", "rho", "e", "h"))).hexdigest()
    return out


@pytest.mark.slow
def test_runs_are_bit_identical_compiled_fresh_and_loaded_from_the_cache(tmp_path):
    fresh = _process(tmp_path / "cache")
    assert fresh["entries"] > 0                                  # it wrote its programs
    cached = _process(tmp_path / "cache")
    assert cached["entries"] == fresh["entries"]                 # and the second loaded them
    here = _here()
    for key, digest in here.items():
        assert fresh[key]["digest"] == cached[key]["digest"] == digest, key
        assert fresh[key]["steps"] == cached[key]["steps"]
    assert sum(cached[k]["compile"] for k in here) < sum(fresh[k]["compile"] for k in here)
    nudged = _process(tmp_path / "cache", perturb=True)
    for key in here:
        assert nudged[key]["digest"] != here[key], key           # the comparison can fail
