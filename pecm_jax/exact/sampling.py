"""The exact fields at (x, t): sampling of the solution's regions and fans, written once for
NumPy and ``jax.numpy`` (``xp``), so that it runs eagerly on NumPy input and traces inside
``jax.jit`` (and differentiates) on JAX input."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

__all__ = ["sample_xi"]


def _hermite(fan, q, xp, dt):
    """(e, J) of ``fan`` at q by cubic Hermite interpolation on the nodes."""
    n = len(fan.e)
    s = (q - fan.q_tail) / fan.dq
    i = xp.clip(xp.floor(s), 0, n - 2).astype(xp.int32)
    t = s - i
    E, dE = xp.asarray(fan.e, dt), xp.asarray(fan.de, dt)
    Jn, dJn = xp.asarray(fan.J, dt), xp.asarray(fan.dJ, dt)
    t2, t3 = t * t, t * t * t
    h00, h10 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t
    h01, h11 = -2 * t3 + 3 * t2, t3 - t2
    h = fan.dq
    e = h00 * E[i] + h10 * h * dE[i] + h01 * E[i + 1] + h11 * h * dE[i + 1]
    J = h00 * Jn[i] + h10 * h * dJn[i] + h01 * Jn[i + 1] + h11 * h * dJn[i + 1]
    return e, J


def _gfan_state(fan, q, xp, dt):
    e, J = _hermite(fan, q, xp, dt)
    rho = xp.exp(q)
    p = fan.mat.pressure_raw(rho, e)
    c2 = fan.mat.sound_speed_sq(rho, e, p)
    c = xp.sqrt(xp.maximum(c2, 0.0))
    u = fan.u0 + fan.sign * J
    return rho, u, p, e, c


def _gfan(xi, fan, head, tail, dt, xp):
    """A general fan sampled at xi: the q with u + sign·c = xi by 64 bisections (ξ is monotone
    in q), then one Newton step whose slope carries d(state)/dξ for gradients."""
    lo_x, hi_x = (head, tail) if fan.sign < 0 else (tail, head)
    xc = xp.clip(xi, lo_x, hi_x)
    qK = fan.q_tail + fan.dq * (len(fan.e) - 1)
    xi_of = lambda q: (lambda st: st[1] + fan.sign * st[4])(_gfan_state(fan, q, xp, dt))
    lo = xp.full(xc.shape, fan.q_tail, dtype=dt)
    hi = xp.full(xc.shape, qK, dtype=dt)
    target = jax.lax.stop_gradient(xc) if xp is jnp else xc

    def body(_, lh):
        lo, hi = lh
        mid = 0.5 * (lo + hi)
        up = fan.sign * (xi_of(mid) - target) > 0.0
        return xp.where(up, lo, mid), xp.where(up, mid, hi)

    if xp is jnp:
        lo, hi = jax.lax.fori_loop(0, 64, body, (lo, hi))
        qb = jax.lax.stop_gradient(0.5 * (lo + hi))
        dh = 1e-6 * fan.dq
        slope = jax.lax.stop_gradient((xi_of(qb + dh) - xi_of(qb - dh)) / (2 * dh))
        q = qb - (xi_of(qb) - xc) / slope
    else:
        for k in range(64):
            lo, hi = body(k, (lo, hi))
        q = 0.5 * (lo + hi)
    q = xp.clip(q, fan.q_tail, qK)
    rho, u, p, e, _ = _gfan_state(fan, q, xp, dt)
    return (xp.asarray(rho).astype(dt), xp.asarray(u).astype(dt), xp.asarray(p).astype(dt),
            xp.asarray(e).astype(dt))



def _fan(xi, mat, rho0, u0, p0, c0, head, tail, sign, dt, xp):
    """Self-similar stiffened-gas fan of side sign (−1 left, +1 right), xi clipped to the fan."""
    g, P = mat.gamma, mat.p_inf
    lo, hi = (head, tail) if sign < 0 else (tail, head)
    xc = xp.clip(xi, lo, hi)
    a = 2.0 / (g + 1.0)
    # left:  u − c = xi, u + 2c/(g−1) = u0 + 2c0/(g−1);  right: u + c = xi, u − 2c/(g−1) = ...
    c = a * (c0 - sign * 0.5 * (g - 1.0) * (u0 - xc))
    c = xp.maximum(c, 0.0)
    u = a * (-sign * c0 + 0.5 * (g - 1.0) * u0 + xc)
    ratio = c / c0
    rho = rho0 * ratio ** (2.0 / (g - 1.0))
    p = (p0 + P) * ratio ** (2.0 * g / (g - 1.0)) - P
    if P > 0.0:
        e = c * c / (g * (g - 1.0)) + P / rho - mat.e_shift
    else:
        e = c * c / (g * (g - 1.0))
    return rho.astype(dt), u.astype(dt), p.astype(dt), e.astype(dt)


def sample_xi(sol, xi, dt, xp):
    b0, b1, b2, b3, b4, b5 = sol.xi_bounds
    region = xp.select(
        [xi < b0, xi < b1, xi < b2, xi < b3, xi < b4, xi < b5],
        [0, 1, 2, 3, 4, 5], 6).astype(xp.int32)
    nan = math.nan

    def const(val):
        return xp.full(xi.shape, val, dtype=dt)

    # region 1 / 5 fans (only evaluated meaningfully when the side has a rarefaction)
    fans = {}
    for sign, key in ((-1.0, "L"), (+1.0, "R")):
        rho0 = sol.rho_L if key == "L" else sol.rho_R
        gfan = sol.fans[0 if key == "L" else 1] if sol.fans else None
        if gfan is not None:
            head, tail = (b0, b1) if key == "L" else (b5, b4)
            fans[key] = _gfan(xi, gfan, head, tail, dt, xp)
            continue
        if rho0 > 0.0 and not sol.fans:
            mat = sol.mat_L if key == "L" else sol.mat_R
            u0 = sol.u_L if key == "L" else sol.u_R
            p0 = sol.p_L if key == "L" else sol.p_R
            c0 = math.sqrt(mat.gamma * (p0 + mat.p_inf) / rho0)
            head, tail = (b0, b1) if key == "L" else (b5, b4)
            if c0 > 0.0 and math.isfinite(head) and math.isfinite(tail):
                fans[key] = _fan(xi, mat, rho0, u0, p0, c0, head, tail, sign, dt, xp)
                continue
        fans[key] = (const(nan),) * 4

    states = {
        0: (sol.rho_L, sol.u_L if sol.rho_L > 0 else nan, sol.p_L, sol.e_L),
        2: (sol.rho_star_L, sol.u_star_L, sol.p_star, sol.e_star_L),
        3: (0.0, nan, sol.p_floor, nan),
        4: (sol.rho_star_R, sol.u_star_R, sol.p_star, sol.e_star_R),
        6: (sol.rho_R, sol.u_R if sol.rho_R > 0 else nan, sol.p_R, sol.e_R),
    }
    out = {}
    for i, name in enumerate(("rho", "v", "p", "e")):
        f = const(states[6][i])
        for code in (4, 3, 2, 0):
            f = xp.where(region == code, xp.asarray(states[code][i], dtype=dt), f)
        f = xp.where(region == 1, fans["L"][i], f)
        f = xp.where(region == 5, fans["R"][i], f)
        out[name] = f
    out["region"] = region
    return out

