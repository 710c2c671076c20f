"""The paper reproduction: `pecm_jax.paper.reproduce`, the `paper` CLI subcommand and the notebook."""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pecm_jax import paper
from pecm_jax.cli import main
from conftest import fake_terminal

ROOT = Path(__file__).resolve().parents[1]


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
    """RKPM on Model 4 stops with a named status: a result, so the command exits 0 and its
    summary says so."""
    terminal = fake_terminal(monkeypatch)
    rc = main(["paper", "--dx", "4e-3", "--out-dir", str(tmp_path), "--models", "model4",
               "--methods", "rkpm"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "model4" in out and "stopped at step" in out
    assert "stopped with a named status" in out and "model4/rkpm" in out
    assert (tmp_path / "model4.png").exists()
    # on a terminal: a bar of the runs, each run's own bar, a line per run
    err = terminal.getvalue()
    assert "paper model4 RKPM" in err and "1/1" in err and "model4/rkpm" in err
    assert "model4 RKPM: " in err and "stopped at step" in err
    assert main(["paper", "--models", "nope", "--out-dir", str(tmp_path)]) == 2


@pytest.mark.slow
def test_paper_animate_writes_a_gif_of_the_snapshot_times(tmp_path, monkeypatch):
    """--animate without ffmpeg: <case>.gif through matplotlib.animation's Pillow writer, one
    frame per snapshot time up to max_frames (40), 1000/fps ms per frame; MP4 needs ffmpeg."""
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert paper.animation_suffix() == ".gif"
    assert main(["paper", "--dx", "6e-3", "--out-dir", str(tmp_path), "--models", "model2",
                 "--methods", "pecm", "--animate", "--quiet"]) == 0
    with Image.open(tmp_path / "model2.gif") as im:
        assert im.n_frames == 40
        assert abs(im.info["duration"] - 1000 / 8) <= 10     # fps 8 (GIF: whole centiseconds)
    cr = paper.run_case("model2", "pecm", 6e-3, n_frames=40, progress=False)
    times = len(set(cr.result.snapshots["t"].tolist()))
    assert times > 40
    small = paper.animate_case([cr], tmp_path / "small.gif", fps=4, max_frames=5)
    with Image.open(small) as im:
        assert im.n_frames == 5 and im.info["duration"] == 250
        im.seek(4)             # the last frame: its title ("model2: t = 5e-06 s") is drawn
        title = np.asarray(im.convert("L"))[:18, 150:390]     # above the axes, centred
    assert (title < 128).sum() > 50
    with pytest.raises(ValueError, match="ffmpeg"):
        paper.animate_case([cr], tmp_path / "m.mp4")
    with pytest.raises(ValueError, match=r"\.gif or an \.mp4"):
        paper.animate_case([cr], tmp_path / "m.png")


def test_a_scene_file_added_to_the_scenes_folder_is_a_case(tmp_path, monkeypatch):
    """The cases are derived from the scene files: a new file in the scenes folder is a case of
    its own name, titled by its description, spacing scaled from its own (dx rule 'scaled'),
    outside the default cases; the shipped cases stay as they are, first."""
    from pecm_jax import scene
    from pecm_jax.paper import cases
    folder = tmp_path / "scenes"
    folder.mkdir()
    for p in scene.SCENE_DIR.glob("*.toml"):
        shutil.copy(p, folder / p.name)
    text = (scene.SCENE_DIR / "sod.toml").read_text()
    assert text.count("description = ") == 1
    text = text.replace(text[text.index("description = "):].splitlines()[0],
                        'description = "A new tube (Sod under another name)"')
    (folder / "newtube.toml").write_text(text)
    monkeypatch.setattr(scene, "SCENE_DIR", folder)
    got = cases.derive_cases()
    assert list(got) == list(paper.CASES) + ["newtube"]
    assert all(got[k] == c for k, c in paper.CASES.items())
    new = got["newtube"]
    assert new == paper.Case("newtube", "newtube", "scaled", None,
                             "A new tube (Sod under another name)")
    assert "newtube" not in paper.DEFAULT_CASES
    setup = paper.case_setup(new, "pecm", 2e-3)
    assert setup.scene.name == "newtube" and setup.scene.dx == pytest.approx(2 * 2.5e-3)
    assert setup.n_real == 200                    # Sod's [-0.5, 0.5] at 5 mm

    # a folder other than the shipped one: the case refers to its file by path; no description:
    # the file name is the title
    other = tmp_path / "other"
    other.mkdir()
    (other / "tube2.toml").write_text("\n".join(
        line for line in text.splitlines() if not line.startswith("description")))
    got = cases.derive_cases(other)
    assert list(got) == ["tube2"] and got["tube2"].title == "tube2"
    assert got["tube2"].scene == str(other / "tube2.toml")
    assert paper.case_setup(got["tube2"], "rkpm", 1e-3).scene.name == "tube2"


def test_the_table_writer(tmp_path):
    from pecm_jax.tables import markdown, write_csv
    assert markdown([["a", 1], ["b", 2.5]], ["name", "x"], "lr") == (
        "| name | x |\n|---|---:|\n| a | 1 |\n| b | 2.5 |")
    with pytest.raises(ValueError, match="columns"):
        markdown([], ["a", "b"], "l")
    path = write_csv(tmp_path / "t.csv", [{"a": 0.1, "b": "x"}, {"c": 3}])
    assert path.read_bytes() == b"a,b,c\r\n0.1,x,\r\n,,3\r\n"
