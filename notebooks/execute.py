"""Re-execute the notebooks in place, so that they are stored with their outputs (figures and
tables as a reader sees them on the web).

    python notebooks/execute.py [--fast] [NOTEBOOK ...]      # default: every notebooks/*.ipynb

``--fast`` sets ``PECM_NOTEBOOK_FAST=1`` (the reduced runs the tests execute); without it the
notebooks run in full. Each notebook runs top to bottom in its own directory with a fresh
kernel; a cell that raises stops that notebook with the error (nothing is written for it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def execute(path: Path, fast: bool, timeout: int = 3600) -> float:
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    env = dict(os.environ)
    if fast:
        os.environ["PECM_NOTEBOOK_FAST"] = "1"
    else:
        os.environ.pop("PECM_NOTEBOOK_FAST", None)
    try:
        t0 = time.perf_counter()
        NotebookClient(nb, timeout=timeout, kernel_name="python3",
                       resources={"metadata": {"path": str(path.parent)}}).execute()
        wall = time.perf_counter() - t0
    finally:
        os.environ.clear()
        os.environ.update(env)
    nbformat.write(nb, path)
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", type=Path)
    ap.add_argument("--fast", action="store_true")
    args = ap.parse_args(argv)
    paths = args.notebooks or sorted(HERE.glob("*.ipynb"))
    for p in paths:
        wall = execute(p.resolve(), args.fast)
        size = p.stat().st_size
        print(f"{p}: executed in {wall:.0f} s, {size / 1024:.0f} KB with outputs", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
