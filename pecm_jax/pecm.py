"""PECM (paper §IV, eqs. 16–25) as a term set over the pair engine (:mod:`pecm_jax.engine`).

Two corrected kernels: W^RKPM with the weights b_j (continuity and energy) and the
mass-weighted W^PECM with m_j = b_j ρ_j (momentum; eqs. 16–18). The factors are Π^PECM_1 (19),
Π^PECM_2 (20), the heat flux H^PECM (21) and the velocity factor Φ^PECM (22); the discrete
equations are (23)–(25).
"""

from __future__ import annotations

import dataclasses
from typing import final

import jax.numpy as jnp

from .schemes import Scheme, Side
from .scheme import (Options, Params, heat_flux_pecm, pecm_rate_terms, pi_pecm_1, pi_pecm_2,
                     velocity_factor)

__all__ = ["PECM"]


@final
@dataclasses.dataclass(frozen=True)
class PECM(Scheme):
    """The PECM term set: Π^PECM_1,2 (19–20), H^PECM (21), Φ^PECM (22), rates (23)–(25)."""

    method = "pecm"
    terms = "paper"
    weights: tuple = ("b", "m")

    def rate_terms(self, I: Side, J: Side, pv: dict, params: Params, opts: Options):
        M, sp = pv["M"], pv["sp"]
        rho_i, rho_j = I["rho"], J["rho"]
        mu, c_ij, rho_ij, gate = pv["mu"], pv["c_ij"], pv["rho_ij"], pv["gate_pi"]
        rho_hat = rho_i * rho_j / (rho_i + rho_j)
        pi1 = pi_pecm_1(mu, c_ij, rho_ij, params.alpha, params.beta, gate)
        pi2 = pi_pecm_2(mu, c_ij, rho_hat if opts.pi2_density == "harmonic" else rho_ij,
                        params.alpha, params.beta, gate)
        hf = heat_flux_pecm(pv["zeta_ij"], rho_hat if opts.heat_density == "harmonic" else rho_ij,
                            pv["e_rec"], pv["r_raw"], pv["h_ij"], params.eta, pv["gate_h"], sp)
        phi = velocity_factor(pv["p_rec"], pv["r_raw"], pv["h_ij"], c_ij, rho_ij, params.delta,
                              params.theta, M, sp)
        p_i = I["p"]
        p_j = jnp.where(M, J["p"] - (p_i if opts.pressure == "difference" else 0.0), 0.0)
        return pecm_rate_terms(pv["b_j"], p_i, p_j, pv["v_ij"], phi, pi1, pi2, hf, pv["grad_b"],
                               pv["grad_m"], sp)

    def finish(self, sums, f: dict):
        drho, dv, de = sums
        return f["rho"] * drho, dv, de / f["rho"]
