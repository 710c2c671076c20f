"""The scheme interface: what a term set supplies to the pair engine (:mod:`pecm_jax.engine`).

A *scheme* is a set of pair terms — the paper's PECM (:class:`pecm_jax.pecm.PECM`), RKPM
(:class:`pecm_jax.rkpm.RKPM`), the conservative Godunov-type PECM of the accurate preset
(:class:`pecm_jax.gpecm.GodunovPECM`) — and a few *trace-time flags* that tell the engine how to
evaluate them (which correction weights, which energy, whether the self pair or the faces
take part, the symmetry of the rate terms). The flags are fields of a frozen dataclass:
a scheme is static, hashable configuration. A run's :class:`~pecm_jax.integrate.Model`
holds its scheme as a static field, so every key under which a compiled program is kept (JAX's
own trace cache, the driver's chunks, calibration's programs) changes when a flag changes; a
variant is a new instance (``dataclasses.replace(scheme, rate_symmetry=0)``), never a class
edited for the process.

The engine finds the scheme of a run's :class:`~pecm_jax.scheme.Options` (its ``method`` and
``terms``) in the registry of :mod:`pecm_jax.registry`.

A pass calls a term ``term(I, J, M)``: ``I`` and ``J`` map field names to the values of the two
clouds of each pair (:class:`Side`), ``M`` is the pair mask; the term returns a pytree of
per-pair arrays, summed onto cloud i.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

from .scheme import Options, PairGeometry, Params
from .state import MaterialTable

__all__ = ["Side", "Scheme", "WEIGHTS", "ENERGIES"]

#: the correction weights a scheme may use: 'b' = m/ρ (W^RKPM, eqs. 9–10), 'm' (W^PECM, 17–18)
WEIGHTS = ("b", "m")
#: the energy a scheme's third rate is of
ENERGIES = ("internal", "total")


class Side:
    """The values of one cloud of each pair: ``side['rho']``. Over the window the i side holds
    per-cloud arrays and the j side their shifted columns; over the extra pairs both are
    gathers. Values are made on first use and kept."""

    def __init__(self, get):
        self._get, self._cache = get, {}

    def __getitem__(self, name):
        if name not in self._cache:
            self._cache[name] = self._get(name)
        return self._cache[name]


@dataclasses.dataclass(frozen=True)
class Scheme(abc.ABC):
    """A scheme: its correction weights, its pair terms over the shared engine, and the
    trace-time flags (dataclass fields, static and hashable) the engine reads.

    ``method`` and ``terms`` (class constants) are the :class:`~pecm_jax.scheme.Options` the
    scheme implements.

    Flags:

    - ``weights``: the per-cloud weights ω_j of its corrected kernels ('b' = m/ρ for W^RKPM,
      'm' for W^PECM); the engine forms each kernel's corrected gradient, named
      ``grad_<weight>`` in the pair values handed to :meth:`rate_terms`.
    - ``energy``: the energy the third rate is of: 'internal' (de/dt) or 'total' (dE/dt,
      E = e + v²/2; the integrator then updates E, conservatively in time).
    - ``own_slopes``: with ``reconstruct`` on, the scheme limits its own slopes
      (:meth:`slope_terms` over each cloud's nearest neighbour on either side, and
      :meth:`slopes`) in place of the engine's cloud gradients g_v, g_e, g_p.
    - ``uses_factor_inputs``: the pair values of :func:`pecm_jax.engine.factor_inputs` (the
      paper's modularizing factors) are handed to :meth:`rate_terms`.
    - ``self_pair``: False where the rate terms vanish on the self pair (i, i) (the engine then
      leaves it out of the rate pass; with n_c = 1 the self pair's corrected gradient is not
      zero).
    - ``faces``: the scheme evolves each cloud's volume through the faces it shares with its
      nearest neighbour on either side (:meth:`face_terms` of each cloud and the previous and
      the next along x, then :meth:`volume_rate`); the engine hands dV/dt to :meth:`finish` as
      ``f['dV']``.
    - ``rate_symmetry``: −1 where rate_terms(J, I) = −rate_terms(I, J) to the bit
      (pairwise-conservative terms), +1 where they are equal, 0 neither. With a symmetric
      neighbour relation (``kernel_h='h_ij'``) a ±1 scheme's rate pass evaluates each window
      pair once (:meth:`pecm_jax.engine.Frame.pass_`); the face terms are symmetric by
      definition and evaluated once per face.
    """

    method: ClassVar[str]
    terms: ClassVar[str]

    weights: tuple = ()
    energy: str = "internal"
    own_slopes: bool = False
    uses_factor_inputs: bool = True
    self_pair: bool = True
    faces: bool = False
    rate_symmetry: int = 0

    def __post_init__(self):
        if not isinstance(self.weights, tuple) or any(w not in WEIGHTS for w in self.weights):
            raise ValueError(f"{type(self).__name__}: weights must be a tuple of {WEIGHTS}, "
                             f"got {self.weights!r}")
        if self.energy not in ENERGIES:
            raise ValueError(f"{type(self).__name__}: energy must be one of {ENERGIES}, got "
                             f"{self.energy!r}")
        if self.rate_symmetry not in (-1, 0, 1) or isinstance(self.rate_symmetry, bool):
            raise ValueError(f"{type(self).__name__}: rate_symmetry must be -1, 0 or 1, got "
                             f"{self.rate_symmetry!r}")
        for k in ("own_slopes", "uses_factor_inputs", "self_pair", "faces"):
            if not isinstance(getattr(self, k), bool):
                raise ValueError(f"{type(self).__name__}: {k} must be a bool, got "
                                 f"{getattr(self, k)!r}")

    def flags(self) -> dict:
        """The trace-time flags as a dict (for reports)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def slope_terms(self, I: Side, J: Side, g: PairGeometry):
        """Per-pair terms of the scheme's slope pass (only if ``own_slopes``); ``g``: the pair
        geometry (mask ``g.mask``)."""
        raise NotImplementedError(f"{type(self).__name__} has no slope pass of its own")

    def slopes(self, sums, opts: Options) -> dict:
        """Per-cloud fields (name → array) from the summed :meth:`slope_terms` (limited as
        ``opts.reconstruct`` says)."""
        raise NotImplementedError(f"{type(self).__name__} has no slope pass of its own")

    def face_terms(self, I: Side, J: Side, g: PairGeometry, params: Params, opts: Options):
        """Per-face values of the face between cloud i and the next cloud j along x (only if
        ``faces``; ``g.mask`` is False where j is not i's neighbour)."""
        raise NotImplementedError(f"{type(self).__name__} has no faces")

    def volume_rate(self, lo, hi, f: dict):
        """dV/dt of every cloud from the :meth:`face_terms` of its faces with the previous
        (``lo``) and the next (``hi``) cloud along x."""
        raise NotImplementedError(f"{type(self).__name__} has no faces")

    def cloud_fields(self, f: dict, opts: Options, mats: MaterialTable) -> dict:
        """Extra per-cloud fields the scheme's pair terms read (default: none); ``f`` holds the
        engine's fields, among them the material index ``material``."""
        return {}

    @abc.abstractmethod
    def rate_terms(self, I: Side, J: Side, pv: dict, params: Params, opts: Options):
        """Per-pair terms (dρ, dv, de) of cloud i; ``pv``: the engine's pair values (geometry
        ``g``, mask ``M``, b_j, v_ij, the corrected gradients, the factor inputs)."""

    @abc.abstractmethod
    def finish(self, sums, f: dict):
        """(dρ/dt, dv/dt, de/dt) of every cloud from the summed terms and the cloud fields."""
