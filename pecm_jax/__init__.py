"""pecm-jax: PECM and RKPM meshfree solvers for 1D compressible flows with strong discontinuities.

Importing the package changes nothing of the process's JAX: no configuration, no environment.
Two things a run usually wants are one call each, made by the program that owns the process
(the ``pecm-jax`` command line makes both):

- float64, the default precision of every setup: ``jax.config.update("jax_enable_x64", True)``
  before building; a float64 setup asked for while it is off is a clear error
  (:func:`pecm_jax.exceptions.require_x64`); float32 is chosen per run with ``precision='f32'``;
- the persistent compilation cache: :func:`enable_compilation_cache` (:mod:`pecm_jax.cache`).

The names below are what a user calls. The engine's internals (``step``, ``Pairs``,
``Capacity``, ``allocate``, the schemes' classes, ...) stay in their modules
(:mod:`pecm_jax.integrate`, :mod:`pecm_jax.neighbours`, :mod:`pecm_jax.schemes`, ...); the
paper reproduction is :mod:`pecm_jax.paper` (not imported here, nor is matplotlib).
"""

from .cache import clear_compilation_cache, compilation_cache_info, enable_compilation_cache
from .calibrate import CalibrationResult, TrainScene, load_params, save_params
from .driver import Result, SimulationError, describe, estimate_steps, run
from .engine import rates
from .exceptions import InputError
from .exact import ExactSolverError, RiemannSolution, solve
from .integrate import simulate
from .io import save_result
from .kernels import KERNELS, Kernel, get_kernel
from .materials import (EOS, JWL, EOSParameterError, Material, MieGruneisen, StiffenedGas, Tait,
                        ideal_gas)
from .metrics import errors, errors_against
from .neighbours import find_pairs
from .order import member_errors, observed_order, resolution_setups
from .presets import PRESETS, Preset, get_preset
from .scene import District, Scene, SceneError, Setup, build, list_scenes, load_scene
from .scheme import TABLE_III, Options, Params
from .smooth import SimpleWave, get_smooth
from .sweep import SweepResult

__version__ = "0.1.0"

# Functions whose name is also a module's (sweep, calibrate) are reached through their module
# (pecm_jax.sweep.sweep, pecm_jax.calibrate.calibrate), so that the module stays importable as
# pecm_jax.<name>.
__all__ = [
    # scenes, setups and runs
    "Scene", "District", "Setup", "SceneError", "InputError", "load_scene", "list_scenes",
    "build", "run", "Result", "SimulationError", "describe", "estimate_steps", "simulate",
    # the scheme, its parameters and presets
    "Params", "Options", "TABLE_III", "PRESETS", "Preset", "get_preset",
    # one rate evaluation over neighbour pairs, and kernels
    "rates", "find_pairs", "Kernel", "KERNELS", "get_kernel",
    # materials
    "Material", "EOS", "StiffenedGas", "MieGruneisen", "JWL", "Tait", "ideal_gas",
    "EOSParameterError",
    # exact solutions and errors
    "solve", "RiemannSolution", "ExactSolverError", "SimpleWave", "get_smooth", "errors",
    "errors_against",
    # sweeps, orders, calibration, results on disk
    "SweepResult", "resolution_setups", "member_errors", "observed_order", "TrainScene",
    "CalibrationResult", "save_params", "load_params", "save_result",
    # the persistent compilation cache
    "enable_compilation_cache", "compilation_cache_info", "clear_compilation_cache",
]
