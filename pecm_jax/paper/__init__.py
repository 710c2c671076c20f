"""Reproduce the paper: Figures 1–5, the error table, the run summary and (optionally) animations.

:func:`reproduce` (``pecm-jax paper``) runs every case with PECM and RKPM at the parameters of the
scene files (Table III for Models 1–5) and writes, into ``out_dir``, a figure per case
(``<case>.png``), the error table (``errors.md`` / ``errors.csv``), the run summary with the
interface diagnostics (``summary.md`` / ``summary.csv`` / ``summary.json``) and, with
``animate=True``, an animation per case (``<case>.mp4`` where ffmpeg is installed, else
``<case>.gif``). A run that breaks down never stops the command: it is reported.

The modules, one concern each:

- :mod:`~pecm_jax.paper.cases`: the case registry, derived from the scene files
  (:data:`CASES`, :data:`DEFAULT_CASES`, :data:`PAPER_MODELS`, :class:`Case`);
- :mod:`~pecm_jax.paper.running`: setups, runs, errors, interface diagnostics and
  :func:`reproduce`;
- :mod:`~pecm_jax.paper.reporting`: the error, summary and convergence tables;
- :mod:`~pecm_jax.paper.pinned`: the pinned error tables the tests hold the scheme to;
- :mod:`~pecm_jax.paper.figures`: :func:`plot_case`;
- :mod:`~pecm_jax.paper.animation`: :func:`animate_case`, :func:`animation_suffix`.
"""

from __future__ import annotations

# the names without a comment are __all__; those marked F401 are reached as paper.<name> as
# before the split, outside __all__
from ..plotting import DISTRICT_COLORS, FIELD_SYMBOL, METHOD_MARKERS  # noqa: F401
from ..plotting import PANEL_FIELDS as FIELDS  # noqa: F401
from .animation import animate_case, animation_suffix
from .cases import CASES, DEFAULT_CASES, PAPER_MODELS, Case
from .cases import CASE_SETTINGS, MATERIAL_CASES, REFERENCE_DX, derive_cases  # noqa: F401
from .figures import plot_case
from .pinned import PINNED_COMMAND, PINNED_DX, pinned_table, write_pinned_table  # noqa: F401
from .reporting import (convergence_markdown, error_rows, errors_markdown, summary_markdown,
                        summary_rows)
from .reporting import TARGET_L1  # noqa: F401
from .running import (CaseRun, Reproduction, case_setup, interface_diagnostics,
                      max_relative_error, reproduce, run_case)
from .running import fixed_domain, status_text  # noqa: F401

__all__ = ["PAPER_MODELS", "CASES", "DEFAULT_CASES", "Case", "CaseRun", "Reproduction",
           "reproduce", "case_setup", "run_case", "plot_case", "animate_case", "animation_suffix",
           "error_rows",
           "errors_markdown", "summary_rows", "summary_markdown", "interface_diagnostics",
           "max_relative_error", "convergence_markdown", "PINNED_DX", "pinned_table",
           "write_pinned_table"]
