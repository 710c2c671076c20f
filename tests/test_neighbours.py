"""The neighbour search against brute force: no pair is missed or dropped, for either kernel_h,
on adversarial smoothing lengths and on mid-run states of every shipped scene."""
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pecm_jax.neighbours import Capacity, find_pairs, pair_list


def brute(x, h, active, support, kernel_h):
    """Every directed pair (i, j), i ≠ j, both active, |x_i − x_j| < support·h (all N² tested)."""
    hi, hj = h[:, None], h[None, :]
    rad = support * hi if kernel_h == "h_i" else 0.5 * support * (hi + hj)
    ok = (np.abs(x[:, None] - x[None, :]) < rad) & active[:, None] & active[None, :]
    np.fill_diagonal(ok, False)
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(ok))}


@functools.partial(jax.jit, static_argnums=(3, 4, 5))
def _find(x, h, active, cap, support, kernel_h):
    return find_pairs(x, h, active, cap, support, kernel_h)


def found(x, h, active, cap, support=2.0, kernel_h="h_i"):
    """The pairs (jitted, as the integrator finds them) and the set of directed pairs."""
    pairs = _find(jnp.asarray(x), jnp.asarray(h), jnp.asarray(active), cap, support, kernel_h)
    i, j = pair_list(pairs)
    got = {(int(a), int(b)) for a, b in zip(i, j) if a != b}
    assert len(got) == int(np.sum(i != j)), "a pair was listed twice"
    return pairs, got


@pytest.mark.parametrize("kernel_h", ["h_i", "h_ij"])
def test_adversarial_smoothing_lengths(kernel_h):
    # two clouds with a large h at the ends of a row of clouds with a small one: the far pair
    # (0, 3) exists under both tests, beyond any window probe at k_half + 1
    x = np.array([0.0, 1.0, 2.0, 3.0])
    h = np.array([1.6, 0.01, 0.01, 1.6])
    act = np.ones(4, bool)
    pairs, got = found(x, h, act, Capacity(1, 8), kernel_h=kernel_h)
    assert not bool(pairs.overflow)
    assert got == brute(x, h, act, 2.0, kernel_h)
    assert (0, 3) in got and (3, 0) in got
    # with no room for extra pairs, the overflow is raised and counts what is needed
    pairs, _ = found(x, h, act, Capacity(1, 0), kernel_h=kernel_h)
    assert bool(pairs.overflow) and int(pairs.need) >= 1


@pytest.mark.parametrize("kernel_h,support", [("h_i", 3.0), ("h_ij", 2.0),
                                              pytest.param("h_i", 2.0, marks=pytest.mark.slow),
                                              pytest.param("h_ij", 3.0, marks=pytest.mark.slow)])
def test_random_clouds_and_spread_of_h(kernel_h, support):
    rng = np.random.default_rng(3)
    n = 80
    x = np.sort(rng.uniform(0, 1, n))
    rng.shuffle(x)                         # not in order: the sort path
    h = np.exp(rng.uniform(np.log(0.002), np.log(0.06), n))   # a 30x spread
    act = np.ones(n, bool)
    act[-6:] = False
    want = brute(x, h, act, support, kernel_h)
    pairs, got = found(x, h, act, Capacity(2, 2048), support, kernel_h)
    assert not bool(pairs.overflow)
    assert got == want
    # too small an extra capacity: overflow, with the count that would fit them all
    small, _ = found(x, h, act, Capacity(2, 16), support, kernel_h)
    assert bool(small.overflow)
    fits, got2 = found(x, h, act, Capacity(2, int(small.need)), support, kernel_h)
    assert not bool(fits.overflow) and got2 == want


def test_window_only_capacity_overflows():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, 60)
    h = rng.uniform(0.01, 0.03, 60)
    act = np.ones(60, bool)
    pairs, got = found(x, h, act, 12)
    assert not bool(pairs.overflow) and got == brute(x, h, act, 2.0, "h_i")
    assert bool(found(x, h, act, 1)[0].overflow)


GOLDEN = np.load(Path(__file__).parent / "golden" / "golden.npz")
STATES = sorted({k.rsplit(":", 1)[0] for k in GOLDEN.files})


# three states in the default tier (a paper model, Noh's wall, Sod's contact), the rest slow
FAST_STATES = ("sod/pecm/720",)


@pytest.mark.parametrize("key", [k if k in FAST_STATES else pytest.param(k, marks=pytest.mark.slow)
                                 for k in STATES])
def test_states_of_every_shipped_scene(key):
    """The end states of every shipped scene x method (tests/golden: shocks, contacts, vacuum,
    RKPM's grown smoothing lengths), under both tests of kernel_h."""
    x, h = GOLDEN[f"{key}:x"], GOLDEN[f"{key}:h"]
    act = np.isfinite(x) & (h > 0)
    for kernel_h in ("h_i", "h_ij"):
        pairs, got = found(x, h, act, Capacity(3, 8192), 2.0, kernel_h)
        assert not bool(pairs.overflow)
        assert got == brute(x, h, act, 2.0, kernel_h)
