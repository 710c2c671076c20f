"""Writing results: the final state (and snapshots) as .npz, with a JSON sidecar of the scene,
parameters, options and run summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["save_result", "summary"]


def summary(result) -> dict:
    s = result.setup
    return {
        "scene": s.scene.to_dict() | {"left": _district(s.scene.left), "right": _district(s.scene.right)},
        "method": s.model.opts.method,
        "options": {k: getattr(s.model.opts, k) for k in s.model.opts.__dataclass_fields__},
        "params": s.params.to_dict(),
        "precision": "f64" if s.dtype.__name__ == "float64" else "f32",
        "clouds": {"left": s.n_left, "right": s.n_right, "ghost_per_side": s.n_ghost,
                   "extent": list(s.extent)},
        "t": result.t, "steps": result.steps, "status": result.status,
        "wall_time_s": result.wall_time, "compile_time_s": result.compile_time,
        "k_half": result.k_half, "n_extra": result.n_extra,
        "reallocations": result.reallocations,
    }


def _district(d):
    return {"rho": d.rho, "v": d.v, "e": d.e, "p": d.p, "name": d.name,
            "material": d.material.to_dict()}


def save_result(result, path) -> Path:
    """Write ``path`` (.npz: final fields of all clouds incl. ghosts, and ``snap_*`` arrays) and
    ``path`` with suffix .json (the summary)."""
    path = Path(path)
    arrays = result.fields(include_ghosts=True)
    if result.snapshots is not None:
        arrays.update({f"snap_{k}": v for k, v in result.snapshots.items()})
    np.savez_compressed(path, **arrays)
    side = path.with_suffix(".json")
    side.write_text(json.dumps(summary(result), indent=2, default=str))
    return side
