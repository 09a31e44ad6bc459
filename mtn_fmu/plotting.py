"""Figures of the project's results, built on :class:`matplotlib.figure.Figure` directly.

Nothing here imports :mod:`matplotlib.pyplot` or calls ``matplotlib.use``: a notebook or an
application that shows its own figures keeps its backend, and no figure is registered with
pyplot's global state (no leak over a long study). A figure is saved with :func:`save`,
or shown by whoever holds it (Jupyter renders a returned ``Figure`` inline).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["TRANSIENT_FRACTION", "save", "signals_figure", "subplots", "transient_end"]

#: The zoomed panel of :func:`signals_figure` shows this first fraction of the run.
TRANSIENT_FRACTION = 0.02


def subplots(
    nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], **kw: Any
) -> tuple[Figure, Any]:
    """A new :class:`~matplotlib.figure.Figure` and its axes, as ``pyplot.subplots`` gives
    them, without pyplot."""
    # matplotlib (0.3 s to import) loads when the first figure is drawn, not with every tool
    # that can draw one: the one function-local import of the figures
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def save(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` (its suffix picks the format), creating the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def transient_end(time: NDArray[np.float64], fraction: float = TRANSIENT_FRACTION) -> float:
    """The end of the first ``fraction`` of the run (at least two samples)."""
    t0, t1 = float(time[0]), float(time[-1])
    return max(t0 + fraction * (t1 - t0), float(time[min(2, len(time) - 1)]))


def signals_figure(
    data: NDArray[np.void],
    output_column: str = "y",
    reference_column: str = "y_ref",
    columns: Sequence[str] | None = None,
) -> Figure:
    """One row per signal of the structured array ``data`` (with a ``time`` field): the
    whole run on the left, its first :data:`TRANSIENT_FRACTION` on the right (where a
    tracking loop's transient is, a vertical line at the scale of the whole run). The
    output is drawn against its reference."""
    skip = {"time", reference_column}
    names = list(columns or [n for n in data.dtype.names if n not in skip])
    time = data["time"]
    end = transient_end(time)
    zoom = time <= end
    fig, axes = subplots(
        len(names),
        2,
        figsize=(11, 1.8 * len(names) + 0.6),
        squeeze=False,
        gridspec_kw={"width_ratios": (3, 2)},
    )
    for row, name in zip(axes, names, strict=True):
        for ax, keep in zip(row, (slice(None), zoom), strict=True):
            if name == output_column:
                ax.plot(time[keep], data[reference_column][keep], "k--", lw=1, label="y_ref")
            ax.plot(time[keep], data[name][keep], lw=1, label=name)
            ax.grid(True, alpha=0.3)
        row[0].set_ylabel(name)
    axes[0, 0].set_title("whole run")
    axes[0, 1].set_title(f"first {TRANSIENT_FRACTION:.0%} (t <= {end:.4g} s)")
    axes[0, 0].legend(loc="lower right")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig
