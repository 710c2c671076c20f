"""The paper's models (Tables I–II, read from the scene files), Sod and planar Noh, and the
summary tables of ``docs/exact.md``; ``python -m pecm_jax.exact`` prints them.

Not imported by :mod:`pecm_jax.exact` itself: :func:`paper_model` reads the scene files, and the
scenes' layout uses :func:`pecm_jax.exact.solve`.
"""

from __future__ import annotations

import argparse

from ..exceptions import InputError
from ..materials import Material
from ..scene import load_scene
from ..tables import markdown
from .solution import RiemannSolution
from .solver import solve

__all__ = ["paper_model", "paper_models", "sod", "noh", "summary_markdown", "main"]


def paper_model(n: int, *, no_tension: bool | None = None) -> dict:
    """Keyword arguments of :func:`solve` for the paper's model n (Tables I–II), x0 = 0.

    The single source of Tables I–II is the scene files ``pecm_jax/scenes/model{n}.toml`` (what
    the solver runs); ``tests/test_exact.py`` checks them against the paper's printed tables.
    Both e and p of Table I are passed, so they are checked against the EOS. ``no_tension``
    overrides the files' floor (``no_tension = true`` for every material: the convention of
    ``docs/exact.md``, the same in runs and exact solutions).
    """
    if n not in (1, 2, 3, 4, 5):
        raise InputError(f"paper models are 1..5, got {n!r}")
    sc = load_scene(f"model{n}")
    args = {}
    for key, d, side in (("L", sc.left, "left"), ("R", sc.right, "right")):
        mat = d.material
        mat = Material(gamma=mat.gamma, c0sq=mat.c0sq, rho0=mat.rho0,
                       no_tension=mat.no_tension if no_tension is None else no_tension,
                       name=f"model{n}-{side}")
        args.update({f"mat_{key}": mat, f"rho_{key}": d.rho, f"u_{key}": d.v, f"p_{key}": d.p,
                     f"e_{key}": d.e})
    args["x0"] = sc.interface
    return args


def paper_models() -> dict:
    """{n: RiemannSolution} for the paper's five models."""
    return {n: solve(**paper_model(n)) for n in range(1, 6)}


def sod() -> RiemannSolution:
    """Sod: (1, 0, 1 | 0.125, 0, 0.1), ideal gas γ = 1.4."""
    g = Material(gamma=1.4, name="ideal-1.4")
    return solve(g, 1.0, 0.0, 1.0, g, 0.125, 0.0, 0.1)


def noh() -> RiemannSolution:
    """Planar Noh: ρ = 1, u = ±1 (colliding), p = 1e-6, γ = 5/3."""
    g = Material(gamma=5.0 / 3.0, name="ideal-5/3")
    return solve(g, 1.0, 1.0, 1e-6, g, 1.0, -1.0, 1e-6)


def summary_markdown(solutions: dict) -> str:
    """Markdown tables (star states; waves) for {label: RiemannSolution}."""
    stars = markdown(
        ([lab, f"{s.p_star:.8g}", f"{s.u_star:.8g}", f"{s.rho_star_L:.8g}", f"{s.rho_star_R:.8g}",
          f"{s.e_star_L:.8g}", f"{s.e_star_R:.8g}",
          f"yes: u_free = {s.u_free_L:.6g} / {s.u_free_R:.6g}" if s.vacuum else "no"]
         for lab, s in solutions.items()),
        ["case", "p* (Pa)", "u* (m/s)", "ρ*L", "ρ*R", "e*L (J/kg)", "e*R (J/kg)", "vacuum"],
        "lrrrrrrl")

    def wtxt(w):
        cav = ", cavitates" if w.cavitates else ""
        if w.kind == "rarefaction":
            return f"rarefaction {w.speed:.6g} / {w.tail_speed:.6g}{cav}"
        if w.kind == "vacuum":
            return f"vacuum {w.speed:.6g} … {w.tail_speed:.6g}"
        if w.kind == "none":
            return f"none (characteristic {w.speed:.6g})"
        return f"{w.kind} {w.speed:.6g}"

    waves = markdown(([lab] + [wtxt(w) for w in s.waves[:3]]
                      + [f"{s.min_speed():.6g} / {s.max_speed():.6g}"]
                      for lab, s in solutions.items()),
                     ["case", "left wave (head / tail speed)", "middle", "right wave (head / tail)",
                      "min / max speed"])
    return stars + "\n\n" + waves


def main(argv=None) -> int:
    """``python -m pecm_jax.exact [MODEL ...] [--extra]``: print star states and wave tables."""
    ap = argparse.ArgumentParser(prog="python -m pecm_jax.exact",
                                 description="Exact Riemann solutions of the paper's models")
    ap.add_argument("models", nargs="*", type=int, default=[1, 2, 3, 4, 5],
                    help="paper model numbers (default: all five)")
    ap.add_argument("--extra", action="store_true", help="also print Sod and planar Noh")
    ap.add_argument("--markdown", action="store_true",
                    help="print the summary tables of docs/exact.md instead")
    args = ap.parse_args(argv)
    if args.markdown:
        sols = {f"Model {n}": solve(**paper_model(n)) for n in args.models}
        if args.extra:
            sols.update({"Sod": sod(), "Noh": noh()})
        print(summary_markdown(sols))
        return 0
    blocks = []
    for n in args.models:
        blocks.append(f"=== Model {n} ===\n" + solve(**paper_model(n)).table())
    if args.extra:
        blocks.append("=== Sod ===\n" + sod().table())
        blocks.append("=== Noh (planar) ===\n" + noh().table())
    print("\n\n".join(blocks))
    return 0


