"""Figures in the paper's layout: ρ, v, p, e against x, clouds coloured by district, the exact
solution as a line beneath them.

The constants here are shared by every figure of the package (:func:`plot_results` and
:mod:`pecm_jax.paper`'s figures and animations): the field labels (:data:`FIELDS`, long, and
:data:`PANEL_FIELDS`, symbol and unit), :data:`FIELD_SYMBOL`, the district colours (left blue,
right red), the method markers (PECM circles, RKPM crosses) and the log-scale rule
(:func:`log_scale`: values spanning more than three decades).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from .exceptions import InputError
from .metrics import FIELDS as METRIC_FIELDS
from .order import observed_order

__all__ = ["plot_result", "plot_results", "plot_order", "FIELDS", "PANEL_FIELDS", "FIELD_SYMBOL", "FIELD_UNIT",
           "DISTRICT_COLORS", "METHOD_MARKERS", "LOG_RATIO", "log_scale"]

FIELD_SYMBOL = {"rho": "ρ", "v": "v", "p": "p", "e": "e"}
FIELD_UNIT = {"rho": "kg/m³", "v": "m/s", "p": "Pa", "e": "J/kg"}
# (key, axis label): long labels, and the paper's short ones (symbol [unit])
FIELDS = (("rho", "density [kg/m³]"), ("v", "velocity [m/s]"), ("p", "pressure [Pa]"),
          ("e", "specific internal energy [J/kg]"))
PANEL_FIELDS = tuple((k, f"{FIELD_SYMBOL[k]} [{FIELD_UNIT[k]}]") for k, _ in FIELDS)
DISTRICT_COLORS = ("tab:blue", "tab:red")
METHOD_MARKERS = {"pecm": "o", "rkpm": "x"}
LOG_RATIO = 1e3            # a panel is drawn on a log scale when max / min exceeds this


def log_scale(values, *, all_positive: bool = True) -> bool:
    """Whether a panel of ``values`` is drawn on a log scale: the finite values span more than
    :data:`LOG_RATIO` (max / min). ``all_positive``: every finite value must be positive (else
    ``False``); otherwise only the positive values count."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if all_positive:
        return v.size > 0 and bool(np.all(v > 0)) and v.max() / v.min() > LOG_RATIO
    v = v[v > 0]
    return v.size > 0 and v.max() / max(v.min(), 1e-300) > LOG_RATIO


def plot_results(results, path=None, title=None, exact=True, labels=None, n_exact=2000):
    """One four-panel figure for one or more :class:`~pecm_jax.driver.Result` of the same scene
    (e.g. PECM and RKPM overlaid). Returns the matplotlib figure (and saves it to ``path``)."""

    results = [r for r in results if r is not None]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    axes = axes.ravel()
    scene = results[0].setup.scene
    t = results[0].t
    sol = None
    if exact:
        try:
            sol = scene.exact()
        except InputError:  # no exact solution for this scene: draw the clouds only
            sol = None
    all_x = np.concatenate([r.fields()["x"] for r in results])
    lo, hi = all_x.min(), all_x.max()
    xs = np.linspace(lo, hi, n_exact)
    ex = None
    if sol is not None and t > 0:
        ex = {k: np.asarray(v) for k, v in sol.sample(xs, t).items()}
    for ax, (key, lab) in zip(axes, FIELDS):
        vals = []
        if ex is not None:
            ax.plot(xs, ex[key], "k-", lw=1.2, label="exact", zorder=1)
            vals.append(ex[key])
        for ri, r in enumerate(results):
            f = r.fields()
            meth = r.setup.model.opts.method
            name = labels[ri] if labels else meth.upper()
            if not r.ok:
                name += f" (stopped: step {r.status.get('step')}, last good state)"
            for d in (0, 1):
                sel = f["district"] == d
                ax.plot(f["x"][sel], f[key][sel], METHOD_MARKERS.get(meth, "o"), ms=3.5,
                        mfc="none" if ri else None, color=DISTRICT_COLORS[d], alpha=0.85,
                        label=f"{name} {'left' if d == 0 else 'right'}", zorder=2 + ri)
            vals.append(f[key])
        if key == "rho" and log_scale(np.concatenate(vals), all_positive=False):
            ax.set_yscale("log")
        ax.set_xlabel("x [m]")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(title or f"{scene.name}: t = {t:.4g} s")
    if path:
        fig.savefig(path, dpi=110)
    return fig


def plot_result(result, path=None, **kw):
    return plot_results([result], path, **kw)


def plot_order(dxs, runs: dict, path=None, metric: str = "L1", district: str = "all",
               title: str = ""):
    """Log–log figure of error against ΔX, one panel per field; ``runs`` maps a label (e.g. the
    method) to its list of error dicts (one per ΔX). Dashed lines: slopes 1 and 2."""
    dxs = np.asarray(dxs, dtype=float)
    fig, axes = plt.subplots(1, len(METRIC_FIELDS), figsize=(13, 3.6), constrained_layout=True)
    for ax, fld in zip(axes, METRIC_FIELDS):
        for (lab, errs), mk in zip(runs.items(), "osd^v"):
            e = np.asarray([er[fld][district][metric] for er in errs])
            q = observed_order(dxs, errs, metric)[fld][district]["order"]
            ax.loglog(dxs, e, mk + "-", label=f"{lab}: q = {q:.2f}")
        ref = np.asarray([er[fld][district][metric] for er in next(iter(runs.values()))])
        if np.all(np.isfinite(ref)) and np.all(ref > 0):
            for p, ls in ((1, ":"), (2, "--")):
                ax.loglog(dxs, ref[0] * (dxs / dxs[0]) ** p, "k" + ls, lw=0.8,
                          label=f"slope {p}")
        ax.set_xticks(dxs, [f"{d:.3g}" for d in dxs], minor=False)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.tick_params(axis="x", labelrotation=30, labelsize=7)
        ax.set_xlabel("ΔX [m]")
        ax.set_title(fld)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0].set_ylabel(f"{metric} ({district})")
    if title:
        fig.suptitle(title)
    if path:
        fig.savefig(path, dpi=100)
    return fig
