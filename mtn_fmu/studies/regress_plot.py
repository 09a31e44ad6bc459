"""The figure of a regress scenario that left its golden band: ``<name>.png``."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.outputs import save_figure
from mtn_fmu.plotting import axis_label, subplots
from mtn_fmu.studies.golden import SignalCheck

__all__ = ["plot_difference"]


def plot_difference(
    name: str,
    data: NDArray[np.void],
    golden: dict[str, NDArray[np.float64]],
    checks: Sequence[SignalCheck],
    report_dir: Path,
    title: str = "",
    units: Mapping[str, str] | None = None,
    save: Callable[..., Path] = save_figure,
) -> Path:
    """``<name>.png``: for each failed signal, its deviation from the golden and the band
    (``atol + rtol |golden|``), the points outside it marked; titled with what ran, the
    deviations in the signals' units; written by ``save`` (``save_figure``)."""

    failed = [c for c in checks if not c.passed]
    fig, axes = subplots(len(failed), 1, sharex=True, figsize=(9, 2.4 * len(failed) + 0.9))
    axes = np.atleast_1d(axes)
    t = golden["time"]
    k = np.searchsorted(np.asarray(data["time"]), t)
    for ax, check in zip(axes, failed, strict=True):
        g = golden[check.signal]
        d = np.asarray(data[check.signal], dtype=float)[k] - g
        band = check.atol + check.rtol * np.abs(g)
        out = np.abs(d) > band
        ax.fill_between(
            t,
            -band,
            band,
            color="tab:green",
            alpha=0.25,
            lw=0,
            label=f"allowed band (atol {check.atol:.3g}, rtol {check.rtol:.3g})",
        )
        ax.plot(t, d, lw=0.8, color="tab:blue", label="this run - golden")
        ax.plot(t[out], d[out], "r.", ms=3, label=f"outside ({check.outside} of {check.points})")
        ax.set_ylabel(axis_label(f"d {check.signal}", unit=(units or {}).get(check.signal, "")))
        ax.set_title(
            f"{check.signal}: worst {check.max_deviation:.3g} at {check.worst_time:.4g} s",
            fontsize=8,
        )
        ax.legend(loc="best", fontsize=7)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        f"{title or name}\ndeviation from the golden result: {len(failed)} signal(s) outside "
        "their band",
        fontsize=10,
    )
    fig.tight_layout()
    path = report_dir / f"{name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    return save(fig, path, dpi=100)
