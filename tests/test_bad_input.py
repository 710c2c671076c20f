"""Bad input: every kind is refused where it is taken, with an exception that names the field
(and, for scene files, the file and key) and the allowed range. Complements
``test_core.py::test_bad_scene_inputs_raise_clear_errors`` (unknown scene and method, malformed
TOML, τ > 1, ΔX < 0, h0 < ΔX, γ = 1 and t_end = 0 in a file, a misspelt parameter, interface
outside the domain, too few clouds) and ``test_eos_inconsistent_state_is_rejected``, which are
not repeated here."""

import math
import re
from pathlib import Path

import pytest

import pecm_jax as pj
from pecm_jax.materials import Material
from pecm_jax.scene import SceneError

GAS = Material(gamma=1.4, name="gas")
METAL = Material(gamma=3.0, c0sq=3.6e6, rho0=1.8e3, name="metal")


def _district(**kw):
    args = dict(material=GAS, rho=1.0, v=0.0, p=1.0)
    args.update(kw)
    return pj.District.make(args.pop("material"), args.pop("rho"), where="left", **args)


def _scene(**kw):
    d = pj.District.make(GAS, 1.0, 0.0, p=1.0)
    args = dict(name="t", left=d, right=d, t_end=0.1, dx=0.01)
    args.update(kw)
    return pj.Scene(**args)


def _build(**kw):
    return pj.build(_scene(domain=(-0.2, 0.2)), **kw)


def _run(**kw):
    return pj.run(_build(), **kw)


# (what, callable, exception, regex naming the field and the allowed range)
PYTHON_CASES = [
    ("gamma <= 1", lambda: Material(gamma=0.9), ValueError, r"gamma must be > 1"),
    ("gamma not finite", lambda: Material(gamma=math.nan), ValueError, r"gamma must be a finite"),
    ("gamma not a number", lambda: Material(gamma="1.4"), ValueError, r"gamma must be a finite"),
    ("negative c0^2", lambda: Material(gamma=3.0, c0sq=-1.0, rho0=1.0), ValueError,
     r"c0sq must be >= 0"),
    ("negative rho0", lambda: Material(gamma=3.0, c0sq=1.0, rho0=-1.0), ValueError,
     r"rho0 must be >= 0"),
    ("zero density", lambda: _district(rho=0.0), SceneError, r"left: density must be > 0"),
    ("negative density", lambda: _district(rho=-2.0), SceneError, r"density must be > 0"),
    ("infinite density", lambda: _district(rho=math.inf), SceneError, r"left: rho must be finite"),
    ("NaN velocity", lambda: _district(v=math.nan), SceneError, r"left: v must be finite"),
    ("density not a number", lambda: _district(rho="1"), SceneError, r"rho must be a number"),
    ("negative pressure", lambda: _district(p=-1.0), SceneError, r"pressure must be >= 0"),
    ("neither e nor p", lambda: _district(p=None), SceneError, r"give the specific internal"),
    ("p inconsistent with EOS(rho, e), ideal gas",
     lambda: _district(e=2.5, p=2.0), SceneError, r"disagrees with EOS"),
    ("tension in the initial state",
     lambda: pj.District.make(METAL, 1.0e3, 0.0, e=0.0, where="right"), SceneError,
     r"right: EOS pressure .* negative.*p >= 0"),
    ("material not a Material", lambda: pj.District.make({"gamma": 1.4}, 1.0, p=1.0),
     SceneError, r"material must be a pecm_jax.Material"),
    ("dx = 0", lambda: _scene(dx=0.0), SceneError, r"dx must be > 0"),
    ("dx not finite", lambda: _scene(dx=math.inf), SceneError, r"dx must be finite"),
    ("t_end < 0", lambda: _scene(t_end=-1e-6), SceneError, r"t_end must be > 0"),
    ("t_end not a number", lambda: _scene(t_end="1e-6"), SceneError, r"t_end must be a number"),
    ("h0 < dx", lambda: _scene(h0_over_dx=0.99), SceneError, r"h0_over_dx must be >= 1"),
    ("tau = 0", lambda: _scene(params=(("tau", 0.0),)), SceneError, r"tau must be in \(0, 1\]"),
    ("tau > 1 in Params", lambda: pj.Params.make(tau=1.01), ValueError, r"tau must be in \(0, 1\]"),
    ("negative alpha", lambda: pj.Params.make(alpha=-1.0), ValueError, r"alpha must be >= 0"),
    ("non-finite eps", lambda: pj.Params.make(eps=math.nan), ValueError, r"eps must be finite"),
    ("unknown scheme parameter", lambda: pj.Params.make(kappa=1.0), ValueError,
     r"unknown scheme parameter.*kappa"),
    ("n_c = 2", lambda: _scene(n_c=2), SceneError, r"n_c must be 0 or 1"),
    ("unknown spacing", lambda: _scene(spacing="log"), SceneError,
     r"spacing must be 'equal' or 'equal_mass'"),
    ("min_clouds < 4", lambda: _scene(min_clouds=2), SceneError, r"min_clouds must be an integer >= 4"),
    ("negative margin", lambda: _scene(margin_supports=-1.0), SceneError,
     r"margin_supports must be >= 0"),
    ("domain of one number", lambda: _scene(domain=(0.5,)), SceneError,
     r"domain must be \[x_min, x_max\]"),
    ("interface not finite", lambda: _scene(interface=math.nan), SceneError,
     r"interface must be finite"),
    ("unknown option", lambda: _scene(options=(("smoothing", 1),)), SceneError,
     r"unknown option 'smoothing'"),
    ("option value outside its choices", lambda: _scene(options=(("heat_density", "max"),)),
     SceneError, r"heat_density must be one of \('harmonic', 'mean'\)"),
    ("unknown precision", lambda: _build(precision="f16"), SceneError,
     r"precision must be 'f64' or 'f32'"),
    ("pad_to too small", lambda: _build(pad_to=8), SceneError, r"pad_to=8 is smaller"),
    ("k_half < 1", lambda: _build(k_half=0), SceneError, r"k_half must be an integer >= 1"),
    ("run: unknown on_error", lambda: _run(on_error="ignore"), ValueError,
     r"on_error must be 'raise' or 'return'"),
    ("run: snapshot_every = 0", lambda: _run(snapshot_every=0), ValueError,
     r"snapshot_every must be >= 1"),
    ("run: block = 0", lambda: _run(block=0), ValueError, r"block must be an integer >= 1"),
    ("run: chunk_steps = 0", lambda: _run(chunk_steps=0), ValueError,
     r"chunk_steps must be an integer >= 1"),
    ("run: max_steps < 0", lambda: _run(max_steps=-5), ValueError,
     r"max_steps must be an integer >= 1"),
    ("run: max_reallocations < 0", lambda: _run(max_reallocations=-1), ValueError,
     r"max_reallocations must be an integer >= 0"),
]


@pytest.mark.parametrize("what,fn,exc,pattern", PYTHON_CASES, ids=[c[0] for c in PYTHON_CASES])
def test_python_input_is_refused_with_field_and_range(what, fn, exc, pattern):
    with pytest.raises(exc, match=pattern):
        fn()


# Edits of paper Model 1's scene file: (what, old, new, regex naming the key and the range).
FILE_CASES = [
    ("left density <= 0", "rho = 2.500e3", "rho = -2.500e3", r"\[left\]: density must be > 0"),
    ("right pressure inconsistent", "p = 3.500e10\nv = -1.500e3", "p = 3.0e10\nv = -1.500e3",
     r"\[right\]: pressure .* disagrees with EOS"),
    ("missing right district", "[right]", "[rigth]", r"unknown key\(s\) \['rigth'\]"),
    ("material without gamma", "c0sq = 3.600e6, rho0 = 1.800e3, gamma = 3.0 }",
     "c0sq = 3.600e6, rho0 = 1.800e3 }", r"\[left\]\.material\.gamma: missing"),
    ("negative c0sq in a file", "c0sq = 3.600e6", "c0sq = -3.600e6",
     r"\[left\]\.material: .*c0sq must be >= 0"),
    ("unknown district key", "v = 1.500e3", "v = 1.500e3\nvelocity = 2.0",
     r"\[left\]: unknown key\(s\) \['velocity'\]"),
    ("density as text", "rho = 2.500e3", "rho = 'heavy'", r"\[left\]: rho must be a number"),
    ("dx missing", "dx = 1.0e-3\n", "", r"\[numerics\] dx missing"),
    ("negative eps", "eps = 0.01", "eps = -0.01", r"eps must be >= 0"),
    ("option value outside its choices", "theta = 0.01", "theta = 0.01\nheat_density = 'max'",
     r"heat_density must be one of"),
    ("unknown top-level key", "t_end = 5.0e-6", "t_end = 5.0e-6\nt_stop = 1.0",
     r"unknown key\(s\) \['t_stop'\]"),
    ("t_end missing", "t_end = 5.0e-6\n", "", r"key 't_end' missing"),
]


@pytest.mark.parametrize("what,old,new,pattern", FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_scene_file_errors_name_the_file_and_key(tmp_path, what, old, new, pattern):
    src = (pj.scene.SCENE_DIR / "model1.toml").read_text()
    assert old in src, what
    path = tmp_path / "edited.toml"
    path.write_text(src.replace(old, new, 1))
    with pytest.raises(SceneError, match=pattern) as info:
        pj.load_scene(path)
    assert str(path) in str(info.value)


def test_missing_scene_file_names_the_path(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(SceneError, match="does not exist") as info:
        pj.load_scene(path)
    assert str(path) in str(info.value)


# --params / --options: valid JSON that is not a parameter or option table. (flag, JSON, regex
# of the message after "pecm-jax: error: "; the file's path is checked separately)
JSON_CASES = [
    ("--params", {"alpah": 2.0}, r"--params: .*unknown scheme parameter 'alpah'; known: tau, alpha"),
    ("--params", {"alpha": "big"}, r"scheme parameter 'alpha' must be a number, got 'big'"),
    ("--params", {"alpha": True}, r"scheme parameter 'alpha' must be a number, got True"),
    ("--params", {"alpha": [1.0]}, r"scheme parameter 'alpha' must be a number"),
    ("--params", {"alpha": -1.0}, r"scheme parameter alpha must be >= 0"),
    ("--params", {"tau": 2.0}, r"tau must be in \(0, 1\]"),
    ("--params", {"params": {"alpha": 2.0}, "note": "B3"},
     r"unknown key\(s\) \['note'\]; a parameter file has params, options, calibration"),
    ("--params", {"params": [2.0]}, r"'params' must be a JSON object, got \[2.0\]"),
    ("--params", {"params": {"beta": None}}, r"table 'params': scheme parameter 'beta' must be a number"),
    ("--params", [1, 2], r"expected a JSON object of scheme params, got \[1, 2\]"),
    ("--options", {"smoothing": "h_ij"},
     r"--options: .*unknown scheme option 'smoothing'; known: gradient, heat_density"),
    ("--options", {"method": "rkpm"}, r"unknown scheme option 'method'"),
    ("--options", {"kernel_h": 3}, r"option 'kernel_h' must be a string, got 3"),
    ("--options", {"heat_gate_tol": "small"}, r"option 'heat_gate_tol' must be a number"),
    ("--options", {"kernel_h": "h_max"}, r"option kernel_h must be one of \('h_i', 'h_ij'\)"),
    ("--options", {"options": {"kernel": "quintic"}}, r"table 'options': .*kernel"),
    ("--options", "h_ij", r"expected a JSON object of scheme options, got 'h_ij'"),
]


@pytest.mark.parametrize("flag,obj,pattern", JSON_CASES, ids=[f"{c[0]} {c[1]}" for c in JSON_CASES])
@pytest.mark.parametrize("given", ["file", "inline"])
def test_cli_json_tables_name_the_key(tmp_path, capsys, flag, obj, pattern, given):
    """`run --params/--options` refuse a table with an unknown key, a value of the wrong type or
    out of range with exit code 2, before anything is built, naming the flag, the file (or
    inline JSON) and the key."""
    import json
    from pecm_jax.cli import main
    text = json.dumps(obj)
    if given == "file":
        path = tmp_path / "table.json"
        path.write_text(text)
        text = str(path)
    assert main(["run", "model2", flag, text, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert re.search(pattern, err), err
    assert (str(path) if given == "file" else "inline JSON") in err


@pytest.mark.parametrize("cmd", [["paper", "--models", "model2"], ["order", "model2"],
                                 ["calibrate", "model2", "--quiet"]])
def test_every_command_reads_its_json_tables_with_the_same_checks(tmp_path, capsys, cmd):
    from pecm_jax.cli import main
    out = ["--out-dir", str(tmp_path)] if cmd[0] in ("paper", "order") else []
    assert main(cmd + out + ["--params", '{"kappa": 1.0}']) == 2
    assert "--params: inline JSON: unknown scheme parameter 'kappa'" in capsys.readouterr().err
    assert main(cmd + out + ["--options", '{"heat_pairs": 1}']) == 2
    assert "--options: inline JSON: option 'heat_pairs' must be a string" in \
        capsys.readouterr().err
    assert main(cmd + out + ["--params", str(tmp_path / "absent.json")]) == 2
    assert f"no such file: {tmp_path / 'absent.json'}" in capsys.readouterr().err


def test_a_calibrate_output_is_read_back_by_params_and_options(tmp_path):
    """The document save_params writes (params, options, calibration) passes both loaders."""
    from pecm_jax.io import read_json_table
    b3 = Path(__file__).resolve().parents[1] / "docs" / "params_B3.json"
    assert read_json_table(str(b3), "options")["kernel_h"] == "h_ij"
    prm = read_json_table(b3, "params")
    assert set(prm) == {"alpha", "beta", "delta", "eps", "eta", "g1", "g2", "theta"}
    doc = tmp_path / "p.json"
    doc.write_text('{"params": {"alpha": 2}, "calibration": {}}')
    assert read_json_table(str(doc), "params") == {"alpha": 2.0}
    assert read_json_table(str(doc), "options") is None      # no options table: the scene's


def test_paper_with_an_unknown_case_lists_the_known_ones(tmp_path, capsys):
    from pecm_jax import paper
    from pecm_jax.cli import main
    assert main(["paper", "--models", "model1,model9", "--out-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown model 'model9'" in err and ", ".join(paper.CASES) in err
    with pytest.raises(ValueError, match=r"unknown case\(s\) \['model9'\]; known: \['model1'"):
        paper.reproduce(out_dir=tmp_path, models=("model9",), progress=False)
    with pytest.raises(ValueError, match="unknown scheme parameter 'kappa'"):
        paper.reproduce(out_dir=tmp_path, models=("model1",), params={"kappa": 1.0},
                        progress=False)
    assert not list(tmp_path.iterdir())          # refused before anything was written


# ---------------------------------------------------------------------------------------------
# the command line's exit codes: the user's input 2 (one line), a stopped run a result, a case
# that raised 1, an internal error its traceback


def test_only_the_users_input_gets_the_one_line_message(capsys, monkeypatch):
    from pecm_jax import cli
    assert cli.main(["run", "no_such_scene"]) == 2
    assert capsys.readouterr().err.startswith("pecm-jax: error: ")
    assert cli.main(["run", "model1", "--params", '{"tau": 3}']) == 2
    assert cli.main(["paper", "--methods", "sph"]) == 2
    # an internal error (a ValueError that is not the user's) is not turned into a message:
    # it propagates, so that Python shows its traceback and exits with 1

    def broken(*a, **k):
        raise ValueError("an internal bug")

    monkeypatch.setattr(cli, "build", broken)
    with pytest.raises(ValueError, match="an internal bug"):
        cli.main(["run", "model1"])


def test_paper_exits_non_zero_when_a_case_raised(tmp_path, capsys, monkeypatch):
    """A case that raised: exit 1, and the command names it; the other cases run and are
    written. (A run that stops with a named status is a result, exit 0:
    tests/test_paper.py::test_cli_paper_subcommand.)"""
    from pecm_jax import cli
    from pecm_jax.paper import running
    real = running.run

    def flaky(setup, **kw):
        if setup.scene.name == "model2":
            raise RuntimeError("a broken case")
        return real(setup, **kw)

    monkeypatch.setattr(running, "run", flaky)
    rc = cli.main(["paper", "--dx", "8e-3", "--out-dir", str(tmp_path / "b"), "--models",
                   "model2,model4", "--methods", "pecm", "--quiet"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "1 of 2 case(s) raised" in err and "model2/pecm: RuntimeError: a broken case" in err
    assert (tmp_path / "b" / "model4.png").exists()            # the other case ran


@pytest.mark.slow
def test_an_internal_error_exits_1_with_its_traceback(tmp_path):
    """As a process: the traceback on stderr and exit status 1 (not 2)."""
    import subprocess
    import sys
    code = ("import sys\nfrom pecm_jax import cli\n"
            "def broken(*a, **k):\n    raise ValueError('an internal bug')\n"
            "cli.build = broken\nsys.exit(cli.main(['run', 'model1', '--quiet']))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path)
    assert p.returncode == 1
    assert "Traceback" in p.stderr and "ValueError: an internal bug" in p.stderr
    assert "pecm-jax: error" not in p.stderr
