"""The reproduction cases, derived from the scene files.

Every scene file ``<name>.toml`` of the scene folder (:data:`pecm_jax.scene.SCENE_DIR`) is a case
``<name>``; :data:`CASE_SETTINGS` adds what a scene file does not say: the figure title and how
the case's spacing follows the paper spacing ``dx`` (:class:`Case`), and extra cases that reuse
a scene (``sod720``: Sod at 720 clouds). A scene without settings is a case with the dx rule
``'scaled'`` (its own spacing at ΔX = 1 mm, following ``dx``) and its ``description`` as the
title (the file name where the file has none or does not parse). :data:`CASES` lists the
settings' cases first, in their order, then the other scenes by name.

:data:`DEFAULT_CASES` are the cases ``pecm-jax paper`` runs: the paper's Models 1–5, Sod (at the
scaled and at 720 clouds), Noh and the material cases; ``blastwave`` and any added scene are
cases outside it.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import InputError
from .. import scene as scene_mod

__all__ = ["Case", "CASES", "CASE_SETTINGS", "DEFAULT_CASES", "PAPER_MODELS", "MATERIAL_CASES",
           "REFERENCE_DX", "derive_cases"]

PAPER_MODELS = ("model1", "model2", "model3", "model4", "model5")
MATERIAL_CASES = ("copper_impact", "al_steel_impact", "jwl_copper")
DEFAULT_CASES = PAPER_MODELS + ("sod", "sod720", "noh") + MATERIAL_CASES
REFERENCE_DX = 1.0e-3
_FLOOR = " (no-tension floor p ≥ 0 in run and exact solution)"
DX_RULES = ("paper", "scaled", "fixed")


@dataclass(frozen=True)
class Case:
    """One reproduction case: a shipped scene and how its spacing follows ``dx``.

    ``dx_rule``: ``'paper'`` (spacing = dx), ``'scaled'`` (scene spacing × dx / 1 mm) or
    ``'fixed'`` (``fixed_dx``).
    """

    name: str
    scene: str
    dx_rule: str = "paper"
    fixed_dx: float | None = None
    title: str = ""

    def spacing(self, scene, dx: float) -> float:
        if self.dx_rule == "paper":
            return dx
        if self.dx_rule == "scaled":
            return scene.dx * dx / REFERENCE_DX
        return float(self.fixed_dx)


# case -> the Case fields a scene file does not give (``scene``: the scene's name where it is
# not the case's)
CASE_SETTINGS = {
    "model1": {"title": "Figure 1 — Model 1: symmetric impact" + _FLOOR},
    "model2": {"title": "Figure 2 — Model 2: dynamic equilibrium" + _FLOOR},
    "model3": {"title": "Figure 3 — Model 3: explosive against heavy metal" + _FLOOR},
    "model4": {"title": "Figure 4 — Model 4: heavy metal into thin gas" + _FLOOR},
    "model5": {"title": "Figure 5 — Model 5: separation and vacuum" + _FLOOR},
    "sod": {"dx_rule": "scaled", "title": "Sod shock tube"},
    "sod720": {"scene": "sod", "dx_rule": "fixed", "fixed_dx": 1.0 / 720.0,
               "title": "Sod shock tube, 720 clouds"},
    "noh": {"dx_rule": "scaled", "title": "Planar Noh problem"},
    "blastwave": {"dx_rule": "fixed", "fixed_dx": 1.0 / 400.0,
                  "title": "PySPH's blast wave, 400 clouds"},
    "copper_impact": {"title": "Copper–copper plate impact, Mie–Grüneisen" + _FLOOR},
    "al_steel_impact": {"title": "Aluminium flyer onto steel, Mie–Grüneisen" + _FLOOR},
    "jwl_copper": {"title": "PBX-9404 products (JWL) against copper (metal: no-tension floor)"},
}


def _description(path: Path) -> str:
    """The scene file's ``description``, or ``''`` (no such key, or a file that does not parse:
    its error is reported where the case is built)."""
    try:
        d = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return ""
    desc = d.get("description", "")
    return desc if isinstance(desc, str) else ""


def derive_cases(scene_dir=None, settings: dict | None = None) -> dict[str, Case]:
    """The cases of the scene files in ``scene_dir`` (default :data:`pecm_jax.scene.SCENE_DIR`)
    under ``settings`` (default :data:`CASE_SETTINGS`): a case per setting whose scene file is
    there, then a case per other scene file (dx rule ``'scaled'``, title the scene's
    description). A case refers to a scene of the shipped folder by name, to another by path."""
    shipped = Path(scene_mod.SCENE_DIR).resolve()
    scene_dir = shipped if scene_dir is None else Path(scene_dir).resolve()
    settings = CASE_SETTINGS if settings is None else settings
    files = {p.stem: p for p in sorted(scene_dir.glob("*.toml"))}

    def ref(stem):
        return stem if scene_dir == shipped else str(files[stem])

    cases = {}
    for name, kw in settings.items():
        kw = dict(kw)
        stem = kw.pop("scene", name)
        if stem not in files:
            continue
        if kw.get("dx_rule", "paper") not in DX_RULES:
            raise InputError(f"case {name!r}: dx_rule must be one of {DX_RULES}, "
                             f"got {kw['dx_rule']!r}")
        kw["title"] = kw.get("title") or _description(files[stem]) or name
        cases[name] = Case(name, ref(stem), **kw)
    for stem, path in files.items():
        if stem not in cases:
            cases[stem] = Case(stem, ref(stem), "scaled", title=_description(path) or stem)
    return cases


CASES = derive_cases()
