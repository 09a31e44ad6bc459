"""Pure-Python closed loop: the MTN controller, a sampled plant and a reference.

This is the reference against which the FMU co-simulation is checked. Time is computed
from the step counter, ``t_k = t_0 + k h``, never accumulated. At each communication point
``t_k`` the plant output ``y_k`` is measured, the controller computes ``u_k``, and the plant
advances over ``[t_k, t_{k+1})`` with ``u_k`` held.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.controller import MTNController
from mtn_fmu.errors import InputError
from mtn_fmu.metrics import TrackingMetrics, tracking_metrics
from mtn_fmu.plotting import save, signals_figure
from mtn_fmu.reference import Reference

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ClosedLoopResult", "Plant", "SignalResult", "simulate_closed_loop"]

#: The recorded signals, in the order of the result's columns.
SIGNALS = ("time", "y_ref", "y", "u", "y_d", "nu", "inv_b_hat", "a_over_b_hat", "w_norm")


class Plant(Protocol):
    """A sampled plant: ``u`` is held constant over each step (zero-order hold)."""

    @property
    def state(self) -> NDArray[np.float64]:
        """The state ``x`` at the current time (a copy)."""
        ...

    @property
    def output(self) -> float:
        """The measured output ``y = x_1``."""
        ...

    def reset(self, x0: NDArray[np.float64] | None = None) -> None:
        """Back to the initial state (or to ``x0``)."""
        ...

    def step(self, u: float, h: float) -> float:
        """Advance by ``h`` with ``u`` held; return the new output."""
        ...


@dataclass(frozen=True)
class SignalResult:
    """Signals at every communication point ``t_0 .. t_0 + m h`` (``m + 1`` rows) as a
    structured array, and the metrics of ``output_column`` against ``reference_column``."""

    data: NDArray[np.void]
    step_size: float
    reference_column: str = "y_ref"
    output_column: str = "y"

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        return self.data[name]

    @property
    def time(self) -> NDArray[np.float64]:
        return self.data["time"]

    def metrics(self) -> TrackingMetrics:
        """RMSE, MAE, MAPE of the output against the raw reference at every point."""
        return tracking_metrics(self.data[self.output_column], self.data[self.reference_column])

    def figure(
        self,
        columns: Sequence[str] | None = None,
        *,
        title: str | None = None,
        units: Mapping[str, str] | None = None,
        limits: Mapping[str, tuple[float | None, float | None]] | None = None,
    ) -> Figure:
        """The run at a glance (:func:`mtn_fmu.plotting.signals_figure`): the output
        against its reference, the error, ``u`` and the other signals, the whole run
        beside its transient; titled with ``title`` (what ran) and the metrics, axes in
        ``units``, ``limits`` drawn. matplotlib's global backend and pyplot's state are
        left alone, so a notebook keeps its own."""
        return signals_figure(
            self.data,
            self.output_column,
            self.reference_column,
            columns,
            title=title,
            units=units,
            limits=limits,
        )

    def plot(
        self,
        path: str | Path,
        columns: Sequence[str] | None = None,
        *,
        title: str | None = None,
        units: Mapping[str, str] | None = None,
        limits: Mapping[str, tuple[float | None, float | None]] | None = None,
    ) -> Path:
        """Save :meth:`figure` as an image at ``path`` (its suffix picks the format)."""
        return save(self.figure(columns, title=title, units=units, limits=limits), path)


@dataclass(frozen=True)
class ClosedLoopResult(SignalResult):
    """The pure-Python loop's signals: the fields of ``SIGNALS`` plus ``z_hat[i]`` and
    ``x[i]`` (the plant state)."""

    metadata: dict[str, object] = field(default_factory=dict)


def simulate_closed_loop(
    controller: MTNController,
    plant: Plant,
    reference: Reference,
    stop_time: float,
    start_time: float = 0.0,
    measurement_delay: int = 0,
) -> ClosedLoopResult:
    """Run the sampled loop at the controller's sample time from ``start_time`` to ``stop_time``.

    Parameters
    ----------
    controller : MTNController
        Used as given (reset it first for a fresh run).
    plant : Plant
        Advanced with ``u`` held over each sample.
    reference : Reference
        ``y_ref(t)``.
    stop_time, start_time : float
        ``[t_0, T]``; ``(T - t_0) / h`` must be a whole number of samples.
    measurement_delay : int
        Samples by which the controller's ``y`` lags the plant's: 0 for a sequential
        (Gauss-Seidel) master, 1 for what a parallel (Jacobi) master such as FMPy's SSP
        simulation adds. Before ``t_0`` the plant's initial output is repeated. The
        recorded ``y`` is the plant's own.
    """
    if isinstance(measurement_delay, bool) or not (
        isinstance(measurement_delay, int) and measurement_delay >= 0
    ):
        raise InputError(f"measurement_delay must be an integer >= 0, got {measurement_delay!r}")
    h = controller.h
    span = stop_time - start_time
    if not (math.isfinite(span) and span > 0):
        raise InputError(f"stop_time must be after start_time, got [{start_time}, {stop_time}]")
    steps = round(span / h)
    if abs(steps * h - span) > 1e-9 * max(1.0, span):
        raise InputError(f"(stop_time - start_time) = {span} is not a multiple of h = {h}")
    n = controller.structure.n
    t = start_time + h * np.arange(steps + 1)
    r = reference.sample(t)
    nx = plant.state.size
    names = [
        *SIGNALS,
        *(f"z_hat[{i}]" for i in range(1, n + 2)),
        *(f"x[{i}]" for i in range(1, nx + 1)),
    ]
    data = np.zeros(steps + 1, dtype=[(name, "f8") for name in names])
    rows = np.empty((steps + 1, len(names)))
    y = plant.output
    # y_k, .., y_(k-d): the controller reads the oldest
    history = deque([y] * (measurement_delay + 1), maxlen=measurement_delay + 1)
    for k in range(steps + 1):
        x = plant.state
        u = controller.step(history[0], r[k])
        o = controller.outputs
        rows[k, :9] = (t[k], r[k], y, u, o.x_d[0], o.nu, o.inv_b_hat, o.a_over_b_hat, o.w_norm)
        rows[k, 9 : 9 + n + 1] = o.z_hat
        rows[k, 9 + n + 1 :] = x
        if k < steps:
            y = plant.step(u, h)
            history.append(y)
    for j, name in enumerate(names):
        data[name] = rows[:, j]
    return ClosedLoopResult(data, h, metadata={"steps": steps})
