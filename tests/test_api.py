"""The public API: pecm_jax.__all__ is complete and hides no module, and nothing outside the
package (tests, benchmarks, notebooks) uses a private name of pecm_jax."""

import ast
import importlib
import json
import pkgutil
import re
import types
from pathlib import Path

import pecm_jax as pj

ROOT = Path(__file__).resolve().parents[1]
OUTSIDE = ("tests", "benchmarks", "notebooks")


def test_all_lists_every_public_name_of_the_package_and_nothing_else():
    assert len(pj.__all__) == len(set(pj.__all__))
    public = {n for n in dir(pj) if not n.startswith("_")
              and not isinstance(getattr(pj, n), types.ModuleType)}
    assert public == set(pj.__all__)
    star: dict = {}
    exec("from pecm_jax import *", star)
    assert set(star) - {"__builtins__"} == set(pj.__all__)
    for name in pj.__all__:                       # each is the object of its own module
        obj = getattr(pj, name)
        home = getattr(obj, "__module__", None)
        if isinstance(home, str) and home.startswith("pecm_jax."):
            assert getattr(importlib.import_module(home), name) is obj, name


def test_no_exported_name_hides_a_module():
    """``pecm_jax.X`` must stay the module X for every module (``pecm_jax.run`` is the
    function because the driver module is ``pecm_jax.driver``)."""
    modules = {m.name for m in pkgutil.iter_modules(pj.__path__)}
    assert "driver" in modules and "run" not in modules
    assert not modules & set(pj.__all__)
    for m in modules - {"__main__"}:
        importlib.import_module(f"pecm_jax.{m}")
        assert isinstance(getattr(pj, m), types.ModuleType), m


def _sources():
    for d in OUTSIDE:
        for path in sorted((ROOT / d).rglob("*.py")):
            yield path, path.read_text()
        for path in sorted((ROOT / d).rglob("*.ipynb")):
            nb = json.loads(path.read_text())
            code = ("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
            yield path, "\n".join(line for block in code for line in block.splitlines()
                                  if not line.lstrip().startswith(("%", "!")))


def private_uses(tree) -> list:
    """(line, text) of every private pecm_jax name used in a module's syntax tree: imported
    (``from pecm_jax.x import _y``) or read as an attribute of an imported pecm_jax module
    (``m._y``, ``pecm_jax.x._y``)."""
    aliases, out = set(), []
    is_private = lambda n: n.startswith("_") and not n.startswith("__")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pecm_jax"):
            for a in node.names:
                if is_private(a.name):
                    out.append((node.lineno, f"from {node.module} import {a.name}"))
                aliases.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            aliases.update(a.asname or a.name.split(".")[0] for a in node.names
                           if a.name.startswith("pecm_jax"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in aliases:
                out.append((node.lineno, ast.unparse(node)))
    return out


def test_the_private_use_finder_finds_both_kinds():
    src = ("import pecm_jax.calibrate as C\nfrom pecm_jax.paper import _errors, run_case\n"
           "from pecm_jax import driver\nC._field_scales(1)\ndriver.advance_chunk\n"
           "driver.run.__module__\n")
    assert private_uses(ast.parse(src)) == [(2, "from pecm_jax.paper import _errors"),
                                            (4, "C._field_scales")]


def test_nothing_outside_the_package_uses_a_private_name_of_pecm_jax():
    found = [f"{path.relative_to(ROOT)}:{line}: {text}" for path, src in _sources()
             for line, text in private_uses(ast.parse(src))]
    assert found == []


def documented_functions(markdown: str) -> list:
    """The backticked names of the function column of the equation table in
    docs/interpretation.md: ``module.name`` (a pecm_jax module) or a bare name of
    :mod:`pecm_jax.scheme`."""
    names = []
    for line in markdown.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) > 3 and cells[1] not in ("equation", "---"):
            names += re.findall(r"`([A-Za-z_][\w.]*)`", cells[2])
    return names


def test_the_interpretation_page_names_functions_that_exist():
    names = documented_functions((ROOT / "docs" / "interpretation.md").read_text())
    assert {"rkpm_rate_terms", "engine.rates", "pecm.PECM"} <= set(names)
    missing = []
    for name in names:
        mod, _, attr = name.rpartition(".")
        if not hasattr(importlib.import_module(f"pecm_jax.{mod or 'scheme'}"), attr):
            missing.append(name)
    assert missing == []
