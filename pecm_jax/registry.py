"""The registry of schemes the engine reads: (``Options.method``, ``Options.terms``) → the
:class:`~pecm_jax.schemes.Scheme` class that implements them.

The shipped term sets are listed here, each by its own module; :func:`register` adds another
(a subclass of :class:`~pecm_jax.schemes.Scheme` whose ``method`` and ``terms`` are its key).
:func:`scheme_for` is what :class:`~pecm_jax.integrate.Model` and
:func:`pecm_jax.engine.rates` call to resolve the scheme of a run's options.
"""

from __future__ import annotations

from .gpecm import GodunovPECM
from .pecm import PECM
from .rkpm import RKPM
from .scheme import Options
from .schemes import Scheme

__all__ = ["SCHEMES", "register", "scheme_for"]

#: (method, terms) → scheme class
SCHEMES: dict[tuple[str, str], type[Scheme]] = {
    (c.method, c.terms): c for c in (PECM, RKPM, GodunovPECM)}


def register(cls: type[Scheme]) -> type[Scheme]:
    """Add a scheme class under its (``method``, ``terms``); a key that is taken is an error
    (a shipped scheme is not replaced for the process). Returns ``cls`` (usable as a class
    decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Scheme)):
        raise TypeError(f"register: {cls!r} is not a subclass of pecm_jax.schemes.Scheme")
    key = (cls.method, cls.terms)
    if key in SCHEMES and SCHEMES[key] is not cls:
        raise ValueError(f"register: (method, terms) = {key} is already {SCHEMES[key].__name__}")
    SCHEMES[key] = cls
    return cls


def scheme_for(opts: Options) -> Scheme:
    """The scheme (with its default flags) of ``opts``' method and terms."""
    key = (opts.method, opts.terms)
    if key not in SCHEMES:
        raise ValueError(f"no scheme for method={opts.method!r} with terms={opts.terms!r}; "
                         f"known: {sorted(SCHEMES)}")
    return SCHEMES[key]()
