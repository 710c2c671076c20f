"""Presets: named sets of scheme options and parameter defaults.

A preset is selected with ``--preset NAME`` on ``run``, ``paper``, ``order``, ``sweep`` and
``calibrate``, with ``preset=`` in :func:`pecm_jax.scene.build`, or with ``preset = "NAME"`` in a
scene's ``[numerics]``. ``pecm-jax presets`` lists them.

- ``paper`` (default): the paper's PECM as printed, eqs. (16)–(25), Table III.
- ``accurate``: the conservative Godunov-type PECM (:mod:`pecm_jax.gpecm`,
  docs/accurate_scheme.md).

Rules (:meth:`Preset.resolve`): a preset's *options* are fixed — an explicit option (from the
scene file, ``options=`` or ``--options``) that the preset sets to another value is an error
naming both (the same value is accepted, so a resolved scene can be built again);
its *parameters* are defaults — explicit parameters (``params=``, ``--params``) override them,
and they override a scene file's own parameters (the paper's scenes spell out Table III) unless
the preset itself comes from that scene file. A preset applies to PECM runs; RKPM runs keep the
paper's baseline.
"""

from __future__ import annotations

import abc
from typing import ClassVar, final

from .exceptions import InputError

__all__ = ["Preset", "PaperPreset", "AccuratePreset", "PRESETS", "get_preset", "describe_presets"]


class Preset(abc.ABC):
    """A named set of scheme options (fixed) and parameter defaults, for one or more methods."""

    name: ClassVar[str]
    summary: ClassVar[str]
    methods: ClassVar[tuple] = ("pecm",)
    #: the scene numerics the preset sets (``n_c``, ``h0_over_dx``); they override the scene's
    #: (the paper's scenes spell out Table III's n_c = 0 and h0 = 1.5 ΔX)
    numerics: ClassVar[dict] = {}

    @property
    @abc.abstractmethod
    def options(self) -> dict:
        """The :class:`~pecm_jax.scheme.Options` fields the preset sets."""

    @property
    @abc.abstractmethod
    def params(self) -> dict:
        """The parameter defaults (:class:`~pecm_jax.scheme.Params` names) the preset sets."""

    def resolve(self, method: str, options: dict, params_under: dict, params_over: dict,
                where: str = "the options") -> tuple[dict, dict]:
        """(options, params) of a run with this preset: ``options`` are the explicit ones (an
        error if they repeat one the preset sets), ``params_under`` those the preset's override
        (a scene's own), ``params_over`` those that override the preset's (explicit)."""
        if method not in self.methods:
            return dict(options), {**params_under, **params_over}
        clash = sorted(k for k in set(options) & set(self.options) if options[k] != self.options[k])
        if clash:
            k = clash[0]
            raise InputError(f"preset {self.name!r} sets option {k}={self.options[k]!r}; "
                             f"{where} also give {k}={options[k]!r}: drop one of them")
        return {**self.options, **options}, {**params_under, **self.params, **params_over}

    def describe(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in {**self.options, **self.numerics}.items()
                         ) or "(none)"
        pars = ", ".join(f"{k}={v:g}" for k, v in self.params.items()) or "(Table III)"
        return (f"{self.name}: {self.summary}\n    methods: {', '.join(self.methods)}\n"
                f"    options: {opts}\n    parameters: {pars}")


@final
class PaperPreset(Preset):
    """The paper's PECM as printed (eqs. 16–25) with Table III: no option, no parameter set."""

    name = "paper"
    summary = "the paper's PECM, eqs. (16)-(25) as printed, Table III parameters (default)"

    @property
    def options(self) -> dict:
        return {}

    @property
    def params(self) -> dict:
        return {}


@final
class AccuratePreset(Preset):
    """The conservative Godunov-type PECM (:mod:`pecm_jax.gpecm`): a pairwise two-shock Riemann
    problem on limited midpoint states, antisymmetric pair forces, total energy evolved,
    volumes through Riemann faces, the pair smoothing length h_ij, the renormalised, linearly
    corrected (n_c = 1) gradient, and h0 = 1.2 ΔX (sharper shocks than Table III's 1.5 ΔX;
    docs/accurate_scheme.md). Uncalibrated parameters: α = 1, β = 2 (as Table III, here the
    impedance's acoustic and shock coefficients), τ = 0.25."""

    name = "accurate"
    numerics = {"n_c": 1, "h0_over_dx": 1.2}
    summary = ("conservative Godunov-type PECM: pairwise Riemann problem, antisymmetric "
               "pair forces, total energy, volumes through Riemann faces "
               "(docs/accurate_scheme.md)")

    @property
    def options(self) -> dict:
        return {"terms": "godunov", "kernel_h": "h_ij", "reconstruct": "superbee",
                "gradient": "renormalised"}

    @property
    def params(self) -> dict:
        return {"alpha": 1.0, "beta": 2.0, "tau": 0.25}


PRESETS: dict[str, Preset] = {p.name: p for p in (PaperPreset(), AccuratePreset())}


def get_preset(name: str | Preset | None) -> Preset:
    """The preset called ``name`` (``None``: ``paper``); an unknown name lists the known ones."""
    if isinstance(name, Preset):
        return name
    if name is None:
        return PRESETS["paper"]
    if name not in PRESETS:
        raise InputError(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)}")
    return PRESETS[name]


def describe_presets() -> str:
    """What ``pecm-jax presets`` prints."""
    return "\n".join(p.describe() for p in PRESETS.values())
