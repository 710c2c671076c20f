"""pecm-jax: PECM and RKPM meshfree solvers for 1D compressible flows with strong discontinuities.

Importing :mod:`pecm_jax` enables JAX's 64-bit mode once (``jax_enable_x64``): float64 is the
default precision of every run; float32 is chosen per run with ``precision='f32'``. It also
switches on the persistent compilation cache (:mod:`pecm_jax.cache`; ``PECM_JAX_CACHE_DIR``
moves it or, set to ``off``, switches it off).
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from .cache import enable_compilation_cache  # noqa: E402

enable_compilation_cache()

from .integrate import Model, Status, simulate, step  # noqa: E402
from .kernels import CubicSpline, get_kernel  # noqa: E402
from .materials import Material  # noqa: E402
from .neighbours import Capacity, Pairs, allocate, capacity_for, find_pairs  # noqa: E402
from .driver import Result, SimulationError, run  # noqa: E402
from .scene import District, Scene, SceneError, Setup, build, list_scenes, load_scene  # noqa: E402
from .engine import rates  # noqa: E402
from .scheme import TABLE_III, Options, Params  # noqa: E402
from .presets import PRESETS, Preset, get_preset  # noqa: E402
from .state import Clouds, MaterialTable  # noqa: E402

__version__ = "0.1.0"

__all__ = ["Material", "Clouds", "MaterialTable", "Params", "Options", "TABLE_III", "Model",
           "Status", "Scene", "District", "Setup", "SceneError", "Result", "SimulationError",
           "build", "run", "simulate", "step", "rates", "load_scene", "list_scenes", "find_pairs",
           "capacity_for", "Pairs", "Capacity", "allocate", "CubicSpline", "get_kernel",
           "PRESETS", "Preset", "get_preset"]
