"""The test suite's configuration: the process's JAX (float64, a persistent compilation cache of
its own), the tiers, and shared fixtures.

Tiers. ``python -m pytest -q`` runs the default tier: everything not marked ``slow`` (the
``-m "not slow"`` of ``pyproject.toml``). ``python -m pytest -q --full`` runs every test (what
``.ci/run`` runs). The markers are registered strictly (``--strict-markers``): an unknown
marker is an error. A default-tier test whose call takes longer than ``tier_test_budget``
seconds, or a default tier longer than ``tier_budget`` seconds in all, fails the run with a
message to mark the slow test ``slow`` (both in ``pyproject.toml``; the budget is what the
README promises).
"""
import functools
import gc
import io
import os
import sys
import tempfile
import time
from pathlib import Path

# A persistent compilation cache shared by the test process and the notebook kernels and
# subprocesses it starts (they inherit the environment). Set before pecm_jax reads it; an
# existing setting wins.
os.environ.setdefault("PECM_JAX_CACHE_DIR",
                      str(Path(tempfile.gettempdir()) / "pecm-jax-test-compilation-cache"))

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pecm_jax  # noqa: E402
from pecm_jax.cache import release_compiled  # noqa: E402

pecm_jax.enable_compilation_cache()


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true",
                     help="run every test, the slow tier too (what CI runs)")
    parser.addini("tier_budget", "seconds the default tier may take in all", default="300")
    parser.addini("tier_test_budget", "seconds one default-tier test's call may take",
                  default="60")


def pytest_configure(config):
    if config.getoption("full"):
        config.option.markexpr = ""
    default = config.option.markexpr == "not slow"
    if default and os.environ.get("JAX_DISABLE_MOST_OPTIMIZATIONS") is None:
        # The default tier compiles with XLA's backend optimisations off: a cold compile is most
        # of its time. The rounding is not the same: the default tier's small golden outputs hold
        # to 1e-12 under it, the full-size ones do not (measured: up to 5.8e-8 on RKPM's
        # Sod720), so ``--full`` (CI), and any other selection, runs the programs as they ship.
        # JAX_DISABLE_MOST_OPTIMIZATIONS=0 runs the default tier as shipped too.
        jax.config.update("jax_disable_most_optimizations", True)
    config._tier = {"default": default, "start": time.time(), "over": []}
    _CONFIG["config"] = config


def pytest_runtest_logreport(report):
    """A default-tier test's call over its budget (read from the reports, so that it works the
    same under pytest-xdist, where the tests run in workers)."""
    config = _CONFIG.get("config")
    if config is None or report.when != "call":
        return
    tier = config._tier
    limit = float(config.getini("tier_test_budget"))
    if tier["default"] and "slow" not in report.keywords and report.duration > limit:
        tier["over"].append((report.nodeid, report.duration))


_CONFIG: dict = {}


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    tier = config._tier
    if not tier["default"]:
        return
    total = time.time() - tier["start"]
    budget = float(config.getini("tier_budget"))
    lines = [f"{nodeid}: {took:.0f} s (budget {config.getini('tier_test_budget')} s per test)"
             for nodeid, took in tier["over"]]
    if total > budget and terminalreporter.stats.get("passed"):
        lines.append(f"the default tier took {total:.0f} s (budget {budget:.0f} s)")
    if lines:
        terminalreporter.section("default tier over its budget: mark the slow tests "
                                 "@pytest.mark.slow", red=True)
        for line in lines:
            terminalreporter.line(line, red=True)
        config._tier["failed"] = True


def pytest_sessionfinish(session, exitstatus):
    tier = getattr(session.config, "_tier", {})
    if tier.get("default") and exitstatus == 0:
        total = time.time() - tier["start"]
        if tier["over"] or total > float(session.config.getini("tier_budget")):
            session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs(request):
    """With ``--full``, after each test module, drop the programs this process keeps compiled
    (JAX's own caches and the package's, :class:`pecm_jax.cache.Compiled`), so that a worker
    does not hold every executable of the whole suite; later modules load theirs from the
    persistent compilation cache. The default tier keeps them: its modules share many small
    programs, and it is short."""
    yield
    if request.config.getoption("full"):
        release_compiled()
        gc.collect()


class Terminal(io.StringIO):
    """A text buffer that says it is a terminal (so that progress bars draw into it)."""

    def isatty(self):
        return True


def fake_terminal(monkeypatch) -> Terminal:
    """``sys.stderr`` replaced by a :class:`Terminal` for the rest of the test; returns the
    buffer. Call it in the test's body: pytest sets its own ``sys.stderr`` after the fixtures."""
    buf = Terminal()
    monkeypatch.setattr(sys, "stderr", buf)
    return buf


@functools.lru_cache(maxsize=None)
def _shared_run(name, method, dx, precision, items):
    setup = pecm_jax.build(pecm_jax.load_scene(name), method, dx=dx, precision=precision,
                           **dict(items))
    return pecm_jax.run(setup, progress=False, on_error="return")


def shared_run(name, method="pecm", *, dx=None, precision="f64", **build_kw):
    """The :class:`~pecm_jax.driver.Result` of a shipped scene built with these arguments and
    run to t_end, once per test process: tests that need the same run share it (read only)."""
    return _shared_run(name, method, dx, precision, tuple(sorted(build_kw.items())))


@pytest.fixture(scope="session")
def paper_scenes():
    return {n: pecm_jax.load_scene(n) for n in pecm_jax.list_scenes()}


def run_notebook(path, env: dict | None = None, timeout: int = 600):
    """Execute the notebook at ``path`` top to bottom (in its own directory, with ``env`` set
    for the kernel) and return the executed notebook (``nbformat`` node). The stored outputs
    (the notebooks are committed with them, ``notebooks/execute.py``) are cleared first, so only
    what this execution produced is there; :func:`notebook_values` reads the values a notebook
    records."""
    import nbformat  # part of the test extra: fail if missing
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs, c.execution_count = [], None
    old = {k: os.environ.get(k) for k in (env or {})}
    os.environ.update(env or {})
    try:
        NotebookClient(nb, timeout=timeout, kernel_name="python3",
                       resources={"metadata": {"path": str(Path(path).parent)}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb


def notebook_text(nb) -> str:
    """The text of all the outputs of an executed notebook."""
    return "\n".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", ()))


def notebook_values(nb) -> dict:
    """The values an executed notebook recorded with ``record`` of ``notebooks/nbvalues.py``
    (the ``application/x-pecm-values+json`` outputs), merged in cell order."""
    out = {}
    for c in nb.cells:
        for o in c.get("outputs", ()):
            data = o.get("data", {})
            if "application/x-pecm-values+json" in data:
                out.update(data["application/x-pecm-values+json"])
    return out
