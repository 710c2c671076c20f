"""Resolution sweeps and the observed order of accuracy.

Order of accuracy: :func:`observed_order` fits log(error) = q log(ΔX) + c by least squares per
field and district and gives q with its standard error; :func:`plot_order` draws the log–log
figure. ``pecm-jax order SCENE --dx 2e-3 1e-3 5e-4 2.5e-4`` does both (``docs/order.md``).
"""

from __future__ import annotations

import math
from typing import Sequence

import jax
import numpy as np

from .exceptions import InputError
from .driver import Result
from .metrics import errors
from .tables import markdown
from .scene import Scene, build, load_scene
from .smooth import SimpleWave, get_smooth, is_smooth

__all__ = ["resolution_setups", "exact_of", "member_errors", "observed_order", "order_table",
]


def resolution_setups(scene, method: str, dxs: Sequence[float], **build_kw):
    """One :class:`~pecm_jax.scene.Setup` per ΔX of ``scene`` (a shipped scene name, a
    :class:`~pecm_jax.scene.Scene`, or a smooth scene of :mod:`pecm_jax.smooth`)."""
    if isinstance(scene, str):
        scene = get_smooth(scene) if is_smooth(scene) else load_scene(scene)
    dxs = [float(d) for d in dxs]
    if not dxs or any(not (d > 0 and math.isfinite(d)) for d in dxs):
        raise InputError(f"dx values must be finite and > 0, got {dxs}")
    if isinstance(scene, SimpleWave):
        return [scene.build(method, dx=d, **build_kw) for d in dxs]
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a name, a Scene or a SimpleWave, got {type(scene).__name__}")
    return [build(scene, method, dx=d, **build_kw) for d in dxs]


def exact_of(setup):
    """The exact solution of a setup's scene: an object with ``.sample(x, t)``."""
    return setup.smooth if setup.smooth is not None else setup.scene.exact()


def member_errors(result: Result, exact=None) -> dict:
    """:func:`pecm_jax.metrics.errors` of one result against ``exact`` (default: its scene's exact
    solution), over the real clouds (no ghosts, no padding). A stopped run is measured at its
    last good state and time."""
    exact = exact if exact is not None else exact_of(result.setup)
    f = result.fields()
    t = result.t
    if not t > 0:
        raise InputError("member_errors: the run did not advance (t = 0)")
    ex = {k: np.asarray(v) for k, v in exact.sample(f["x"], t).items()}
    err = errors(f["x"], f["rho"], f["v"], f["p"], f["e"], f["m"] / f["rho"], f["district"],
                 np.ones_like(f["x"], bool), ex)
    return jax.tree_util.tree_map(float, err)


def observed_order(dxs, errs, metric: str = "L1") -> dict:
    """Least-squares slope of log(error) against log(ΔX) per field and district.

    ``errs[k]`` is an :func:`pecm_jax.metrics.errors` dict of the run at ``dxs[k]``. Returns
    ``{field: {district: {'order', 'stderr', 'intercept', 'n'}}}``: ``order`` the slope q of
    log e = q log ΔX + c, ``stderr`` its standard error (√(SSR/(n−2)/Σ(log ΔX − mean)²), NaN for
    two points). Non-positive or non-finite errors are left out (n counts the points used)."""
    dxs = np.asarray(dxs, dtype=float)
    if len(errs) != len(dxs):
        raise InputError(f"observed_order: {len(dxs)} dx values but {len(errs)} error sets")
    if len(dxs) < 2 or np.unique(dxs).size < 2:
        raise InputError("observed_order: need at least two different dx values")
    out = {}
    for fld in errs[0]:
        out[fld] = {}
        for dk in errs[0][fld]:
            e = np.asarray([float(er[fld][dk][metric]) for er in errs])
            ok = np.isfinite(e) & (e > 0)
            X, Y = np.log(dxs[ok]), np.log(e[ok])
            n = int(ok.sum())
            if n < 2 or np.unique(X).size < 2:
                out[fld][dk] = {"order": math.nan, "stderr": math.nan, "intercept": math.nan,
                                "n": n}
                continue
            q, c = np.polyfit(X, Y, 1)
            if n > 2:
                ssr = float(np.sum((Y - (q * X + c)) ** 2))
                se = math.sqrt(ssr / (n - 2) / float(np.sum((X - X.mean()) ** 2)))
            else:
                se = math.nan
            out[fld][dk] = {"order": float(q), "stderr": se, "intercept": float(c), "n": n}
    return out


def order_table(fits: dict, title: str = "") -> str:
    """Markdown table of :func:`observed_order` results (one row per field)."""
    dks = list(next(iter(fits.values())))
    cell = lambda r: f"{r['order']:.2f}" + (
        f" ± {r['stderr']:.2f}" if math.isfinite(r["stderr"]) else "")
    rows = [[fld] + [cell(per[dk]) for dk in dks] for fld, per in fits.items()]
    head = f"**{title}**\n\n" if title else ""
    return head + markdown(rows, ["field", *dks], "l" + "r" * len(dks))
