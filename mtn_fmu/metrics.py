"""Tracking metrics of Tables 1 and 2 of Sun et al. (2023).

For the error ``e_k = y_k - r_k`` at the ``m`` communication points of ``[0, T]``:

.. math::

    \\mathrm{RMSE} = \\sqrt{\\frac{1}{m}\\sum_k e_k^2}, \\qquad
    \\mathrm{MAE} = \\frac{1}{m}\\sum_k |e_k|, \\qquad
    \\mathrm{MAPE} = \\frac{100}{m}\\sum_k \\left|\\frac{e_k}{r_k}\\right| \\;[\\%].

For one error signal ``RMSE >= MAE`` always (Cauchy-Schwarz), which the paper's Table 1
does not satisfy (algorithm notes, erratum 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from mtn_fmu.errors import InputError

__all__ = ["TrackingMetrics", "mae", "mape", "rmse", "tracking_metrics"]


def _pair(y: ArrayLike, r: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    ya = np.asarray(y, dtype=float).ravel()
    ra = np.asarray(r, dtype=float).ravel()
    if ya.shape != ra.shape or ya.size == 0:
        raise InputError(f"y and r must be non-empty and of one length, got {ya.size}, {ra.size}")
    if not (np.all(np.isfinite(ya)) and np.all(np.isfinite(ra))):
        raise InputError("y and r must be finite")
    return ya, ra


def rmse(y: ArrayLike, r: ArrayLike) -> float:
    """Root mean square error ``sqrt(mean((y - r)^2))``."""
    ya, ra = _pair(y, r)
    return float(np.sqrt(np.mean((ya - ra) ** 2)))


def mae(y: ArrayLike, r: ArrayLike) -> float:
    """Mean absolute error ``mean(|y - r|)``."""
    ya, ra = _pair(y, r)
    return float(np.mean(np.abs(ya - ra)))


def mape(y: ArrayLike, r: ArrayLike) -> float:
    """Mean absolute percentage error ``100 mean(|(y - r) / r|)`` in percent.

    Raises ``ValueError`` if the reference is zero anywhere (the ratio is undefined).
    """
    ya, ra = _pair(y, r)
    if np.any(ra == 0):
        raise InputError("MAPE is undefined where the reference is zero")
    return float(100.0 * np.mean(np.abs((ya - ra) / ra)))


@dataclass(frozen=True)
class TrackingMetrics:
    """RMSE, MAE (units of ``y``) and MAPE (percent) of one run."""

    rmse: float
    mae: float
    mape: float

    def as_dict(self) -> dict[str, float]:
        return {"RMSE": self.rmse, "MAE": self.mae, "MAPE": self.mape}


def tracking_metrics(y: ArrayLike, r: ArrayLike) -> TrackingMetrics:
    """All three metrics of ``y`` against the raw reference ``r``.

    MAPE is NaN when the reference is zero at some point (it is undefined there).
    """
    ya, ra = _pair(y, r)
    percent = mape(ya, ra) if np.all(ra != 0) else float("nan")
    return TrackingMetrics(rmse(ya, ra), mae(ya, ra), percent)
