"""The error a user's input raises: a bad scene, a bad argument, a bad parameter or option file.

:class:`InputError` is a ``ValueError``; the command line (:mod:`pecm_jax.cli`) prints it as one
line and exits with 2. Any other exception is an internal error: the command line shows its
traceback and exits with 1. Its subclasses say where the input was bad:
:class:`pecm_jax.scene.SceneError`, :class:`pecm_jax.materials.EOSParameterError`,
:class:`pecm_jax.exact.ExactSolverError`.
"""

from __future__ import annotations

import jax

__all__ = ["InputError", "require_x64"]


class InputError(ValueError):
    """Input that cannot be used, with a message naming what and where."""


def require_x64(what: str = "float64") -> None:
    """Refuse float64 work while JAX's 64-bit mode is off: without it JAX would silently make
    every float64 array float32. The message gives the one line that turns it on."""
    if not jax.config.jax_enable_x64:
        raise InputError(
            f"{what} needs JAX's 64-bit mode, which is off in this process: run "
            "jax.config.update('jax_enable_x64', True) before building (pecm-jax's command "
            "line does it), or ask for precision='f32'")
