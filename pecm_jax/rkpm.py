"""RKPM (paper §III, eqs. 8–15) as a term set over the pair engine (:mod:`pecm_jax.engine`).

The corrected kernel W^RKPM takes the weights b_j = m_j/ρ_j (eqs. 9–10); the artificial
viscosity is Π^SPH (11), the heat flux H^SPH (12), and the discrete equations are (13)–(15),
symmetric in p_i/ρ_i² + p_j/ρ_j².
"""

from __future__ import annotations

import dataclasses
from typing import final

import jax.numpy as jnp

from .schemes import Scheme, Side
from .scheme import Options, Params, heat_flux_sph, pi_sph, rkpm_rate_terms

__all__ = ["RKPM"]


@final
@dataclasses.dataclass(frozen=True)
class RKPM(Scheme):
    """The RKPM term set: Π^SPH (11), H^SPH (12) and the rates (13)–(15)."""

    method = "rkpm"
    terms = "paper"
    weights: tuple = ("b",)

    def cloud_fields(self, f: dict, opts: Options, mats) -> dict:
        return {"prr": f["p"] / f["rho"] ** 2}

    def rate_terms(self, I: Side, J: Side, pv: dict, params: Params, opts: Options):
        M, sp = pv["M"], pv["sp"]
        pi = pi_sph(pv["mu"], pv["c_ij"], pv["rho_ij"], params.alpha, params.beta, pv["gate_pi"])
        hf = heat_flux_sph(pv["zeta_ij"], pv["e_rec"], pv["r_raw"], pv["rho_ij"], pv["h_ij"],
                           params.eta, pv["gate_h"], sp)
        m_j = jnp.where(M, J["m"], 0.0)
        pp = jnp.where(M, I["prr"] + J["prr"], 0.0)
        return rkpm_rate_terms(m_j, pp, pv["v_ij"], pi, hf, pv["grad_b"], sp)

    def finish(self, sums, f: dict):
        return sums
