"""The reproduction's animations: :func:`animate_case` draws one case from its runs' snapshots
(:class:`matplotlib.animation.FuncAnimation`), panels ρ, v, p, e, the methods overlaid, the exact
solution at each frame's time; :func:`animation_suffix` is the format :func:`~pecm_jax.paper.reproduce`
writes (MP4 where ffmpeg is on the PATH, else GIF). Labels, colours, markers and the log-scale
rule are those of :mod:`pecm_jax.plotting`.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
import numpy as np

from ..plotting import DISTRICT_COLORS, METHOD_MARKERS, log_scale
from ..plotting import PANEL_FIELDS as FIELDS
from ..scheme import eos
import equinox as eqx
import jax.numpy as jnp

__all__ = ["animate_case", "animation_suffix"]


def animation_suffix() -> str:
    """The animation format :func:`reproduce` writes: ``'.mp4'`` where ffmpeg is on the PATH,
    else ``'.gif'``."""
    return ".mp4" if shutil.which("ffmpeg") else ".gif"


def animate_case(case_runs, path, *, fps: int = 8, dpi: int = 60, max_frames: int = 40) -> Path:
    """An animation of one case from the runs' snapshots (:class:`matplotlib.animation.FuncAnimation`):
    panels ρ, v, p, e, the methods overlaid (PECM circles, RKPM crosses), the exact solution at
    each frame's time as a line. One frame per snapshot time of the runs, at most
    ``max_frames`` (evenly chosen), ``fps`` frames per second. A run that stopped keeps its last
    frame. Axis limits are fixed from the exact solution and the PECM run.

    The format follows ``path``'s suffix: ``.gif`` is written with Pillow, ``.mp4`` with ffmpeg
    (a ``ValueError`` where ffmpeg is not on the PATH)."""

    path = Path(path)
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"{path}: an animation is a .gif or an .mp4")
    if path.suffix == ".mp4" and not shutil.which("ffmpeg"):
        raise ValueError(f"{path}: an MP4 needs ffmpeg on the PATH; write a .gif instead")
    runs = [cr for cr in case_runs if cr.result is not None and cr.result.snapshots is not None]
    if not runs:
        raise ValueError("no snapshots: run with snapshot_every")
    frames_by_run = []
    for cr in runs:
        sn = cr.result.snapshots
        setup = cr.result.setup
        real = np.asarray(setup.clouds.real)
        dist = np.asarray(setup.clouds.district)[real]
        frs = []
        for i in range(len(sn["t"])):
            cl = eqx.tree_at(lambda c: (c.rho, c.e), setup.clouds,
                             (jnp.asarray(sn["rho"][i]), jnp.asarray(sn["e"][i])))
            p, _ = eos(cl, setup.model.mats)
            frs.append({"t": float(sn["t"][i]), "x": sn["x"][i][real], "rho": sn["rho"][i][real],
                        "v": sn["v"][i][real], "e": sn["e"][i][real], "p": np.asarray(p)[real],
                        "district": dist})
        frames_by_run.append(frs)
    t_all = sorted({fr["t"] for frs in frames_by_run for fr in frs})
    if len(t_all) > max_frames:
        t_all = [t_all[i] for i in np.linspace(0, len(t_all) - 1, max_frames).round().astype(int)]
    sol = runs[0].result.setup.scene.exact()
    x_lo = min(float(np.min(fr["x"])) for fr in frames_by_run[0])
    x_hi = max(float(np.max(fr["x"])) for fr in frames_by_run[0])
    xs = np.linspace(x_lo, x_hi, 800)
    t_end = max(t_all)
    ex_all = [{k: np.asarray(v, float) for k, v in sol.sample(xs, max(t, 1e-300)).items()}
              for t in np.linspace(0, t_end, 6)]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6))
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=0.92, wspace=0.28, hspace=0.3)
    axes = axes.ravel()
    limits, logs = {}, {}
    for key, _ in FIELDS:
        vals = np.concatenate([e[key] for e in ex_all] + [fr[key] for fr in frames_by_run[0]])
        vals = vals[np.isfinite(vals)]
        logs[key] = log_scale(np.concatenate([e[key] for e in ex_all]))
        if logs[key]:
            v = vals[vals > 0]
            limits[key] = (v.min() / 3, v.max() * 3)
        else:
            lo, hi = vals.min(), vals.max()
            pad = 0.08 * (hi - lo if hi > lo else max(abs(hi), 1.0))
            limits[key] = (lo - pad, hi + pad)

    def pick(frs, t):
        best = frs[0]
        for fr in frs:
            if fr["t"] <= t + 1e-15 * max(1.0, abs(t)):
                best = fr
        return best

    lines = {}
    for ax, (key, lab) in zip(axes, FIELDS):
        lines[(key, "exact")], = ax.plot([], [], "k-", lw=1.0, label="exact")
        for cr in runs:
            for d in (0, 1):
                lines[(key, cr.method, d)], = ax.plot(
                    [], [], METHOD_MARKERS.get(cr.method, "o"), ms=3, mfc="none", mew=0.8,
                    color=DISTRICT_COLORS[d],
                    label=f"{cr.method.upper()} {'left' if d == 0 else 'right'}")
        if logs[key]:
            ax.set_yscale("log")
        ax.set_ylim(*limits[key])
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylabel(lab)
        ax.set_xlabel("x [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, loc="best")
    title = fig.suptitle("", fontsize=10)

    def draw(k):
        t = t_all[k]
        ex = {kk: np.asarray(v, float) for kk, v in sol.sample(xs, max(t, 1e-300)).items()}
        for key, _ in FIELDS:
            lines[(key, "exact")].set_data(xs, ex[key])
            for cr, frs in zip(runs, frames_by_run):
                fr = pick(frs, t)
                for d in (0, 1):
                    sel = fr["district"] == d
                    lines[(key, cr.method, d)].set_data(fr["x"][sel], fr[key][sel])
        stopped = [f"{cr.method.upper()} stopped at t = {cr.result.t:.3g} s"
                   for cr, frs in zip(runs, frames_by_run) if not cr.result.ok and t > frs[-1]["t"]]
        title.set_text(f"{runs[0].case.name}: t = {t:.4g} s" +
                       (("   [" + "; ".join(stopped) + "]") if stopped else ""))
        return list(lines.values()) + [title]

    writer = FFMpegWriter(fps=fps) if path.suffix == ".mp4" else PillowWriter(fps=fps)
    # no blitting: saving draws every frame whole, and a blitted figure title is not drawn
    anim = FuncAnimation(fig, draw, frames=len(t_all), repeat=False)
    anim.save(path, writer=writer, dpi=dpi)
    plt.close(fig)
    return path
