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
from .kernels import KERNELS, CubicSpline, Kernel, WendlandC2, get_kernel  # noqa: E402
from .materials import (EOS, JWL, EOSParameterError, Material, MieGruneisen,  # noqa: E402
                        StiffenedGas, Tait, ideal_gas)
from .neighbours import Capacity, Pairs, allocate, capacity_for, find_pairs  # noqa: E402
from .driver import Result, SimulationError, describe, estimate_steps, run  # noqa: E402
from .scene import District, Scene, SceneError, Setup, build, list_scenes, load_scene  # noqa: E402
from .engine import rates  # noqa: E402
from .scheme import TABLE_III, Options, Params  # noqa: E402
from .presets import PRESETS, Preset, get_preset  # noqa: E402
from .state import Clouds, MaterialTable  # noqa: E402
from .exact import ExactSolverError, RiemannSolution, solve  # noqa: E402
from .metrics import errors, errors_against  # noqa: E402
from .smooth import SimpleWave, get_smooth  # noqa: E402
from .sweep import SweepResult  # noqa: E402
from .order import member_errors, observed_order, resolution_setups  # noqa: E402
from .calibrate import CalibrationResult, TrainScene, load_params, save_params  # noqa: E402
from .paper import reproduce  # noqa: E402
from .io import save_result  # noqa: E402

__version__ = "0.1.0"

# The public API. Functions whose name is also a module's (sweep, calibrate) are reached through
# their module (pecm_jax.sweep.sweep, pecm_jax.calibrate.calibrate), so that the module stays
# importable as pecm_jax.<name>.
__all__ = [
    # scenes, setups and runs
    "Scene", "District", "Setup", "SceneError", "load_scene", "list_scenes", "build",
    "run", "Result", "SimulationError", "describe", "estimate_steps", "simulate", "step",
    "Model", "Status", "Clouds", "MaterialTable",
    # the scheme, its parameters and presets
    "Params", "Options", "TABLE_III", "rates", "PRESETS", "Preset", "get_preset",
    # neighbours and kernels
    "find_pairs", "capacity_for", "Pairs", "Capacity", "allocate", "Kernel", "CubicSpline",
    "WendlandC2", "KERNELS", "get_kernel",
    # materials
    "Material", "EOS", "StiffenedGas", "MieGruneisen", "JWL", "Tait", "ideal_gas",
    "EOSParameterError",
    # exact solutions and errors
    "solve", "RiemannSolution", "ExactSolverError", "SimpleWave", "get_smooth", "errors",
    "errors_against",
    # sweeps, orders, calibration, the paper, results on disk
    "SweepResult", "resolution_setups", "member_errors", "observed_order", "TrainScene",
    "CalibrationResult", "save_params", "load_params", "reproduce", "save_result",
    # the persistent compilation cache
    "enable_compilation_cache",
]
