"""Tests of the EOS interface (pecm_jax.materials) and the material table the engine calls."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pecm_jax as pj
from pecm_jax.materials import (JWL, EOSParameterError, Material, MieGruneisen,
                                StiffenedGas, Tait, pressure, sound_speed)
from pecm_jax.scene import SCENE_DIR, SceneError, load_scene
from pecm_jax.state import MaterialTable

COPPER = MieGruneisen(rho0=8930.0, c0=3940.0, s=1.49, gamma0=2.0, name="copper")
PBX9404 = JWL(A=852.4e9, B=18.02e9, R1=4.6, R2=1.3, omega=0.38, rho0=1840.0, name="PBX-9404")
WATER = Tait(rho0=998.0, B=3.31e8, n=7.15, gamma0=0.11, p0=1.0e5, name="water")
SG = StiffenedGas(gamma=4.4, p_inf=6.0e8, name="water-sg")
PAPER = Material(gamma=5.0, c0sq=2.5e7, rho0=2.0e4, name="metal")

# (material, densities, energies) covering compression and expansion
CASES = {
    "copper": (COPPER, np.array([7000.0, 8500.0, 8930.0, 9500.0, 11000.0, 13000.0]),
               np.array([1e5, 0.0, 5e4, 2e5, 1e6, 3e6])),
    "pbx9404": (PBX9404, np.array([100.0, 900.0, 1840.0, 2500.0, 3200.0]),
                np.array([2e6, 4e6, 5.5e6, 6e6, 8e6])),
    "water": (WATER, np.array([990.0, 998.0, 1100.0, 1300.0]), np.array([0.0, 1e3, 5e4, 2e5])),
    "stiffened": (SG, np.array([900.0, 1000.0, 1500.0]), np.array([6e5, 7e5, 1e6])),
    "paper": (PAPER, np.array([1.9e4, 2.0e4, 2.4e4]), np.array([1e5, 2.5e5, 1e6])),
}


def jarr(a):
    return jnp.asarray(a, dtype=jnp.float64)


# ------------------------------------------------------------------------------------------
# The paper's family is unchanged bit for bit
# ------------------------------------------------------------------------------------------

def test_paper_family_table_is_bitwise_the_former_arithmetic():
    """MaterialTable (the engine's only EOS entry point) against the former module functions
    on gathered parameters: identical bits, including the floor and the E_NEG mask."""
    mats = [Material(gamma=1.5), Material(gamma=5.0, c0sq=2.5e7, rho0=2.0e4, no_tension=True)]
    tab = MaterialTable.from_materials(mats)
    rng = np.random.default_rng(0)
    n = 400
    k = rng.integers(0, 2, n)
    rho = np.where(k == 0, rng.uniform(0.1, 5.0, n), rng.uniform(1.5e4, 2.5e4, n))
    e = np.where(k == 0, rng.uniform(-1e6, 1e7, n), rng.uniform(-1e5, 1e6, n))
    c0sq = jnp.asarray([0.0, 2.5e7])[k]
    rho0 = jnp.asarray([0.0, 2.0e4])[k]
    gamma = jnp.asarray([1.5, 5.0])[k]
    nt = jnp.asarray([False, True])[k]
    f = jax.jit(lambda r, ee, kk: tab.pressure_and_sound_speed(r, ee, kk))
    p, c = f(jarr(rho), jarr(e), jnp.asarray(k, jnp.int32))
    @jax.jit            # both jitted, as in the engine (XLA may contract a*b + c under jit)
    def old(r, ee, c0sq, rho0, gamma, nt):
        p = pressure(r, ee, c0sq, rho0, gamma, nt)
        return p, sound_speed(r, ee, p, c0sq, gamma)
    p_old, c_old = old(jarr(rho), jarr(e), c0sq, rho0, gamma, nt)
    np.testing.assert_array_equal(np.asarray(p), np.asarray(p_old))
    np.testing.assert_array_equal(np.asarray(c), np.asarray(c_old))
    bad = tab.inadmissible(jarr(rho), jarr(e), jnp.asarray(k, jnp.int32))
    np.testing.assert_array_equal(np.asarray(bad), (k == 0) & (e < 0.0))
    assert np.any(np.asarray(p) == 0.0) and np.any(np.asarray(bad))   # both paths exercised


# ------------------------------------------------------------------------------------------
# Every EOS: inverse, sound speed, analytic derivatives
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("key", sorted(CASES))
def test_energy_inverts_pressure(key):
    mat, rho, e = CASES[key]
    p = mat.pressure_raw(rho, e)
    e_back = mat.energy(rho, p)
    scale = np.abs(e) + np.abs(mat.e_ref(rho)) + np.abs(p) / rho
    np.testing.assert_array_less(np.abs(e_back - e), 1e-13 * scale + 1e-300)


@pytest.mark.parametrize("key", sorted(CASES))
def test_reference_derivatives_match_autodiff(key):
    mat, rho, _ = CASES[key]
    m = jax.tree_util.tree_map(jnp.asarray, mat)
    for i, r in enumerate(rho):
        dp, de, dG = m.ref_derivatives(jnp.asarray(r))
        for name, val, fn in (("p_ref", dp, m.p_ref), ("e_ref", de, m.e_ref), ("G", dG, m.G)):
            ad = float(jax.grad(fn)(jnp.asarray(r)))
            # one-sided at a kink: autodiff of the branch taken there
            assert abs(float(val) - ad) <= 1e-12 * (abs(ad) + abs(float(fn(r))) / r + 1e-300), \
                (key, name, r, float(val), ad)


@pytest.mark.parametrize("key", sorted(CASES))
def test_sound_speed_is_the_isentropic_derivative(key):
    """c² = dp/dρ along de = p/ρ² dρ, by autodiff of p(ρ, e) — independent of the formula."""
    mat, rho, e = CASES[key]
    m = jax.tree_util.tree_map(jnp.asarray, mat)
    for r, ee in zip(rho, e):
        r, ee = jnp.asarray(r), jnp.asarray(ee)
        p = m.pressure_raw(r, ee)
        dp_drho, dp_de = jax.grad(m.pressure_raw, argnums=(0, 1))(r, ee)
        c2_ad = dp_drho + dp_de * p / (r * r)
        c2 = m.sound_speed_sq(r, ee, p)
        assert abs(float(c2 - c2_ad)) <= 1e-12 * abs(float(c2_ad)), (key, float(r), float(c2),
                                                                     float(c2_ad))


def test_mie_gruneisen_reference_is_the_us_up_hugoniot():
    """States on the principal Hugoniot (Us = c0 + s up) satisfy the Rankine–Hugoniot energy
    relation from (ρ0, p = 0, e = 0) with this EOS: e(ρ_H, p_H) = ½ p_H (1/ρ0 − 1/ρ_H)."""
    for up in (10.0, 300.0, 1000.0, 2500.0):
        rho_h, p_h, _ = COPPER.hugoniot(up)
        e_h = COPPER.energy(rho_h, p_h)
        rh = 0.5 * p_h * (1.0 / COPPER.rho0 - 1.0 / rho_h)
        # to the rounding of ρ_H (p − p_ref cancels): judged on the energy scale c0²
        assert abs(e_h - rh) <= 1e-13 * (rh + COPPER.c0 ** 2)
        assert rh == pytest.approx(0.5 * up * up, rel=1e-13)       # e_H = up²/2


def test_mie_gruneisen_continuous_at_rho0_and_domain():
    r0 = COPPER.rho0
    lo, hi = r0 * (1 - 1e-9), r0 * (1 + 1e-9)
    # no jump across ρ0, only the slopes' change over the 2e-9 ρ0 window, measured on
    # 2026-12-18 (each bound 1.5x it): p_ref by c0² (hi − lo) = 2.0e-9 ρ0 c0², e_ref (flat at ρ0)
    # by 3.5e-18 J/kg (round-off), dp_ref/dρ = c0² by 1.96e-9 of itself
    assert abs(COPPER.p_ref(hi) - COPPER.p_ref(lo)) <= 3.0e-9 * COPPER.pressure_scale
    assert abs(COPPER.e_ref(hi) - COPPER.e_ref(lo)) <= 1e-12 * COPPER.c0 ** 2
    d_lo, d_hi = COPPER.ref_derivatives(lo), COPPER.ref_derivatives(hi)
    assert d_hi[0] == pytest.approx(d_lo[0], rel=2.9e-9)              # dp_ref/dρ = c0²
    assert COPPER.c(r0, 0.0) == pytest.approx(3940.0, rel=1e-14)
    assert COPPER.rho_max == pytest.approx(8930.0 * 1.49 / 0.49, rel=1e-15)
    bad = COPPER.inadmissible(np.array([9000.0, COPPER.rho_max * 1.0001]), np.array([0.0, 0.0]))
    assert list(bad) == [False, True]


def test_tait_cold_curve():
    r = np.array([990.0, 998.0, 1050.0, 1200.0])
    e = WATER.e_ref(r)
    p = WATER.pressure_raw(r, e)
    np.testing.assert_allclose(p, 1e5 + 3.31e8 * ((r / 998.0) ** 7.15 - 1.0), rtol=1e-14)
    c2 = WATER.sound_speed_sq(r, e, p)
    np.testing.assert_allclose(c2, 7.15 * 3.31e8 * (r / 998.0) ** 6.15 / 998.0, rtol=1e-13)
    assert WATER.c(998.0, 1e5) == pytest.approx(math.sqrt(7.15 * 3.31e8 / 998.0), rel=1e-13)


def test_jwl_is_omega_rho_e_at_large_expansion():
    r = 1e-3
    assert PBX9404.pressure_raw(r, 1e6) == pytest.approx(0.38 * r * 1e6, rel=1e-12)


# ------------------------------------------------------------------------------------------
# The table under jit / vmap / grad, with mixed kinds
# ------------------------------------------------------------------------------------------

def test_table_mixed_kinds_under_jit_vmap_grad():
    tab = MaterialTable.from_materials([PBX9404, COPPER])
    idx = jnp.asarray([0, 1, 1, 0], jnp.int32)
    rho = jarr([1840.0, 8930.0, 9500.0, 1000.0])
    e = jarr([5.5e6, 0.0, 1e5, 4e6])
    p, c = jax.jit(lambda t, r, ee, i: t.pressure_and_sound_speed(r, ee, i))(tab, rho, e, idx)
    for i, m in enumerate([PBX9404, COPPER, COPPER, PBX9404]):
        assert float(p[i]) == pytest.approx(m.p(float(rho[i]), float(e[i])), rel=1e-14)
        assert float(c[i]) == pytest.approx(m.c(float(rho[i]), float(p[i])), rel=1e-13)
    # a batch of tables (as sweep stacks them) under vmap
    t2 = jax.tree_util.tree_map(lambda a: jnp.stack([a, a]), tab)
    pb, _ = jax.vmap(lambda t: t.pressure_and_sound_speed(rho, e, idx))(t2)
    np.testing.assert_allclose(np.asarray(pb[0]), np.asarray(p), rtol=1e-14)
    # grad w.r.t. an EOS parameter (copper's c0) through the table: p_ref and e_ref scale
    # with c0², so dp/dc0 = (2/c0)(p_ref − G e_ref)
    def f(c0):
        t = MaterialTable(rows=(tab.rows[0], tab.rows[1].__class__(
            rho0=tab.rows[1].rho0, c0=c0, s=tab.rows[1].s, gamma0=tab.rows[1].gamma0,
            no_tension=tab.rows[1].no_tension, name="copper")))
        return t.pressure(rho, e, idx)[2]
    g = float(jax.grad(f)(jnp.asarray(3940.0)))
    want = 2.0 / 3940.0 * (COPPER.p_ref(9500.0) - COPPER.G(9500.0) * COPPER.e_ref(9500.0))
    assert g == pytest.approx(want, rel=1e-12)
    assert tab.n_materials == 2 and tab.no_tension.tolist() == [False, True]


def test_no_tension_floor_is_per_material():
    rho, e = 8000.0, 0.0                             # expanded copper: tension
    floored = COPPER
    raw = MieGruneisen(rho0=8930.0, c0=3940.0, s=1.49, gamma0=2.0, no_tension=False)
    assert floored.p(rho, e) == 0.0 and raw.p(rho, e) < 0.0
    eta = 1 - 8930.0 / 8000.0                        # p_ref − G e_ref, linear branch
    p_exp = 8930.0 * 3940.0 ** 2 * eta - 2.0 * 8930.0 * 0.5 * 3940.0 ** 2 * eta ** 2
    assert raw.p(rho, e) == pytest.approx(p_exp, rel=1e-14)


# ------------------------------------------------------------------------------------------
# Bad parameters and states
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("make,key,pattern", [
    (lambda: MieGruneisen(rho0=8930.0, c0=3940.0, s=0.0, gamma0=2.0), "s", r"s must be > 0"),
    (lambda: MieGruneisen(rho0=8930.0, c0=3940.0, s=1.49, gamma0=-1.0), "gamma0",
     r"gamma0 must be > 0"),
    (lambda: MieGruneisen(rho0=0.0, c0=3940.0, s=1.49, gamma0=2.0), "rho0",
     r"rho0 must be > 0 \(reference density, in kg/m\^3\)"),
    (lambda: MieGruneisen(rho0=8930.0, c0=-1.0, s=1.49, gamma0=2.0), "c0", r"in m/s"),
    (lambda: JWL(A=1e11, B=1e9, R1=1.0, R2=4.0, omega=0.3, rho0=1600.0), "R1",
     r"R1 must be > R2"),
    (lambda: JWL(A=-1e11, B=1e9, R1=4.0, R2=1.0, omega=0.3, rho0=1600.0), "A", r"A must be > 0"),
    (lambda: Tait(rho0=998.0, B=3.3e8, n=1.0, gamma0=0.1), "n", r"n must be > 1"),
    (lambda: MieGruneisen(rho0=8930.0, c0="fast", s=1.49, gamma0=2.0), "c0",
     r"c0 must be a finite number"),
])
def test_parameter_out_of_range(make, key, pattern):
    with pytest.raises(EOSParameterError, match=pattern) as info:
        make()
    assert info.value.key == key


def test_state_checks():
    with pytest.raises(ValueError, match=r"no-tension material cannot start in tension"):
        COPPER.check_state(8000.0, 0.0, None, where="[left]")
    with pytest.raises(ValueError, match=r"outside the domain .* must be < 27154.5 kg/m\^3"):
        COPPER.check_state(30000.0, 0.0, None, where="[left]")
    e, p = COPPER.check_state(8930.0, 0.0, 0.0, where="[left]")
    assert (e, p) == (0.0, 0.0)
    with pytest.raises(ValueError, match="disagrees with EOS"):
        PBX9404.check_state(1840.0, 5.5e6, 1e10, where="[left]")


SCENE_TEXT = (SCENE_DIR / "copper_impact.toml").read_text()


@pytest.mark.parametrize("old,new,pattern", [
    ('eos = "mie_gruneisen", name = "copper", rho0', 'eos = "mie_gruneisn", name = "copper", rho0',
     r"\[left\]\.material\.eos: unknown eos 'mie_gruneisn'; known: \["),
    ("s = 1.49", "s = -1.49", r"\[left\]\.material: .*s must be > 0 \(Us-up slope, dimensionless\)"),
    ('gamma0 = 2.0', 'gamma0 = 2.0, Gamma0 = 2.0', r"\[left\]\.material: unknown key\(s\) \['Gamma0'\]"),
    ('rho = "8930 kg/m^3"\nv = "500 m/s"', 'rho = "8000 kg/m^3"\nv = "500 m/s"',
     r"\[left\]: EOS pressure .* is negative; a no-tension material cannot start in tension"),
    ('rho = "8930 kg/m^3"\nv = "500 m/s"', 'rho = "8.93 g/cm^3"\nv = "500 m/s"',
     r"mixed units: .* is in SI .* but .*\[left\]\.rho is in g-cm-us \(g/cm\^3\)"),
    ('c0 = "3940 m/s"', 'c0 = "3940 kg/m^3"', r"\[left\]\.material\.c0: .* is a density, but c0 is a "
     r"velocity \(m/s\)"),
    ('c0 = "3940 m/s"', 'c0 = "3940 furlong/s"', r"unknown unit 'furlong/s' for a velocity"),
])
def test_scene_file_material_errors(tmp_path, old, new, pattern):
    assert old in SCENE_TEXT
    path = tmp_path / "bad.toml"
    path.write_text(SCENE_TEXT.replace(old, new, 1))
    with pytest.raises(SceneError, match=pattern) as info:
        load_scene(path)
    assert str(path) in str(info.value)


def test_scene_in_one_other_unit_system(tmp_path):
    """A scene written wholly in g-cm-us loads to the same SI numbers."""
    txt = SCENE_TEXT
    for a, b in (('"8930 kg/m^3"', '"8.93 g/cm^3"'), ('"3940 m/s"', '"0.394 cm/us"'),
                 ('"500 m/s"', '"0.05 cm/us"'), ('"-500 m/s"', '"-0.05 cm/us"'),
                 ("\ne = 0.0", '\ne = "0 Mbar*cm^3/g"')):
        txt = txt.replace(a, b)
    path = tmp_path / "cgs.toml"
    path.write_text(txt)
    a, b = load_scene(path), load_scene("copper_impact")
    assert a.left.material.c0 == pytest.approx(b.left.material.c0, rel=1e-15)
    assert a.right.v == pytest.approx(b.right.v, rel=1e-15) and a.left.rho == 8930.0


# ------------------------------------------------------------------------------------------
# The new scenes run under both methods
# ------------------------------------------------------------------------------------------

# the plateau pressure at the contact against p*, at 4 mm: each bound 1.5x the error measured
# on 2026-12-18 (copper 2.29 %, aluminium-steel 4.99 %, JWL-copper 0.050 %)
PLATEAU_TOL = {"copper_impact": 0.035, "al_steel_impact": 0.075, "jwl_copper": 0.00075}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["copper_impact", "al_steel_impact", "jwl_copper"])
def test_new_scenes_run_pecm(name):
    sc = load_scene(name)
    res = pj.run(pj.build(sc, "pecm", dx=4e-3), progress=False, on_error="return")
    assert res.ok and res.t == pytest.approx(sc.t_end)
    f = res.fields()
    sol = sc.exact()
    near = np.abs(f["x"] - sol.u_star * res.t) < 6e-3
    assert np.median(f["p"][near]) == pytest.approx(sol.p_star, rel=PLATEAU_TOL[name])


@pytest.mark.slow
def test_new_scene_runs_rkpm():
    sc = load_scene("copper_impact")
    res = pj.run(pj.build(sc, "rkpm", dx=4e-3), progress=False, on_error="return")
    assert res.ok and res.t == pytest.approx(sc.t_end)
    f, sol = res.fields(), sc.exact()
    # the plateau pressure at the contact against p*: 1.5x the 3.20 % measured
    near = np.abs(f["x"] - sol.u_star * res.t) < 6e-3
    assert np.median(f["p"][near]) == pytest.approx(sol.p_star, rel=0.048)


@pytest.mark.slow
def test_a_fourth_eos_is_one_class():
    """Tait water in a scene next to copper: nothing but the class was needed."""
    sc = pj.Scene(name="water_copper",
                  left=pj.District.make(WATER, 1100.0, 300.0, e=float(WATER.e_ref(1100.0))),
                  right=pj.District.make(COPPER, 8930.0, 0.0, e=0.0), t_end=2e-6, dx=4e-3)
    sol = sc.exact()
    assert [w.kind for w in sol.waves] == ["shock", "contact", "shock"]
    res = pj.run(pj.build(sc, "pecm"), progress=False, on_error="return")
    assert res.ok and res.t == pytest.approx(sc.t_end)
    f = res.fields()
    # water pushes copper: the plateau pressure at the contact against p*, 1.5x the 3.38 %
    # measured
    near = np.abs(f["x"] - sc.interface - sol.u_star * res.t) < 6e-3
    assert np.median(f["p"][near]) == pytest.approx(sol.p_star, rel=0.051)
