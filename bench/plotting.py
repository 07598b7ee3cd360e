"""The one figure style of every PNG the bench writes (Figs. 4-6 of ``bench analyze`` and
``bench paper``, Figs. 9-16 of ``bench replay``): 1600 x 900 px, titles and axis labels in words
with units, one colour per source, marker lines and shaded windows named in the legend.

Matplotlib with the Agg backend (files only: never needs a display).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

SIZE_IN = (16.0, 9.0)
DPI = 100  # 1600 x 900 px
STYLE: Any = {  # matplotlib rcParams (its stubs type the keys as a Literal)
    "font.size": 15,
    "axes.titlesize": 18,
    "axes.labelsize": 15,
    "legend.fontsize": 13,
    "xtick.labelsize": 13,
    "ytick.labelsize": 13,
    "axes.grid": True,
    "grid.linewidth": 0.4,
    "grid.color": "0.8",
    "lines.linewidth": 1.2,
    "legend.framealpha": 0.9,
}
MARGINS = {"left": 0.07, "right": 0.985, "top": 0.94, "bottom": 0.08, "hspace": 0.12}
# One colour per source, the same in every figure.
COLORS = {
    "simulation": "tab:blue",  # the pure model (the paper's simulation curves)
    "measured": "tab:red",  # the bench's speed & torque sensor (the experimental curves)
    "truth": "0.45",  # the simulated bench's ground truth (/sim/motor)
    "without": "tab:blue",  # quarter car: road only
    "with": "tab:red",  # quarter car: road + motor force
    "difference": "tab:purple",
    "reference": "black",
    "event": "0.3",
    "window": "0.88",
}


def envelope(t: npt.ArrayLike, y: npt.ArrayLike, bins: int = 1600) -> tuple[np.ndarray, ...]:
    """``(t, y)`` reduced to each bin's minimum and maximum, in time order: the same picture
    at 1600 px width (every extreme is kept), drawn in a fraction of the time."""
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    size = t.size // bins
    if size < 4:
        return t, y
    n = size * bins
    tb, yb = t[:n].reshape(bins, size), y[:n].reshape(bins, size)
    lo, hi = np.argmin(yb, axis=1), np.argmax(yb, axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(bins)
    keep_t = np.column_stack((tb[rows, first], tb[rows, second])).ravel()
    keep_y = np.column_stack((yb[rows, first], yb[rows, second])).ravel()
    return np.append(keep_t, t[n:]), np.append(keep_y, y[n:])


@contextmanager
def figure(rows: int = 1, *, height_ratios: Sequence[float] | None = None,
           sharex: bool = True) -> Iterator[tuple[Any, list[Any]]]:
    """A 1600 x 900 figure with ``rows`` axes in the shared style; closed on exit."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            rows, 1, figsize=SIZE_IN, dpi=DPI, sharex=sharex, squeeze=False,
            gridspec_kw={"height_ratios": list(height_ratios)} if height_ratios else None)
        fig.subplots_adjust(**MARGINS)  # fixed: a layout engine costs more than the drawing
        try:
            yield fig, [ax for row in axes for ax in row]
        finally:
            plt.close(fig)


def save(fig: Any, path: Path) -> None:
    """Write the figure (exactly SIZE_IN x DPI pixels)."""
    with plt.rc_context(STYLE):
        fig.savefig(path, dpi=DPI)


def mark_time(ax: Any, t_s: float, label: str) -> None:
    """A vertical dotted line at ``t_s``, named in the legend."""
    ax.axvline(t_s, color=COLORS["event"], ls=":", lw=1.2, label=label)


def mark_level(ax: Any, value: float, label: str) -> None:
    """A horizontal dashed reference line, named in the legend."""
    ax.axhline(value, color=COLORS["reference"], ls="--", lw=0.9, label=label)


def shade_windows(ax: Any, windows: Sequence[tuple[float, float]], label: str) -> None:
    """Shade the (start, end) spans; one legend entry for all of them."""
    for i, (start, end) in enumerate(windows):
        ax.axvspan(start, end, color=COLORS["window"], zorder=0, label=label if i == 0 else None)
