"""The error tables of the paper's models, pinned: PECM and RKPM on Models 1–5 at ΔX = 2 mm.

``tests/data/paper_errors_2mm.json`` holds, for each model × method, the run's status and step
count and the normalised L1 error of ρ, v, p, e in each district — the cells that
``pecm-jax paper`` reports in ``errors.md`` (:func:`pecm_jax.paper.pinned_table`). This test
reruns them and holds every cell to 2 % of its stored value, with an absolute floor of 1e-9
(normalised, i.e. 1e-7 %) for the cells at round-off: PECM on Model 2 is exact up to round-off,
≤ 4e-15 here and ≤ 3e-12 at 0.5 mm (docs/paper_reproduction.md), while the smallest cell of a
real error is 5.5e-6 (RKPM, Model 4, right ρ). Perturbing the initial energies by 1e-13 moves
no cell by more than 4e-10 relative, so 2 % is far above round-off (and above the last-bit
changes of a re-fused engine). It is also a loose guard: α of Table III raised by 5 % moves one
cell past it (RKPM, Model 3, right ρ, by 3.1 %; 17 cells by more than 1 %), β raised by 5 %
three cells, α raised by 20 % 32 of the 80 cells.

After a deliberate change of the scheme, regenerate the table (and say why in the commit)::

    python -c "from pecm_jax.paper import write_pinned_table; write_pinned_table('tests/data/paper_errors_2mm.json')"
"""

import json
from pathlib import Path

import pytest

from pecm_jax import paper

pytestmark = pytest.mark.slow      # ten runs at 2 mm; the 4 mm goldens are in the default tier

DATA = Path(__file__).parent / "data" / "paper_errors_2mm.json"
REL = 0.02       # of each figure
FLOOR = 1e-9     # absolute, for the cells at round-off (see the module docstring)


@pytest.fixture(scope="module")
def tables():
    want = json.loads(DATA.read_text())
    return want, paper.pinned_table(want["dx"])


def _runs(table):
    return {(r["case"], r["method"]): r for r in table["runs"]}


def test_the_data_file_is_the_full_table_at_2mm():
    want = json.loads(DATA.read_text())
    assert want["dx"] == paper.PINNED_DX == 2e-3
    runs = _runs(want)
    assert set(runs) == {(c, m) for c in paper.PAPER_MODELS for m in ("pecm", "rkpm")}
    for r in runs.values():
        assert {k: set(v) for k, v in r["L1_norm"].items()} == {
            k: {"d0", "d1"} for k in ("rho", "v", "p", "e")}


def test_status_and_steps_are_the_pinned_ones(tables):
    want, got = (_runs(t) for t in tables)
    for key, w in want.items():
        g = got[key]
        assert g["ok"] == w["ok"], (key, g["status"], w["status"])
        assert abs(g["steps"] - w["steps"]) <= REL * w["steps"], (key, g["steps"], w["steps"])


def test_error_cells_within_two_percent_of_the_pinned_table(tables):
    want, got = (_runs(t) for t in tables)
    off = []
    for key, w in want.items():
        for field, per in w["L1_norm"].items():
            for d, v in per.items():
                g = got[key]["L1_norm"][field][d]
                if not abs(g - v) <= max(REL * abs(v), FLOOR):
                    off.append(f"{key[0]}/{key[1]} {field} {d}: {g:.6g}, pinned {v:.6g}")
    assert not off, f"{len(off)} cells moved:\n" + "\n".join(off)
