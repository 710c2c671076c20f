import gc
import io
import os
import sys
import tempfile
from pathlib import Path

# A persistent compilation cache shared by the test process and the notebook kernels it starts
# (they inherit the environment): the notebooks compile many of the programs the tests already
# compiled. Set before jax is imported; an existing setting wins.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      str(Path(tempfile.gettempdir()) / "pecm-jax-test-compilation-cache"))

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pecm_jax  # noqa: E402,F401


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """After each test module, drop the programs this process keeps compiled (JAX's own caches
    and the package's, :class:`pecm_jax.cache.Compiled`), so that the suite's process does not
    hold every executable of every module; later modules load theirs from the persistent
    compilation cache."""
    yield
    from pecm_jax.cache import release_compiled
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


@pytest.fixture(scope="session")
def paper_scenes():
    return {n: pecm_jax.load_scene(n) for n in pecm_jax.list_scenes()}


def run_notebook(path, env: dict | None = None, timeout: int = 600) -> str:
    """Execute the notebook at ``path`` top to bottom (in its own directory, with ``env`` set
    for the kernel) and return the text of all its outputs. The stored outputs (the notebooks
    are committed with them, ``notebooks/execute.py``) are cleared first, so only what this
    execution prints is returned."""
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
    return "\n".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", ()))
