"""Scores of d-dimensional runs against their scene's exact solution.

:func:`score` takes the final clouds of a run of a :class:`~pecm_jax.scene_nd.SceneND` (or
another code's particles, e.g. PySPH's, as plain arrays) and returns the volume-weighted errors
of :mod:`pecm_jax.metrics` over the region where the exact solution applies, and the problem's
own figures:

- ``noh`` (:mod:`pecm_jax.exact.noh`): L1 of ρ, v_r, p, e over r < ``r_max``; the plateau
  density (the volume-weighted mean over 0.25 r_s < r < 0.75 r_s, away from the wall-heating
  core and the shock; exact ((γ+1)/(γ−1))^d: 16 in 2D, 64 in 3D) and the shock radius (where
  the binned radial density profile falls through the mean of the plateau and the pre-shock
  density; exact t/3);
- ``sedov`` (:mod:`pecm_jax.exact.sedov`): L1 over r < 1.2 r_s and the shock radius (the
  radius of the density peak of the binned profile);
- ``gresho`` (:mod:`pecm_jax.exact.gresho`): L1 of v_φ, ρ, p over the box;
- ``riemann``: the 1D solution along the scene's (rotated) normal
  (:func:`pecm_jax.metrics.planar_errors`), over ``s_range`` and |tangential| < ``tangential``,
  each side with its velocity along the normal (a plate impact's flyer and target).

:func:`run_scored` runs a scene at one spacing and scores it (one row of the verification
tables); :func:`resolution_sweep` runs it at several and adds the observed orders.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax.numpy as jnp
import numpy as np

from .exact import solve
from .exact.gresho import gresho
from .exact.noh import noh
from .exact.sedov import sedov
from .exceptions import InputError
from .driver import run
from .metrics import planar_errors, radial_errors
from .scene_nd import build_nd
from .scheme import eos

__all__ = ["score", "radial_profile", "run_scored", "resolution_sweep", "successive_order",
           "total_energy"]


def radial_profile(r, q, vol, edges):
    """The volume-weighted mean of ``q`` in each radial bin of ``edges`` (NaN where empty)."""
    k = np.digitize(r, edges) - 1
    out = np.full(len(edges) - 1, np.nan)
    for b in range(len(edges) - 1):
        sel = k == b
        if np.any(sel):
            out[b] = np.sum(q[sel] * vol[sel]) / np.sum(vol[sel])
    return out


def _crossing(centres, prof, level, start):
    """The first radius beyond ``start`` where ``prof`` falls through ``level`` (linear)."""
    for b in range(len(centres) - 1):
        if centres[b] < start or np.isnan(prof[b]) or np.isnan(prof[b + 1]):
            continue
        if prof[b] >= level > prof[b + 1]:
            f = (prof[b] - level) / (prof[b] - prof[b + 1])
            return float(centres[b] + f * (centres[b + 1] - centres[b]))
    return math.nan


def score(scene, x, v, rho, p, e, m, t: float) -> dict:
    """Errors of the clouds (positions ``x`` (N, d), velocities ``v`` (N, d), ``rho``, ``p``,
    ``e``, masses ``m``) at time ``t`` against ``scene.exact``; volumes are m/ρ."""
    if scene.exact is None:
        raise InputError(f"scene {scene.name!r} has no exact solution to score against")
    kind, args = scene.exact[0], dict(scene.exact[1])
    x, v = np.asarray(x, np.float64), np.asarray(v, np.float64)
    rho, p, e, m = (np.asarray(a, np.float64) for a in (rho, p, e, m))
    vol = m / rho
    d = x.shape[1]
    out = {"kind": kind, "t": float(t), "n": int(x.shape[0])}
    if kind == "noh":
        geom, gamma, u0 = args.get("geometry", d), args.get("gamma", 5 / 3), args.get("u0", 1.0)
        r_max = args.get("r_max", 0.5)
        fn = lambda r, tt: noh(r, tt, geom, gamma=gamma, u0=u0)
        out["errors"] = _plain(radial_errors(x, vol, rho, v, p, e, fn, t, r_max=r_max))
        r = np.linalg.norm(x, axis=1)
        r_s = fn(np.zeros(1), t)["r_shock"]
        r_s = float(np.asarray(r_s))
        plateau = (r > 0.25 * r_s) & (r < 0.75 * r_s)
        # the volume-weighted mean density over the band; NaN (and a count of 0) when the run
        # is too coarse to put a cloud in it
        out["plateau_clouds"] = int(np.sum(plateau))
        out["plateau"] = (float(np.sum(rho[plateau] * vol[plateau]) / np.sum(vol[plateau]))
                          if plateau.any() else float("nan"))
        out["plateau_exact"] = ((gamma + 1.0) / (gamma - 1.0)) ** d
        edges = np.linspace(0.0, 2.0 * r_s, 41)
        cen = 0.5 * (edges[1:] + edges[:-1])
        prof = radial_profile(r, rho, vol, edges)
        pre = float(np.asarray(fn(np.asarray([r_s * 1.001]), t)["rho"])[0])
        out["shock_radius"] = _crossing(cen, prof, 0.5 * (out["plateau"] + pre), 0.5 * r_s)
        out["shock_radius_exact"] = r_s
    elif kind == "sedov":
        geom, gamma = args.get("geometry", d), args.get("gamma", 1.4)
        sol = sedov(geom, gamma, args.get("rho0", 1.0), args.get("energy", 1.0))
        r_s = float(sol.shock_radius(t))
        out["errors"] = _plain(radial_errors(x, vol, rho, v, p, e, sol.sample, t,
                                             r_max=1.2 * r_s))
        r = np.linalg.norm(x, axis=1)
        edges = np.linspace(0.0, 1.5 * r_s, 61)
        cen = 0.5 * (edges[1:] + edges[:-1])
        prof = radial_profile(r, rho, vol, edges)
        out["shock_radius"] = float(cen[int(np.nanargmax(prof))])
        out["shock_radius_exact"] = r_s
        out["peak_density"] = float(np.nanmax(prof))
        out["peak_density_exact"] = (gamma + 1.0) / (gamma - 1.0)
    elif kind == "gresho":
        g = gresho(x, centre=tuple(args.get("centre", (0.5, 0.5))),
                   gamma=args.get("gamma", 5 / 3), box=args.get("box", 1.0))
        dx_ = x - np.asarray(args.get("centre", (0.5, 0.5)))
        box = args.get("box", 1.0)
        if box is not None:
            dx_ = dx_ - box * np.round(dx_ / box)
        rr = np.linalg.norm(dx_, axis=1)
        unit_t = np.stack([-dx_[:, 1], dx_[:, 0]], axis=1) / np.maximum(rr, 1e-300)[:, None]
        v_phi = np.sum(v * unit_t, axis=1)
        w = vol / np.sum(vol)
        out["errors"] = {
            "v_phi": {"L1": float(np.sum(w * np.abs(v_phi - g["v_phi"])))},
            "rho": {"L1": float(np.sum(w * np.abs(rho - g["rho"])))},
            "p": {"L1": float(np.sum(w * np.abs(p - g["p"])))}}
    elif kind == "riemann":
        sol, n, c, tang = tube(scene, x)
        valid = tang < args.get("tangential", 0.2)
        s_range = tuple(args.get("s_range", (-0.4, 0.4)))
        out["errors"] = _plain(planar_errors(x, vol, rho, v, p, e, sol, t, normal=tuple(n),
                                             origin=tuple(c), region=s_range, valid=valid))
    else:
        raise InputError(f"unknown exact kind {kind!r}")
    return out


def tube(scene, x):
    """The 1D problem of a ``riemann`` scene along its normal: the first two material regions
    (the left one on the normal's minus side), each with its velocity along the normal (a plate
    impact); with ``mirror``, the first region against its mirror image (an impact on a wall).
    Returns (the :class:`~pecm_jax.exact.RiemannSolution`, the unit normal and the origin as
    turned with the scene's ``rotation``, and |the tangential coordinate| of the points ``x``)."""
    args = dict(scene.exact[1])
    solids = [r for r in scene.regions if not r.region.vacuum]
    left, right = (solids[0], solids[0]) if args.get("mirror") else solids[:2]
    th = math.radians(scene.rotation)
    n0 = np.asarray(args.get("normal", (1.0, 0.0)), np.float64)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    n = rot @ n0
    u_l, u_r = (float(np.dot(np.asarray(r.v, np.float64), n0)) for r in (left, right))
    if args.get("mirror"):
        u_l = -u_r
    sol = solve(left.material, left.rho, u_l, left.p, right.material, right.rho, u_r, right.p)
    c = scene.centre
    if "origin" in args:                      # turned with the scene about its centre
        c = scene.centre + rot @ (np.asarray(args["origin"], np.float64) - scene.centre)
    tang = np.abs((np.asarray(x, np.float64) - c) @ np.array([-n[1], n[0]]))
    return sol, n, c, tang


def _plain(err):
    return {f: {k: float(val) for k, val in d.items()} for f, d in err.items()}


def run_scored(scene, method: str, dx: float, *, precision: str = "f64",
               progress: bool = True, save=None):
    """Run ``scene`` (a :class:`~pecm_jax.scene_nd.SceneND`) with ``method`` at spacing ``dx``
    and score its real clouds (:func:`score`). ``save(result)``, if given, is called with
    the run's result before it is scored (so that a failure in scoring keeps the run).
    Returns (row, result, fields): the row holds the run's counts, times (run and compile, and
    the whole process of build + run), capacity, the scene's parameters and lattice, status, the relative change of the total
    energy Σ m (e + |v|²/2) of the real clouds over the run (``energy_change``: the paper's
    scheme does not conserve it), and the score."""
    su = build_nd(scene, method, dx=dx,
                  dtype=jnp.float64 if precision == "f64" else jnp.float32)
    energy0 = total_energy(su.clouds)
    t0 = time.perf_counter()
    res = run(su, on_error="return", progress=progress)
    wall = time.perf_counter() - t0
    if save is not None:
        save(res)
    c = res.clouds
    p, _ = eos(c, su.model.mats)
    real = np.asarray(c.active & ~c.ghost)
    f = {k: np.asarray(getattr(c, k))[real] for k in ("x", "v", "rho", "e", "m")}
    f["p"] = np.asarray(p)[real]
    s = score(scene, f["x"], f["v"], f["rho"], f["p"], f["e"], f["m"], res.t)
    row = dict(scene=scene.name, method=method, rotation=scene.rotation, dx=dx,
               n=su.n_real, n_ghost=su.n_ghost, steps=res.steps, t=res.t,
               status=res.status["name"], run_s=res.wall_time, compile_s=res.compile_time,
               process_s=wall, reallocations=res.reallocations,
               capacity=dataclasses.asdict(res.setup.model.capacity), precision=precision,
               n_c=scene.n_c, params=dict(scene.params), lattice=scene.lattice,
               energy_change=total_energy(c) / energy0 - 1.0,
               **{k: v for k, v in s.items() if k not in ("errors", "kind", "t", "n")},
               errors=s["errors"])
    return row, res, f


def total_energy(clouds) -> float:
    """Σ m (e + |v|²/2) over the real clouds (the ghosts and padding left out)."""
    real = np.asarray(clouds.active & ~clouds.ghost)
    m, e, v = (np.asarray(a, np.float64)[real] for a in (clouds.m, clouds.e, clouds.v))
    return float(np.sum(m * (e + 0.5 * np.sum(v.reshape(len(m), -1) ** 2, axis=1))))


def successive_order(coarse: dict, fine: dict, field: str = "rho") -> float:
    """The order of L1(``field``) between two rows of :func:`run_scored`:
    log(L1_coarse / L1_fine) / log(ΔX_coarse / ΔX_fine); NaN unless both runs completed
    (status ``'ok'``) with a positive error (a refused run's error is of where it stopped)."""
    e0, e1 = coarse["errors"][field]["L1"], fine["errors"][field]["L1"]
    if coarse.get("status", "ok") != "ok" or fine.get("status", "ok") != "ok" or not (
            e0 > 0.0 and e1 > 0.0):
        return math.nan
    return math.log(e0 / e1) / math.log(coarse["dx"] / fine["dx"])


def resolution_sweep(scene, method: str, dxs, *, precision: str = "f64",
                     progress: bool = True, on_row=None):
    """:func:`run_scored` at each spacing of ``dxs`` (coarse to fine); each row after the first
    gets ``order_rho``, the observed order against the row before it. ``on_row(row, result,
    fields)`` is called after each run. Returns the rows."""
    rows = []
    for dx in sorted(dxs, reverse=True):
        row, res, f = run_scored(scene, method, dx, precision=precision, progress=progress)
        if rows:
            row["order_rho"] = successive_order(rows[-1], row)
        rows.append(row)
        if on_row is not None:
            on_row(row, res, f)
    return rows
