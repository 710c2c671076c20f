"""Progress bars of long work (runs, sweeps, calibration, the stress matrix, ``paper``), by tqdm.

:func:`bar` makes every bar of the package, on stderr. ``enabled=False`` (``--quiet``,
``progress=False``) hides it; ``True`` or ``None`` shows it when stderr is a terminal (tqdm's
``disable=None``), so redirected output and CI logs carry no bar. A bar opened while another is
open (a run inside ``paper``) takes the next line and clears itself when it closes; the
outermost one stays on screen. :func:`write` prints a line above any open bar.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["bar", "move_to", "write", "BY_FRACTION"]

BY_FRACTION = "{l_bar}{bar}| [{elapsed}{postfix}]"   # a bar whose count is not a number of items


def bar(total, desc: str, enabled: bool | None = None, *, unit: str = "it",
        bar_format: str | None = None) -> tqdm:
    """A tqdm bar on stderr of ``total`` (a count, or a float such as the simulated end time
    with ``bar_format=BY_FRACTION``), labelled ``desc``; hidden when ``enabled`` is False or
    stderr is not a terminal."""
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=None,
                disable=True if enabled is False else None, dynamic_ncols=True,
                bar_format=bar_format)


def move_to(b: tqdm, n, **postfix) -> None:
    """Advance ``b`` to ``n`` done, showing ``postfix`` (``key=value``, floats to 4 significant
    digits) after the bar."""
    if b.disable:
        return
    b.set_postfix({k: f"{v:.4g}" if isinstance(v, float) else v for k, v in postfix.items()},
                  refresh=False)
    b.update(n - b.n)


def write(text: str) -> None:
    """``text`` as a line on stderr, above any open bar."""
    tqdm.write(text, file=sys.stderr)
