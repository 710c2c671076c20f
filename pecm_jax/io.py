"""Writing results: the final state (and snapshots) as .npz, with a JSON sidecar of the scene,
parameters, options and run summary; reading scheme parameters and options given as JSON."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from .exceptions import InputError
from .scheme import TABLE_III, Params
from .scene import _OPTION_KEYS
from .scheme import Options

__all__ = ["save_result", "summary", "read_json_table", "DOCUMENT_KEYS"]

# the top-level keys of a parameter file as pecm_jax.calibrate.save_params writes it
DOCUMENT_KEYS = ("params", "options", "calibration")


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
        "n_c_fallback": {"steps": result.fallback_steps, "max_clouds": result.fallback_max},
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


def read_json_table(source, kind: str, flag: str | None = None) -> dict | None:
    """Scheme parameters (``kind='params'``) or scheme options (``kind='options'``) given as
    inline JSON (``'{"kernel_h": "h_ij"}'``) or as a JSON file, checked key by key.

    The JSON object is the table itself or a document as :func:`pecm_jax.calibrate.save_params`
    writes it (top-level keys among :data:`DOCUMENT_KEYS`), whose ``kind`` table is taken.
    Invalid JSON, an unknown key (of the table or of the document), a value of the wrong type
    and a value out of range are a ``ValueError`` that names ``flag`` (default ``kind``), the
    file (or "inline JSON") and the key; a ``.json`` path that does not exist is a
    ``FileNotFoundError``. Returns None for an empty ``source`` and for a document without a
    ``kind`` table; parameters come back as floats."""
    if kind not in ("params", "options"):
        raise InputError(f"kind must be 'params' or 'options', got {kind!r}")
    if source is None or not str(source).strip():
        return None
    flag = flag or kind
    path = Path(source)
    try:
        is_file = path.is_file()
    except OSError:          # inline JSON longer than a file name may be
        is_file = False
    if not is_file and (isinstance(source, Path) or str(source).strip().endswith(".json")):
        raise FileNotFoundError(f"{flag}: no such file: {source}")
    where = str(path) if is_file else "inline JSON"
    try:
        d = json.loads(path.read_text() if is_file else str(source))
    except json.JSONDecodeError as err:
        raise InputError(f"{flag}: not a JSON object or a JSON file: {str(source)!r} "
                         f"({err})") from None
    if not isinstance(d, dict):
        raise InputError(f"{flag}: {where}: expected a JSON object of scheme {kind}, got {d!r}")
    if set(d) & set(DOCUMENT_KEYS):
        unknown = sorted(set(d) - set(DOCUMENT_KEYS))
        if unknown:
            raise InputError(f"{flag}: {where}: unknown key(s) {unknown}; a parameter file has "
                             f"{', '.join(DOCUMENT_KEYS)}")
        d = d.get(kind)
        if d is None:
            return None
        if not isinstance(d, dict):
            raise InputError(f"{flag}: {where}: {kind!r} must be a JSON object, got {d!r}")
        where += f", table {kind!r}"
    return (_checked_params if kind == "params" else _checked_options)(d, f"{flag}: {where}")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _checked_params(d: dict, where: str) -> dict:
    for k, v in d.items():
        if k not in TABLE_III:
            raise InputError(f"{where}: unknown scheme parameter {k!r}; known: "
                             f"{', '.join(TABLE_III)}")
        if not _is_number(v):
            raise InputError(f"{where}: scheme parameter {k!r} must be a number, got {v!r}")
    try:
        Params.check(**d)
    except ValueError as err:
        raise InputError(f"{where}: {err}") from None
    return {k: float(v) for k, v in d.items()}


def _checked_options(d: dict, where: str) -> dict:
    defaults = {f.name: f.default for f in dataclasses.fields(Options)}
    for k, v in d.items():
        if k not in _OPTION_KEYS:
            raise InputError(f"{where}: unknown scheme option {k!r}; known: "
                             f"{', '.join(sorted(_OPTION_KEYS))}")
        number = isinstance(defaults[k], float)
        if not (_is_number(v) if number else isinstance(v, type(defaults[k]))):
            raise InputError(f"{where}: option {k!r} must be a "
                             f"{'number' if number else 'string'}, got {v!r}")
    try:
        Options(**d)
    except (ValueError, TypeError) as err:
        raise InputError(f"{where}: {err}") from None
    return dict(d)
