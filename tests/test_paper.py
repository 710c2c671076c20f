"""The paper reproduction: `pecm_jax.paper.reproduce`, the `paper` CLI subcommand and the notebook."""

import csv
import json
from pathlib import Path


from pecm_jax import paper
from pecm_jax.cli import main
from conftest import fake_terminal, run_notebook

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "paper_models.ipynb"


def test_reproduce_two_models_coarse(tmp_path, monkeypatch):
    terminal = fake_terminal(monkeypatch)
    rep = paper.reproduce(dx=4e-3, out_dir=tmp_path, models=("model2", "model4"),
                          progress=False)
    assert terminal.getvalue() == ""          # progress=False (--quiet): no bar, no lines
    for name in ("model2.png", "model4.png", "errors.md", "errors.csv", "summary.md",
                 "summary.csv", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    # figures are small enough to commit
    assert (tmp_path / "model4.png").stat().st_size < 150_000

    # the error table: every model x method x field x district, finite for runs that finished
    with open(tmp_path / "errors.csv") as fh:
        rows = list(csv.DictReader(fh))
    keys = {(r["case"], r["method"], r["field"], r["district"]) for r in rows}
    for case in ("model2", "model4"):
        for method in ("pecm", "rkpm"):
            for field in ("rho", "v", "p", "e"):
                for d in ("d0", "d1"):
                    assert (case, method, field, d) in keys

    # Model 2 stays exact under PECM (float64), RKPM does not
    m2p, m2r = rep.run("model2", "pecm"), rep.run("model2", "rkpm")
    assert m2p.ok and m2p.diagnostics["max_rel"] <= 1e-12
    assert m2r.diagnostics["max_rel"] > 1e-3

    # RKPM breaks down on Model 4 and the tables say where, when and which quantity
    m4r = rep.run("model4", "rkpm")
    assert not m4r.ok
    st = m4r.result.status
    assert st["step"] >= 0 and st["quantity"] in ("x", "v", "rho", "e", "h", "dt", "pairs")
    md = (tmp_path / "errors.md").read_text()
    assert "model4 / RKPM" in md and f"stopped at step {st['step']}" in md
    assert st["quantity"] in md and f"district {st.get('district')}" in md
    summ = json.loads((tmp_path / "summary.json").read_text())
    rk = [r for r in summ["runs"] if r["case"] == "model4" and r["method"] == "rkpm"][0]
    assert rk["ok"] is False and "stopped" in rk["status"]
    assert rep.run("model4", "pecm").ok


def test_cli_paper_subcommand(tmp_path, capsys, monkeypatch):
    terminal = fake_terminal(monkeypatch)
    rc = main(["paper", "--dx", "4e-3", "--out-dir", str(tmp_path), "--models", "model4",
               "--methods", "rkpm"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "model4" in out and "stopped at step" in out
    assert (tmp_path / "model4.png").exists()
    # on a terminal: a bar of the runs, each run's own bar, a line per run
    err = terminal.getvalue()
    assert "paper model4 RKPM" in err and "1/1" in err and "model4/rkpm" in err
    assert "model4 RKPM: " in err and "stopped at step" in err
    assert main(["paper", "--models", "nope", "--out-dir", str(tmp_path)]) == 2


def test_notebook_runs_in_fast_mode():
    text = run_notebook(NOTEBOOK, {"PECM_NOTEBOOK_FAST": "1"})
    assert "DX = 4 mm" in text
