"""Compiled programs: the persistent compilation cache on disk, and the programs a process keeps.

The persistent cache
--------------------
XLA's compiled programs can be kept on disk, so that a second process running the same programs
(same shapes, options, capacities, precision and JAX version) loads them instead of compiling.
Importing :mod:`pecm_jax` does not switch it on; :func:`enable_compilation_cache` does (the
``pecm-jax`` command line calls it), and ``pecm-jax cache`` shows and clears it.

- Location, first that applies: the ``path`` argument; ``$PECM_JAX_CACHE_DIR``; a directory
  already set for JAX itself (``$JAX_COMPILATION_CACHE_DIR`` or
  ``jax.config.jax_compilation_cache_dir``); else the user's own cache directory,
  ``$XDG_CACHE_HOME/pecm-jax/xla`` (by default ``~/.cache/pecm-jax/xla``).
- ``PECM_JAX_CACHE_DIR=off`` (or ``0``, ``none``, ``false``, empty) switches it off.
- Bounded: JAX's own least-recently-used eviction (``jax_compilation_cache_max_size``) keeps
  it under ``max_size`` bytes, by default :data:`DEFAULT_MAX_SIZE` or
  ``$PECM_JAX_CACHE_MAX_MB`` megabytes.
- Every program is cached, however short its compile (JAX's default skips those under 1 s),
  whichever of the above set the directory: ``min_compile_time`` (default 0 s) and the
  minimum entry size (0) are set every time.
- A directory that cannot be created or written (or a full disk) gives a warning, and runs go
  on uncached.

The programs of a process
-------------------------
:class:`Compiled` keeps compiled programs by key (the driver's chunks, calibration's
programs), the most recently used ones only; :func:`release_compiled` drops them all.
"""

from __future__ import annotations

import collections
import os
import tempfile
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
from jax.experimental.compilation_cache import compilation_cache as _jax_cache
from jax.sharding import NamedSharding

__all__ = ["enable_compilation_cache", "cache_dir", "compilation_cache_info",
           "clear_compilation_cache", "Compiled", "signature", "release_compiled",
           "DEFAULT_MAX_SIZE"]

#: the default bound of the persistent cache (bytes)
DEFAULT_MAX_SIZE = 2 << 30
_OFF = {"off", "0", "none", "false", ""}
_KEEPERS: list = []   # every Compiled of the process (release_compiled empties them)


class Compiled:
    """Compiled programs by key, kept for the process: the ``size`` most recently used (a long
    session of many shapes, such as the stress matrix or a test suite, does not keep every
    executable it ever compiled). ``misses`` counts the programs compiled (a key not kept)."""

    def __init__(self, size: int = 64):
        self.size, self._d = int(size), collections.OrderedDict()
        self.misses = 0
        _KEEPERS.append(self)

    def get(self, key, make):
        """``(program, seconds)``: the program kept for ``key``, or ``make()`` compiled now,
        and the seconds its compile took (0 when it was kept)."""
        if key in self._d:
            self._d.move_to_end(key)
            return self._d[key], 0.0
        t0 = time.perf_counter()
        exe = make()
        self.misses += 1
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


def signature(tree, *extra) -> tuple:
    """The key of a program compiled for the inputs ``tree``: its tree structure (which holds
    every static field of its modules: a :class:`~pecm_jax.integrate.Model`'s options,
    scheme, capacity, loops, checks) and each leaf's shape, dtype, weak type and, for an array
    split over devices, its sharding; then ``extra`` (the program's static arguments and the
    values it bakes in). Two inputs with the same signature run the same program."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    shard = lambda a: a.sharding if isinstance(getattr(a, "sharding", None), NamedSharding) else None
    return (treedef, tuple((jnp.shape(a), jnp.result_type(a).name, getattr(a, "weak_type", False),
                            shard(a)) for a in leaves)) + extra


def release_compiled() -> None:
    """Drop every compiled program this process keeps in memory — the package's
    (:class:`Compiled`) and JAX's own caches — for a long session that moves on to other
    shapes. Programs compiled again later load from the persistent compilation cache."""
    for keeper in _KEEPERS:
        keeper.clear()
    jax.clear_caches()


def cache_dir(path=None) -> Path | None:
    """The directory the persistent cache uses or would use (module docstring); None when it
    is switched off."""
    if path is not None:
        return Path(path).expanduser()
    env = os.environ.get("PECM_JAX_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in _OFF else Path(env).expanduser()
    jax_dir = os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir
    if jax_dir:
        return Path(jax_dir).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pecm-jax" / "xla"


def _max_size(max_size) -> int:
    if max_size is None:
        mb = os.environ.get("PECM_JAX_CACHE_MAX_MB")
        if mb is None or not mb.strip():
            return DEFAULT_MAX_SIZE
        try:
            max_size = int(float(mb) * (1 << 20))
        except ValueError:
            raise ValueError(f"PECM_JAX_CACHE_MAX_MB must be a number of megabytes, got "
                             f"{mb!r}") from None
    max_size = int(max_size)
    if max_size < 1:
        raise ValueError(f"the compilation cache's max_size must be >= 1 byte, got {max_size}")
    return max_size


def enable_compilation_cache(path=None, *, max_size: int | None = None,
                             min_compile_time: float = 0.0) -> Path | None:
    """Switch the persistent compilation cache on (module docstring) and return its directory,
    or None when it is switched off or cannot be written (then a warning says why, and runs go
    on uncached). ``max_size``: its bound in bytes (least recently used entries are evicted
    beyond it); ``min_compile_time``: the shortest compile (s) whose program is kept."""
    where = cache_dir(path)
    if where is None:
        return None
    size = _max_size(max_size)
    try:
        where.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=where, prefix=".write-test-") as fh:
            fh.write(b"\0" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as err:
        warnings.warn(f"pecm-jax: the compilation cache directory {str(where)!r} cannot be "
                      f"written ({err.strerror or err}); running without a persistent cache. "
                      "Set PECM_JAX_CACHE_DIR to a writable directory, or to 'off'.",
                      RuntimeWarning, stacklevel=2)
        return None
    _add_access_times(where)
    if jax.config.jax_compilation_cache_dir != str(where):
        # JAX opens its cache once, at the first compile that consults it: another directory
        # takes effect only after a reset
        _jax_cache.reset_cache()
    jax.config.update("jax_compilation_cache_dir", str(where))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_time))
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    jax.config.update("jax_compilation_cache_max_size", size)
    return where


def _add_access_times(where: Path) -> None:
    """Give every entry written without a size bound (no ``-atime`` file beside it: by an
    older pecm-jax, or by JAX without ``jax_compilation_cache_max_size``) the access time JAX's
    eviction reads (its modification time), so that the bounded cache can evict it."""
    for entry in _entries(where):
        atime = entry.with_name(entry.name[:-len("-cache")] + "-atime")
        if not atime.exists():
            try:
                atime.write_bytes(int(entry.stat().st_mtime_ns).to_bytes(8, "little"))
            except OSError:
                return


def _entries(where: Path):
    return [p for p in where.iterdir() if p.is_file() and p.name.endswith("-cache")]


def compilation_cache_info(path=None) -> dict:
    """Where the persistent cache is and how big: ``dir`` (None when off), ``exists``,
    ``entries`` (compiled programs), ``bytes`` (all its files), ``max_size`` (the bound
    :func:`enable_compilation_cache` sets) and ``enabled`` (whether this process writes to it
    now)."""
    where = cache_dir(path)
    info = {"dir": where, "exists": bool(where and where.is_dir()), "entries": 0, "bytes": 0,
            "max_size": _max_size(None),
            "enabled": bool(where and jax.config.jax_compilation_cache_dir
                            and Path(jax.config.jax_compilation_cache_dir) == where)}
    if info["exists"]:
        files = [p for p in where.rglob("*") if p.is_file()]
        info["entries"] = len(_entries(where))
        info["bytes"] = sum(p.stat().st_size for p in files)
    return info


def clear_compilation_cache(path=None) -> int:
    """Delete the persistent cache's compiled programs (its ``*-cache`` and ``*-atime`` files;
    nothing else in the directory); returns the number of programs deleted."""
    where = cache_dir(path)
    if where is None or not where.is_dir():
        return 0
    n = 0
    for p in list(where.iterdir()):
        if p.is_file() and (p.name.endswith("-cache") or p.name.endswith("-atime")):
            n += p.name.endswith("-cache")
            p.unlink()
    return n
