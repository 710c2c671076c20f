"""The pair engine in d = 1, 2, 3 dimensions: the schemes' pair terms over a neighbour table.

The same contract as the 1D window engine (:mod:`pecm_jax.engine`): a scheme
(:class:`pecm_jax.schemes.Scheme`) supplies ``term(I, J, M)`` and its flags, the engine
evaluates them. Here the pairs are the rows of a :class:`~pecm_jax.cells.NeighbourTable`
(cloud i's partners in ``idx[i, :]``, padded with N): the i side of a term is a per-cloud array
broadcast over the row (shape (N, 1) or (N, 1, d)), the j side the gathered partners ((N, K) or
(N, K, d)), the mask the kernel test ``sees``, and the sum runs over the row. Vectors (x, v, the
pair separation **r**_ij, ∇W) carry a trailing axis of length d, and the equations form their
products through :data:`pecm_jax.scheme.VECTOR` (the pair values hand it to the terms as
``pv['sp']``), so each equation is still the one function of :mod:`pecm_jax.scheme`.

Passes, as in 1D: (1) the correction moments of each weight (n_c = 0: M_00; n_c = 1: the
(d + 1) × (d + 1) system of :func:`~pecm_jax.scheme.moment_matrix`), solved per cloud, with the
singular case counted; (2) for the paper's factors, the velocity divergence that ζ reads;
(3) the rates.

The smoothing length follows the volume in d dimensions: h ∝ (m/ρ)^(1/d), so dh/dt =
−(h/(d ρ)) dρ/dt (in d = 1 the paper's −(h/ρ) dρ/dt; docs/interpretation.md).

What is one-dimensional only (refused here with an error that says so): the accurate preset
(``terms='godunov'``: its volumes go through the two nearest faces), the limited reconstruction
and the renormalised gradient.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .cells import NeighbourTable, PairList
from .engine import _inexact, factor_inputs
from .neighbours import materialise
from .exceptions import InputError
from .kernels import get_kernel
from .registry import scheme_for
from .scheme import (VECTOR, Options, PairGeometry, Params, Rates, correction_coefficients_nd,
                     corrected_kernel_nd, divergence_term, eos, moment_terms,
                     singular_moment_matrix, zeta)
from .schemes import Scheme, Side
from .state import Clouds, MaterialTable

__all__ = ["TableFrame", "PairFrame", "check_options_nd", "pair_separation", "evaluate_rates_nd"]

# the values of the padding row (index N) that empty table slots gather: finite, and masked out
_PAD = dict(rho=1.0, h=1.0, m=0.0, b=0.0, c=1.0)


def check_options_nd(opts: Options, dim: int):
    """Refuse, with a message that says why, what the d-dimensional engine does not run."""
    if opts.terms == "godunov":
        raise InputError(
            f"the accurate preset (terms='godunov') is one-dimensional: its volume update goes "
            f"through the two nearest faces along x; in d = {dim} run the paper's PECM or RKPM "
            "(its d-dimensional form is the next issue)")
    if opts.reconstruct != "off":
        raise InputError(f"reconstruct={opts.reconstruct!r} is one-dimensional in this version "
                         f"(d = {dim}); use reconstruct='off'")
    if opts.gradient != "frozen":
        raise InputError(f"gradient={opts.gradient!r} is one-dimensional in this version "
                         f"(d = {dim}); use gradient='frozen'")


def pair_separation(x_i, x_j, box):
    """**r**_ij = x_i − x_j, the minimum image along the periodic axes of ``box`` (per axis
    None or (lo, hi))."""
    r = x_i - x_j
    if box is None or all(b is None for b in box):
        return r
    cols = []
    for a, b in enumerate(box):
        ra = r[..., a]
        if b is not None:
            length = b[1] - b[0]
            ra = ra - length * jnp.round(ra / length)
        cols.append(ra)
    return jnp.stack(cols, axis=-1)


class TableFrame:
    """Per-cloud fields and the pair passes over a neighbour table: ``pass_(term)`` is
    Σ_k term(I, J, M)[i, k] for every cloud i (a pytree of per-pair arrays summed over the row).
    Each field's partner values are gathered once per frame into a buffer of their own
    (:func:`~pecm_jax.neighbours.materialise`: XLA's CPU fusion would otherwise repeat the
    gather in every consumer). Gathering the fields packed as the rows of one (N, F) array was
    measured slower (the consumers then read strided columns)."""

    def __init__(self, table, fields: dict, box=None, cache=None, batch_axis=None):
        self.table, self.fields, self.box = table, dict(fields), box
        self.batch_axis = batch_axis
        self.n = next(iter(fields.values())).shape[0]
        self.mask = self._mask()
        self._cache = cache if cache is not None else {}

    def _mask(self):
        return self.table.sees

    def with_fields(self, **more):
        return type(self)(self.table, {**self.fields, **more}, self.box, dict(self._cache),
                          self.batch_axis)

    def _gathered(self, side, a, name):
        pad = jnp.full((1,) + a.shape[1:], _PAD.get(name, 0), a.dtype)
        return jnp.concatenate([a, pad])[self.table.idx]

    def _take(self, side, name):
        key = (side, name)
        if key not in self._cache:
            g = self._gathered(side, self.fields[name], name)
            self._cache[key] = (materialise(g, g.reshape(-1), self.batch_axis) if _inexact(g)
                                else g)
        return self._cache[key]

    def sides(self):
        i_side = Side(lambda k: self.fields[k][:, None])
        j_side = Side(lambda k: self._take("j", k))
        return i_side, j_side

    def total(self, out):
        """Σ over each cloud's pairs of a pytree of per-pair arrays."""
        return jax.tree_util.tree_map(lambda a: jnp.sum(a, axis=1), out)

    def pass_(self, term, aux=None):
        i_side, j_side = self.sides()
        out = term(i_side, j_side, self.mask) if aux is None else term(i_side, j_side,
                                                                       self.mask, aux)
        return self.total(out)


class PairFrame(TableFrame):
    """Per-cloud fields and the pair passes over a :class:`~pecm_jax.cells.PairList`: both
    sides are gathers of the list's (i, j), each materialised once per frame, and the sums
    over each cloud's pairs are segment sums over the sorted i."""

    def _mask(self):
        return self.table.mask

    def _gathered(self, side, a, name):
        return a[getattr(self.table, side)]

    def sides(self):
        return Side(lambda k: self._take("i", k)), Side(lambda k: self._take("j", k))

    def total(self, out):
        seg = lambda a: jax.ops.segment_sum(a, self.table.i, num_segments=self.n,
                                            indices_are_sorted=True)
        return jax.tree_util.tree_map(seg, out)


def evaluate_rates_nd(clouds: Clouds, table: NeighbourTable | PairList, mats: MaterialTable, params: Params,
                      opts: Options, scheme: Scheme | None = None, box=None,
                      batch_axis: str | None = None) -> Rates:
    """Time derivatives of (**x**, **v**, ρ, e, h) of every cloud in d dimensions (``clouds.x``
    and ``clouds.v`` of shape (N, d)) over the neighbour ``table``
    (:func:`pecm_jax.cells.find_neighbours`, :func:`~pecm_jax.cells.find_gather`) or pair list
    (:func:`pecm_jax.cells.find_pair_list`): d**x**/dt = **v**, dh/dt = −(h/(d ρ)) dρ/dt, and
    the scheme's dρ/dt, d**v**/dt, de/dt from its pair terms. ``box``: the periodic axes (as in
    :func:`~pecm_jax.cells.find_neighbours`). The table's overflow flag is not read here: the
    integrator carries it in the run's status. ``batch_axis``: the name of a ``jax.vmap`` the
    evaluation runs under (the model's), so that its buffers' conds stay branches
    (:func:`~pecm_jax.neighbours.materialise`). Returns, as in 1D, the count of real clouds
    whose n_c = 1 correction fell back to n_c = 0 (``Rates.fallback``)."""
    if clouds.x.ndim != 2:
        raise InputError(f"the d-dimensional engine takes positions of shape (N, d), got "
                         f"{tuple(clouds.x.shape)}")
    dim = clouds.x.shape[1]
    check_options_nd(opts, dim)
    scheme = scheme_for(opts) if scheme is None else scheme
    if (scheme.method, scheme.terms) != (opts.method, opts.terms):
        raise ValueError(f"scheme {type(scheme).__name__} is for method={scheme.method!r}, "
                         f"terms={scheme.terms!r}; the options say method={opts.method!r}, "
                         f"terms={opts.terms!r}")
    kernel = get_kernel(opts.kernel)
    sp = VECTOR
    p, c = eos(clouds, mats)
    rho, h = clouds.rho, clouds.h
    f = dict(x=clouds.x, rho=rho, v=clouds.v, e=clouds.e, h=h, c=c, b=clouds.m / rho,
             m=clouds.m, p=p)
    f.update(scheme.cloud_fields({**f, "material": clouds.material}, opts, mats))
    if opts.heat_pairs == "same_material":
        f["mat"] = clouds.material
    frame = PairFrame if isinstance(table, PairList) else TableFrame
    fr = frame(table, f, box, batch_axis=batch_axis)
    n_c = opts.n_c

    def pair_geometry_nd(I, J, M):
        r = jnp.where(M[..., None], pair_separation(I["x"], J["x"], box), 0.0)
        hk = jnp.broadcast_to(I["h"] if opts.kernel_h == "h_i" else 0.5 * (I["h"] + J["h"]),
                              M.shape)
        w, dw = kernel.w_dw_nd(r, hk)
        return PairGeometry(mask=M, r=r, w=jnp.where(M, w, 0.0),
                            dw=jnp.where(M[..., None], dw, 0.0))

    # the geometry of every pair, computed once into buffers of its own and read by each pass
    i_side, j_side = fr.sides()
    g_all = pair_geometry_nd(i_side, j_side, fr.mask)
    g_all = PairGeometry(mask=fr.mask, **dict(zip(("r", "w", "dw"), materialise(
        (g_all.r, g_all.w, g_all.dw), g_all.w.reshape(-1), batch_axis))))
    geo = lambda I, J, M: g_all

    # pass 1: the correction moments of each weight (a whole-table expression: the sums over
    # the rows are the moment matrix's own)
    g0 = g_all
    mom = {}
    for wname in scheme.weights:
        wj = jnp.where(fr.mask, j_side[wname], 0.0)
        if n_c == 0:
            mom[wname] = fr.total(jnp.where(fr.mask, wj * g0.w, 0.0))
        else:
            mom[wname] = fr.total(moment_terms(wj, g0.w, g0.r, i_side["h"], fr.mask))
    real = clouds.active & ~clouds.ghost
    singular = jnp.zeros(real.shape, bool)
    coef = {}
    for wname in scheme.weights:
        if n_c == 0:
            m0 = mom[wname]
            pos = m0 > 0.0
            coef[wname] = (jnp.where(pos, 1.0 / jnp.where(pos, m0, 1.0), 0.0),
                           jnp.zeros_like(clouds.x))
        else:
            sing = singular_moment_matrix(mom[wname])
            singular = singular | sing
            coef[wname] = correction_coefficients_nd(mom[wname], sing)
    fallback = jnp.sum(real & singular).astype(jnp.int32)
    fr = fr.with_fields(**{f"{q}_{w}": coef[w][k] for w in scheme.weights
                           for k, q in enumerate(("a0", "a1"))})

    def common(I, J, M):
        g = geo(I, J, M)
        pv = dict(g=g, M=M, sp=sp, b_j=jnp.where(M, J["b"], 0.0),
                  v_ij=jnp.where(M[..., None], I["v"] - J["v"], 0.0), r_pair=g.r)
        for wname in scheme.weights:
            a0, a1 = I[f"a0_{wname}"], I[f"a1_{wname}"]
            if n_c == 0:
                grad = a0[..., None] * g.dw
            else:
                grad = corrected_kernel_nd(a0, a1, g.w, g.dw, g.r, I["h"])[1]
            pv[f"grad_{wname}"] = jnp.where(M[..., None], grad, 0.0)
        return pv

    if scheme.uses_factor_inputs:        # ζ (under eq. 12) enters the paper's heat fluxes only
        def pass_div(I, J, M):
            pv = common(I, J, M)
            return divergence_term(pv["b_j"], pv["v_ij"], pv["grad_b"], sp)

        div_v = fr.pass_(pass_div)
        fr = fr.with_fields(z=zeta(h, c, div_v, params.g1, params.g2))

    def pass_rates(I, J, M, prm):
        pv = common(I, J, M)
        if scheme.uses_factor_inputs:
            pv.update(factor_inputs(I, J, M, prm, opts, sp, r=pv["r_pair"]))
        return scheme.rate_terms(I, J, pv, prm, opts)

    sums = fr.pass_(pass_rates, aux=params)
    drho, dv, de = scheme.finish(sums, fr.fields)
    dh = -(h / (dim * rho)) * drho
    return Rates(x=clouds.v, v=dv, rho=drho, e=de, h=dh, fallback=fallback)
