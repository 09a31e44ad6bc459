"""Golden results: reading a golden CSV, checking that it can judge a run, and the band
check of a result against it (``mtn-fmu regress``, :mod:`mtn_fmu.studies.regress`).

A golden file is checked before anything runs (:func:`read_golden`): every column the
scenario compares is there, every value is finite, the time strictly increases, every time
is a communication point of the run, and every point the scenario's ``[golden]`` keeps is
there (a short series is refused, not compared over its few points). A file that fails is
unusable input (:class:`~mtn_fmu.errors.InputError`) naming the file, the column and the
row (the row under the header, and the file's line).

The band (:func:`check_golden`): a point is inside it only if
``|actual - golden| <= atol + rtol |golden|`` holds, so a NaN in the result is outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.errors import InputError
from mtn_fmu.studies.scenario import Scenario, read_signal_csv

__all__ = [
    "GOLDEN_FILE_LIMIT",
    "SignalCheck",
    "check_golden",
    "golden_columns",
    "read_golden",
    "validate_golden",
]

#: The largest golden file read (bytes): every point of a 20 s run at 1e-4 s with ten
#: signals is about 50 MB; the shipped ones are below 400 kB.
GOLDEN_FILE_LIMIT = 64 * 1024 * 1024


@dataclass(frozen=True)
class SignalCheck:
    """One recorded signal against its golden band, with the worst point."""

    signal: str
    points: int
    outside: int
    max_deviation: float
    worst_time: float
    worst_actual: float
    worst_golden: float
    worst_allowed: float
    atol: float
    rtol: float

    @property
    def passed(self) -> bool:
        return self.outside == 0

    def describe(self) -> str:
        band = f"|d| <= {self.atol:g}" + (f" + {self.rtol:g} |golden|" if self.rtol else "")
        worst = (
            f"worst at t = {self.worst_time:.6g} s: {self.worst_actual:.9g} against golden "
            f"{self.worst_golden:.9g} (d = {self.worst_actual - self.worst_golden:.3g}, "
            f"allowed {self.worst_allowed:.3g})"
        )
        if self.passed and self.max_deviation == 0.0:
            return f"{self.signal}: all {self.points} points within {band}; equal to the golden"
        if self.passed:
            return f"{self.signal}: all {self.points} points within {band}; {worst}"
        return (
            f"{self.signal}: {self.outside} of {self.points} points outside the band {band}; "
            f"{worst}"
        )


def read_golden(scenario: Scenario) -> dict[str, NDArray[np.float64]]:
    """The golden columns of ``scenario``, read and checked (:func:`validate_golden`).

    Raises
    ------
    InputError
        The file is missing, not a regular file, too large, not a CSV of numbers, or does
        not fit the scenario; the message names the file, the column and the row.
    """
    spec = scenario.golden
    if spec is None:
        raise InputError(f"{scenario.name}: the scenario has no [golden] table")
    golden = read_signal_csv(spec.file, "golden file", limit=GOLDEN_FILE_LIMIT)
    validate_golden(scenario, golden)
    return golden


def _row(i: int) -> str:
    """Index ``i`` of a column as the file's row (under the header) and line."""
    return f"row {i + 1} (line {i + 2})"


def validate_golden(scenario: Scenario, golden: dict[str, NDArray[np.float64]]) -> None:
    """Check that golden columns can judge a run of ``scenario``.

    They must hold ``time`` and every signal of ``[golden]``, only finite values, strictly
    increasing times that are communication points of the run, and every point the
    scenario's ``[golden]`` keeps (:meth:`GoldenSpec.indices`): a golden file cut short, or
    a NaN in it, would otherwise compare nothing and pass.

    Raises
    ------
    InputError
        Naming the file, the column and the row of the first problem.
    """
    spec = scenario.golden
    if spec is None:
        raise InputError(f"{scenario.name}: the scenario has no [golden] table")
    where = f"golden file {spec.file}"
    again = "restore it (from git) or rewrite it from a trusted build with --update-golden"
    columns = ", ".join(map(repr, golden)) or "none"
    missing = [s for s in ("time", *spec.names) if s not in golden]
    if missing:
        raise InputError(
            f"{where}: no column {', '.join(map(repr, missing))} (it has {columns}); {again}"
        )
    for name, column in golden.items():
        column = np.asarray(column, dtype=float)
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            value = float(column[bad[0]])
            raise InputError(
                f"{where}: column {name!r}, {_row(int(bad[0]))}: {value!r} is not a finite "
                f"number ({bad.size} of its {column.size} values are not); {again}"
            )
    t = np.asarray(golden["time"], dtype=float)
    if t.size == 0:
        raise InputError(f"{where}: no rows; {again}")
    back = np.flatnonzero(~(np.diff(t) > 0))
    if back.size:
        i = int(back[0]) + 1
        how = "repeats the time of" if t[i] == t[i - 1] else "goes back from"
        raise InputError(
            f"{where}: column 'time', {_row(i)}: {t[i]:.9g} {how} the row before "
            f"({t[i - 1]:.9g}); the time must strictly increase; {again}"
        )
    run = scenario.run
    k = np.rint((t - run.start_time) / run.step_size).astype(np.int64)
    times = run.times()
    on_grid = (k >= 0) & (k <= run.steps)
    on_grid[on_grid] &= np.abs(times[k[on_grid]] - t[on_grid]) <= 1e-6 * run.step_size
    if not np.all(on_grid):
        i = int(np.flatnonzero(~on_grid)[0])
        raise InputError(
            f"{where}: column 'time', {_row(i)}: {t[i]:.9g} is not a communication point of "
            f"the run ([{run.start_time:g}, {run.stop_time:g}] in steps of "
            f"{run.step_size:g} s); {again}"
        )
    needed = spec.indices(run)
    absent = needed[~np.isin(needed, k)]
    if absent.size:
        span = f"{t.size} rows from t = {t[0]:.9g} to {t[-1]:.9g} s"
        keeps = (
            f"the scenario's [golden] keeps {needed.size} points from t = "
            f"{run.start_time:g} to {run.stop_time:g} s"
        )
        raise InputError(
            f"{where}: a short series: {span}, {keeps}; t = {times[absent[0]]:.9g} s is "
            f"missing ({absent.size} points are); {again}"
        )


def check_golden(
    scenario: Scenario,
    data: NDArray[np.void],
    golden: dict[str, NDArray[np.float64]],
) -> list[SignalCheck]:
    """Compare a result with the golden columns, signal by signal.

    A point is inside its band only if ``|actual - golden| <= atol + rtol |golden|``
    holds: a NaN in the result is outside it.

    Parameters
    ----------
    scenario : Scenario
        Gives the time grid and each signal's band (``scenario.golden``).
    data : structured array
        The result, one row per communication point.
    golden : mapping
        The golden file's columns (``time`` and the signals).

    Returns
    -------
    list of SignalCheck

    Raises
    ------
    InputError
        The golden columns do not fit the scenario (:func:`validate_golden`), or the result
        does not have a row per communication point.
    """
    validate_golden(scenario, golden)
    run = scenario.run
    t_gold = np.asarray(golden["time"], dtype=float)
    k = np.rint((t_gold - run.start_time) / run.step_size).astype(np.int64)
    if len(data) != run.steps + 1:
        raise InputError(f"the result has {len(data)} rows, the run {run.steps + 1} points")
    checks = []
    for tol in scenario.golden.signals:  # type: ignore[union-attr]
        g = np.asarray(golden[tol.signal], dtype=float)
        actual = np.asarray(data[tol.signal], dtype=float)[k]
        dev = np.abs(actual - g)
        allowed = tol.allowed(g)
        outside = ~(dev <= allowed)  # NaN: outside
        dev = np.where(np.isnan(dev), np.inf, dev)
        excess = dev - allowed  # the golden is finite (validated), so is allowed
        worst = int(np.argmax(excess))
        checks.append(
            SignalCheck(
                signal=tol.signal,
                points=int(g.size),
                outside=int(np.count_nonzero(outside)),
                max_deviation=float(np.max(dev)),
                worst_time=float(t_gold[worst]),
                worst_actual=float(actual[worst]),
                worst_golden=float(g[worst]),
                worst_allowed=float(allowed[worst]),
                atol=tol.atol,
                rtol=tol.rtol,
            )
        )
    return checks


def golden_columns(scenario: Scenario, data: NDArray[np.void]) -> dict[str, NDArray[np.float64]]:
    """The columns the golden file keeps: decimated time and the golden signals."""
    spec = scenario.golden
    if spec is None:
        raise InputError("the scenario has no [golden] table")
    idx = spec.indices(scenario.run)
    cols = {"time": np.asarray(data["time"], dtype=float)[idx]}
    cols.update({s: np.asarray(data[s], dtype=float)[idx] for s in spec.names})
    return cols
