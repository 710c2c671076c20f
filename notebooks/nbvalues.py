"""``record(**values)``: a notebook cell's output that carries the values it computed, as JSON
(``application/x-pecm-values+json``), for the tests that execute the notebooks
(``tests/conftest.py``: ``notebook_values``). Shown as nothing in Jupyter."""

import json
import math

from IPython.display import display

MIME = "application/x-pecm-values+json"


def _plain(v):
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, str)) or v is None:
        return v
    f = float(v)
    return f if math.isfinite(f) else str(f)


def record(**values):
    """Display ``values`` (numbers, strings, lists, dicts of them) as the notebook's record."""
    display({MIME: json.loads(json.dumps(_plain(values)))}, raw=True)
