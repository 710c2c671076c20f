"""The persistent compilation cache: where it is, its bound (least recently used entries
evicted), the same settings whoever chose its directory, a warning (and no cache) where it
cannot be written, and ``pecm-jax cache`` to see and clear it."""
import errno
import os
import tempfile
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

import pecm_jax as pj
from pecm_jax import cache
from pecm_jax.cli import main


@pytest.fixture
def restore_cache():
    """Whatever a test does to the process's cache, the suite's own is back afterwards."""
    yield
    cache.enable_compilation_cache()


def _compile_some(k0, n):
    for k in range(k0, k0 + n):
        jax.jit(lambda x, k=k: jnp.sin(x) * k + jnp.cos(x) ** k)(jnp.ones(7)).block_until_ready()


def test_the_cache_is_bounded_least_recently_used_out(tmp_path, restore_cache):
    where = cache.enable_compilation_cache(tmp_path, max_size=9000)
    assert where == tmp_path and jax.config.jax_compilation_cache_max_size == 9000
    _compile_some(100, 8)
    info = pj.compilation_cache_info(tmp_path)
    entries = sorted(tmp_path.glob("*-cache"))
    assert 1 <= info["entries"] < 8                       # some were evicted
    assert sum(p.stat().st_size for p in entries) <= 9000
    assert info["enabled"] and info["dir"] == tmp_path


def test_the_settings_are_the_same_whichever_variable_set_the_directory(tmp_path, monkeypatch,
                                                                        restore_cache):
    """JAX's own variable (or config) sets the directory when pecm-jax's is not set; the
    minimum compile time and entry size are pecm-jax's either way (JAX's default would skip
    compiles under 1 s)."""
    monkeypatch.delenv("PECM_JAX_CACHE_DIR", raising=False)
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jaxs"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    where = cache.enable_compilation_cache()
    assert where == tmp_path / "jaxs"
    assert jax.config.jax_compilation_cache_dir == str(tmp_path / "jaxs")
    assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.0
    assert jax.config.jax_persistent_cache_min_entry_size_bytes == 0
    monkeypatch.setenv("PECM_JAX_CACHE_DIR", str(tmp_path / "ours"))
    assert cache.cache_dir() == tmp_path / "ours"                 # pecm-jax's wins
    monkeypatch.setenv("PECM_JAX_CACHE_DIR", "off")
    assert cache.cache_dir() is None and cache.enable_compilation_cache() is None
    monkeypatch.delenv("PECM_JAX_CACHE_DIR")
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
    jax.config.update("jax_compilation_cache_dir", None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "pecm-jax" / "xla"    # the user's own


def test_an_unwritable_or_full_directory_warns_and_runs_go_on_uncached(tmp_path, monkeypatch,
                                                                      restore_cache):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.warns(RuntimeWarning, match="cannot be written.*without a persistent cache"):
        assert cache.enable_compilation_cache(blocker / "sub") is None
    real = tempfile.NamedTemporaryFile

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(tempfile, "NamedTemporaryFile", full)
    with pytest.warns(RuntimeWarning, match="No space left on device"):
        assert cache.enable_compilation_cache(tmp_path / "full") is None
    monkeypatch.setattr(tempfile, "NamedTemporaryFile", real)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                            # the run itself: no warning
        s = pj.build(pj.load_scene("model2"), "pecm", dx=8e-3)
        assert pj.run(s, progress=False).ok


def test_entries_written_without_a_bound_get_access_times(tmp_path, restore_cache):
    """Entries an unbounded cache wrote (no ``-atime`` beside them) are given one, so that the
    bound can evict them (JAX's eviction reads every entry's access time)."""
    (tmp_path / "jit_f-abc-cache").write_bytes(b"x" * 100)
    cache.enable_compilation_cache(tmp_path)
    assert (tmp_path / "jit_f-abc-atime").stat().st_size == 8


def test_the_cache_command_shows_and_clears_it(tmp_path, monkeypatch, capsys, restore_cache):
    monkeypatch.setenv("PECM_JAX_CACHE_DIR", str(tmp_path))
    cache.enable_compilation_cache()
    _compile_some(200, 2)
    assert main(["cache"]) == 0
    out = capsys.readouterr().out
    assert f"location: {tmp_path}" in out and "programs: 2" in out and "MB" in out
    assert main(["cache", "--clear"]) == 0
    out = capsys.readouterr().out
    assert "cleared 2 compiled programs" in out and "programs: 0" in out
    assert not list(Path(tmp_path).glob("*-cache"))
    monkeypatch.setenv("PECM_JAX_CACHE_DIR", "off")
    assert main(["cache"]) == 0 and "switched off" in capsys.readouterr().out
