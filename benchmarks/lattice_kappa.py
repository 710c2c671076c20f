"""κ = −Σ_j b_j r_ij ∇_iW^X_ij, the corrected (frozen) gradient of f = x on a uniform lattice, as
a function of h0/ΔX (docs/order.md, cause 1). Prints a Markdown table.

    python benchmarks/lattice_kappa.py [--h0 1.2 1.5 2.0 2.5 3.0] [--kernel cubic_spline]

One interior cloud of an infinite uniform lattice (ΔX = 1, b_j = 1, equal masses and h, so the
RKPM and PECM weights agree), its neighbours at r_ij = ±1, ±2, …; the correction coefficients and
κ are the scheme's own (:func:`pecm_jax.scheme.correction_coefficients` and
:func:`pecm_jax.scheme.gradient_renormalisation`, which divides them by κ), for n_c = 0 and 1.
κ = 1 means the gradient of a linear field is exact; otherwise every gradient is κ times the
true one.
"""

from __future__ import annotations

import argparse

import jax.numpy as jnp

import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
from pecm_jax.kernels import KERNELS, get_kernel
from pecm_jax.scheme import (PairGeometry, correction_coefficients, gradient_renormalisation,
                             moments, renormalisation_moments)


def kappa(h0: float, n_c: int, kernel: str = "cubic_spline") -> float:
    """κ of an interior cloud on a unit lattice with h = h0 (in units of ΔX)."""
    k = get_kernel(kernel)
    n = int(k.support * h0) + 2
    r = jnp.arange(-n, n + 1, dtype=jnp.float64)
    r = r[r != 0]                                   # r_ij = x_i − x_j, j ≠ i
    geo = PairGeometry(mask=jnp.ones_like(r, dtype=bool), r=r, w=k.w(r, h0), dw=k.dw(r, h0))
    weight = jnp.ones_like(r)
    # the cloud itself: W(0) in the moments, r = 0 in the gradient sums
    mom = tuple(jnp.sum(m) for m in moments(weight, geo, n_c))
    mom = (mom[0] + k.w(jnp.zeros(()), h0),) + mom[1:]
    srm = tuple(jnp.sum(s) for s in renormalisation_moments(weight, geo, n_c))
    a0, a1 = correction_coefficients(mom, n_c)
    b0, _ = gradient_renormalisation((a0, a1), mom, srm, n_c)
    return float(a0 / b0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--h0", type=float, nargs="+", default=[1.2, 1.5, 2.0, 2.5, 3.0],
                    help="h0/ΔX values")
    ap.add_argument("--kernel", default="cubic_spline", choices=sorted(KERNELS))
    a = ap.parse_args(argv)
    print(f"**κ on a uniform lattice, {a.kernel}**\n")
    print("| h0/ΔX | κ (n_c = 0) | κ (n_c = 1) |\n|---:|---:|---:|")
    for h0 in a.h0:
        print(f"| {h0:g} | {kappa(h0, 0, a.kernel):.5g} | {kappa(h0, 1, a.kernel):.5g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
