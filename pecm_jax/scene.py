"""Scenes: Riemann problems of two districts, loaded from TOML or built in Python.

A scene models only what it needs. The domain is sized from the exact solution: by t_end the
fastest wave into the left district has disturbed the material initially within
(v_L − s_min)·t_end of the interface (s_min the leftmost signal speed; likewise on the right), so
each district gets that length plus ``margin_supports`` kernel supports (2h0 each), and at least
``min_clouds`` clouds. Beyond each end, ghost clouds keep the far-field state and move with it. A
scene may instead fix the domain (``domain = [x_min, x_max]``, e.g. Sod on [−0.5, 0.5]); then a
warning is raised when a wave would reach the ghosts before t_end.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from .exceptions import InputError, require_x64
from .exact import solve
from .integrate import Model
from .kernels import get_kernel
from .materials import EOS, EOS_KINDS, EOSParameterError, Material, eos_from_params
from .neighbours import capacity_for
from .presets import get_preset
from .scheme import TABLE_III, Options, Params
from .state import Clouds, MaterialTable

__all__ = ["District", "Scene", "Setup", "load_scene", "list_scenes", "build", "SCENE_DIR",
           "SceneError"]

SCENE_DIR = Path(__file__).parent / "scenes"
_SCHEME_KEYS = set(TABLE_III)
_OPTION_KEYS = {f.name for f in dataclasses.fields(Options)} - {"method", "n_c"}


class SceneError(InputError):
    """A scene (file or Python) that cannot be built; the message names the file and key."""


def _num(val, where, key, *, positive=False, nonneg=False, allow_none=False):
    if val is None and allow_none:
        return None
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise SceneError(f"{where}: {key} must be a number, got {val!r}")
    val = float(val)
    if not math.isfinite(val):
        raise SceneError(f"{where}: {key} must be finite, got {val}")
    if positive and val <= 0.0:
        raise SceneError(f"{where}: {key} must be > 0, got {val}")
    if nonneg and val < 0.0:
        raise SceneError(f"{where}: {key} must be >= 0, got {val}")
    return val


@dataclasses.dataclass(frozen=True)
class District:
    """A uniform initial state of one material: ρ [kg/m³], v [m/s], e [J/kg], p [Pa]."""

    material: Material
    rho: float
    v: float
    e: float
    p: float
    name: str = ""

    @classmethod
    def make(cls, material: EOS, rho, v=0.0, e=None, p=None, name="", where="district"):
        if not isinstance(material, EOS):
            raise SceneError(f"{where}: material must be a pecm_jax.Material or another "
                             f"pecm_jax.materials.EOS, got {material!r}")
        rho = _num(rho, where, "rho")
        v = _num(v, where, "v")
        e = _num(e, where, "e", allow_none=True)
        p = _num(p, where, "p", allow_none=True)
        try:
            e, p = material.check_state(rho, e, p, where=where)
        except ValueError as err:
            raise SceneError(str(err)) from None
        return cls(material, rho, v, e, p, name)


@dataclasses.dataclass(frozen=True)
class Scene:
    """A two-district Riemann problem and its numerical parameters (Table III defaults).

    ``dx`` is the initial spacing of the left district; with ``spacing='equal'`` the right
    district has the same spacing (as in the paper), with ``'equal_mass'`` its spacing is
    dx·ρ_L/ρ_R so that all clouds carry the same mass. ``h0_over_dx`` sets h0 = h0_over_dx·ΔX
    per district. ``params`` overrides Table III, ``options`` the scheme :class:`Options`.
    """

    name: str
    left: District
    right: District
    t_end: float
    dx: float
    interface: float = 0.0
    h0_over_dx: float = 1.5
    n_c: int = 0
    spacing: str = "equal"
    domain: tuple[float, float] | None = None
    margin_supports: float = 6.0
    min_clouds: int = 10
    params: tuple = ()
    options: tuple = ()
    preset: str = "paper"
    boundary: str = "ghosts"
    description: str = ""
    source: str = "python"

    def __post_init__(self):
        w = f"scene {self.name!r} ({self.source})"
        _num(self.t_end, w, "t_end", positive=True)
        _num(self.dx, w, "dx", positive=True)
        _num(self.interface, w, "interface")
        h = _num(self.h0_over_dx, w, "h0_over_dx", positive=True)
        if h < 1.0:
            raise SceneError(f"{w}: h0_over_dx must be >= 1 (h0 >= dx), got {h}")
        if self.n_c not in (0, 1):
            raise SceneError(f"{w}: n_c must be 0 or 1, got {self.n_c!r}")
        if self.boundary not in ("ghosts", "free"):
            raise SceneError(f"{w}: [domain] boundary must be 'ghosts' (far-field ghost clouds) or "
                             f"'free' (none: an isolated system), got {self.boundary!r}")
        try:
            get_preset(self.preset)
        except ValueError as err:
            raise SceneError(f"{w}: {err}") from None
        if self.spacing not in ("equal", "equal_mass"):
            raise SceneError(f"{w}: spacing must be 'equal' or 'equal_mass', got {self.spacing!r}")
        if not isinstance(self.min_clouds, int) or self.min_clouds < 4:
            raise SceneError(f"{w}: min_clouds must be an integer >= 4, got {self.min_clouds!r}")
        _num(self.margin_supports, w, "margin_supports", nonneg=True)
        if self.domain is not None:
            if len(self.domain) != 2:
                raise SceneError(f"{w}: domain must be [x_min, x_max], got {self.domain!r}")
            lo, hi = (_num(d, w, "domain") for d in self.domain)
            if not lo < self.interface < hi:
                raise SceneError(f"{w}: interface {self.interface} must lie inside the domain "
                                 f"[{lo}, {hi}]")
        for k, v in dict(self.params).items():
            if k not in _SCHEME_KEYS:
                raise SceneError(f"{w}: unknown scheme parameter {k!r}; known: {sorted(_SCHEME_KEYS)}")
        try:
            Params.check(**dict(self.params))
        except ValueError as err:
            raise SceneError(f"{w}: {err}") from None
        for k in dict(self.options):
            if k not in _OPTION_KEYS:
                raise SceneError(f"{w}: unknown option {k!r}; known: {sorted(_OPTION_KEYS)}")
        try:
            Options(n_c=self.n_c, **dict(self.options))
        except (ValueError, TypeError) as err:
            raise SceneError(f"{w}: {err}") from None

    def replace(self, **kw) -> "Scene":
        """A copy with fields replaced; ``params=``/``options=`` dicts are merged."""
        if "params" in kw and isinstance(kw["params"], dict):
            kw["params"] = tuple(sorted({**dict(self.params), **kw["params"]}.items()))
        if "options" in kw and isinstance(kw["options"], dict):
            kw["options"] = tuple(sorted({**dict(self.options), **kw["options"]}.items()))
        return dataclasses.replace(self, **kw)

    @property
    def dx_right(self) -> float:
        if self.spacing == "equal":
            return self.dx
        return self.dx * self.left.rho / self.right.rho

    def exact(self):
        """The exact Riemann solution of this scene (:func:`pecm_jax.exact.solve`)."""
        L, R = self.left, self.right
        return solve(L.material, L.rho, L.v, L.p, R.material, R.rho, R.v, R.p, x0=self.interface)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["params"] = dict(self.params)
        d["options"] = dict(self.options)
        return d


@dataclasses.dataclass(frozen=True)
class Setup:
    """A built scene: initial clouds, the run model and parameters, and layout information.

    Immutable: a changed setup is a new one (``dataclasses.replace(setup, model=...)``).
    ``smooth`` is the exact solution of a smooth scene (:mod:`pecm_jax.smooth`), which its
    :class:`~pecm_jax.scene.Scene` does not have; ``None`` for a Riemann problem."""

    scene: Scene
    clouds: Clouds
    model: Model
    params: Params
    materials: tuple
    n_left: int
    n_right: int
    n_ghost: int
    extent: tuple[float, float]
    dtype: Any
    smooth: Any = None

    @property
    def n_real(self) -> int:
        return self.n_left + self.n_right


# Units. A dimensional value in a scene file is a plain number (SI) or a string "<number> <unit>".
# A scene uses one system: SI (with its decimal prefixes) or the shock-physics g-cm-us system;
# plain numbers count as SI, so a plain number beside a g-cm-us string is a mixed-units error.
_DIMENSION_OF_UNIT = {"kg/m^3": "density", "m/s": "velocity", "Pa": "pressure",
                      "J/kg": "specific energy", "m^2/s^2": "specific energy", "1": "dimensionless",
                      "s": "time", "m": "length"}
_UNITS = {  # unit -> (dimension, factor to SI, system)
    "kg/m^3": ("density", 1.0, "SI"), "g/cm^3": ("density", 1e3, "g-cm-us"),
    "m/s": ("velocity", 1.0, "SI"), "km/s": ("velocity", 1e3, "SI"),
    "mm/us": ("velocity", 1e3, "SI"), "cm/us": ("velocity", 1e4, "g-cm-us"),
    "Pa": ("pressure", 1.0, "SI"), "kPa": ("pressure", 1e3, "SI"), "MPa": ("pressure", 1e6, "SI"),
    "GPa": ("pressure", 1e9, "SI"), "Mbar": ("pressure", 1e11, "g-cm-us"),
    "kbar": ("pressure", 1e8, "g-cm-us"),
    "J/kg": ("specific energy", 1.0, "SI"), "kJ/kg": ("specific energy", 1e3, "SI"),
    "MJ/kg": ("specific energy", 1e6, "SI"), "m^2/s^2": ("specific energy", 1.0, "SI"),
    "km^2/s^2": ("specific energy", 1e6, "SI"),
    "Mbar*cm^3/g": ("specific energy", 1e8, "g-cm-us"), "cm^2/us^2": ("specific energy", 1e8,
                                                                      "g-cm-us"),
    "s": ("time", 1.0, "SI"), "us": ("time", 1e-6, "SI"), "ms": ("time", 1e-3, "SI"),
    "m": ("length", 1.0, "SI"), "mm": ("length", 1e-3, "SI"), "cm": ("length", 1e-2, "g-cm-us"),
}
_SI_UNIT = {"density": "kg/m^3", "velocity": "m/s", "pressure": "Pa",
            "specific energy": "J/kg", "time": "s", "length": "m"}


class _Units:
    """Collects the unit system of every dimensional value of one scene file."""

    def __init__(self, source):
        self.source = source
        self.seen = []            # (where.key, system, unit)

    def value(self, val, dim, where, key):
        """SI float of ``val`` (a number, or "<number> <unit>" of dimension ``dim``)."""
        if isinstance(val, str) and dim != "dimensionless":
            parts = val.split()
            if len(parts) != 2:
                raise SceneError(f"{where}: {key} must be a number or '<number> <unit>', got "
                                 f"{val!r}")
            num, unit = parts
            try:
                x = float(num)
            except ValueError:
                raise SceneError(f"{where}.{key}: {num!r} is not a number") from None
            unit = unit.replace("µ", "u").replace("**", "^")
            if unit not in _UNITS:
                known = sorted(u for u, (d, _, _) in _UNITS.items() if d == dim)
                raise SceneError(f"{where}.{key}: unknown unit {unit!r} for a {dim}; known: "
                                 f"{known}")
            udim, factor, system = _UNITS[unit]
            if udim != dim:
                raise SceneError(f"{where}.{key}: {val!r} is a {udim}, but {key} is a {dim} "
                                 f"({_SI_UNIT[dim]})")
            if dim not in ("time", "length"):       # times and lengths mix freely
                self.seen.append((f"{where}.{key}", system, unit))
            return _num(x * factor, where, key)
        if dim not in ("dimensionless", "time", "length") and val is not None:
            self.seen.append((f"{where}.{key}", "SI", "plain number = " + _SI_UNIT[dim]))
        return val

    def check(self):
        systems = {}
        for loc, system, unit in self.seen:
            systems.setdefault(system, (loc, unit))
        if len(systems) > 1:
            (s1, (l1, u1)), (s2, (l2, u2)) = sorted(systems.items())[:2]
            raise SceneError(f"{self.source}: mixed units: {l1} is in {s1} ({u1}) but {l2} is in "
                             f"{s2} ({u2}); write every dimensional value of a scene in one "
                             f"system (plain numbers are SI)")


def _material_from_toml(tab, where, units: _Units | None = None) -> EOS:
    units = units or _Units(where)
    if not isinstance(tab, dict):
        raise SceneError(f"{where}: must be a table: eos = one of {sorted(EOS_KINDS)} (default "
                         "'paper': gamma, c0sq, rho0), its parameters, no_tension, name")
    tab = dict(tab)
    kind = tab.pop("eos", "paper")
    if kind not in EOS_KINDS:
        raise SceneError(f"{where}.eos: unknown eos {kind!r}; known: {sorted(EOS_KINDS)}")
    cls = EOS_KINDS[kind]
    name = tab.pop("name", "")
    if "no_tension" in tab and not isinstance(tab["no_tension"], bool):
        raise SceneError(f"{where}.no_tension: must be true or false, got {tab['no_tension']!r}")
    default_nt = cls.__dataclass_fields__["no_tension"].default
    no_tension = tab.pop("no_tension", default_nt)
    if kind == "paper" and "gamma" not in tab:
        raise SceneError(f"{where}.gamma: missing (eos 'paper': gamma, c0sq, rho0)")
    params = {}
    for key, val in tab.items():
        if key not in cls.PARAMS or (kind == "ideal_gas" and key != "gamma"):
            allowed = ["gamma"] if kind == "ideal_gas" else sorted(cls.PARAMS)
            raise SceneError(f"{where}: unknown key(s) [{key!r}] for eos {kind!r}; allowed: "
                             f"{allowed + ['eos', 'name', 'no_tension']}")
        unit = cls.PARAMS[key][2]
        params[key] = units.value(val, _DIMENSION_OF_UNIT.get(unit, "dimensionless"), where, key)
    try:
        return eos_from_params(kind, params, no_tension=no_tension, name=name)
    except EOSParameterError as err:
        raise SceneError(f"{where}: {err}") from None
    except (ValueError, TypeError) as err:
        raise SceneError(f"{where}: {err}") from None


def _district_from_toml(tab, where, units: _Units | None = None) -> District:
    units = units or _Units(where)
    if not isinstance(tab, dict):
        raise SceneError(f"{where}: missing or not a table")
    extra = set(tab) - {"rho", "v", "e", "p", "material", "name"}
    if extra:
        raise SceneError(f"{where}: unknown key(s) {sorted(extra)}")
    for key in ("rho", "material"):
        if key not in tab:
            raise SceneError(f"{where}.{key}: missing")
    mat = _material_from_toml(tab["material"], f"{where}.material", units)
    dims = {"rho": "density", "v": "velocity", "e": "specific energy", "p": "pressure"}
    vals = {k: units.value(tab.get(k), dims[k], where, k) for k in dims}
    return District.make(mat, vals["rho"], 0.0 if vals["v"] is None else vals["v"], vals["e"],
                         vals["p"], name=tab.get("name", ""), where=where)


def scene_from_dict(d: dict, source: str = "python") -> Scene:
    """Build a :class:`Scene` from a TOML-shaped dict; errors name ``source`` and the key."""
    allowed = {"name", "description", "t_end", "interface", "left", "right", "numerics", "domain"}
    extra = set(d) - allowed
    if extra:
        raise SceneError(f"{source}: unknown key(s) {sorted(extra)}; allowed: {sorted(allowed)}")
    name = d.get("name") or Path(source).stem
    for key in ("t_end", "left", "right"):
        if key not in d:
            raise SceneError(f"{source}: key {key!r} missing")
    units = _Units(source)
    left = _district_from_toml(d["left"], f"{source}: [left]", units)
    right = _district_from_toml(d["right"], f"{source}: [right]", units)
    t_end = units.value(d["t_end"], "time", source, "t_end")
    interface = units.value(d.get("interface", 0.0), "length", source, "interface")
    num = dict(d.get("numerics", {}))
    if "dx" in num:
        num["dx"] = units.value(num["dx"], "length", f"{source}: [numerics]", "dx")
    units.check()
    dom = dict(d.get("domain", {}))
    extra = set(dom) - {"extent", "spacing", "margin_supports", "min_clouds", "boundary"}
    if extra:
        raise SceneError(f"{source}: [domain] unknown key(s) {sorted(extra)}")
    kw = {}
    for key in ("dx", "h0_over_dx", "n_c", "preset"):
        if key in num:
            kw[key] = num.pop(key)
    if "dx" not in kw:
        raise SceneError(f"{source}: [numerics] dx missing")
    params = {k: num.pop(k) for k in list(num) if k in _SCHEME_KEYS}
    options = {k: num.pop(k) for k in list(num) if k in _OPTION_KEYS}
    if num:
        raise SceneError(f"{source}: [numerics] unknown key(s) {sorted(num)}; allowed: "
                         f"{sorted(_SCHEME_KEYS | _OPTION_KEYS | {'dx', 'h0_over_dx', 'n_c', 'preset'})}")
    if "extent" in dom:
        kw["domain"] = tuple(dom["extent"])
    for key in ("spacing", "margin_supports", "min_clouds", "boundary"):
        if key in dom:
            kw[key] = dom[key]
    try:
        return Scene(name=name, left=left, right=right, t_end=t_end,
                     interface=interface, params=tuple(sorted(params.items())),
                     options=tuple(sorted(options.items())), description=d.get("description", ""),
                     source=source, **kw)
    except TypeError as err:
        raise SceneError(f"{source}: {err}") from None


def list_scenes() -> list[str]:
    """Names of the shipped scenes."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.toml"))


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a shipped scene by name (see :func:`list_scenes`) or a TOML file by path."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        p = SCENE_DIR / f"{name_or_path}.toml"
        if not p.exists():
            raise SceneError(f"unknown scene {str(name_or_path)!r}; shipped scenes: "
                             f"{', '.join(list_scenes())} (or give a path to a .toml file)")
    if not p.exists():
        raise SceneError(f"scene file {str(p)!r} does not exist")
    try:
        d = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{p}: malformed TOML: {err}") from None
    return scene_from_dict(d, source=str(p))


def _district_layout(length_needed, dx, min_clouds):
    return max(int(math.ceil(length_needed / dx - 1e-9)), min_clouds)


def build(scene: Scene, method: str = "pecm", *, dx: float | None = None,
          t_end: float | None = None, precision: str = "f64", params: dict | None = None,
          options: dict | None = None, k_half: int | None = None, check: bool = True,
          pad_multiple: int = 128, pad_to: int | None = None,
          preset: str | None = None) -> Setup:
    """Lay out the clouds of ``scene`` and make the run :class:`~pecm_jax.integrate.Model`.

    ``dx``, ``t_end``, ``params`` (scheme parameters) and ``options`` override the scene's.
    ``precision`` is ``'f64'`` (default) or ``'f32'``. The cloud arrays are padded with inactive
    clouds to a multiple of ``pad_multiple`` (or to ``pad_to``), so that runs of nearby sizes
    share one compiled program (and can be batched); padding takes no part in any sum.

    ``preset``: a name in :data:`pecm_jax.presets.PRESETS` (default: the scene's own, ``paper``
    unless its ``[numerics]`` says otherwise); its options and parameter defaults are merged by
    the rules of :mod:`pecm_jax.presets`, and the returned ``setup.scene`` holds the result.
    """
    if method not in ("pecm", "rkpm"):
        raise SceneError(f"unknown method {method!r}; choose 'pecm' or 'rkpm'")
    if precision not in ("f64", "f32"):
        raise SceneError(f"precision must be 'f64' or 'f32', got {precision!r}")
    if precision == "f64":
        require_x64("precision='f64' (the default)")
    if k_half is not None and (isinstance(k_half, bool) or not isinstance(k_half, int)
                               or k_half < 1):
        raise SceneError(f"k_half must be an integer >= 1 (neighbour window half-width), "
                         f"got {k_half!r}")
    repl = {}
    if dx is not None:
        repl["dx"] = dx
    if t_end is not None:
        repl["t_end"] = t_end
    if repl:
        scene = scene.replace(**repl)
    pre = get_preset(scene.preset if preset is None else preset)
    if preset is not None and method not in pre.methods and pre.options:
        raise SceneError(f"preset {pre.name!r} is a scheme for {', '.join(pre.methods)}; "
                         f"method {method!r} keeps the paper's baseline (drop the preset)")
    from_scene = preset is None
    try:
        opts_d, prm_d = pre.resolve(
            method, {**dict(scene.options), **(options or {})},
            {} if from_scene else dict(scene.params),
            {**(dict(scene.params) if from_scene else {}), **(params or {})},
            where="the scene's and the given options")
    except ValueError as err:
        raise SceneError(str(err)) from None
    numerics = pre.numerics if method in pre.methods else {}
    scene = dataclasses.replace(scene, options=tuple(sorted(opts_d.items())),
                                params=tuple(sorted(prm_d.items())), preset=pre.name, **numerics)
    dtype = jnp.float64 if precision == "f64" else jnp.float32
    L, R = scene.left, scene.right
    dxl, dxr = scene.dx, scene.dx_right
    h0l, h0r = scene.h0_over_dx * dxl, scene.h0_over_dx * dxr
    x0 = scene.interface
    if scene.domain is None:
        sol = scene.exact()
        need_l = max(0.0, (L.v - sol.min_speed()) * scene.t_end)
        need_r = max(0.0, (sol.max_speed() - R.v) * scene.t_end)
        n_l = _district_layout(need_l + scene.margin_supports * 2.0 * h0l, dxl, scene.min_clouds)
        n_r = _district_layout(need_r + scene.margin_supports * 2.0 * h0r, dxr, scene.min_clouds)
    else:
        lo, hi = scene.domain
        n_l = int(round((x0 - lo) / dxl))
        n_r = int(round((hi - x0) / dxr))
        if min(n_l, n_r) < scene.min_clouds:
            raise SceneError(f"scene {scene.name!r}: too few clouds per district ({n_l} left, "
                             f"{n_r} right; need >= {scene.min_clouds}): make dx smaller")
        sol = scene.exact()
        need_l = max(0.0, (L.v - sol.min_speed()) * scene.t_end) + 2.0 * h0l
        need_r = max(0.0, (sol.max_speed() - R.v) * scene.t_end) + 2.0 * h0r
        if need_l > n_l * dxl or need_r > n_r * dxr:
            warnings.warn(f"scene {scene.name!r}: a wave reaches the boundary ghosts before "
                          f"t_end = {scene.t_end} (needs {need_l:.4g} left, {need_r:.4g} right)")
    opts = Options(method=method, n_c=scene.n_c, **dict(scene.options))
    kernel = get_kernel(opts.kernel)
    # ghosts: enough clouds beyond each end to fill one kernel support of the edge cloud
    n_g = int(math.ceil(kernel.support * scene.h0_over_dx)) + 1 if scene.boundary == "ghosts" else 0
    kl = np.arange(n_l + n_g)[::-1]
    kr = np.arange(n_r + n_g)
    xl = x0 - (kl + 0.5) * dxl
    xr = x0 + (kr + 0.5) * dxr
    nl_tot, nr_tot = len(xl), len(xr)
    x = np.concatenate([xl, xr])
    ghost = np.concatenate([kl >= n_l, kr >= n_r])
    district = np.concatenate([np.zeros(nl_tot, np.int32), np.ones(nr_tot, np.int32)])
    materials = [L.material, R.material]   # always two rows: one table shape for every scene
    mat_idx = district.astype(np.int32)
    sel = lambda a, b: np.where(district == 0, a, b)
    clouds = Clouds(
        x=jnp.asarray(x, dtype), v=jnp.asarray(sel(L.v, R.v), dtype),
        rho=jnp.asarray(sel(L.rho, R.rho), dtype), e=jnp.asarray(sel(L.e, R.e), dtype),
        h=jnp.asarray(sel(h0l, h0r), dtype), m=jnp.asarray(sel(L.rho * dxl, R.rho * dxr), dtype),
        material=jnp.asarray(mat_idx), district=jnp.asarray(district),
        ghost=jnp.asarray(ghost), active=jnp.ones(len(x), bool))
    n_tot = clouds.n
    target = pad_to if pad_to is not None else -(-n_tot // max(1, pad_multiple)) * max(1, pad_multiple)
    if target < n_tot:
        raise SceneError(f"pad_to={target} is smaller than the {n_tot} clouds of the scene")
    clouds = clouds.pad_to(target)
    kh = k_half if k_half is not None else capacity_for(max(h0l / dxl, h0r / dxr),
                                                        support=kernel.support)
    model = Model(mats=MaterialTable.from_materials(materials, dtype),
                  t_end=jnp.asarray(scene.t_end, dtype), opts=opts, k_half=kh, check=check)
    prm = Params.make(dtype=dtype, **dict(scene.params))
    extent = (float(x0 - n_l * dxl), float(x0 + n_r * dxr))
    return Setup(scene=scene, clouds=clouds, model=model, params=prm, materials=tuple(materials),
                 n_left=n_l, n_right=n_r, n_ghost=n_g, extent=extent, dtype=dtype)
