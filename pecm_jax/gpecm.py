"""Godunov-type conservative PECM (the ``accurate`` preset) as a term set over the pair engine.

An extension, not in the paper (docs/accurate_scheme.md). It replaces the artificial terms Π,
Φ and H (19)–(22) and the non-conservative forms (24)–(25) by a Riemann problem between the two
clouds of each pair, as Godunov SPH does for SPH (Inutsuka 2002, J. Comput. Phys. 179; Murante
et al. 2011, MNRAS 417; Puri & Ramachandran 2014, J. Comput. Phys. 270):

- the pair's two states are the clouds' velocity and pressure extrapolated to the pair's
  midpoint with one-sided, MC-limited slopes (:func:`one_sided_slope_terms`, :func:`mc_slope`,
  :func:`midpoint_states`): second order in smooth flow, first order at a jump;
- an approximate Riemann solver with two-shock impedances (:func:`riemann_two_shock`) gives the
  interface pressure P*_ij and velocity v*_ij; it needs only ρ and c, so it serves every EOS
  and pairs of different materials;
- the pair force is antisymmetric, F_ij = −P*_ij G_ij with G_ij = b_i b_j (∇_iW^R_ij −
  ∇_jW^R_ji) (:func:`antisymmetric_gradient`; the corrected kernel of eqs. 8–10), so total
  momentum is conserved pair by pair;
- the total specific energy E = e + v²/2 is evolved with the work of the same forces at the
  interface velocity, m_i dE_i/dt = Σ_j F_ij · v*_ij: since F_ji = −F_ij and v*_ji = v*_ij,
  Σ_i m_i E_i is conserved to round-off, in time as well (the integrator updates E, not e);
- the continuity equation (23) is replaced by the Lagrangian volume equation of each cloud,
  dV_i/dt = v*_{i+½} − v*_{i−½} (:func:`volume_rate`), V = m/ρ, over the faces the cloud
  shares with its nearest neighbour on either side along x, each moving with the Riemann
  velocity of that pair; a face's velocity is shared by its two clouds, so Σ_i V_i is
  conserved face by face (and in time: the integrator updates V, not ρ). Mass is Σ_i m_i,
  constant. Without it (the earlier form dρ_i/dt = ρ_i Σ_j b_j 2 (v_i − v_c,ij) ∇_iW^R_ij,
  not conservative) a shock left a ΔX-independent density offset behind it (Sod +0.34 %),
  which held the observed order to 0.89–0.90. The faces are a 1D construction (the nearest
  neighbours along x; in more dimensions they would need effective face areas).

PECM's mass-weighted kernel W^P (16)–(18) is *not* used: in an antisymmetric force it breaks
Model 2's exactness (see :func:`antisymmetric_gradient`).

Parameters (array leaves of :class:`~pecm_jax.scheme.Params`): α scales the acoustic impedance
ρc and β the shock term of the two-shock impedance; τ is the CFL number. The other Table III
parameters (δ, ε, g1, g2, η, θ) take no part.
"""

from __future__ import annotations

import dataclasses
from typing import final

import jax.numpy as jnp

from .schemes import Scheme, Side
from .kernels import get_kernel
from .scheme import Options, Params, PairGeometry, corrected_gradient

__all__ = ["GodunovPECM", "midpoint_states", "riemann_two_shock", "antisymmetric_gradient",
           "godunov_rate_terms", "volume_rate", "face_velocity", "volume_consistency",
           "mc_slope", "superbee_slope", "LIMITERS"]


def one_sided_slope_terms(qs_i, qs_j, w, d, M):
    """Per-pair terms of the one-sided least-squares slopes at cloud i of the fields ``qs``
    (d = x_j − x_i, w the pair's weight b_j W_ij): for each field (num₋, num₊), num = Σ w
    (q_j − q_i) d over the side d < 0 or d > 0, then the shared (den₋, den₊), den = Σ w d²; a
    side's slope is num/den (exact for linear q)."""
    lo = jnp.where(M & (d < 0.0), w, 0.0)
    hi = jnp.where(M & (d > 0.0), w, 0.0)
    nums = tuple(((q_j - q_i) * d * lo, (q_j - q_i) * d * hi) for q_i, q_j in zip(qs_i, qs_j))
    return nums + ((d * d * lo, d * d * hi),)


def mc_slope(s_lo, s_hi):
    """The monotonised-central limited slope of the two one-sided slopes (van Leer 1977):
    sign · min(2|s₋|, 2|s₊|, |s₋ + s₊|/2) where they agree in sign, else 0 (an extremum, or a
    jump on one side: first order there). Exact for linear data (s₋ = s₊)."""
    ok = s_lo * s_hi > 0.0
    m = jnp.minimum(jnp.minimum(2.0 * jnp.abs(s_lo), 2.0 * jnp.abs(s_hi)),
                    0.5 * jnp.abs(s_lo + s_hi))
    return jnp.where(ok, jnp.sign(s_lo) * m, 0.0)


def superbee_slope(s_lo, s_hi):
    """The superbee-limited slope of the two one-sided slopes (Roe 1985): where they agree in
    sign, sign · max(min(2|s₋|, |s₊|), min(|s₋|, 2|s₊|)), else 0. The most compressive of
    the TVD limiters: it steepens a smeared jump (a weak shock, a contact) back towards the
    data's own slopes, where MC (:func:`mc_slope`) takes their mean. Exact for linear data."""
    ok = s_lo * s_hi > 0.0
    a, b = jnp.abs(s_lo), jnp.abs(s_hi)
    m = jnp.maximum(jnp.minimum(2.0 * a, b), jnp.minimum(a, 2.0 * b))
    return jnp.where(ok, jnp.sign(s_lo) * m, 0.0)


#: the slope limiter of each ``Options.reconstruct`` (the preset's: superbee)
LIMITERS = {"van_leer": mc_slope, "superbee": superbee_slope}


def midpoint_states(q_i, q_j, s_i, s_j, r):
    """(q_i*, q_j*): the values of clouds i and j extrapolated linearly to the pair's midpoint
    with their limited slopes s_i, s_j (:func:`mc_slope`); r = x_i − x_j. Each moves by at
    most half the pair's jump towards the other, so they lie between q_i and q_j, in order (no
    anti-diffusion on a pair wider than the slopes' stencil). With zero slopes they are q_i and
    q_j (first order)."""
    half = 0.5 * (q_j - q_i)             # half the jump from i towards j

    def clip(a, hj):                     # a move a towards the partner, at most hj, never away
        return jnp.clip(a, jnp.minimum(hj, 0.0), jnp.maximum(hj, 0.0))

    return q_i + clip(-0.5 * s_i * r, half), q_j + clip(0.5 * s_j * r, -half)


def impedances(rho_l, u_l, c_l, rho_r, u_r, c_r, alpha, beta):
    """Two-shock (Dukowicz-type) impedances W_K = ρ_K (α c_K + β max(u_l − u_r, 0)) of the
    left (smaller x) and right states: the acoustic impedance ρc plus a shock term that grows
    with the compression."""
    comp = jnp.maximum(u_l - u_r, 0.0)
    return rho_l * (alpha * c_l + beta * comp), rho_r * (alpha * c_r + beta * comp)


def riemann_two_shock(p_l, u_l, w_l, p_r, u_r, w_r, p_floor, mask):
    """Interface pressure and velocity (P*, u*) of the Riemann problem between a left state
    (at smaller x) and a right state with impedances W_l, W_r (:func:`impedances`):

        P* = (W_r p_l + W_l p_r + W_l W_r (u_l − u_r)) / (W_l + W_r),
        u* = (W_l u_l + W_r u_r + p_l − p_r) / (W_l + W_r).

    With β = 0 it is the acoustic (linearised) solver; with α = 1 and β = (γ + 1)/4 it is exact
    for a symmetric strong-shock collision of an ideal gas (Noh: P* = 4/3). It needs only ρ and
    c, so it holds for any EOS and at an interface of two materials. P* is floored at
    ``p_floor`` (0 between two no-tension materials, −∞ otherwise). Where W_l + W_r vanishes
    (a pair at rest in vacuum) or outside ``mask``, P* = (p_l + p_r)/2, u* = (u_l + u_r)/2
    (double-where: no division by zero in either pass)."""
    du = u_l - u_r
    den = w_l + w_r
    ok = mask & (den > 0.0)
    inv = jnp.where(ok, 1.0 / jnp.where(ok, den, 1.0), 0.0)
    p_star = jnp.where(ok, (w_r * p_l + w_l * p_r + w_l * w_r * du) * inv, 0.5 * (p_l + p_r))
    u_star = jnp.where(ok, (w_l * u_l + w_r * u_r + p_l - p_r) * inv, 0.5 * (u_l + u_r))
    return jnp.maximum(p_star, p_floor), u_star


def face_velocity(v_star, v_i, v_j, c_min, consistency=1.0):
    """The velocity of the face between two neighbouring clouds: the Riemann velocity v*,
    kept within k c_min of the range of the clouds' own velocities, c_min the smaller of their
    sound speeds and k = ``consistency`` (:func:`volume_consistency` of the two clouds, the
    smaller, to the fourth power; 1 where each cloud's volume matches its spacing).

    The linearised solver's pressure-driven part (p_l − p_r)/(W_l + W_r) is unbounded where
    one side has almost no impedance (a cold, light gas struck by a dense one): v* ran 700 m/s
    ahead of both clouds and compressed the light cloud 400-fold while it moved away. And the
    pair force on a cloud scales with its volume, so a cloud whose volume has fallen behind its
    spacing is pushed ever more weakly and compressed ever further: k closes the bound on such
    a cloud's faces until its volume and spacing agree again. Symmetric in the pair, so the
    volumes stay conservative; v* itself wherever it is in range."""
    width = c_min * consistency
    lo = jnp.minimum(v_i, v_j) - width
    hi = jnp.maximum(v_i, v_j) + width
    return jnp.clip(v_star, lo, hi)


def volume_consistency(x, vol, present):
    """min(1, V_i / L_i) of every cloud of a sorted frame: its volume against its spacing,
    L_i the mean distance to the neighbours present on either side (``present``: the clouds
    that are real or ghost, not padding); 1 for a cloud with no neighbour."""
    nxt = jnp.concatenate([present[1:], jnp.zeros(1, bool)]) & present
    prv = jnp.concatenate([jnp.zeros(1, bool), present[:-1]]) & present
    d_hi = jnp.where(nxt, jnp.concatenate([x[1:], x[-1:]]) - x, 0.0)
    d_lo = jnp.where(prv, x - jnp.concatenate([x[:1], x[:-1]]), 0.0)
    n = nxt.astype(x.dtype) + prv.astype(x.dtype)
    spacing = (d_hi + d_lo) / jnp.where(n > 0.0, n, 1.0)
    ok = (n > 0.0) & (spacing > 0.0)
    return jnp.where(ok, jnp.minimum(1.0, vol / jnp.where(ok, spacing, 1.0)), 1.0)


def volume_rate(has_hi, v_hi, has_lo, v_lo, v):
    """dV_i/dt of a cloud from the velocities of its two faces (its nearest neighbours along x):
    the Lagrangian volume equation dV_i/dt = v*_{i+½} − v*_{i−½}, with v* the Riemann velocity
    of each face (:func:`riemann_two_shock`). Each face's velocity is shared by its two clouds,
    so Σ_i V_i changes only by the velocities of the outermost faces: the volume is conserved
    pair by pair, as momentum and energy are, and the post-shock state satisfies the
    Rankine–Hugoniot conditions (no ΔX-independent offset behind a shock; the observed order on
    Sod and Model 1 is 1). A face that is missing (no neighbour within the support, or a gap
    opening: a free surface) moves as the mirror of the cloud's other face about the cloud,
    v_face = 2 v_i − v_other (a cloud with neither keeps its volume)."""
    both = has_hi & has_lo
    return jnp.where(both, v_hi - v_lo,
                     jnp.where(has_lo, 2.0 * (v - v_lo),
                               jnp.where(has_hi, 2.0 * (v_hi - v), 0.0)))


def antisymmetric_gradient(b_i, b_j, grad_ij, grad_ji):
    """G_ij = b_i b_j (∇_iW^R_ij − ∇_jW^R_ji), the geometric factor of the pair force, from the
    corrected kernel with volume weights (eqs. 8–10). G_ji = −G_ij, so the pair forces cancel;
    and with a uniform pressure on a uniform lattice Σ_j G_ij = 0 whatever the densities, so
    Model 2 stays exact. (The mass-weighted W^P of eqs. 16–18 in the same antisymmetric form,
    m_i b_j ∇_iW^P_ij − m_j b_i ∇_jW^P_ji, gives Σ_j G_ij = ΔX Σ_j m_j a_j ∇W_ij ≠ 0 next to
    a density jump: Model 2 then errs by 2–5 %; docs/accurate_scheme.md.)"""
    return b_i * b_j * (grad_ij - grad_ji)


def godunov_rate_terms(p_star, v_star, G):
    """Pair terms of the conservative PECM momentum and energy, before the outer 1/m_i:

        dv_i/dt = −(1/m_i) Σ_j P*_ij G_ij
        dE_i/dt = −(1/m_i) Σ_j P*_ij v*_ij G_ij                   (E = e + v²/2)
    """
    return (-p_star * G, -p_star * v_star * G)


@final
@dataclasses.dataclass(frozen=True)
class GodunovPECM(Scheme):
    """The conservative Godunov-type PECM term set (``Options(terms='godunov')``)."""

    method = "pecm"
    terms = "godunov"
    weights: tuple = ("b",)
    energy: str = "total"
    own_slopes: bool = True
    uses_factor_inputs: bool = False
    faces: bool = True
    self_pair: bool = False     # G_ii = b_i b_i (∇_iW_ii − ∇_iW_ii) = 0: no force on itself
    rate_symmetry: int = -1     # G_ji = −G_ij, P*_ji = P*_ij, v*_ji = v*_ij: each pair once

    def slope_terms(self, I: Side, J: Side, g: PairGeometry):
        """One-sided slopes of v and p (:func:`one_sided_slope_terms`) from the nearest
        neighbour on each side (unit weights: a single pair per side)."""
        M = g.mask
        return one_sided_slope_terms((I["v"], I["p"]), (J["v"], J["p"]),
                                     jnp.ones_like(g.r), -g.r, M)

    def slopes(self, sums, opts: Options) -> dict:
        """The limited slopes of v and p (:data:`LIMITERS` of ``opts.reconstruct``)."""
        (nv_lo, nv_hi), (np_lo, np_hi), (d_lo, d_hi) = sums
        inv = lambda d: jnp.where(d > 0.0, 1.0 / jnp.where(d > 0.0, d, 1.0), 0.0)
        i_lo, i_hi = inv(d_lo), inv(d_hi)
        limit = LIMITERS[opts.reconstruct]
        return {"sv": limit(nv_lo * i_lo, nv_hi * i_hi),
                "sp": limit(np_lo * i_lo, np_hi * i_hi)}

    def cloud_fields(self, f: dict, opts: Options, mats) -> dict:
        """The pressure floor of each cloud's material: 0 for a no-tension material, else the
        pressure its EOS reaches at vanishing density with the cloud's e (0 for an ideal gas,
        −γp∞ for a stiffened gas, −c0²ρ0 for the paper's family): the Riemann problem's P*
        never goes below what the material can hold; and how far each cloud's volume has
        fallen behind its spacing (:func:`volume_consistency`), which bounds its faces."""
        nt = mats.no_tension[f["material"]]
        p_vac = mats.pressure(1e-9 * f["rho"], f["e"], f["material"])
        return {"p_floor": jnp.where(nt, 0.0, jnp.minimum(p_vac, 0.0)).astype(f["p"].dtype),
                "vol_ok": volume_consistency(f["x"], f["b"], f["m"] > 0.0)}

    def pair_riemann(self, I: Side, J: Side, M, r, params: Params, opts: Options):
        """The Riemann problem of the pair (i, j) along its axis s = sign(x_i − x_j), between
        the clouds' midpoint states (:func:`midpoint_states`): (P*, v*, coupled), with P*
        floored at the pair's pressure floor, v* = s u* in the lab frame, and ``coupled``
        False where the pair pulls apart past the floor (a gap opening: the pair's face is a
        free surface) or is no pair."""
        s = jnp.where(r >= 0.0, 1.0, -1.0)
        if opts.reconstruct != "off":
            v_i, v_j = midpoint_states(I["v"], J["v"], I["sv"], J["sv"], r)
            p_i, p_j = midpoint_states(I["p"], J["p"], I["sp"], J["sp"], r)
        else:
            v_i, v_j, p_i, p_j = I["v"], J["v"], I["p"], J["p"]
        # left = j, right = i along s (r = x_i − x_j)
        u_l, u_r = s * v_j, s * v_i
        w_l, w_r = impedances(J["rho"], u_l, J["c"], I["rho"], u_r, I["c"], params.alpha,
                              params.beta)
        floor = jnp.maximum(I["p_floor"], J["p_floor"])
        p_raw, u_star = riemann_two_shock(p_j, u_l, w_l, p_i, u_r, w_r, -jnp.inf, M)
        p_star = jnp.where(M, jnp.maximum(p_raw, floor), 0.0)
        v_star = jnp.where(M, s * u_star, 0.0)
        return p_star, v_star, M & (p_raw >= floor)

    def face_terms(self, I: Side, J: Side, g: PairGeometry, params: Params, opts: Options):
        """(coupled, v*) of the face between cloud i and its neighbour j along x: 1 and the
        Riemann velocity where the two clouds are a coupled pair, else (0, 0) — a free
        surface (:func:`volume_rate`). Symmetric in the pair: with ``kernel_h='h_ij'`` the
        engine evaluates each face once and hands it to both clouds, so Σ V changes only at
        the outermost faces, to the bit."""
        _, v_star, coupled = self.pair_riemann(I, J, g.mask, g.r, params, opts)
        k = jnp.minimum(I["vol_ok"], J["vol_ok"]) ** 4
        v_face = face_velocity(v_star, I["v"], J["v"], jnp.minimum(I["c"], J["c"]), k)
        return (jnp.where(coupled, 1.0, 0.0).astype(v_face.dtype),
                jnp.where(coupled, v_face, 0.0))

    def volume_rate(self, lo, hi, f: dict):
        """dV_i/dt = v*_{i+½} − v*_{i−½} (:func:`volume_rate`)."""
        return volume_rate(hi[0] > 0.5, hi[1], lo[0] > 0.5, lo[1], f["v"])

    def rate_terms(self, I: Side, J: Side, pv: dict, params: Params, opts: Options):
        M, g = pv["M"], pv["g"]
        r = g.r
        # the partner's corrected gradient ∇_jW^R_ji: its own coefficients, r_ji = −r_ij, and
        # the kernel of h_ij (symmetric: ∇_jW_ji = −∇_iW_ij) or of h_j
        if opts.kernel_h == "h_ij":
            w_ji, dw_ji = g.w, -g.dw
        else:
            w, dw = get_kernel(opts.kernel).w_dw(-r, J["h"])
            w_ji, dw_ji = jnp.where(M, w, 0.0), jnp.where(M, dw, 0.0)
        geo_ji = PairGeometry(mask=M, r=-r, w=w_ji, dw=dw_ji)
        grad_ji = corrected_gradient(J["a0_b"], J["a1_b"], geo_ji, opts.n_c)
        G = antisymmetric_gradient(I["b"], pv["b_j"], pv["grad_b"], grad_ji)
        p_star, v_star, _ = self.pair_riemann(I, J, M, r, params, opts)
        return godunov_rate_terms(p_star, v_star, G)

    def finish(self, sums, f: dict):
        dv, dE = sums
        m = f["m"]
        pos = m > 0.0                                   # padding clouds have no mass
        inv_m = jnp.where(pos, 1.0 / jnp.where(pos, m, 1.0), 0.0)
        # dρ/dt = −(ρ/V) dV/dt = −ρ² dV/dt / m (the integrator updates V itself)
        return -f["rho"] * f["rho"] * f["dV"] * inv_m, dv * inv_m, dE * inv_m
