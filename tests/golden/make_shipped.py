"""Write the golden outputs of what ships (``tests/test_golden_shipped.py``).

    python tests/golden/make_shipped.py --tier small    # golden_shipped_small.npz (default tier)
    python tests/golden/make_shipped.py --tier full     # golden_shipped_full.npz  (slow tier)

Every case of ``pecm-jax paper`` (:data:`pecm_jax.paper.CASES`: the paper's Models 1-5, Sod,
Sod720, Noh, the blast wave and the material scenes) with each shipped scheme as it ships: the
paper's PECM and RKPM with the scenes' own numerics (Table III, the no-tension floors of the
scene files), and the ``accurate`` preset, built by :func:`pecm_jax.paper.case_setup` and run by
:func:`pecm_jax.run` to t_end (or to a refused step). ``full``: the paper's ΔX = 1 mm (the
cases' own spacing rules: Sod and Noh scaled, Sod720 and the blast wave fixed). ``small``:
ΔX = 4 mm for the cases whose spacing follows ΔX, so that the default test tier can run them
all. Stored per case: the final x, v, rho, e, h of every cloud, the step count, the time and
the status code; beside the ``.npz`` a manifest (``.manifest.json``) with the commit of the
code that wrote it, the command, the versions and the file's sha256.
"""
from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import pecm_jax as pj  # noqa: E402
from pecm_jax import paper  # noqa: E402

HERE = Path(__file__).resolve().parent
TIERS = {"small": 4e-3, "full": 1e-3}
#: the shipped schemes: (label, method, preset)
SCHEMES = (("pecm", "pecm", None), ("rkpm", "rkpm", None), ("accurate", "pecm", "accurate"))
FIELDS = ("x", "v", "rho", "e", "h")


def cases(tier: str):
    """(key, case, method, preset, dx) of every golden case of ``tier``; the small tier leaves
    out the cases of fixed spacing (they do not follow ΔX, and are in the full tier)."""
    dx = TIERS[tier]
    for name, case in paper.CASES.items():
        if tier == "small" and case.dx_rule == "fixed":
            continue
        for label, method, preset in SCHEMES:
            yield f"{name}/{label}/{tier}", name, method, preset, dx


def run_case(name, method, preset, dx):
    """The end state of one case as it ships (arrays of :data:`FIELDS`, steps, t, code)."""
    setup = paper.case_setup(name, method, dx, preset=preset)
    res = pj.run(setup, on_error="return", progress=False)
    c = res.clouds
    out = {k: np.asarray(getattr(c, k)) for k in FIELDS}
    out.update(steps=np.asarray(res.steps), t=np.asarray(res.t),
               code=np.asarray(res.status["code"]))
    return out, res


def machine() -> dict:
    """What decides the bits of a compiled program besides the code: the CPU (its model and
    instruction-set flags, a hash of /proc/cpuinfo's), JAX and jaxlib."""
    model, flags = platform.processor() or platform.machine(), ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                flags = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model, "cpu_flags_sha256": hashlib.sha256(flags.encode()).hexdigest(),
            "jax": jax.__version__, "machine": platform.machine()}


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _git(*args) -> str:
    try:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tier", choices=tuple(TIERS), required=True)
    ap.add_argument("--out", default=None, help="default tests/golden/golden_shipped_<tier>.npz")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else HERE / f"golden_shipped_{args.tier}.npz"
    data, meta = {}, {}
    for key, name, method, preset, dx in cases(args.tier):
        t0 = time.perf_counter()
        arrays, res = run_case(name, method, preset, dx)
        data.update({f"{key}:{k}": a for k, a in arrays.items()})
        meta[key] = dict(case=name, method=method, preset=preset or "paper", dx=dx,
                         n=int(arrays["x"].size), steps=int(res.steps), t=float(res.t),
                         status=res.status["name"])
        print(f"{key:32s} N={arrays['x'].size:5d} steps={res.steps:6d} "
              f"{res.status['name'][:40]:>40s} {time.perf_counter() - t0:6.1f} s", flush=True)
    np.savez_compressed(out, **data)
    dirty = _git("status", "--porcelain", "--untracked-files=no", "--", "pecm_jax")
    manifest = {
        "file": out.name, "sha256": sha256(out),
        "commit": _git("rev-parse", "HEAD"), "code_modified_since_commit": bool(dirty),
        "command": f"python tests/golden/make_shipped.py --tier {args.tier}",
        "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "jax": jax.__version__, "jaxlib": jax.lib.__version__ if hasattr(jax.lib, "__version__")
        else jax.__version__, "numpy": np.__version__, "python": platform.python_version(),
        "machine": platform.machine(), "platform": machine(), "cases": meta}
    out.with_suffix(".manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB) and {out.with_suffix('.manifest.json').name}")


if __name__ == "__main__":
    sys.exit(main())
