"""The paper's equations: corrections, modularizing factors and discrete rates, one function each.

RKPM (paper §III, eqs. 8–15) and PECM (§IV, eqs. 16–25) are term sets
(:mod:`pecm_jax.rkpm`, :mod:`pecm_jax.pecm`) over the shared pair engine
(:mod:`pecm_jax.engine`), built from the functions here. Every paper equation lives in one
function that cites its number. Where the OCR of the paper is damaged, the reading of
``shared/notes/interpretation.md`` is the default and the alternatives are named options of
:class:`Options`.

Notation: r_ij = x_i − x_j, v_ij = v_i − v_j, ∇_i W_ij = ∂W(r_ij, h_i)/∂x_i, b_j = m_j/ρ_j,
pair means h_ij, c_ij, ρ_ij, ζ_ij, and ρ̂_ij = ρ_iρ_j/(ρ_i + ρ_j).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .exceptions import InputError
from .kernels import get_kernel, sum_components
from .state import Clouds, MaterialTable

__all__ = ["Params", "Options", "PairGeometry", "Rates", "eos", "TABLE_III", "Space", "LINE",
           "VECTOR"]

TABLE_III = dict(tau=0.1, alpha=1.0, beta=2.0, eps=0.01, g1=1.0, g2=1.0, eta=0.01, delta=0.1,
                 theta=0.01)


class Params(eqx.Module):
    """Scheme parameters you may differentiate (array leaves). Defaults: paper Table III."""

    alpha: Float[Array, ""]
    beta: Float[Array, ""]
    eps: Float[Array, ""]
    g1: Float[Array, ""]
    g2: Float[Array, ""]
    eta: Float[Array, ""]
    delta: Float[Array, ""]
    theta: Float[Array, ""]
    tau: Float[Array, ""]

    @staticmethod
    def check(**overrides) -> dict:
        """Table III with ``overrides`` (None: keep Table III's), every value checked: a known
        name, finite, τ in (0, 1], the others ≥ 0 (δ may be negative). Returns name → float."""
        unknown = set(overrides) - set(TABLE_III)
        if unknown:
            raise InputError(f"unknown scheme parameter(s) {sorted(unknown)}; known: {sorted(TABLE_III)}")
        vals = {**TABLE_III, **{k: v for k, v in overrides.items() if v is not None}}
        for k, v in vals.items():
            v = vals[k] = float(v)
            if not math.isfinite(v):
                raise InputError(f"scheme parameter {k} must be finite, got {v}")
            if k == "tau" and not (0.0 < v <= 1.0):
                raise InputError(f"tau must be in (0, 1], got {v}")
            if k != "delta" and v < 0.0:
                raise InputError(f"scheme parameter {k} must be >= 0, got {v}")
        return vals

    @classmethod
    def make(cls, dtype=jnp.float64, **overrides) -> "Params":
        """The parameters (:meth:`check`-ed) as arrays of ``dtype``."""
        vals = cls.check(**overrides)
        return cls(**{k: jnp.asarray(vals[k], dtype=dtype) for k in TABLE_III})

    def astype(self, dtype) -> "Params":
        return Params(**{k: jnp.asarray(getattr(self, k), dtype=dtype) for k in TABLE_III})

    def to_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in TABLE_III}


@dataclasses.dataclass(frozen=True)
class Options:
    """Static (hashable) scheme configuration.

    - ``method``: ``'pecm'`` (eqs. 16–25) or ``'rkpm'`` (eqs. 8–15).
    - ``n_c``: order of the correction polynomial, 0 or 1 (eqs. 9–10, 17–18).
    - ``kernel``: a name in :data:`pecm_jax.kernels.KERNELS`.
    - ``heat_gate_tol``: the heat fluxes (12), (21) act only in compression, where
      μ_ij < −tol·c_ij. A bare sign test on v_ij·r_ij flips on round-off and smears Model 2's
      energy jump (interpretation note); tol = 1e-8 ignores round-off. 0 gives the printed test.
    - ``heat_density``: ρ_* in H^PECM (21): ``'harmonic'`` ρ̂_ij (default: what enters the internal
      energy is dominated by the lighter matter; Model 4 runs) or ``'mean'`` ρ_ij (as printed;
      Model 4 blows up in the first steps).
    - ``pi2_density``: density in Π2 (20): ``'harmonic'`` ρ̂_ij as printed, or ``'mean'`` (study).
    - ``mu_h``: h in μ_ij: ``'h_ij'`` (Monaghan's symmetric form, default) or ``'h_j'`` (print).
    - ``heat_pairs``: ``'all'`` pairs carry heat flux (default, as printed), or ``'same_material'``.
    - ``kernel_h``: the smoothing length of W_ij and ∇_iW_ij (and of the neighbour test):
      ``'h_i'`` (gather, the interpretation note's reading, default) or ``'h_ij'`` = (h_i + h_j)/2
      (symmetric: ∇_iW_ij = −∇_jW_ji; a cloud with a small h still sees a neighbour with a large
      one, which matters where the spacing jumps, e.g. at Sod's contact).
    - ``gradient``: how ∇W^X is formed: ``'frozen'`` differentiates the corrected kernel with its
      correction coefficients held fixed (for n_c = 0: C_i ∇W_ij; keeps Model 2 exact);
      ``'renormalised'`` divides that gradient by κ_i = −Σ_j ω_j r_ij ∇_iW^X_ij (ω_j the weight of
      its correction: b_j for W^R, m_j for W^P), so that the gradient of a linear field is exact
      on any cloud arrangement (:func:`gradient_renormalisation`; an extension, not in the paper).
    - ``pressure``: the pressure in the PECM momentum equation (24): ``'p_j'`` as printed, or
      ``'difference'``, p_j − p_i (an extension: the same wherever Σ_j b_j ∇_iW^P_ij = 0, e.g.
      on a uniform lattice; on a distorted one it keeps a large background pressure out of the
      force). With ``gradient='renormalised'`` it makes smooth flow second order at the paper's
      h0 = 1.5 ΔX (docs/order.md). RKPM's symmetric form (14) is unaffected.
    - ``reconstruct``: the pair differences that drive the artificial terms — v_ij in μ_ij and
      the compression gates of Π (11, 19, 20) and H (12, 21), e_i − e_j in H, p_i − p_j in Φ
      (22) — are ``'off'``: the raw differences (as printed), or ``'van_leer'``: differences of
      the values reconstructed linearly to the pair's midpoint with van Leer-limited cloud
      gradients (:func:`limited_difference`; an extension). In smooth flow they are O(h³), so
      the artificial terms no longer make the scheme first order; across a jump the limiter
      gives the raw difference back. The physical terms (v_ij in 23–25) are unchanged. With
      ``terms='godunov'`` it selects the limiter of the midpoint states of the pair Riemann
      problem: ``'van_leer'`` (van Leer's monotonised central) or ``'superbee'`` (Roe's, the
      preset's; only there).
    - ``terms``: PECM's pair terms — ``'paper'``: the factors (19)–(22) and rates (23)–(25) as
      printed (:class:`pecm_jax.pecm.PECM`), or ``'godunov'``: the conservative Godunov-type
      PECM of the ``accurate`` preset (:class:`pecm_jax.gpecm.GodunovPECM`; an extension: a
      pairwise Riemann problem in place of Π, Φ and H, antisymmetric pair forces of the
      volume-weighted corrected kernel (8)–(10), total energy evolved, volumes through Riemann
      faces; docs/accurate_scheme.md).
      Only for ``method='pecm'``.
    """

    method: str = "pecm"
    n_c: int = 0
    kernel: str = "cubic_spline"
    heat_gate_tol: float = 1e-8
    heat_density: str = "harmonic"
    pi2_density: str = "harmonic"
    mu_h: str = "h_ij"
    heat_pairs: str = "all"
    gradient: str = "frozen"
    kernel_h: str = "h_i"
    pressure: str = "p_j"
    reconstruct: str = "off"
    terms: str = "paper"

    def __post_init__(self):
        choices = dict(method=("pecm", "rkpm"), n_c=(0, 1), heat_density=("harmonic", "mean"),
                       pi2_density=("harmonic", "mean"), mu_h=("h_ij", "h_j"),
                       heat_pairs=("all", "same_material"), gradient=("frozen", "renormalised"),
                       kernel_h=("h_i", "h_ij"), pressure=("p_j", "difference"),
                       reconstruct=("off", "van_leer", "superbee"), terms=("paper", "godunov"))
        for k, allowed in choices.items():
            if getattr(self, k) not in allowed:
                raise InputError(f"option {k} must be one of {allowed}, got {getattr(self, k)!r}")
        if self.reconstruct == "superbee" and self.terms != "godunov":
            raise InputError("option reconstruct='superbee' is a slope limiter of "
                             "terms='godunov' (the accurate preset); the paper's terms "
                             "reconstruct with 'van_leer' or 'off'")
        get_kernel(self.kernel)
        if self.terms != "paper" and self.method != "pecm":
            raise InputError(f"option terms={self.terms!r} is a PECM term set; method "
                             f"{self.method!r} takes terms='paper'")
        if not (self.heat_gate_tol >= 0.0):
            raise InputError(f"heat_gate_tol must be >= 0, got {self.heat_gate_tol}")


@dataclasses.dataclass(frozen=True)
class Space:
    """How the equations' vector products are formed. ``LINE`` (the 1D engine): r_ij, v_ij and
    ∇W are scalars, a·b and s a are plain products. ``VECTOR`` (d ≥ 2, and the d-dimensional
    engine in d = 1): vectors carry a trailing axis of length d; a·b sums over it and a scalar
    s (without that axis) scales a vector. Each equation is written once with these, so that
    its 1D form is the same arithmetic, in the same order, as its scalar form."""

    vector: bool

    def dot(self, a, b):
        """a · b."""
        return sum_components(a * b) if self.vector else a * b

    def scale(self, s, a):
        """s a for a scalar s and a vector a."""
        return s[..., None] * a if self.vector else s * a

    def div(self, a, s):
        """a / s for a vector a and a scalar s."""
        return a / s[..., None] if self.vector else a / s

    def norm2(self, a):
        """|a|²."""
        return sum_components(a * a) if self.vector else a**2

    def lift(self, mask):
        """A per-pair mask broadcast against a vector."""
        return mask[..., None] if self.vector else mask


LINE = Space(vector=False)
VECTOR = Space(vector=True)


class PairGeometry(eqx.Module):
    """r_ij = x_i − x_j, W(r_ij, h) and ∂W(r_ij, h)/∂x_i of a set of pairs, and their mask
    (h = h_i, or h_ij = (h_i + h_j)/2 for ``kernel_h='h_ij'``); zero where masked."""

    mask: Array
    r: Array
    w: Array
    dw: Array


def _safe_div(num, den, mask, sp: Space | None = None):
    """num/den where mask, 0 elsewhere, with a safe denominator (double-where); with ``sp``
    the numerator is a vector of that space and the denominator a scalar."""
    den_safe = jnp.where(mask, den, 1.0)
    if sp is None:
        return jnp.where(mask, num / den_safe, 0.0)
    return jnp.where(sp.lift(mask), sp.div(num, den_safe), 0.0)


def moments(weight_j, geo: PairGeometry, n_c: int):
    """Per-offset terms of the moments Σ_j ω_j W_ij r_ij^k, k = 0 … 2n_c."""
    ww = weight_j * geo.w
    if n_c == 0:
        return (ww,)
    return (ww, ww * geo.r, ww * geo.r * geo.r)


def correction_coefficients(mom, n_c: int):
    """Solve the consistency conditions Σ_j ω_j C_ij W_ij r_ij^k = δ_k0 (k = 0 … n_c) for the
    correction polynomial C_ij = a0_i + a1_i r_ij from the summed moments; returns (a0, a1).

    Eqs. (9)–(10) with ω_j = b_j (RKPM); eqs. (17)–(18) with ω_j = b_j ρ_j = m_j (PECM). For
    n_c = 1 a cloud whose moment matrix is singular (fewer than two distinct neighbours, e.g. an
    isolated free-surface cloud) falls back to n_c = 0.
    """
    m0 = mom[0]
    pos = m0 > 0.0
    a0_shepard = jnp.where(pos, 1.0 / jnp.where(pos, m0, 1.0), 0.0)
    if n_c == 0:
        return a0_shepard, jnp.zeros_like(m0)
    m1, m2 = mom[1], mom[2]
    det = m0 * m2 - m1**2
    ok = det > 1e-10 * jnp.maximum(m0 * m2, jnp.finfo(det.dtype).tiny)
    det_safe = jnp.where(ok, det, 1.0)
    return jnp.where(ok, m2 / det_safe, a0_shepard), jnp.where(ok, -m1 / det_safe, 0.0)


def singular_moments(mom, n_c: int):
    """Where the n_c = 1 moment matrix of eqs. (9)–(10) / (17)–(18) is singular (its
    determinant below 1e-10 of m0·m2: fewer than two distinct neighbours), so that
    :func:`correction_coefficients` falls back to n_c = 0 there; all False for n_c = 0."""
    m0 = mom[0]
    if n_c == 0:
        return jnp.zeros(m0.shape, bool)
    m1, m2 = mom[1], mom[2]
    det = m0 * m2 - m1**2
    return ~(det > 1e-10 * jnp.maximum(m0 * m2, jnp.finfo(det.dtype).tiny))


# ----- the correction in d dimensions (the (d + 1) × (d + 1) moment system) ---------------------

def moment_terms(weight_j, w, r, h_i, mask):
    """ω_j W_ij P_ij P_ijᵀ of each pair, P_ij = (1, **r**_ij/h_i): the terms of the moment system
    of eqs. (9)–(10) (ω_j = b_j) and (17)–(18) (ω_j = m_j) for n_c = 1 in d dimensions, in any
    layout: ``weight_j``, ``w``, ``mask`` of the pairs' shape, ``r`` with a trailing d, ``h_i``
    broadcastable to the pairs. Scaling r by h_i keeps M dimensionless (its conditioning
    independent of the units); returns the pairs' shape + (d+1, d+1)."""
    p = jnp.concatenate([jnp.ones(r.shape[:-1] + (1,), r.dtype), r / h_i[..., None]], axis=-1)
    ww = jnp.where(mask, weight_j * w, 0.0)
    return ww[..., None, None] * p[..., :, None] * p[..., None, :]


def moment_matrix(weight_j, w, r, h_i, mask):
    """M_i = Σ_j ω_j W_ij P_ij P_ijᵀ (eqs. 9–10, 17–18 for n_c = 1 in d dimensions) over a
    neighbour table: ``weight_j``, ``w``, ``mask`` of shape (N, K), ``r`` (N, K, d), ``h_i``
    (N,); the sum over each row of :func:`moment_terms`. Returns (N, d+1, d+1)."""
    return jnp.sum(moment_terms(weight_j, w, r, h_i[:, None], mask), axis=1)


def _eliminate(m, rhs=None):
    """Gaussian elimination of a batch of symmetric (d+1) × (d+1) moment matrices (d + 1 ≤ 4),
    unrolled over the rows and vectorised over the clouds (a batched LAPACK call costs
    microseconds a matrix on the CPU): the pivots (whose product is det M), and, given
    ``rhs`` (…, d+1), the solution of M a = rhs. No row exchanges: M is positive semidefinite,
    so the pivots are ≥ 0, and a matrix with a pivot that is not positive is singular (the
    caller keeps the solve away from it, double-where)."""
    n1 = m.shape[-1]
    a = [[m[..., r, c] for c in range(n1)] for r in range(n1)]
    b = None if rhs is None else [rhs[..., r] for r in range(n1)]
    piv = []
    for k in range(n1):
        p = a[k][k]
        piv.append(p)
        ok = p > 0.0
        inv_p = jnp.where(ok, 1.0 / jnp.where(ok, p, 1.0), 0.0)
        for r in range(k + 1, n1):
            f = a[r][k] * inv_p
            a[r] = [a[r][c] - f * a[k][c] for c in range(n1)]
            if b is not None:
                b[r] = b[r] - f * b[k]
    if b is None:
        return piv, None
    x = [None] * n1
    for k in reversed(range(n1)):
        acc = b[k]
        for c in range(k + 1, n1):
            acc = acc - a[k][c] * x[c]
        ok = piv[k] > 0.0
        x[k] = jnp.where(ok, acc / jnp.where(ok, piv[k], 1.0), 0.0)
    return piv, jnp.stack(x, axis=-1)


def singular_moment_matrix(m, rtol: float = 1e-10):
    """Where the d-dimensional moment matrix of :func:`moment_matrix` is singular: det M below
    ``rtol`` of the product of its diagonal (the test of :func:`singular_moments` in 1D,
    det < 1e-10 m0 m2; the ratio is 1 for a diagonal M and 0 when the neighbours do not span
    the d directions, e.g. clouds on a line in 2D), so that :func:`correction_coefficients_nd`
    falls back to n_c = 0."""
    m = jax.lax.stop_gradient(m)
    piv, _ = _eliminate(m)
    det, diag = piv[0], m[..., 0, 0]
    for k in range(1, m.shape[-1]):
        det, diag = det * piv[k], diag * m[..., k, k]
    return ~(det > rtol * jnp.maximum(diag, jnp.finfo(m.dtype).tiny))


def correction_coefficients_nd(m, singular):
    """The correction C_ij = a0_i + a1_i · r_ij/h_i that satisfies the consistency conditions
    Σ_j ω_j C_ij W_ij P_ij = e_0 (eqs. 9–10, 17–18 with n_c = 1 in d dimensions): (a0, a1) =
    M_i⁻¹ e_0 (:func:`_eliminate`); where ``singular``, the n_c = 0 correction a0 = 1/M_00,
    a1 = 0 (double-where: the solve never sees a singular matrix). Returns a0 (N,) and a1
    (N, d)."""
    n1 = m.shape[-1]
    eye = jnp.eye(n1, dtype=m.dtype)
    m_safe = jnp.where(singular[:, None, None], eye, m)
    e0 = jnp.zeros((m.shape[0], n1), m.dtype).at[:, 0].set(1.0)
    _, a = _eliminate(m_safe, e0)
    m00 = m[:, 0, 0]
    pos = m00 > 0.0
    shepard = jnp.where(pos, 1.0 / jnp.where(pos, m00, 1.0), 0.0)
    a0 = jnp.where(singular, shepard, a[:, 0])
    a1 = jnp.where(singular[:, None], 0.0, a[:, 1:])
    return a0, a1


def corrected_kernel_nd(a0, a1, w, dw, r, h_i):
    """W^X_ij = C_ij W_ij and its gradient with the coefficients held fixed (eqs. 8, 16 in d
    dimensions): ∇_i W^X_ij = C_ij ∇_iW_ij + W_ij a1_i / h_i, with C_ij = a0_i + a1_i · r_ij/h_i.
    ``w`` of the pairs' shape, ``dw`` and ``r`` with a trailing d; ``a0``, ``h_i`` (and ``a1``
    with its trailing d) broadcastable to the pairs, or per cloud over a table ((N,) and (N, d)
    against (N, K)). Returns (W^X, ∇W^X)."""
    if a0.ndim < w.ndim:                  # per cloud, over the rows of a table
        a0, a1, h_i = a0[:, None], a1[:, None, :], h_i[:, None]
    inv_h = 1.0 / h_i
    c = a0 + sum_components(a1 * r) * inv_h
    return c * w, c[..., None] * dw + (w * inv_h)[..., None] * a1


def corrected_gradient(a0, a1, geo: PairGeometry, n_c: int):
    """∇_i W^X_ij of the corrected kernel W^X = (a0 + a1 r_ij) W_ij (eqs. 8, 16) with the
    coefficients held fixed: (a0 + a1 r) ∇W + a1 W. For n_c = 0 this is C_i ∇_iW_ij: with it,
    Σ_j b_j ∇_iW_ij = 0 on a uniform lattice and Model 2 has zero rates (interpretation note)."""
    if n_c == 0:
        return a0 * geo.dw
    return (a0 + a1 * geo.r) * geo.dw + a1 * geo.w


def renormalisation_moments(weight_j, geo: PairGeometry, n_c: int):
    """Per-offset terms of Σ_j ω_j r_ij ∂W_ij (and, for n_c = 1, Σ_j ω_j r_ij² ∂W_ij)."""
    s1 = weight_j * geo.r * geo.dw
    return (s1,) if n_c == 0 else (s1, s1 * geo.r)


def gradient_renormalisation(coef, mom, srm, n_c: int):
    """The correction coefficients (a0, a1) divided by κ_i = −Σ_j ω_j r_ij ∇_iW^X_ij, which makes
    −Σ_j ω_j r_ij ∇_iW^X_ij = 1: the corrected gradient of f = x is then exact whatever the
    lattice (with the frozen gradient it is 0.984 on a uniform lattice at h0 = 1.5 ΔX, see
    docs/order.md). ``mom``: the moments of :func:`moments`; ``srm``: those of
    :func:`renormalisation_moments`. Where κ_i ≤ 0.1 (a cloud with almost no neighbours on one
    side) the gradient is left as it is (double-where: no division by a small κ)."""
    a0, a1 = coef
    kappa = -a0 * srm[0] if n_c == 0 else -(a0 * srm[0] + a1 * (srm[1] + mom[1]))
    ok = kappa > 0.1
    inv = jnp.where(ok, 1.0 / jnp.where(ok, kappa, 1.0), 1.0)
    return a0 * inv, a1 * inv


def rkpm_kernel_gradient(coef_b, geo: PairGeometry, n_c: int):
    """∇_i W^RKPM_ij (eqs. 8–10), coefficients from the consistency Σ_j b_j C_ij W_ij r_ij^k = δ_k0."""
    return corrected_gradient(*coef_b, geo, n_c)


def pecm_kernel_gradient(coef_m, geo: PairGeometry, n_c: int):
    """∇_i W^PECM_ij (eqs. 16–18), coefficients from Σ_j b_j ρ_j C_ij W_ij r_ij^k = δ_k0."""
    return corrected_gradient(*coef_m, geo, n_c)


def mu_ij(v_ij, r, h_pair, h_ij, eps, mask, sp: Space = LINE):
    """μ_ij = h v_ij · r_ij / (|r_ij|² + ε h_ij²) (definitions under eq. 12; ε as in Table III)."""
    return _safe_div(sp.dot(sp.scale(h_pair, v_ij), r), sp.norm2(r) + eps * h_ij**2, mask)


def compression_gate(v_ij, r, mask, sp: Space = LINE):
    """The printed switch of eqs. (11), (19), (20): active where v_ij · r_ij < 0."""
    return mask & (sp.dot(v_ij, r) < 0.0)


def heat_gate(mu, c_ij, tol, mask):
    """Switch of the heat fluxes (12), (21): compression beyond round-off, μ_ij < −tol·c_ij."""
    return mask & (mu < -tol * c_ij)


def artificial_pressure_core(mu, c_ij, alpha, beta):
    """(−α c_ij μ_ij + β μ_ij²), the common bracket of eqs. (11), (19), (20)."""
    return -alpha * c_ij * mu + beta * mu**2


def pi_sph(mu, c_ij, rho_ij, alpha, beta, gate):
    """Π^SPH_ij (eq. 11) = (−α c_ij μ_ij + β μ_ij²)/ρ_ij in compression, else 0."""
    return jnp.where(gate, artificial_pressure_core(mu, c_ij, alpha, beta) / rho_ij, 0.0)


def pi_pecm_1(mu, c_ij, rho_ij, alpha, beta, gate):
    """Π^PECM_ij,1 (eq. 19) = (−α c_ij μ_ij + β μ_ij²) ρ_ij in compression, else 0."""
    return jnp.where(gate, artificial_pressure_core(mu, c_ij, alpha, beta) * rho_ij, 0.0)


def pi_pecm_2(mu, c_ij, rho_hat, alpha, beta, gate):
    """Π^PECM_ij,2 (eq. 20) = (−α c_ij μ_ij + β μ_ij²) ρ̂_ij in compression, else 0."""
    return jnp.where(gate, artificial_pressure_core(mu, c_ij, alpha, beta) * rho_hat, 0.0)


def zeta(h, c, div_v, g1, g2):
    """ζ_i = g1 h_i c_i + g2 h_i² (|∇·v|_i − (∇·v)_i) (definitions under eq. 12)."""
    return g1 * h * c + g2 * h**2 * (jnp.abs(div_v) - div_v)


def heat_flux_sph(zeta_ij, e_ij, r, rho_ij, h_ij, eta, gate, sp: Space = LINE):
    """H^SPH_ij (eq. 12, OCR-repaired) = 2 ζ_ij (e_i − e_j) **r**_ij / [ρ_ij (|r_ij|² + η h_ij²)]
    (a vector in d ≥ 2; it enters eq. 15 through · ∇W)."""
    return _safe_div(sp.scale(2.0 * zeta_ij * e_ij, r), rho_ij * (sp.norm2(r) + eta * h_ij**2),
                     gate, sp)


def heat_flux_pecm(zeta_ij, rho_star, e_ij, r, h_ij, eta, gate, sp: Space = LINE):
    """H^PECM_ij (eq. 21, OCR-repaired) = ζ_ij ρ_* (e_i − e_j) **r**_ij / (|r_ij|² + η h_ij²)
    (a vector in d ≥ 2; it enters eq. 25 through · ∇W)."""
    return _safe_div(sp.scale(zeta_ij * rho_star * e_ij, r), sp.norm2(r) + eta * h_ij**2, gate,
                     sp)


def velocity_factor(p_ij, r, h_ij, c_ij, rho_ij, delta, theta, mask, sp: Space = LINE):
    """Φ^PECM_ij (eq. 22) = δ h_ij (p_i − p_j) **r**_ij / (|r_ij|² + θ h_ij²) / c_ij / ρ_ij (a
    velocity, a vector in d ≥ 2, added to v_ij in eqs. 23 and 25)."""
    return _safe_div(sp.scale(delta * h_ij * p_ij, r),
                     (sp.norm2(r) + theta * h_ij**2) * c_ij * rho_ij, mask, sp)


def limited_difference(f_ij, g_i, g_j, r):
    """f_i − f_j of the values reconstructed to the pair's midpoint, f_i − ½ φ g_i r_ij and
    f_j + ½ φ g_j r_ij, with van Leer's limiter φ = 4 a_i a_j / (a_i + a_j)² (a = g r_ij, the
    jumps the two gradients predict over the pair; φ = 1 where they agree, → 0 where they differ
    in size, 0 where they differ in sign), clipped to lie between 0 and the raw jump. Used with
    ``Options(reconstruct='van_leer')``."""
    a_i, a_j = g_i * r, g_j * r
    prod = a_i * a_j
    # φ = 4 (a_i/s)(a_j/s), s = a_i + a_j: the derivative then holds s⁻², not s⁻⁴, which stays
    # finite in float32 for the jumps of Pa-scale pressures; below prod = √(smallest normal)
    # (float32: 1e-19) φ is taken as 0, where its term ½ φ s is below 1e-9 anyway: a product
    # the CPU flushes to zero would otherwise leave 0/0 in the gradient (double where).
    ok = prod > jnp.sqrt(jnp.finfo(jnp.result_type(prod)).tiny)
    s = jnp.where(ok, a_i + a_j, 1.0)
    phi = jnp.where(ok, 4.0 * (a_i / s) * (a_j / s), 0.0)
    rec = f_ij - 0.5 * phi * (a_i + a_j)
    # the midpoint values stay between f_i and f_j: the reconstructed jump keeps the raw jump's
    # sign and is no larger (no anti-diffusion where a jump is spread over several clouds)
    return jnp.where(rec * f_ij > 0.0, jnp.sign(f_ij) * jnp.minimum(jnp.abs(rec), jnp.abs(f_ij)),
                     0.0)


def divergence_term(b_j, v_ij, grad_r, sp: Space = LINE):
    """Pair term of (∇·v)_i = −Σ_j b_j v_ij · ∇_i W^RKPM_ij (used in ζ)."""
    return sp.dot(sp.scale(-b_j, v_ij), grad_r)


def rkpm_rate_terms(m_j, pp, v_ij, pi, h_flux, grad_r, sp: Space = LINE):
    """Pair terms of the RKPM discrete equations (13)–(15); ``pp`` = p_i/ρ_i² + p_j/ρ_j².

    dρ_i/dt = Σ_j m_j v_ij · ∇_iW^R_ij                                             (13)
    dv_i/dt = −Σ_j m_j (p_i/ρ_i² + p_j/ρ_j² + Π_ij) ∇_iW^R_ij                      (14)
    de_i/dt = ½ Σ_j m_j [(p_i/ρ_i² + p_j/ρ_j² + Π_ij) v_ij + H_ij] · ∇_iW^R_ij     (15)
    """
    force = pp + pi
    return (sp.dot(sp.scale(m_j, v_ij), grad_r), sp.scale(-m_j * force, grad_r),
            sp.dot(sp.scale(0.5 * m_j, sp.scale(force, v_ij) + h_flux), grad_r))


def pecm_rate_terms(b_j, p_i, p_j, v_ij, phi, pi1, pi2, h_flux, grad_r, grad_p,
                    sp: Space = LINE):
    """Pair terms of the PECM discrete equations (23)–(25), without the outer ρ_i, 1/ρ_i.

    dρ_i/dt = ρ_i Σ_j b_j (v_ij + Φ_ij) · ∇_iW^R_ij                                 (23)
    dv_i/dt = −Σ_j b_j (p_j + Π_ij,1) ∇_iW^P_ij                                      (24)
    de_i/dt = (1/ρ_i) Σ_j b_j [(p_i + Π_ij,2)(v_ij + Φ_ij) + H_ij] · ∇_iW^R_ij       (25)
    """
    vphi = v_ij + phi
    return (sp.dot(sp.scale(b_j, vphi), grad_r), sp.scale(-b_j * (p_j + pi1), grad_p),
            sp.dot(sp.scale(b_j, sp.scale(p_i + pi2, vphi) + h_flux), grad_r))


class Rates(eqx.Module):
    """Time derivatives of every cloud. ``E``: for a scheme that evolves the total specific
    energy E = e + v²/2 (conservative in time as well, :mod:`pecm_jax.integrate`), dE/dt, with
    ``e`` then dE/dt − v dv/dt; ``None`` for schemes that evolve e. ``V``: for a scheme that
    evolves each cloud's volume V = m/ρ (conservatively in time as well), dV/dt, with ``rho``
    then −(ρ/V) dV/dt; ``None`` for schemes that evolve ρ."""

    x: Array
    v: Array
    rho: Array
    e: Array
    h: Array
    E: Array | None = None
    V: Array | None = None
    #: the real clouds whose n_c = 1 moment matrix was singular, so that their correction fell
    #: back to n_c = 0 (:func:`singular_moments`; an int32 count, 0 for n_c = 0)
    fallback: Array | None = None


def eos(clouds: Clouds, mats: MaterialTable):
    """Pressure and sound speed of every cloud from its material's EOS."""
    return mats.pressure_and_sound_speed(clouds.rho, clouds.e, clouds.material)
