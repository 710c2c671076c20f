"""Error metrics of a solver result against the exact Riemann solution, at the clouds.

For each field f in ('rho', 'v', 'p', 'e') and each district d (and 'all' clouds):

- ``L1``        = Σ_i b_i |f_i − f_exact,i|                 (b = m/ρ, the cloud length)
- ``Linf``      = max_i |f_i − f_exact,i|
- ``L1_norm``   = L1 / (L_d · max_i |f_exact,i|)
- ``Linf_norm`` = Linf / max_i |f_exact,i|

over the clouds i that are ``valid`` (not ghost / padding), in the district, and where the exact
value is finite. L_d is Σ b over the district's valid clouds, or ``district_length[d]`` if given
('all': the sum over districts). Conventions:

- Keys are strings: ``err[field]['d0']``, ``err[field]['d1']``, …, ``err[field]['all']`` (a JAX
  pytree cannot mix int and str dict keys).
- Vacuum: the exact solution has v = e = NaN there (ρ = p = 0). Points where the exact value of a
  field is not finite are left out of that field's sums and maxima (so ρ and p of a cloud inside
  the exact vacuum still count, with exact value 0; its v and e do not).
- A NaN / inf in the *solver* field of a counted cloud is not masked: it propagates, so a blow-up
  shows as a non-finite error.
- Zero normalisers (max|exact| = 0, e.g. v in Model 1's star region alone; L_d = 0) fall back to
  1, i.e. the normalised value equals the unnormalised one.
- A district with no valid clouds has no error: called on concrete arrays, :func:`errors` raises
  an :class:`~pecm_jax.exceptions.InputError` naming it; traced (inside jit), its entries are NaN.
  Never 0.
- Masked slots use the double-``where`` pattern (values replaced before arithmetic), so padding
  holding NaN or garbage gives neither NaN values nor NaN gradients.

Everything is ``jax.numpy`` without Python control flow on traced values: jittable and
differentiable (returns a pytree of scalar arrays).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .exceptions import InputError
from .tables import markdown

__all__ = ["FIELDS", "errors", "errors_against", "format_table"]

FIELDS = ("rho", "v", "p", "e")
_METRICS = ("L1", "Linf", "L1_norm", "Linf_norm")


def _district_key(d: int) -> str:
    return f"d{d}"


def errors(x, rho, v, p, e, b, district, valid, exact_fields, *, n_districts: int = 2,
           district_length=None) -> dict:
    """Error norms per field and district (see the module docstring).

    All arrays have shape (N,). ``x`` is accepted for symmetry with :func:`errors_against` and is
    not used. ``exact_fields`` maps 'rho', 'v', 'p', 'e' to exact values at the same clouds.
    ``district_length``: optional sequence of n_districts lengths L_d.
    Returns ``{field: {'d0': {...}, …, 'all': {'L1', 'Linf', 'L1_norm', 'Linf_norm'}}}``.
    """
    del x
    fields = {"rho": rho, "v": v, "p": p, "e": e}
    valid = jnp.asarray(valid, dtype=bool)
    district = jnp.asarray(district)
    b = jnp.asarray(b)
    b_safe = jnp.where(valid, b, jnp.zeros_like(b))

    masks = {_district_key(d): valid & (district == d) for d in range(n_districts)}
    masks["all"] = valid
    counts = {k: jnp.sum(m) for k, m in masks.items()}
    if not any(isinstance(a, jax.core.Tracer) for a in counts.values()):
        empty = [k for k, n in counts.items() if int(n) == 0]
        if empty:
            raise InputError(f"errors: district(s) {', '.join(empty)} have no valid clouds; "
                             "their error is undefined")
    if district_length is None:
        lengths = {k: jnp.sum(jnp.where(m, b_safe, 0.0)) for k, m in masks.items()}
    else:
        dl = [jnp.asarray(L, dtype=b_safe.dtype) for L in district_length]
        if len(dl) != n_districts:
            raise InputError(f"district_length needs {n_districts} entries, got {len(dl)}")
        lengths = {_district_key(d): dl[d] for d in range(n_districts)}
        lengths["all"] = sum(dl[1:], dl[0])

    out = {}
    for name in FIELDS:
        f = jnp.asarray(fields[name])
        fx = jnp.asarray(exact_fields[name], dtype=f.dtype)
        fin = jnp.isfinite(fx)
        fx_safe = jnp.where(fin, fx, jnp.zeros_like(fx))
        res = {}
        for key, m in masks.items():
            ok = m & fin
            f_safe = jnp.where(ok, f, fx_safe)            # masked slots: zero difference
            diff = jnp.where(ok, f_safe - fx_safe, 0.0)
            ad = jnp.abs(diff)
            L1 = jnp.sum(jnp.where(ok, b_safe * ad, 0.0))
            Linf = jnp.max(jnp.where(ok, ad, 0.0), initial=0.0)
            scale = jnp.max(jnp.where(ok, jnp.abs(fx_safe), 0.0), initial=0.0)
            scale = jnp.where(scale > 0.0, scale, 1.0)
            L = lengths[key]
            L = jnp.where(L > 0.0, L, 1.0)
            vals = {"L1": L1, "Linf": Linf, "L1_norm": L1 / (L * scale),
                    "Linf_norm": Linf / scale}
            some = counts[key] > 0          # an empty district: NaN, never 0 (docstring)
            res[key] = {k: jnp.where(some, v, jnp.nan) for k, v in vals.items()}
        out[name] = res
    return out


def errors_against(solution, t, x, rho, v, p, e, b, district, valid, **kw) -> dict:
    """Sample ``solution`` (a :class:`pecm_jax.exact.RiemannSolution`) at (x, t), then call
    :func:`errors` with ``**kw``. Positions of invalid slots (which may hold NaN) are replaced by
    the solution's x0 before sampling; they are masked anyway. Jittable (t may be traced)."""
    x = jnp.asarray(x)
    x_safe = jnp.where(jnp.asarray(valid, dtype=bool), x, jnp.asarray(solution.x0, x.dtype))
    ex = solution.sample(x_safe, t)
    return errors(x, rho, v, p, e, b, district, valid, ex, **kw)


def format_table(err: dict) -> str:
    """Markdown table of an :func:`errors` result (one row per field and district)."""
    return markdown(([name, key] + [f"{float(np.asarray(m[k])):.4e}" for k in _METRICS]
                     for name, per in err.items() for key, m in per.items()),
                    ["field", "district", "L1", "Linf", "L1_norm", "Linf_norm"], "llrrrr")
