"""Figures of the project's results, built on :class:`matplotlib.figure.Figure` directly.

Nothing here imports :mod:`matplotlib.pyplot` or calls ``matplotlib.use``: a notebook or an
application that shows its own figures keeps its backend, and no figure is registered with
pyplot's global state (no leak over a long study). A figure is saved with :func:`save`,
or shown by whoever holds it (Jupyter renders a returned ``Figure`` inline).

Every figure says what ran (its title) and in which units (its axis labels: the units the
FMUs declare, passed in by the caller, since this core module reads no FMU). The helpers
here (:func:`axis_label`, :func:`plain_log_ticks`, :func:`case_colours`) are shared by the
figures of the studies.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.metrics import tracking_metrics
from mtn_fmu.outputs import save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "SETTLING_BAND",
    "ZOOM_MARGIN",
    "axis_label",
    "case_colours",
    "plain_log_ticks",
    "save",
    "settling_time",
    "signals_figure",
    "subplots",
    "transient_window",
]

#: The settling band of :func:`signals_figure`'s zoom: the error within this fraction of the
#: output's excursion (the larger of the reference's and the output's peak-to-peak range).
SETTLING_BAND = 0.02

#: The zoom runs on after the settling time by this fraction of the transient's length.
ZOOM_MARGIN = 0.5

#: The whole-run panel of a signal is scaled to what follows the transient when that spans
#: less than this share of the signal's whole range (the transient's peaks are in the zoom).
STEADY_SHARE = 0.2

#: The fewest samples a zoomed panel shows.
ZOOM_SAMPLES = 10

#: The colour cycle of :func:`case_colours` (matplotlib's ``tab10``, as hex).
_TAB10 = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)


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
    """Write ``fig`` to ``path`` atomically (its suffix picks the format), creating the
    folder (:func:`mtn_fmu.outputs.save_figure`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, path, dpi)


def axis_label(name: str, units: Mapping[str, str] | None = None, unit: str | None = None) -> str:
    """``name [unit]``, the unit given or looked up in ``units`` (no brackets without one)."""
    unit = unit if unit is not None else (units or {}).get(name, "")
    return f"{name} [{unit}]" if unit else name


def case_colours(names: Iterable[str]) -> dict[str, str]:
    """One colour per name, in the order first seen, to keep across every panel of a
    figure (a case keeps its colour wherever it is drawn)."""
    return {n: _TAB10[i % len(_TAB10)] for i, n in enumerate(dict.fromkeys(names))}


def plain_log_ticks(ax: Axes, axis: str = "y") -> None:
    """Tick labels of a log axis as plain numbers (``0.001``, ``1.5``, ``20``), not
    ``1.6x10^0``: matplotlib's :class:`~matplotlib.ticker.FuncFormatter` on the major and
    major ticks; an axis within a decade gets evenly spaced ones (1, 1.2, 1.4, ...)."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter

    target = ax.yaxis if axis == "y" else ax.xaxis
    low, high = ax.get_ylim() if axis == "y" else ax.get_xlim()
    plain = FuncFormatter(lambda x, _: f"{x:.3g}" if x > 0 else "")
    if low > 0 and high > 0 and high / low < 10:  # within a decade: evenly spaced ticks
        target.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 5, 10]))
    target.set_major_formatter(plain)
    target.set_minor_formatter(NullFormatter())


def settling_time(
    time: NDArray[np.float64], error: NDArray[np.float64], band: float
) -> float | None:
    """The first time from which ``|error| <= band`` to the end of the run (the first
    sample if it never leaves the band), or None if the last sample is outside it."""
    outside = ~(np.abs(np.asarray(error, dtype=float)) <= band)  # NaN counts as outside
    if not outside.any():
        return float(time[0])
    last = int(np.flatnonzero(outside)[-1])
    return None if last == len(time) - 1 else float(time[last + 1])


def transient_window(
    time: NDArray[np.float64], error: NDArray[np.float64], band: float
) -> tuple[float, float, float | None]:
    """``(start, end, settled)``: the window of the zoomed panel and the settling time.

    The transient runs from the first sample outside the band to the settling time
    (:func:`settling_time`); the window adds :data:`ZOOM_MARGIN` of its length after it,
    and holds at least :data:`ZOOM_SAMPLES` samples. A run that does not settle is shown
    whole (``settled`` None).
    """
    time = np.asarray(time, dtype=float)
    t0, t1 = float(time[0]), float(time[-1])
    settled = settling_time(time, error, band)
    if settled is None:
        return t0, t1, None
    outside = np.flatnonzero(~(np.abs(np.asarray(error, dtype=float)) <= band))
    start = float(time[max(0, int(outside[0]) - 1)]) if outside.size else t0
    h = float(time[1] - time[0]) if len(time) > 1 else 0.0
    end = settled + ZOOM_MARGIN * (settled - start)
    end = max(end, start + ZOOM_SAMPLES * h)
    return start, min(end, t1), settled


def _excursion(*signals: NDArray[np.float64]) -> float:
    """The largest peak-to-peak range among ``signals`` (finite values), else 1."""
    spans = [float(np.ptp(s[np.isfinite(s)])) for s in signals if np.isfinite(s).any()]
    span = max(spans, default=0.0)
    return span if span > 0 else 1.0


def _metrics_line(
    output: NDArray[np.float64], reference: NDArray[np.float64], unit: str, settled: float | None
) -> str:
    m = tracking_metrics(output, reference)
    u = f" {unit}" if unit else ""
    mape = "undefined" if not math.isfinite(m.mape) else f"{m.mape:.3g} %"
    settle = (
        f"settled within {SETTLING_BAND:.0%} at {settled:.4g} s"
        if settled is not None
        else f"not settled within {SETTLING_BAND:.0%}"
    )
    return f"RMSE {m.rmse:.4g}{u}, MAE {m.mae:.4g}{u}, MAPE {mape}; {settle}"


def signals_figure(
    data: NDArray[np.void],
    output_column: str = "y",
    reference_column: str = "y_ref",
    columns: Sequence[str] | None = None,
    *,
    title: str | None = None,
    units: Mapping[str, str] | None = None,
    limits: Mapping[str, tuple[float | None, float | None]] | None = None,
    control_column: str = "u",
) -> Figure:
    """A tracking run at a glance: its title, then one row per panel, the whole run on the
    left and its transient zoomed on the right.

    The rows: the output against its reference (``y_ref`` dashed, drawn on top so the
    output cannot hide it); the tracking error (its magnitude on a log scale over the
    whole run, signed in the zoom, with the settling band); the control ``u`` with its
    limits where given; then every other signal (the estimates). The zoom spans the
    transient, from where the error first leaves the band of :data:`SETTLING_BAND` of
    the output's excursion to its settling time (:func:`transient_window`).

    Parameters
    ----------
    data : structured array
        With a ``time`` field, ``output_column`` and ``reference_column``.
    output_column, reference_column : str
        The tracked output and its reference.
    columns : sequence of str, optional
        The signals to draw (default: every field but ``time`` and the reference); the
        error row follows the output when the output is among them.
    title : str, optional
        What ran (plant, controller, loop, scenario); the headline metrics are added
        beneath it.
    units : mapping, optional
        The unit of each signal (the FMUs' declared units), for the axis labels; the
        error has the output's unit, the reference too unless given.
    limits : mapping, optional
        ``{name: (low, high)}`` drawn as horizontal lines (e.g. ``u``'s limits); a None
        or infinite bound is not drawn.
    control_column : str
        The control signal, drawn right after the error.
    """
    units = dict(units or {})
    out_unit = units.get(output_column, "")
    units.setdefault(reference_column, out_unit)
    skip = {"time", reference_column}
    names = list(columns or [n for n in data.dtype.names if n not in skip])
    rows: list[str] = []
    if output_column in names:
        rows += [output_column, "\0error"]
    if control_column in names:
        rows.append(control_column)
    rows += [n for n in names if n not in rows]
    time = np.asarray(data["time"], dtype=float)
    y = np.asarray(data[output_column], dtype=float)
    r = np.asarray(data[reference_column], dtype=float)
    error = y - r
    band = SETTLING_BAND * _excursion(r, y)
    start, end, settled = transient_window(time, error, band)
    zoom = (time >= start) & (time <= end)
    fig, axes = subplots(
        len(rows),
        2,
        figsize=(12, 1.9 * len(rows) + 1.2),
        squeeze=False,
        gridspec_kw={"width_ratios": (3, 2)},
    )
    for row, name in zip(axes, rows, strict=True):
        for ax, keep in zip(row, (slice(None), zoom), strict=True):
            whole = keep is not zoom
            if name == "\0error":
                _error_panel(ax, time[keep], error[keep], band, whole)
                difference = f"{output_column} - {reference_column}"
                ax.set_ylabel(axis_label(f"|{difference}|" if whole else difference, unit=out_unit))
                continue
            values = np.asarray(data[name], dtype=float)
            ax.plot(time[keep], values[keep], lw=1.4, color="tab:blue", label=name, zorder=2)
            if name == output_column:
                ax.plot(
                    time[keep], r[keep], "--", color="k", lw=1.0, label=reference_column, zorder=3
                )
            low, high = (limits or {}).get(name, (None, None))
            for bound, text in ((low, "lower"), (high, "upper")):
                if bound is not None and math.isfinite(bound):
                    ax.axhline(bound, color="tab:red", ls=":", lw=1, label=f"{name} {text} limit")
            ax.set_ylabel(axis_label(name, units))
            ax.grid(True, alpha=0.3)
            if whole and name != output_column:
                _steady_limits(ax, values[time > end], values)
        if name in (output_column, control_column):
            row[0].legend(loc="best", fontsize=7)
    axes[0, 0].set_title("whole run", fontsize=9)
    settle = f"settled at {settled:.4g} s" if settled is not None else "not settled"
    axes[0, 1].set_title(f"transient: {start:.4g} s to {end:.4g} s ({settle})", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    head = title or f"{output_column} against {reference_column}"
    fig.suptitle(head + "\n" + _metrics_line(y, r, out_unit, settled), fontsize=10)
    fig.tight_layout()
    return fig


def _steady_limits(ax: Axes, after: NDArray[np.float64], values: NDArray[np.float64]) -> None:
    """The whole run's axis scaled to the signal after the transient, where the
    transient's peaks (shown in the zoom) would flatten it to a line: when what follows
    spans less than :data:`STEADY_SHARE` of the whole range. Says so in the panel."""
    after, values = after[np.isfinite(after)], values[np.isfinite(values)]
    if after.size < 2 or values.size < 2:
        return
    span, whole = float(np.ptp(after)), float(np.ptp(values))
    if not 0 < span < STEADY_SHARE * whole:
        return
    pad = 0.15 * span
    ax.set_ylim(float(after.min()) - pad, float(after.max()) + pad)
    ax.text(
        0.01,
        0.97,
        "scaled to after the transient (its peaks: at right)",
        transform=ax.transAxes,
        fontsize=6,
        va="top",
        color="0.35",
    )


def _error_panel(
    ax: Axes, time: NDArray[np.float64], error: NDArray[np.float64], band: float, whole: bool
) -> None:
    """The tracking error: ``|e|`` on a log scale (the whole run: its convergence shows
    where the linear scale is a flat line), or ``e`` signed (the zoom); the band either way."""
    label = f"settling band ({SETTLING_BAND:.0%})"
    if whole:
        magnitude = np.abs(error)
        tiny = max(band * 1e-9, np.finfo(float).tiny)
        ax.semilogy(time, np.maximum(magnitude, tiny), lw=1, color="tab:purple", label="error")
        ax.axhline(band, color="tab:green", ls="--", lw=1, label=label)
        ax.legend(loc="best", fontsize=7)
    else:
        ax.plot(time, error, lw=1, color="tab:purple", label="error")
        ax.axhspan(-band, band, color="tab:green", alpha=0.15, lw=0, label=label)
    ax.grid(True, alpha=0.3)
