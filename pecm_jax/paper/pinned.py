"""The pinned error tables: the paper models' normalised errors at one spacing, stored in
``tests/data/paper_errors_2mm.json`` and held by ``tests/test_paper_pinned.py``."""

from __future__ import annotations

import json
from pathlib import Path

import jax

from ..plotting import PANEL_FIELDS as FIELDS
from .cases import PAPER_MODELS
from .running import run_case

__all__ = ["pinned_table", "write_pinned_table", "PINNED_DX", "PINNED_COMMAND"]

PINNED_DX = 2.0e-3         # the resolution of the pinned error tables (tests/data/)
PINNED_COMMAND = ("python -c \"import jax; jax.config.update('jax_enable_x64', True); "
                  "from pecm_jax.paper import write_pinned_table; "
                  "write_pinned_table('tests/data/paper_errors_2mm.json')\"")


def pinned_table(dx: float = PINNED_DX, models=PAPER_MODELS, methods=("pecm", "rkpm")) -> dict:
    """The error tables of ``models`` × ``methods`` at paper spacing ``dx`` as a JSON-able dict:
    for each run its status (``ok``, ``steps``, the status text) and the normalised L1 of ρ, v,
    p, e per district (the cells of :func:`errors_markdown`, as fractions, not percent).

    ``tests/test_paper_pinned.py`` holds the scheme to the table stored in
    ``tests/data/paper_errors_2mm.json``; :func:`write_pinned_table` regenerates it."""
    runs = [run_case(name, method, dx, progress=False) for name in models for method in methods]
    out = {"dx": dx, "jax": jax.__version__, "command": PINNED_COMMAND, "runs": []}
    for cr in runs:
        if cr.failure:
            raise RuntimeError(f"{cr.case.name} / {cr.method}: {cr.failure}")
        l1 = {k: {d: cr.errors[k][d]["L1_norm"] for d in ("d0", "d1")} for k, _ in FIELDS}
        out["runs"].append({"case": cr.case.name, "method": cr.method, "ok": cr.ok,
                            "steps": cr.result.steps, "status": cr.status_text, "L1_norm": l1})
    return out


def write_pinned_table(path, dx: float = PINNED_DX, **kw) -> Path:
    """Write :func:`pinned_table` to ``path`` (JSON); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(pinned_table(dx, **kw), indent=1) + "\n")
    return path
