"""Verification numbers of docs/exact.md (the general solver), from the repository root:

    python benchmarks/verify_exact.py
"""
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import numpy as np
import test_exact as T
import jax
jax.config.update("jax_enable_x64", True)   # float64: importing pecm_jax leaves JAX as it is
from pecm_jax.exact import solve
from scipy.integrate import quad
# 1 general vs closed
worst = {}
for name, a in T.CLOSED.items():
    b = solve(**T._args(a), method="general")
    ps = max(abs(a.p_L), abs(a.p_R), abs(a.p_star))
    us = max(abs(a.u_L), abs(a.u_R), a.mat_L.c(a.rho_L, a.p_L), a.mat_R.c(a.rho_R, a.p_R))
    d = max(abs(b.p_star - a.p_star)/ps, abs(a.rho_star_L-b.rho_star_L)/a.rho_L, abs(a.rho_star_R-b.rho_star_R)/a.rho_R,
            max((abs(x-y)/us for x,y in zip(a.xi_bounds,b.xi_bounds) if math.isfinite(x)), default=0),
            0 if math.isnan(a.u_star) else abs(a.u_star-b.u_star)/us)
    w = 1.2 * max(abs(a.min_speed()), abs(a.max_speed()))
    xi = np.linspace(-w, w, 1201) + 1e-7 * w
    sa, sb = a.sample(a.x0 + xi, 1.0), b.sample(b.x0 + xi, 1.0)
    ds = max(np.max(np.abs(sa[k][np.isfinite(sa[k])] - sb[k][np.isfinite(sa[k])]))/np.max(np.abs(sa[k][np.isfinite(sa[k])])) for k in ("rho","v","p","e"))
    worst[name] = (d, ds)
print("general vs closed (star/bounds, sampled):", {k: f"{v[0]:.1e}/{v[1]:.1e}" for k,v in worst.items()})
print("max star", max(v[0] for v in worst.values()), "max sampled", max(v[1] for v in worst.values()))
# 2 RH residuals
rh = []
for n, s, w in T.G_SHOCKS:
    left = w.side == "left"
    pre = (s.rho_L, s.u_L, s.p_L, s.e_L) if left else (s.rho_R, s.u_R, s.p_R, s.e_R)
    post = (s.rho_star_L, s.u_star, s.p_star, s.e_star_L) if left else (s.rho_star_R, s.u_star, s.p_star, s.e_star_R)
    r = T.rh_residuals(*pre, *post, w.speed); rh.append((n, w.side, s.mat_L.KIND if left else s.mat_R.KIND, r))
for x in rh: print("RH", x[0], x[1], x[2], [f"{v:.1e}" for v in x[3]])
print("max RH", max(max(x[3]) for x in rh))
# 3 fan invariants
mx_e = mx_j = mx_jwl = 0.0
for n, sol, w in T.G_FANS:
    left = w.side == "left"
    mat = sol.mat_L if left else sol.mat_R
    rK, uK, pK, eK = ((sol.rho_L, sol.u_L, sol.p_L, sol.e_L) if left else (sol.rho_R, sol.u_R, sol.p_R, sol.e_R))
    cK = mat.c(rK, pK)
    xi = w.speed + np.linspace(0.02, 0.98, 9) * (w.tail_speed - w.speed)
    s = sol.sample(sol.x0 + xi, 1.0)
    ref = T._reference_isentrope(mat, rK, eK, 0.999 * float(np.min(s["rho"])))
    for i in range(9):
        rho, u, p, e = (float(s[k][i]) for k in ("rho","v","p","e"))
        mx_e = max(mx_e, abs(e - float(ref(rho)[0]))/(abs(eK)+cK*cK))
        f = lambda r: mat.c(r, float(mat.pressure_raw(r, float(ref(r)[0]))))/r
        I, _ = quad(f, rK, rho, epsabs=0.0, epsrel=1e-13, limit=200)
        inv = u + I if left else u - I
        mx_j = max(mx_j, abs(inv-uK)/(abs(uK)+cK))
        if mat.KIND == "jwl":
            V, VK = mat.rho0/rho, mat.rho0/rK
            cold = lambda v: mat.A*math.exp(-mat.R1*v) + mat.B*math.exp(-mat.R2*v)
            C = (pK - cold(VK))*VK**(1+mat.omega)
            mx_jwl = max(mx_jwl, abs(p - cold(V) - C*V**(-(1+mat.omega)))/pK)
print(f"fans: {len(T.G_FANS)}; max entropy (e vs reference isentrope) {mx_e:.1e}; max Riemann invariant {mx_j:.1e}; JWL closed-form isentrope {mx_jwl:.1e}")
