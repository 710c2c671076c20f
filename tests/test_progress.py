"""Progress bars (pecm_jax.progress, tqdm): drawn on a terminal, never under --quiet or
progress=False, and never into a stderr that is not a terminal."""

import io
import sys

import pecm_jax as pj
from pecm_jax import progress as P
from pecm_jax.cli import main
from conftest import fake_terminal

SCENE, DX = "model1", 6e-3      # 50 real clouds, 75 steps


def test_the_bar_draws_on_a_terminal_only(monkeypatch):
    terminal = fake_terminal(monkeypatch)
    b = P.bar(4, "work", unit="case")
    P.move_to(b, 3, loss=0.012345678, kind="x")
    b.close()
    text = terminal.getvalue()
    assert "work" in text and "3/4" in text and "loss=0.01235" in text and "kind=x" in text
    quiet = P.bar(4, "quiet", enabled=False)
    P.move_to(quiet, 4, loss=1.0)
    quiet.close()
    assert "quiet" not in terminal.getvalue()
    plain = io.StringIO()                  # a file or a pipe: no bar even when asked for one
    monkeypatch.setattr(sys, "stderr", plain)
    b = P.bar(4, "piped", enabled=True)
    P.move_to(b, 4)
    b.close()
    assert plain.getvalue() == ""


def test_a_run_shows_its_simulated_time_and_steps_unless_quiet(monkeypatch):
    terminal = fake_terminal(monkeypatch)
    setup = pj.build(pj.load_scene(SCENE), "pecm", dx=DX)
    res = pj.run(setup)
    text = terminal.getvalue()
    assert f"{SCENE}/pecm" in text and "100%" in text
    assert f"steps={res.steps}" in text and f"t={res.t:.4g}" in text
    terminal.truncate(0)
    terminal.seek(0)
    pj.run(setup, progress=False)
    assert main(["run", SCENE, "--dx", str(DX), "--quiet"]) == 0
    assert terminal.getvalue() == ""
