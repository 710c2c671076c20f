"""Scenes in two and three dimensions: regions of materials on a lattice, boundaries, initial
fields, and the built run (:class:`SceneND`, :func:`build_nd`, :func:`load_scene_nd`).

A scene is a set of regions (:mod:`pecm_jax.regions`: rectangle/box, disc/ball, annulus/shell,
half-plane), each with its material (any EOS of :mod:`pecm_jax.materials`) and its uniform state
(ρ, the vector v, e or p), optionally overlaid by one of the standard initial fields
(:mod:`pecm_jax.initial`: a radial inflow, a point energy deposit, the Gresho–Chan vortex, a
seeded shear layer); a lattice (square or cubic, hexagonal in 2D) of spacing ΔX with
h0 = (h0/ΔX) ΔX; a domain box; and a boundary kind per side of the box:

- ``free``: nothing beyond the clouds (vacuum; the clouds may leave the box);
- ``periodic``: the axis wraps (both sides of the axis must say so; the box must be a whole
  number of lattice rows along it and at least three kernel supports long);
- ``far_field``: layers of ghost clouds beyond the side, in the state of the region they fall in
  (or of the region at the nearest point of the box), which keep that state and move with it —
  the far field of a tube, as the 1D scenes' ghosts;
- ``wall``: a reflecting, rigid wall at the side's plane (free slip): the clouds within a
  kernel reach of it see their mirror images (:meth:`pecm_jax.integrate.ModelND.with_mirrors`:
  reflected positions, reversed normal velocities, rebuilt at every stage), so nothing crosses
  it and an impactor striking it sees its own mirror image; a cloud found beyond it refuses
  the step (status ``WALL_CROSSED``).

A TOML scene file of this kind has ``dim = 2`` or ``3`` at its top (see ``scenes/noh2d.toml``);
:func:`pecm_jax.scene.load_scene` hands such a file here.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import initial as init_fields
from .cells import CellCapacity, PairCapacity
from .exceptions import InputError
from .integrate import ModelND
from .kernels import get_kernel
from .materials import EOS
from .scene import SCENE_DIR, _material_from_toml
from .regions import Annulus, Disc, HalfSpace, Lattice, Rectangle, Region, RegionError
from .scheme import Options, Params
from .state import Clouds, MaterialTable

__all__ = ["SceneND", "RegionState", "SetupND", "build_nd", "scene_nd_from_dict",
           "load_scene_nd", "list_scenes_nd", "SCENE_ND_DIR", "BOUNDARIES", "INITIAL_FIELDS", "SceneNDError"]

BOUNDARIES = ("free", "periodic", "far_field", "wall")
INITIAL_FIELDS = ("radial_inflow", "point_deposit", "gresho_vortex", "shear_layer")
EXACT_KINDS = ("noh", "sedov", "gresho", "riemann")


class SceneNDError(InputError):
    """A d-dimensional scene that cannot be built (the message names the file and key)."""


@dataclasses.dataclass(frozen=True)
class RegionState:
    """A region with its material and uniform state; ``initial``: an initial field of
    :data:`INITIAL_FIELDS` and its keyword arguments (a tuple of (key, value) pairs), applied to
    the region's clouds on top of the uniform state."""

    region: Region
    material: EOS
    rho: float
    v: tuple
    e: float
    p: float
    initial: str | None = None
    initial_args: tuple = ()


@dataclasses.dataclass(frozen=True)
class SceneND:
    """A d-dimensional scene (module docstring). ``boundaries``: one (low side, high side) pair
    of :data:`BOUNDARIES` per axis. ``exact``: the exact solution to score against, a kind of
    :data:`EXACT_KINDS` and its arguments (or None). ``rotation`` (degrees, 2D): the whole
    scene — regions, states and initial fields — turned about the domain's centre before the
    lattice fills it (the lattice stays aligned with the axes: a rotated tube tests isotropy).
    """

    name: str
    dim: int
    regions: tuple
    lattice: str
    dx: float
    t_end: float
    domain: tuple
    boundaries: tuple
    h0_over_dx: float = 1.5
    n_c: int = 0
    params: tuple = ()
    options: tuple = ()
    exact: tuple | None = None
    rotation: float = 0.0
    description: str = ""
    source: str = "python"

    def __post_init__(self):
        w = f"scene {self.name!r} ({self.source})"
        if self.dim not in (2, 3):
            raise SceneNDError(f"{w}: dim must be 2 or 3, got {self.dim!r}")
        for key in ("dx", "t_end", "h0_over_dx"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not (
                    math.isfinite(val) and val > 0):
                raise SceneNDError(f"{w}: {key} must be a positive number, got {val!r}")
        if self.h0_over_dx < 1.0:
            raise SceneNDError(f"{w}: h0_over_dx must be >= 1, got {self.h0_over_dx}")
        if self.n_c not in (0, 1):
            raise SceneNDError(f"{w}: n_c must be 0 or 1, got {self.n_c!r}")
        lat = Lattice(self.lattice, self.dx)
        if lat.dim != self.dim:
            raise SceneNDError(f"{w}: the {self.lattice} lattice is {lat.dim}D, the scene "
                               f"{self.dim}D")
        lo, hi = self.domain
        if len(lo) != self.dim or len(hi) != self.dim or not all(b > a for a, b in zip(lo, hi)):
            raise SceneNDError(f"{w}: domain must be lo = [..], hi = [..] with {self.dim} "
                               f"components each and hi > lo, got {self.domain!r}")
        if len(self.boundaries) != self.dim:
            raise SceneNDError(f"{w}: boundaries need one (low, high) pair per axis, got "
                               f"{self.boundaries!r}")
        for a, pair in enumerate(self.boundaries):
            axis = "xyz"[a]
            if len(pair) != 2 or any(k not in BOUNDARIES for k in pair):
                raise SceneNDError(f"{w}: boundary.{axis} must be two of {BOUNDARIES}, got "
                                   f"{pair!r}")
            if ("periodic" in pair) and pair != ("periodic", "periodic"):
                raise SceneNDError(f"{w}: boundary.{axis}: a periodic axis is periodic on both "
                                   f"sides, got {pair!r}")
        if self.rotation and self.dim != 2:
            raise SceneNDError(f"{w}: rotation is a 2D scene's angle, got it in {self.dim}D")
        try:
            Params.check(**dict(self.params))
            Options(n_c=self.n_c, **dict(self.options))
        except (ValueError, TypeError) as err:
            raise SceneNDError(f"{w}: {err}") from None
        if self.exact is not None and self.exact[0] not in EXACT_KINDS:
            raise SceneNDError(f"{w}: exact.kind must be one of {EXACT_KINDS}, got "
                               f"{self.exact[0]!r}")

    @property
    def box(self):
        """The periodic axes as :func:`pecm_jax.cells.find_neighbours` takes them."""
        lo, hi = self.domain
        return tuple((float(lo[a]), float(hi[a])) if self.boundaries[a][0] == "periodic"
                     else None for a in range(self.dim))

    @property
    def centre(self) -> np.ndarray:
        lo, hi = (np.asarray(b, np.float64) for b in self.domain)
        return 0.5 * (lo + hi)

    def replace(self, **kw) -> "SceneND":
        if "params" in kw and isinstance(kw["params"], dict):
            kw["params"] = tuple(sorted({**dict(self.params), **kw["params"]}.items()))
        if "options" in kw and isinstance(kw["options"], dict):
            kw["options"] = tuple(sorted({**dict(self.options), **kw["options"]}.items()))
        return dataclasses.replace(self, **kw)


@dataclasses.dataclass(frozen=True)
class SetupND:
    """A built d-dimensional scene: the initial clouds, the run model and parameters.
    ``region``: each cloud's region index; ``n_real``/``n_ghost``: the real and ghost clouds."""

    scene: SceneND
    clouds: Clouds
    model: ModelND
    params: Params
    materials: tuple
    region: np.ndarray
    n_real: int
    n_ghost: int
    dtype: Any


def _rotation(scene: SceneND):
    th = math.radians(scene.rotation)
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


def _lattice_points(scene: SceneND, lo, hi, w):
    lat = Lattice(scene.lattice, scene.dx)
    for a, pair in enumerate(scene.boundaries):
        if pair[0] != "periodic":
            continue
        row = scene.dx * (math.sqrt(3.0) if (scene.lattice == "hexagonal" and a == 1) else 1.0)
        k = (hi[a] - lo[a]) / row
        if abs(k - round(k)) > 1e-9 * max(1.0, k):
            raise SceneNDError(f"{w}: the periodic axis {'xyz'[a]} of length {hi[a] - lo[a]} is "
                               f"not a whole number of lattice rows ({row}): the lattice would "
                               "not close on itself")
    return lat, lat.points(lo, hi)


def _owner(scene: SceneND, x, w):
    """The region index of each point (the scene's frame: points turned back by the rotation),
    and whether a region holds it."""
    xs = x
    if scene.rotation:
        c = scene.centre
        xs = (x - c) @ _rotation(scene) + c        # R^T (x − c): into the scene's own frame
    inside = np.stack([rs.region.contains(xs) for rs in scene.regions])
    count = inside.sum(axis=0)
    if np.any(count > 1):
        k = int(np.argmax(count > 1))
        both = [scene.regions[i].region.name for i in np.nonzero(inside[:, k])[0]]
        raise SceneNDError(f"{w}: regions {both} overlap (e.g. at x = "
                           f"{np.round(x[k], 12).tolist()}); cut one with 'minus' or move it")
    return np.argmax(inside, axis=0), count == 1, xs


def build_nd(scene: SceneND, method: str = "pecm", *, dx: float | None = None, dtype=None,
             check: bool = True, options: dict | None = None) -> SetupND:
    """The initial clouds and run model of ``scene`` (optionally at another ``dx``)."""
    if dx is not None:
        scene = scene.replace(dx=float(dx))
    if method not in ("pecm", "rkpm"):
        raise SceneNDError(f"method must be 'pecm' or 'rkpm', got {method!r}")
    w = f"scene {scene.name!r} ({scene.source})"
    dtype = dtype or jax.dtypes.canonicalize_dtype(jnp.float64)
    opts = Options(method=method, n_c=scene.n_c, **{**dict(scene.options), **(options or {})})
    support = get_kernel(opts.kernel).support
    h0 = scene.h0_over_dx * scene.dx
    lo = np.asarray(scene.domain[0], np.float64)
    hi = np.asarray(scene.domain[1], np.float64)
    # far-field sides get ghost layers a support and a spacing deep
    depth = support * h0 + scene.dx
    lo_x, hi_x = lo.copy(), hi.copy()
    for a, (s_lo, s_hi) in enumerate(scene.boundaries):
        if s_lo == "far_field":
            lo_x[a] -= math.ceil(depth / scene.dx) * scene.dx
        if s_hi == "far_field":
            hi_x[a] += math.ceil(depth / scene.dx) * scene.dx
    lat, x = _lattice_points(scene, lo_x, hi_x, w)
    ghost = np.any((x < lo) | (x > hi), axis=1)
    owner, held, _ = _owner(scene, x, w)
    if np.any(~held & ghost):        # a ghost outside every region: the nearest point's region
        k = ~held & ghost
        xc = np.clip(x[k], lo + 0.5 * scene.dx, hi - 0.5 * scene.dx)
        o2, h2, _ = _owner(scene, xc, w)
        owner[k], held[k] = o2, h2
    if np.any(~held):
        k = int(np.argmax(~held))
        raise SceneNDError(f"{w}: no region holds the point x = {np.round(x[k], 12).tolist()} "
                           "of the domain (a gap); fill it, or name a region with vacuum = true")
    solid = np.asarray([not scene.regions[i].region.vacuum for i in owner])
    x, owner, ghost = x[solid], owner[solid], ghost[solid]
    for i, rs in enumerate(scene.regions):
        if not rs.region.vacuum and not np.any(owner[~ghost] == i):
            raise SceneNDError(f"{w}: region {rs.region.name!r} holds no lattice point at ΔX = "
                               f"{scene.dx}; refine the lattice or enlarge the region")
    n = x.shape[0]
    vol = np.full(n, lat.volume)
    mats, mat_of = [], {}
    for rs in scene.regions:
        if id(rs.material) not in mat_of and not rs.region.vacuum:
            mat_of[id(rs.material)] = len(mats)
            mats.append(rs.material)
    rho, e, p = np.empty(n), np.empty(n), np.empty(n)
    v = np.zeros((n, scene.dim))
    material = np.zeros(n, np.int32)
    rot = _rotation(scene) if scene.rotation else None
    for i, rs in enumerate(scene.regions):
        k = owner == i
        if not np.any(k):
            continue
        rho[k], e[k], p[k] = rs.rho, rs.e, rs.p
        v[k] = np.asarray(rs.v) if rot is None else rot @ np.asarray(rs.v)
        material[k] = mat_of[id(rs.material)]
        if rs.initial is not None:
            _apply_initial(scene, rs, k, x, vol, rho, v, e, p, w)
    m = rho * vol
    h = np.full(n, h0)
    mtab = MaterialTable.from_materials(mats, dtype)
    clouds = Clouds(x=jnp.asarray(x, dtype), v=jnp.asarray(v, dtype),
                    rho=jnp.asarray(rho, dtype), e=jnp.asarray(e, dtype),
                    h=jnp.asarray(h, dtype), m=jnp.asarray(m, dtype),
                    material=jnp.asarray(material, jnp.int32),
                    district=jnp.asarray(owner, jnp.int32), ghost=jnp.asarray(ghost),
                    active=jnp.ones(n, bool))
    free = all(b is None for b in scene.box) and opts.kernel_h == "h_i"
    walls = tuple((a, k, float(scene.domain[k][a])) for a, pair in enumerate(scene.boundaries)
                  for k in (0, 1) if pair[k] == "wall")
    model = ModelND(mats=mtab, t_end=jnp.asarray(scene.t_end, dtype), opts=opts,
                    capacity=PairCapacity(1, 1, 1) if free else CellCapacity(1, 1),
                    n_clouds=n, dim=scene.dim, box=scene.box, check=check, walls=walls)
    params = Params.make(dtype, **dict(scene.params))
    return SetupND(scene=scene, clouds=clouds, model=model, params=params,
                   materials=tuple(mats), region=owner, n_real=int((~ghost).sum()),
                   n_ghost=int(ghost.sum()), dtype=dtype)


def _apply_initial(scene, rs: RegionState, k, x, vol, rho, v, e, p, w):
    """Overlay the region's initial field on its clouds ``k`` (in place)."""
    args = dict(rs.initial_args)
    where = f"{w}: region {rs.region.name!r} initial {rs.initial!r}"
    try:
        if rs.initial == "radial_inflow":
            v[k] = init_fields.radial_inflow(x[k], **args)["v"]
        elif rs.initial == "point_deposit":
            out = init_fields.point_deposit(x[k], rho[k] * vol[k], **args)
            e[k] = e[k] + out["e_added"]
            p[k] = _pressures(rs.material, rho[k], e[k])
        elif rs.initial == "gresho_vortex":
            out = init_fields.gresho_vortex(x[k], **args)
            rho[k], v[k], e[k], p[k] = out["rho"], out["v"], out["e"], out["p"]
        elif rs.initial == "shear_layer":
            out = init_fields.shear_layer(x[k], **args)
            rho[k], v[k] = out["rho"], out["v"]
            e[k] = np.asarray([rs.material.check_state(float(r_), None, float(p_), where=where)[0]
                               for r_, p_ in zip(rho[k], p[k])])
    except TypeError as err:
        raise SceneNDError(f"{where}: {err}") from None
    except InputError as err:
        raise SceneNDError(f"{where}: {err}") from None


def _pressures(material: EOS, rho, e):
    return np.asarray(material.pressure(jnp.asarray(rho), jnp.asarray(e)))


# ----- TOML ------------------------------------------------------------------------------------

def _vec(val, dim, where, key):
    if not isinstance(val, (list, tuple)) or len(val) != dim or not all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
            for c in val):
        raise SceneNDError(f"{where}.{key}: must be a list of {dim} finite numbers, got {val!r}")
    return tuple(float(c) for c in val)


def _shape_from_toml(tab, dim, where):
    if not isinstance(tab, dict) or "kind" not in tab:
        raise SceneNDError(f"{where}: must be a table with kind = rectangle | box | disc | ball "
                           "| annulus | shell | half_space")
    tab = dict(tab)
    kind = tab.pop("kind")
    try:
        if kind in ("rectangle", "box"):
            return Rectangle(_vec(tab.pop("lo", None), dim, where, "lo"),
                             _vec(tab.pop("hi", None), dim, where, "hi")), tab
        if kind in ("disc", "ball"):
            return Disc(_vec(tab.pop("centre", None), dim, where, "centre"),
                        float(tab.pop("radius"))), tab
        if kind in ("annulus", "shell"):
            return Annulus(_vec(tab.pop("centre", None), dim, where, "centre"),
                           float(tab.pop("inner")), float(tab.pop("outer"))), tab
        if kind in ("half_space", "half_plane"):
            return HalfSpace(_vec(tab.pop("point", [0.0] * dim), dim, where, "point"),
                             _vec(tab.pop("normal", None), dim, where, "normal")), tab
    except KeyError as err:
        raise SceneNDError(f"{where}: key {err.args[0]!r} missing for kind {kind!r}") from None
    except RegionError as err:
        raise SceneNDError(f"{where}: {err}") from None
    raise SceneNDError(f"{where}.kind: unknown shape {kind!r}; known: rectangle, box, disc, "
                       "ball, annulus, shell, half_space")


def _region_from_toml(tab, dim, where) -> RegionState:
    allowed = {"name", "shape", "minus", "vacuum", "material", "rho", "v", "e", "p", "initial"}
    extra = set(tab) - allowed
    if extra:
        raise SceneNDError(f"{where}: unknown key(s) {sorted(extra)}; allowed: {sorted(allowed)}")
    name = tab.get("name") or where
    shape, rest = _shape_from_toml(tab.get("shape"), dim, f"{where}.shape")
    if rest:
        raise SceneNDError(f"{where}.shape: unknown key(s) {sorted(rest)}")
    minus = tuple(_shape_from_toml(s, dim, f"{where}.minus[{i}]")[0]
                  for i, s in enumerate(tab.get("minus", [])))
    vacuum = bool(tab.get("vacuum", False))
    region = Region(name, shape, minus, vacuum)
    if vacuum:
        return RegionState(region, None, 1.0, (0.0,) * dim, 0.0, 0.0)
    if "material" not in tab or "rho" not in tab:
        raise SceneNDError(f"{where}: material and rho are required (or vacuum = true)")
    mat = _material_from_toml(tab["material"], f"{where}.material")
    v = _vec(tab.get("v", [0.0] * dim), dim, where, "v")
    try:
        e, p = mat.check_state(float(tab["rho"]), tab.get("e"), tab.get("p"), where=where)
    except (ValueError, TypeError) as err:
        raise SceneNDError(f"{where}: {err}") from None
    ini, ini_args = None, ()
    if "initial" in tab:
        it = dict(tab["initial"])
        ini = it.pop("kind", None)
        if ini not in INITIAL_FIELDS:
            raise SceneNDError(f"{where}.initial.kind: must be one of {INITIAL_FIELDS}, got "
                               f"{ini!r}")
        ini_args = tuple(sorted((k, tuple(val) if isinstance(val, list) else val)
                                for k, val in it.items()))
    return RegionState(region, mat, float(tab["rho"]), v, float(e), float(p), ini, ini_args)


def scene_nd_from_dict(d: dict, source: str = "python") -> SceneND:
    """A :class:`SceneND` from a TOML-shaped dict; errors name ``source`` and the key."""
    allowed = {"name", "description", "dim", "t_end", "lattice", "domain", "region", "numerics",
               "exact", "rotation"}
    extra = set(d) - allowed
    if extra:
        raise SceneNDError(f"{source}: unknown key(s) {sorted(extra)}; allowed: {sorted(allowed)}")
    for key in ("dim", "t_end", "lattice", "domain", "region"):
        if key not in d:
            raise SceneNDError(f"{source}: key {key!r} missing")
    dim = d["dim"]
    if dim not in (2, 3):
        raise SceneNDError(f"{source}: dim must be 2 or 3, got {dim!r}")
    lat = dict(d["lattice"])
    extra = set(lat) - {"kind", "dx", "h0_over_dx"}
    if extra:
        raise SceneNDError(f"{source}: [lattice] unknown key(s) {sorted(extra)}")
    dom = dict(d["domain"])
    extra = set(dom) - {"lo", "hi", "boundary"}
    if extra:
        raise SceneNDError(f"{source}: [domain] unknown key(s) {sorted(extra)}")
    lo = _vec(dom.get("lo"), dim, f"{source}: [domain]", "lo")
    hi = _vec(dom.get("hi"), dim, f"{source}: [domain]", "hi")
    bnd = dom.get("boundary", "free")
    if isinstance(bnd, str):
        bnd = {a: bnd for a in "xyz"[:dim]}
    if not isinstance(bnd, dict) or set(bnd) - set("xyz"[:dim]):
        raise SceneNDError(f"{source}: [domain] boundary must be a kind or a table with keys "
                           f"{list('xyz'[:dim])}, got {bnd!r}")
    pairs = []
    for a in "xyz"[:dim]:
        val = bnd.get(a, "free")
        pair = (val, val) if isinstance(val, str) else tuple(val)
        for k in pair:
            if k not in BOUNDARIES:
                raise SceneNDError(f"{source}: [domain] boundary.{a}: unknown boundary kind "
                                   f"{k!r}; known: {BOUNDARIES}")
        pairs.append(pair)
    regions = tuple(_region_from_toml(r, dim, f"{source}: [[region]] {i}")
                    for i, r in enumerate(d["region"]))
    num = dict(d.get("numerics", {}))
    n_c = num.pop("n_c", 0)
    params = {k: num.pop(k) for k in list(num) if k in Params.__annotations__}
    options = {k: num.pop(k) for k in list(num) if k in Options.__dataclass_fields__}
    if num:
        raise SceneNDError(f"{source}: [numerics] unknown key(s) {sorted(num)}")
    exact = None
    if "exact" in d:
        ex = dict(d["exact"])
        kind = ex.pop("kind", None)
        exact = (kind, tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                                    for k, v in ex.items())))
    try:
        return SceneND(name=d.get("name") or Path(source).stem, dim=dim, regions=regions,
                       lattice=lat.get("kind", "square" if dim == 2 else "cubic"),
                       dx=lat.get("dx"), h0_over_dx=lat.get("h0_over_dx", 1.5),
                       t_end=d["t_end"], domain=(lo, hi), boundaries=tuple(pairs), n_c=n_c,
                       params=tuple(sorted(params.items())),
                       options=tuple(sorted(options.items())), exact=exact,
                       rotation=float(d.get("rotation", 0.0)),
                       description=d.get("description", ""), source=source)
    except RegionError as err:
        raise SceneNDError(f"{source}: {err}") from None


#: the shipped d-dimensional scenes (a folder of their own: the 1D scene folder's files are
#: the paper reproduction's cases)
SCENE_ND_DIR = SCENE_DIR / "nd"


def list_scenes_nd() -> list[str]:
    """Names of the shipped d-dimensional scenes."""
    return sorted(p.stem for p in SCENE_ND_DIR.glob("*.toml"))


def load_scene_nd(name_or_path) -> SceneND:
    """A d-dimensional scene: a shipped one by name (:func:`list_scenes_nd`) or a TOML file."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        p = SCENE_ND_DIR / f"{name_or_path}.toml"
        if not p.exists():
            raise SceneNDError(f"unknown scene {str(name_or_path)!r}; shipped d-dimensional "
                               f"scenes: {', '.join(list_scenes_nd())} (or a path to a .toml)")
    if not p.exists():
        raise SceneNDError(f"scene file {str(p)!r} does not exist")
    try:
        d = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SceneNDError(f"{p}: malformed TOML: {err}") from None
    return scene_nd_from_dict(d, source=str(p))
