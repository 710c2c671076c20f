"""The reproduction's figures: :func:`plot_case`, one figure per case in the paper's layout —
rows ρ, v, p, e against x, one column per method, the exact solution as a black line, clouds
coloured by district (left blue, right red), PECM circles and RKPM crosses, a log scale on a
panel whose exact values span more than three decades (clouds at or below zero there drawn as
triangles at a floor below the exact minimum). Labels, colours, markers and the log-scale rule
are those of :mod:`pecm_jax.plotting`.
"""

from __future__ import annotations

import textwrap

import matplotlib.pyplot as plt
import numpy as np

from ..plotting import DISTRICT_COLORS, METHOD_MARKERS, log_scale
from ..status import describe
from ..plotting import PANEL_FIELDS as FIELDS

__all__ = ["plot_case"]


def _panel(ax, key, f, xs, ex, method, log, ms=3.0):
    if ex is not None:
        ax.plot(xs, ex[key], "k-", lw=1.0, zorder=1, label="exact")
    y = np.asarray(f[key], float)
    below = np.zeros_like(y, bool)
    if log:
        floor = 0.3 * np.nanmin(ex[key][np.isfinite(ex[key])]) if ex is not None else None
        below = ~(y > 0)
        if floor is not None and below.any():
            y = np.where(below, floor, y)
    for d in (0, 1):
        sel = (f["district"] == d) & ~below
        ax.plot(f["x"][sel], y[sel], METHOD_MARKERS.get(method, "o"), ms=ms, mfc="none",
                mew=0.8, color=DISTRICT_COLORS[d], zorder=2,
                label="left district" if d == 0 else "right district")
        selb = (f["district"] == d) & below
        if selb.any():
            ax.plot(f["x"][selb], y[selb], "v", ms=ms + 1, color=DISTRICT_COLORS[d], zorder=3,
                    label=f"{int(selb.sum())} clouds ≤ 0 (drawn at floor)")
    if log:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)


def plot_case(case_runs, path=None, *, dpi: int = 80, n_exact: int = 1500, title: str | None = None):
    """One figure for one case: rows ρ, v, p, e; one column per method (e.g. PECM | RKPM). The
    exact solution is the black line; clouds are coloured by district. A run that stopped is
    drawn in its last good state and its column title says so. Returns the figure."""

    runs = [cr for cr in case_runs if cr.result is not None]
    ncol = max(1, len(runs))
    fig, axes = plt.subplots(4, ncol, figsize=(4.6 * ncol + 0.6, 9.0), squeeze=False,
                             constrained_layout=True)
    case = case_runs[0].case
    for ci, cr in enumerate(runs):
        res = cr.result
        f = res.fields()
        sol = res.setup.scene.exact()
        lo, hi = float(np.min(f["x"])), float(np.max(f["x"]))
        xs = np.linspace(lo, hi, n_exact)
        ex = {k: np.asarray(v, float) for k, v in sol.sample(xs, res.t).items()} if res.t > 0 else None
        if ex is None:
            ex0 = {k: np.asarray(v, float) for k, v in sol.sample(xs, 1e-300).items()}
        for ri, (key, lab) in enumerate(FIELDS):
            ax = axes[ri, ci]
            exk = ex if ex is not None else ex0
            _panel(ax, key, f, xs, ex, cr.method, log_scale(exk[key]))
            if ci == 0:
                ax.set_ylabel(lab)
            if ri == 3:
                ax.set_xlabel("x [m]")
        head = f"{cr.method.upper()}  t = {res.t:.4g} s, {res.steps} steps"
        color = "black"
        if not res.ok:
            st = res.status
            head = (f"{cr.method.upper()}: " + textwrap.fill(describe(st, digits=3, method=False), 60)
                    + f"\nshown: last good state, t = {res.t:.3g} s")
            color = "darkred"
        axes[0, ci].set_title(head, fontsize=8.5, color=color)
    for cr in case_runs:
        if cr.result is None:
            fig.text(0.5, 0.01, f"{cr.method.upper()}: {cr.status_text}", ha="center", color="darkred")
    if runs:
        axes[0, 0].legend(fontsize=7, loc="best")
    sc = runs[0].setup.scene if runs else None
    fig.suptitle((title or case.title or case.name) +
                 (f"  (ΔX = {1e3 * sc.dx:.3g} mm)" if sc is not None else ""), fontsize=11)
    if path:
        fig.savefig(path, dpi=dpi)
    return fig
