"""The pair engine: pair passes over the window and the extra pairs, shared by every scheme.

A *scheme* (:class:`pecm_jax.schemes.Scheme`: :class:`pecm_jax.pecm.PECM`,
:class:`pecm_jax.rkpm.RKPM`, :class:`pecm_jax.gpecm.GodunovPECM`; found for a run's options in
:mod:`pecm_jax.registry`) supplies its pair terms and trace-time flags; the engine evaluates
them. :func:`evaluate_rates` runs one evaluation of the rates in
the sorted frame of the :class:`~pecm_jax.neighbours.Pairs`, in two pair passes (three with
``n_c = 1`` or the limited reconstruction):

1. **moments** — the correction moments of each of the scheme's correction weights (eqs. 9–10,
   17–18), the renormalisation moments if asked, and (for n_c = 0) the velocity divergence;
2. (only for n_c = 1 or ``reconstruct``) **cloud gradients** of v, e, p with the RKPM gradient;
3. **rates** — the scheme's factors and discrete equations.

A pass calls a *term* ``term(I, J, M)``: ``I`` and ``J`` map field names to the values of the
two clouds of each pair (:class:`pecm_jax.schemes.Side`), ``M`` is the pair mask, and the term returns a pytree of
per-pair arrays, summed onto cloud i. Over the window a side is a per-cloud array (I) or a
shifted column (J), unrolled offset by offset (or, with ``loop='vmapped'``, one vmapped body);
over the extra pairs both sides are gathers and the sum is a segment sum. The same term serves
both, so no scheme code knows the layout.

A scheme whose rate terms are antisymmetric under the exchange of a pair's clouds
(``Scheme.rate_symmetry``, a pairwise-conservative force) has, with a symmetric neighbour
relation (``kernel_h='h_ij'``), each window pair evaluated once, at its positive offset, and the
negated terms handed to the partner (:meth:`Frame._mirrored`); its faces are evaluated once
each the same way. The per-offset terms are computed into buffers of their own, two outputs
packed in one complex buffer (:func:`buffered`).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .kernels import get_kernel
from .neighbours import Pairs, column, cotangent_barrier, materialise, padded
from .registry import scheme_for
from .scheme import (LINE, Options, PairGeometry, Params, Rates, Space, compression_gate,
                     correction_coefficients, divergence_term, eos, gradient_renormalisation,
                     heat_gate, limited_difference, moments, mu_ij, pecm_kernel_gradient,
                     renormalisation_moments, rkpm_kernel_gradient, singular_moments, zeta)
from .schemes import Scheme, Side
from .state import Clouds, MaterialTable

__all__ = ["Frame", "PairGeometry", "pair_geometry", "pair_sum", "shifted", "rates",
           "evaluate_rates",
           "UNROLL_MAX_K_HALF", "PAIR_LOOPS", "PAIR_ADJOINTS"]

UNROLL_MAX_K_HALF = 8
PAIR_LOOPS = ("auto", "unrolled", "vmapped")
#: how reverse mode differentiates a pair pass: ``'autodiff'`` (JAX transposes the traced pass)
#: or ``'pass'`` (:func:`adjoint_pass`: a ``custom_vjp`` per pass that recomputes each offset's
#: pair terms in the backward pass and assembles their cotangents offset by offset)
PAIR_ADJOINTS = ("autodiff", "pass")


def pair_geometry(I: Side, J: Side, M, kernel, kernel_h: str = "h_i") -> PairGeometry:
    """Pair geometry: r_ij = x_i − x_j, W and ∂W/∂x_i with h_i (or with h_ij = (h_i + h_j)/2 for
    ``kernel_h='h_ij'``)."""
    r = jnp.where(M, I["x"] - J["x"], 0.0)
    hk = I["h"] if kernel_h == "h_i" else 0.5 * (I["h"] + J["h"])
    w, dw = kernel.w_dw(r, hk)
    return PairGeometry(mask=M, r=r, w=jnp.where(M, w, 0.0), dw=jnp.where(M, dw, 0.0))


def pair_sum(f, offsets, unrolled: bool):
    """Σ over the window offsets of the pair terms ``f(o)`` (a pytree of ``(N,)`` arrays).

    Unrolled: one fused vector loop per offset and a fixed summation order (bit-reproducible).
    Vmapped: one traced body whatever the window, so compile time stays bounded."""
    offsets = list(offsets)
    if not offsets:
        raise ValueError("empty pair window")
    if unrolled:
        outs = [f(o) for o in offsets]
        return jax.tree_util.tree_map(lambda *xs: psum(xs), *outs)
    stacked = jax.vmap(f)(jnp.asarray(offsets, jnp.int32))
    return jax.tree_util.tree_map(lambda a: jnp.sum(a, axis=0), stacked)


def shifted(a, o: int):
    """``a[s − o]`` of every slot s (0 where s < o), for a static offset o > 0: the values a
    term computed at slot s − o, handed to the slot at the other end of that pair."""
    return jnp.concatenate([jnp.zeros((o,) + a.shape[1:], a.dtype), a[:a.shape[0] - o]])


def buffered(t):
    """(buffers, unpack): the per-cloud arrays of the pytree ``t`` computed into buffers of
    their own (:func:`~pecm_jax.neighbours.materialise`), consecutive real leaves of one shape
    and dtype packed two to a complex buffer, and the function that unpacks a list of such
    buffers (or of linear combinations of them) into ``t``'s structure. XLA:CPU computes each
    output of a loop fusion in a fusion of its own, recomputing what they share (the pair's
    Riemann problem and geometry); packed, two outputs come from one fusion."""
    leaves, tdef = jax.tree_util.tree_flatten(t)
    if not all(_inexact(a) and not jnp.iscomplexobj(a) for a in leaves):
        raise TypeError("buffered: every leaf must be a real float array")
    packed, k = [], 0
    while k < len(leaves):
        a = leaves[k]
        b = leaves[k + 1] if k + 1 < len(leaves) else None
        if b is not None and a.dtype == b.dtype and a.shape == b.shape:
            packed.append(jax.lax.complex(a, b))
            k += 2
        else:
            packed.append(a)
            k += 1
    bufs = list(materialise(tuple(packed), leaves[0]))

    def unpack(zs):
        out = []
        for z in zs:
            out += [jnp.real(z), jnp.imag(z)] if jnp.iscomplexobj(z) else [z]
        return jax.tree_util.tree_unflatten(tdef, out)

    return bufs, unpack


def psum(columns):
    """Σ of per-offset columns in a fixed order (bit-reproducible)."""
    acc = columns[0]
    for c in columns[1:]:
        acc = acc + c
    return acc


class Frame:
    """Per-cloud fields in the sorted frame of ``pairs``, and the pair passes over them.

    ``loop``: how the window offsets are traced — ``'unrolled'`` (one fused vector loop per
    offset, summed in a fixed order) or ``'vmapped'`` (one vmapped body over the offsets; what
    reverse-mode calibration traces). The layouts not kept, and their measured costs, are in
    docs/performance.md."""

    def __init__(self, pairs: Pairs, fields: dict, loop: str, adjoint: str = "autodiff"):
        if loop not in ("unrolled", "vmapped"):
            raise ValueError(f"unknown pair loop {loop!r}")
        if adjoint not in PAIR_ADJOINTS:
            raise ValueError(f"pair adjoint must be one of {PAIR_ADJOINTS}, got {adjoint!r}")
        self.pairs, self.fields, self.loop, self.adjoint = pairs, dict(fields), loop, adjoint
        self.n, self.kh = next(iter(fields.values())).shape[0], pairs.k_half
        self._padded = {}

    def with_fields(self, **more) -> "Frame":
        fr = Frame(self.pairs, {**self.fields, **more}, self.loop, self.adjoint)
        fr._padded = dict(self._padded)
        return fr

    def _col(self, name, o):
        if name not in self._padded:
            self._padded[name] = padded(self.fields[name], self.kh)
        return column(self._padded[name], self.kh, o, self.n)

    def _mask(self, o):
        if isinstance(o, int):
            return self.pairs.mask[o + self.kh]
        return jax.lax.dynamic_index_in_dim(self.pairs.mask, o + self.kh, keepdims=False)

    def window(self, term, offsets, aux=None):
        """Σ of ``term(I, J, M)`` over the window ``offsets`` only (no extra pairs); with
        ``aux`` (a pytree of arrays the term reads), ``term(I, J, M, aux)``."""
        return self._dispatch(term, list(offsets), aux, extra=False)

    def pass_(self, term, offsets, aux=None, mirror: int = 0):
        """Σ_j of ``term(I, J, M)`` for every cloud i: over the window ``offsets``, then over
        the extra pairs (segment sum). With ``aux`` (a pytree of arrays the term reads, such
        as the scheme parameters), ``term(I, J, M, aux)``: with ``adjoint='pass'`` a term may
        read traced arrays only through its fields and ``aux``.

        ``mirror`` = ±1: the term is (anti)symmetric, term(J, I) = mirror · term(I, J), and the
        mask is symmetric (``kernel_h='h_ij'``); the window is then evaluated at its positive
        offsets only (:meth:`_mirrored`), each pair once."""
        return self._dispatch(term, list(offsets), aux, extra=True, mirror=mirror)

    def _dispatch(self, term, offsets, aux, extra, mirror=0):
        if not offsets and not (extra and self.pairs.n_extra):
            raise ValueError("no pairs to sum: an empty window and no extra-pair list")
        if mirror not in (-1, 0, 1):
            raise ValueError(f"mirror must be -1, 0 or 1, got {mirror!r}")
        if mirror and sorted(offsets) != sorted(-o for o in offsets):
            raise ValueError(f"a mirrored pass needs a symmetric window, got {offsets}")
        if self.adjoint == "pass":
            return adjoint_pass(self, term, offsets, aux, extra, mirror)
        return self._sum(_bound(term, aux), offsets, extra, mirror)

    def _offset(self, term, o):
        """The pair terms of window offset ``o`` (per cloud i)."""
        return term(Side(lambda k: self.fields[k]), Side(lambda k: self._col(k, o)),
                    self._mask(o))

    def _extra(self, term):
        """Σ_j of ``term`` over the extra pairs: both clouds of each pair gathered, the terms
        summed onto the clouds by segment sums, one per output."""
        i, j, m = self.pairs.extra_directed()
        out = term(Side(lambda k: self.fields[k][i]), Side(lambda k: self.fields[k][j]), m)
        seg = lambda a: jax.ops.segment_sum(jnp.where(m, a, 0.0), i, num_segments=self.n)
        return jax.tree_util.tree_map(seg, out)

    def _mirrored(self, term, offsets, sign):
        """Σ over the window ``offsets`` (symmetric) of an (anti)symmetric term with a symmetric
        mask, each pair evaluated once: T_o = term(i, i + o) for the positive offsets o, and
        the cloud at the other end of each pair takes sign · T_o shifted by o (cloud i gets
        sign · T_o[i − o], 0 for i < o); the self pair, if in ``offsets``, once."""
        pos = [o for o in offsets if o > 0]
        # each T_o in a buffer of its own (:func:`buffered`), mirrored, and summed packed
        one = lambda buf, o: [z + sign * shifted(z, o) for z in buf]
        if self.loop == "unrolled":
            bufs = [buffered(self._offset(term, o)) for o in pos]
        else:
            stacked = jax.vmap(lambda o: self._offset(term, o))(jnp.asarray(pos, jnp.int32))
            bufs = [buffered(jax.tree_util.tree_map(lambda a, k=k: a[k], stacked))
                    for k in range(len(pos))]
        unpack = bufs[0][1]
        cols = [one(buf, o) for (buf, _), o in zip(bufs, pos)]
        total = unpack([psum([c[q] for c in cols]) for q in range(len(cols[0]))])
        if 0 in offsets:
            total = jax.tree_util.tree_map(jnp.add, total, self._offset(term, 0))
        return total

    def _sum(self, term, offsets, extra, mirror=0):
        if offsets and mirror:
            total = self._mirrored(term, offsets, mirror)
        else:
            total = (pair_sum(lambda o: self._offset(term, o), offsets, self.loop == "unrolled")
                     if offsets else None)
        if not (extra and self.pairs.n_extra):
            return total
        more = self._extra(term)
        if total is None:
            return more
        return jax.tree_util.tree_map(lambda a, b: a + b, total, more)


def _bound(term, aux):
    return term if aux is None else (lambda I, J, M: term(I, J, M, aux))


def _inexact(a) -> bool:
    return jnp.issubdtype(jnp.result_type(a), jnp.inexact)


def adjoint_pass(fr: Frame, term, offsets, aux, extra: bool, mirror: int = 0):
    """One pair pass of ``fr`` (window ``offsets``, and the extra pairs if ``extra``) as a
    ``jax.custom_vjp``: the forward pass is the plain pass; the backward pass takes, offset by
    offset, JAX's VJP of that offset's pair terms (recomputed from the per-cloud fields, none
    stored) and adds the cotangents of the fields and of ``aux``; then the extra pairs' VJP.
    So a new term needs no hand-written adjoint, and the residuals of a pass are its per-cloud
    inputs only. Reverse mode only: ``jax.jvp`` through it raises JAX's error for forward mode
    of a ``custom_vjp``.

    With ``loop='unrolled'`` the offsets are traced one after the other, with ``'vmapped'`` the
    backward pass loops over them (``lax.fori_loop``, one traced body). A mirrored pass
    (``mirror``, :meth:`Frame._mirrored`) is mirrored forward; backward it takes every offset,
    which is the same sum."""
    floats = {k: v for k, v in fr.fields.items() if _inexact(v)}
    others = {k: v for k, v in fr.fields.items() if not _inexact(v)}
    loop = fr.loop

    def frame(ff, oth, pairs):
        return Frame(pairs, {**ff, **oth}, loop)

    def plain(ff, ax, oth, pairs):
        return frame(ff, oth, pairs)._sum(_bound(term, ax), offsets, extra, mirror)

    run = jax.custom_vjp(plain)

    def fwd(ff, ax, oth, pairs):
        return plain(ff, ax, oth, pairs), (ff, ax, oth, pairs)

    def bwd(res, ct):
        ff, ax, oth, pairs = res
        vjp = lambda f: jax.vjp(f, ff, ax)[1](ct)
        one = lambda o: vjp(lambda ff, ax: frame(ff, oth, pairs)._offset(_bound(term, ax), o))
        add = lambda a, b: jax.tree_util.tree_map(jnp.add, a, b)
        acc = jax.tree_util.tree_map(jnp.zeros_like, (ff, ax))
        if offsets and loop == "unrolled":
            for o in offsets:
                acc = add(acc, one(o))
        elif offsets:
            offs = jnp.asarray(offsets, jnp.int32)
            acc = jax.lax.fori_loop(0, len(offsets), lambda k, a: add(a, one(offs[k])), acc)
        if extra and pairs.n_extra:
            acc = add(acc, vjp(lambda ff, ax: frame(ff, oth, pairs)._extra(_bound(term, ax))))
        g_ff, g_ax = acc
        return g_ff, g_ax, None, None

    run.defvjp(fwd, bwd)
    return run(floats, aux, others, fr.pairs)


# the corrected kernel gradient of each correction weight: W^RKPM (b_j) and W^PECM (m_j)
KERNEL_GRADIENTS = {"b": rkpm_kernel_gradient, "m": pecm_kernel_gradient}


def factor_inputs(I: Side, J: Side, M, params: Params, opts: Options, sp: Space = LINE,
                  r=None) -> dict:
    """The pair quantities the modularizing factors of both schemes read: the (optionally
    reconstructed, :func:`~pecm_jax.scheme.limited_difference`) differences v_ij, e_ij, p_ij,
    the pair means h_ij, c_ij, ρ_ij, ζ_ij, μ_ij, and the compression and heat gates, all zero or
    False outside the mask ``M`` (so no factor is evaluated on a padded or absent pair).
    ``sp``: the space of the vectors (:class:`~pecm_jax.scheme.Space`); ``r``: r_ij where it is
    not x_i − x_j (a periodic axis takes the minimum image)."""
    r = I["x"] - J["x"] if r is None else r
    v_ij, e_ij, p_ij = I["v"] - J["v"], I["e"] - J["e"], I["p"] - J["p"]
    if opts.reconstruct != "off":
        rec = lambda k, q: limited_difference(q, I[k], J[k], r)
        v_ij, e_ij, p_ij = rec("gv", v_ij), rec("ge", e_ij), rec("gp", p_ij)
    h_ij = 0.5 * (I["h"] + J["h"])
    c_ij = 0.5 * (I["c"] + J["c"])
    rho_ij = 0.5 * (I["rho"] + J["rho"])
    mu = mu_ij(v_ij, r, h_ij if opts.mu_h == "h_ij" else J["h"], h_ij, params.eps, M, sp)
    gate_h = heat_gate(mu, c_ij, opts.heat_gate_tol, M)
    if opts.heat_pairs == "same_material":
        gate_h = gate_h & (I["mat"] == J["mat"])
    return dict(r_raw=r, v_rec=v_ij, e_rec=e_ij, p_rec=p_ij, h_ij=h_ij, c_ij=c_ij,
                rho_ij=rho_ij, mu=mu, gate_pi=compression_gate(v_ij, r, M, sp), gate_h=gate_h,
                zeta_ij=0.5 * (I["z"] + J["z"]))


def rates(clouds: Clouds, pairs: Pairs, mats: MaterialTable, params: Params, opts: Options,
          loop: str = "auto", adjoint: str = "autodiff", scheme: Scheme | None = None) -> Rates:
    """Time derivatives of (x, v, ρ, e, h) of every cloud over the neighbour ``pairs``
    (:func:`evaluate_rates`), refusing a pair set that overflowed its capacity: its sums would
    miss the pairs that did not fit. Outside jit the error gives the count needed; under jit
    the run stops with an error that names the capacity (:func:`equinox.error_if`).
    ``scheme``: the term set (default: the registry's for ``opts``,
    :func:`pecm_jax.registry.scheme_for`)."""
    over = pairs.overflow
    if not isinstance(over, jax.core.Tracer):
        if bool(over):
            raise ValueError(
                f"rates: the pairs overflowed their capacity (k_half = {pairs.k_half}, "
                f"n_extra = {pairs.n_extra}); the state needs {int(pairs.need)} extra pairs. "
                "Find them with a capacity that holds them (pecm_jax.neighbours.allocate)")
        return evaluate_rates(clouds, pairs, mats, params, opts, loop, adjoint, scheme)
    out = evaluate_rates(clouds, pairs, mats, params, opts, loop, adjoint, scheme)
    return eqx.error_if(out, over, f"rates: the pairs overflowed their capacity (k_half = "
                        f"{pairs.k_half}, n_extra = {pairs.n_extra}): some pairs are missing "
                        "from the sums; pairs.need holds the count needed")


def evaluate_rates(clouds: Clouds, pairs: Pairs, mats: MaterialTable, params: Params,
                   opts: Options, loop: str = "auto", adjoint: str = "autodiff",
                   scheme: Scheme | None = None) -> Rates:
    """Time derivatives of (x, v, ρ, e, h) of every cloud (ghost and padding rates are zeroed
    by the integrator, not here): dx/dt = v, dh/dt = −(h/ρ) dρ/dt, and the scheme's dρ/dt,
    dv/dt, de/dt from its pair terms (the passes of this module); returned in cloud order,
    with the count of real clouds whose n_c = 1 correction fell back to n_c = 0
    (``Rates.fallback``).

    The pairs' overflow flag is not read here: the integrator carries it in the run's status
    (:func:`pecm_jax.integrate.step`), and :func:`rates` refuses it.

    ``loop``: ``'unrolled'`` window offsets, ``'vmapped'`` (one traced body; what reverse-mode
    calibration uses), or ``'auto'`` (unrolled up to k_half = 8). ``adjoint``: how reverse mode
    differentiates each pair pass (:data:`PAIR_ADJOINTS`). ``scheme``: the term set (default:
    the registry's for ``opts``)."""
    if loop not in PAIR_LOOPS:
        raise ValueError(f"pair loop must be one of {PAIR_LOOPS}, got {loop!r}")
    scheme = scheme_for(opts) if scheme is None else scheme
    if (scheme.method, scheme.terms) != (opts.method, opts.terms):
        raise ValueError(f"scheme {type(scheme).__name__} is for method={scheme.method!r}, "
                         f"terms={scheme.terms!r}; the options say method={opts.method!r}, "
                         f"terms={opts.terms!r}")
    kernel = get_kernel(opts.kernel)
    kh = pairs.k_half
    if loop == "auto":
        loop = "unrolled" if kh <= UNROLL_MAX_K_HALF else "vmapped"
    unrolled = loop == "unrolled"
    cs = Clouds(*pairs.to_sorted(*(getattr(clouds, k) for k in
                  ("x", "v", "rho", "e", "h", "m", "material", "district", "ghost", "active"))))
    p, c = eos(cs, mats)
    # reverse mode through unrolled columns: materialise the cotangents (see cotangent_barrier;
    # on the vmapped path its conditionals cost more than they save)
    cb = cotangent_barrier if unrolled else (lambda a: a)
    x, rho, v, e, h, p, c = (cb(a) for a in (cs.x, cs.rho, cs.v, cs.e, cs.h, p, c))
    b = cb(cs.m / rho)
    f = dict(x=x, rho=rho, v=v, e=e, h=h, c=c, b=b, m=cs.m, p=p)
    f.update(scheme.cloud_fields({**f, "material": cs.material}, opts, mats))
    if opts.heat_pairs == "same_material":
        f["mat"] = cs.material
    fr = Frame(pairs, f, loop, adjoint)
    n_c = opts.n_c
    offs = list(pairs.offsets)
    # With n_c = 0 the self pair's gradient C_i ∇W(0) vanishes: it enters only the moments.
    offs_pairs = [o for o in offs if o != 0] if n_c == 0 else offs
    offs_rates = offs_pairs if scheme.self_pair else [o for o in offs_pairs if o != 0]
    renorm = opts.gradient == "renormalised"
    geo = lambda I, J, M: pair_geometry(I, J, M, kernel, opts.kernel_h)
    own_slopes = opts.reconstruct != "off" and scheme.own_slopes

    def pass_moments(I, J, M):
        g = geo(I, J, M)
        wj = {w: jnp.where(M, J[w], 0.0) for w in scheme.weights}
        out = ()
        for w in scheme.weights:
            out = out + moments(wj[w], g, n_c)
        if renorm:
            for w in scheme.weights:
                out = out + renormalisation_moments(wj[w], g, n_c)
        if n_c == 0 and scheme.uses_factor_inputs:
            # C_i is constant over i's pairs, so Σ_j b_j v_ij C_i ∇W_ij = C_i Σ_j b_j v_ij ∇W_ij:
            # the divergence needs no pass of its own.
            out = out + (wj["b"] * jnp.where(M, I["v"] - J["v"], 0.0) * g.dw,)
        return out

    mom = fr.pass_(pass_moments, offs)
    if own_slopes:
        # the nearest cloud on each side: the window offsets ±1 of the sorted frame (a cloud
        # beyond the support there is no pair: that side's slope is 0, first order)
        slopes = scheme.slopes(fr.window(lambda I, J, M: scheme.slope_terms(I, J, geo(I, J, M)),
                                         [o for o in (-1, 1) if o in offs]), opts)
    mom = tuple(cb(a) for a in mom)
    nm = 1 if n_c == 0 else 3
    nw = len(scheme.weights)
    coef = {w: correction_coefficients(mom[k * nm:(k + 1) * nm], n_c)
            for k, w in enumerate(scheme.weights)}
    # the real clouds whose n_c = 1 correction (of any weight) fell back to n_c = 0
    real = cs.active & ~cs.ghost
    singular = jnp.zeros(real.shape, bool)
    for k in range(len(scheme.weights)):
        singular = singular | singular_moments(mom[k * nm:(k + 1) * nm], n_c)
    fallback = jnp.sum(real & singular).astype(jnp.int32)
    if renorm:
        ns = n_c + 1
        for k, w in enumerate(scheme.weights):
            srm = mom[nw * nm + k * ns: nw * nm + (k + 1) * ns]
            coef[w] = gradient_renormalisation(coef[w], mom[k * nm:(k + 1) * nm], srm, n_c)
    coef = {w: tuple(cb(a) for a in ab) for w, ab in coef.items()}
    fr = fr.with_fields(**{f"a{q}_{w}": coef[w][q] for w in scheme.weights for q in (0, 1)})

    def common(I, J, M):
        g = geo(I, J, M)
        pv = dict(g=g, M=M, sp=LINE, b_j=jnp.where(M, J["b"], 0.0),
                  v_ij=jnp.where(M, I["v"] - J["v"], 0.0))
        for w in scheme.weights:
            pv[f"grad_{w}"] = KERNEL_GRADIENTS[w]((I[f"a0_{w}"], I[f"a1_{w}"]), g, n_c)
        return pv

    recon = opts.reconstruct != "off"
    if own_slopes:
        recon = False
    if recon:
        def pass_grads(I, J, M):
            """Cloud gradients of v, e, p: −Σ_j b_j (f_i − f_j) ∇_iW^R_ij."""
            pv = common(I, J, M)
            d = lambda k: jnp.where(M, I[k] - J[k], 0.0)
            return tuple(divergence_term(pv["b_j"], q, pv["grad_b"])
                         for q in (pv["v_ij"], d("e"), d("p")))

        grads = fr.pass_(pass_grads, offs_pairs)
    more = {}
    if scheme.uses_factor_inputs:        # ζ (under eq. 12) enters the paper's heat fluxes only
        if n_c == 0:
            div_v = -coef["b"][0] * mom[-1]
        elif recon:
            div_v = grads[0]
        else:
            def pass_div(I, J, M):
                pv = common(I, J, M)
                return divergence_term(pv["b_j"], pv["v_ij"], pv["grad_b"])

            div_v = fr.pass_(pass_div, offs_pairs)
        more["z"] = cb(zeta(h, c, div_v, params.g1, params.g2))
    if recon:
        more.update({f"g{k}": cb(q) for k, q in zip("vep", grads)})
    if own_slopes:
        more.update({k: cb(q) for k, q in slopes.items()})
    fr = fr.with_fields(**more)

    def pass_rates(I, J, M, prm):
        pv = common(I, J, M)
        if scheme.uses_factor_inputs:
            pv.update(factor_inputs(I, J, M, prm, opts))
        return scheme.rate_terms(I, J, pv, prm, opts)

    # a symmetric neighbour relation: each pair is evaluated once where the terms allow it
    sym_mask = opts.kernel_h == "h_ij"
    if scheme.faces:
        # the faces between each cloud and its neighbours along x (window offsets −1 and +1 of
        # the sorted frame). A face's terms are the same seen from either cloud: with a
        # symmetric mask each face is evaluated once, by the cloud before it, and the cloud
        # after it takes them shifted by one slot
        face = lambda I, J, M, prm: scheme.face_terms(I, J, geo(I, J, M), prm, opts)
        hi = fr.window(face, [1], aux=params)
        if sym_mask:
            buf, unpack = buffered(hi)
            hi, lo = unpack(buf), unpack([shifted(z, 1) for z in buf])
        else:
            lo = fr.window(face, [-1], aux=params)
        f["dV"] = scheme.volume_rate(lo, hi, f)
    sums = fr.pass_(pass_rates, offs_rates, aux=params,
                    mirror=scheme.rate_symmetry if sym_mask else 0)
    drho, dv, de = scheme.finish(sums, f)
    dh = -(h / rho) * drho
    if scheme.energy == "total":
        dE = de
        if scheme.faces:
            dv, drho, dE, dh, dV = pairs.to_clouds(dv, drho, dE, dh, f["dV"])
            return Rates(x=clouds.v, v=dv, rho=drho, e=dE - clouds.v * dv, h=dh, E=dE, V=dV,
                         fallback=fallback)
        dv, drho, dE, dh = pairs.to_clouds(dv, drho, dE, dh)
        return Rates(x=clouds.v, v=dv, rho=drho, e=dE - clouds.v * dv, h=dh, E=dE,
                     fallback=fallback)
    dv, drho, de, dh = pairs.to_clouds(dv, drho, de, dh)
    return Rates(x=clouds.v, v=dv, rho=drho, e=de, h=dh, fallback=fallback)

