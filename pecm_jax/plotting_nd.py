"""Figures of d-dimensional runs: the field as a coloured scatter with a colour bar, every cloud's
radial (or normal) profile against the exact curve, and an animation of the snapshots.

Not imported by ``import pecm_jax`` (it loads matplotlib).
"""

from __future__ import annotations


import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation

from .verify_nd import tube
from .exact.noh import noh
from .exact.sedov import sedov

__all__ = ["field_figure", "animate"]


def _exact_profile(scene, t, r):
    if scene.exact is None:
        return None
    kind, args = scene.exact[0], dict(scene.exact[1])
    if kind == "noh":
        return noh(r, t, args.get("geometry", scene.dim), gamma=args.get("gamma", 5 / 3),
                   u0=args.get("u0", 1.0))["rho"]
    if kind == "sedov":
        return sedov(args.get("geometry", scene.dim), args.get("gamma", 1.4),
                     args.get("rho0", 1.0), args.get("energy", 1.0)).sample(r, t)["rho"]
    return None


def field_figure(scene, x, rho, p, t, path, title=""):
    """Three panels: ρ as a coloured scatter of the clouds (a slice |z| < ΔX in 3D), ρ of every
    cloud against its distance from the centre with the exact curve, and p as a scatter.
    Written to ``path`` (PNG)."""
    x, rho, p = np.asarray(x), np.asarray(rho), np.asarray(p)
    c = scene.centre
    keep = np.ones(x.shape[0], bool) if x.shape[1] == 2 else np.abs(x[:, 2] - c[2]) < scene.dx
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    size = max(0.5, 4e4 / max(int(keep.sum()), 1) * 0.05)
    for ax, q, name in ((axes[0], rho, "ρ"), (axes[2], p, "p")):
        sc = ax.scatter(x[keep, 0], x[keep, 1], c=q[keep], s=size, cmap="viridis",
                        linewidths=0)
        ax.set_aspect("equal")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        fig.colorbar(sc, ax=ax, label=name)
        ax.set_title(f"{name} at t = {t:.3g}" + (" (slice |z| < ΔX)" if x.shape[1] == 3 else ""))
    ax = axes[1]
    if scene.exact is not None and scene.exact[0] == "riemann":
        # a tube: ρ against the normal coordinate s, over the scored band of the tube
        args = dict(scene.exact[1])
        sol, n, c0, tang = tube(scene, x)
        band = tang < args.get("tangential", 0.2)
        r = (x - c0) @ n
        ax.plot(r[band], rho[band], ".", ms=1.5, color="C0", label="clouds (|tangential| < "
                f"{args.get('tangential', 0.2):g})")
        rr = np.linspace(float(r.min()), float(r.max()), 800)
        ax.plot(rr, np.asarray(sol.sample(rr, t)["rho"]), "k-", lw=1.2, label="exact")
        ax.set_xlabel("s = (x − origin) · n")
    else:
        r = np.linalg.norm(x - c, axis=1)
        ax.plot(r, rho, ".", ms=1.5, color="C0", label="clouds")
        rr = np.linspace(0.0, float(r.max()), 800)
        ex = _exact_profile(scene, t, rr)
        if ex is not None:
            ax.plot(rr, np.asarray(ex), "k-", lw=1.2, label="exact")
        ax.set_xlabel("r = |x − centre|")
    ax.set_ylabel("ρ")
    ax.legend(loc="best")
    ax.set_title("every cloud against the exact curve")
    fig.suptitle(title or scene.name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def animate(scene, snapshots, path, field="rho", fps=10):
    """An animation (matplotlib.animation; GIF through Pillow) of ``field`` over the snapshots
    of :func:`pecm_jax.driver.run` (``Result.snapshots``): a coloured scatter per frame with a
    fixed colour scale."""
    xs, qs, ts = snapshots["x"], snapshots[field], snapshots["t"]
    fig, ax = plt.subplots(figsize=(5.5, 4.8))
    lo, hi = float(np.nanmin(qs)), float(np.nanmax(qs))
    size = max(0.5, 2e3 / max(xs.shape[1], 1))
    sc = ax.scatter(xs[0][:, 0], xs[0][:, 1], c=qs[0], s=size, vmin=lo, vmax=hi,
                    cmap="viridis", linewidths=0)
    fig.colorbar(sc, ax=ax, label=field)
    ax.set_aspect("equal")
    pad = 0.05 * float(np.ptp(xs[..., 0]))
    ax.set_xlim(float(np.min(xs[..., 0])) - pad, float(np.max(xs[..., 0])) + pad)
    ax.set_ylim(float(np.min(xs[..., 1])) - pad, float(np.max(xs[..., 1])) + pad)
    title = ax.set_title("")

    def frame(k):
        sc.set_offsets(xs[k][:, :2])
        sc.set_array(qs[k])
        title.set_text(f"{scene.name}: {field} at t = {ts[k]:.3g}")
        return sc, title

    anim = animation.FuncAnimation(fig, frame, frames=len(ts), blit=False)
    anim.save(path, writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return path


def order_figure(rows_by_method: dict, path, title: str = ""):
    """Log–log figure of the volume-weighted L1 errors against ΔX of a d-dimensional
    resolution sweep (:func:`pecm_jax.verify_nd.resolution_sweep`), one panel per scored field,
    one line per method labelled with its least-squares order; dashed: slopes 1 and 2."""
    first = next(iter(rows_by_method.values()))
    fields = [f for f in first[0]["errors"] if all(f in r["errors"] for r in first)]
    fig, axes = plt.subplots(1, len(fields), figsize=(3.4 * len(fields), 3.4),
                             constrained_layout=True, squeeze=False)
    for ax, fld in zip(axes[0], fields):
        for (lab, rows), mk in zip(rows_by_method.items(), "osd^v"):
            dx = np.asarray([r["dx"] for r in rows])
            e = np.asarray([r["errors"][fld]["L1"] for r in rows])
            ok = np.isfinite(e) & (e > 0)
            q = np.polyfit(np.log(dx[ok]), np.log(e[ok]), 1)[0] if ok.sum() >= 2 else np.nan
            ax.loglog(dx, e, mk + "-", label=f"{lab}: q = {q:.2f}")
        d0, e0 = dx[0], e[0]
        for slope in (1, 2):
            ax.loglog(dx, e0 * (dx / d0) ** slope, "k--", lw=0.6, alpha=0.5)
        ax.set_xlabel("ΔX")
        ax.set_title(f"L1({fld})")
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
