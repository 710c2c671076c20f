"""The persistent compilation cache, on by default for the Python API and the CLI.

XLA's compiled programs are kept on disk, so a second process that runs the same programs
(same shapes, options, capacities, precision and JAX version) loads them instead of compiling.

- Location: ``$PECM_JAX_CACHE_DIR`` if set, else the user cache directory
  (``$XDG_CACHE_HOME/pecm-jax/xla``, by default ``~/.cache/pecm-jax/xla``).
- ``PECM_JAX_CACHE_DIR=off`` (or ``0``, ``none``, empty) switches it off.
- A cache directory set for JAX itself (``JAX_COMPILATION_CACHE_DIR`` or
  ``jax.config.jax_compilation_cache_dir``) is left as it is.
- A directory that cannot be created or written gives a warning, and runs go on uncached.

Every program is cached, however short its compile (JAX's default skips those under 1 s).

Within a process, :class:`Compiled` keeps compiled programs by key (the driver's chunks, the
calibration's value_and_grad), the most recently used ones only.
"""

from __future__ import annotations

import collections
import os
import tempfile
import time
import warnings
from pathlib import Path

import jax

__all__ = ["enable_compilation_cache", "cache_dir", "Compiled", "release_compiled"]

_KEEPERS: list = []   # every Compiled of the process (release_compiled empties them)


class Compiled:
    """Compiled programs by key, kept for the process: the ``size`` most recently used (a long
    session of many shapes, such as the stress matrix or a test suite, does not keep every
    executable it ever compiled)."""

    def __init__(self, size: int = 64):
        self.size, self._d = int(size), collections.OrderedDict()
        _KEEPERS.append(self)

    def get(self, key, make):
        """``(program, seconds)``: the program kept for ``key``, or ``make()`` compiled now,
        and the seconds its compile took (0 when it was kept)."""
        if key in self._d:
            self._d.move_to_end(key)
            return self._d[key], 0.0
        t0 = time.perf_counter()
        exe = make()
        self._d[key] = exe
        while len(self._d) > self.size:
            self._d.popitem(last=False)
        return exe, time.perf_counter() - t0

    def __contains__(self, key):
        return key in self._d

    def __len__(self):
        return len(self._d)

    def clear(self):
        self._d.clear()


def release_compiled() -> None:
    """Drop every compiled program this process keeps in memory — the package's
    (:class:`Compiled`) and JAX's own caches — for a long session that moves on to other
    shapes. Programs compiled again later load from the persistent compilation cache."""
    for keeper in _KEEPERS:
        keeper.clear()
    jax.clear_caches()

_OFF = {"off", "0", "none", "false", ""}


def cache_dir() -> Path | None:
    """The directory the cache would use (None when switched off)."""
    env = os.environ.get("PECM_JAX_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in _OFF else Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pecm-jax" / "xla"


def enable_compilation_cache() -> Path | None:
    """Switch the persistent cache on (see the module docstring); returns its directory, or
    None when it is off, unwritable, or already set up by the user for JAX."""
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return None
    path = cache_dir()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as err:
        warnings.warn(f"pecm-jax: the compilation cache directory {str(path)!r} cannot be "
                      f"written ({err.strerror or err}); running without a persistent cache. "
                      "Set PECM_JAX_CACHE_DIR to a writable directory, or to 'off'.",
                      RuntimeWarning, stacklevel=3)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
