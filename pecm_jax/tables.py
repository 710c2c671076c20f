"""Tables as text: Markdown (GitHub pipe tables) and CSV.

:func:`markdown` writes a header row, the alignment row and one row per row of cells, each row
``| a | b | c |``, the rows joined by newlines without a trailing one. Cells are written as
given (a cell that is not a string through ``str``); the caller formats numbers.
:func:`write_csv` writes a list of dicts as CSV with a header: the columns are the union of the
rows' keys in order of first appearance, floats written with ``repr`` (they read back exactly),
a missing key as an empty cell.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Iterable, Sequence

__all__ = ["markdown", "markdown_header", "markdown_row", "markdown_rule", "write_csv"]


def markdown_row(cells: Iterable) -> str:
    """One row of a Markdown table: ``| a | b | c |``."""
    return "| " + " | ".join(c if isinstance(c, str) else str(c) for c in cells) + " |"


def markdown_rule(align: str) -> str:
    """The alignment row of a Markdown table, one column per letter of ``align``: ``l`` (left,
    ``---``) or ``r`` (right, ``---:``)."""
    bad = set(align) - {"l", "r"}
    if bad:
        raise ValueError(f"align: one of 'l', 'r' per column, got {align!r}")
    return "|" + "".join("---:|" if a == "r" else "---|" for a in align)


def markdown_header(headers: Sequence, align: str | None = None) -> str:
    """The first two lines of a Markdown table (for a table printed row by row with
    :func:`markdown_row`): the ``headers`` row and the alignment row (``align``: a letter per
    column, ``l`` or ``r``; all left when ``None``)."""
    align = "l" * len(headers) if align is None else align
    if len(align) != len(headers):
        raise ValueError(f"align {align!r} has {len(align)} columns, headers {len(headers)}")
    return markdown_row(headers) + "\n" + markdown_rule(align)


def markdown(rows: Iterable[Sequence], headers: Sequence, align: str | None = None) -> str:
    """A Markdown table: :func:`markdown_header` of ``headers`` and ``align``, then one row per
    item of ``rows`` (a sequence of cells each)."""
    return "\n".join([markdown_header(headers, align)] + [markdown_row(r) for r in rows])


def write_csv(path, rows: list[dict], columns: Sequence[str] | None = None) -> Path:
    """Write ``rows`` (dicts) to ``path`` as CSV with a header row; ``columns``: the columns in
    order (default: every key of the rows, in order of first appearance). Floats are written
    with ``repr``. Returns the path."""
    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    path = Path(path)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return path
