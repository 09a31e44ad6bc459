"""The equal-effort tuning search behind the paper's comparison (``mtn_fmu.paper``).

Every method (MTN, RBF, BPNN) gets the same search: the 24 points of
:data:`mtn_fmu.paper.TUNING_GRID` (identification law, adaptation rate, forgetting rate,
and two sizes of its own approximator), on top of the shared
:data:`~mtn_fmu.paper.COMPARISON_SETTINGS`. Each point runs both of the paper's scenarios
in the pure-Python loop, which the FMU co-simulation reproduces bit for bit
(``tests/test_fmu.py``), and is scored by :func:`mtn_fmu.paper.comparison_score`. A point
whose loop diverges scores ``inf``; a point the parameter checks refuse is listed as
``invalid``. Each converged point is also run with one extra sample of loop delay
(:data:`mtn_fmu.paper.DELAY_CHECK`). The ranking, the same for every method, is
:func:`mtn_fmu.paper.selection_key`: robust to that delay first, then identifying
``1/B_n`` within 5 % at the end of the tracking run, then the lower score. The first of
each method is :data:`mtn_fmu.paper.PAPER_TUNING`.
``examples/reference/tuning.csv`` is the committed table of the whole search.

Run with ``python examples/tune_paper.py [--workers 2] [--output tuning.csv]`` (about
10 minutes on two cores).
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

from mtn_fmu.controller import MTNController
from mtn_fmu.errors import ControllerDivergedError, NonFiniteInputError
from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.paper import (
    APPROXIMATORS,
    COMPARISON_SETTINGS,
    DELAY_CHECK,
    SCENARIOS,
    TUNING_GRID,
    Scenario,
    Tuning,
    comparison_score,
    selection_key,
)
from mtn_fmu.parameters import ControllerStructure, MTNParameters
from mtn_fmu.simulation import simulate_closed_loop
from plant_models import HydraulicParameters, HydraulicServo

Changes = tuple[tuple[str, float | int | str], ...]
_SIZE_FIELD = {a: field for a, (field, _) in TUNING_GRID.size.items()}
_METRICS = ("rmse", "mae", "mape")

#: The columns of the search table, in order: derived from the grid and the scenarios.
COLUMNS = (
    "approximator",
    "size",
    *(name for name, _ in TUNING_GRID.common),
    "status",
    *(f"{scenario}_{m}" for scenario in SCENARIOS for m in _METRICS),
    "inv_b_ratio",
    "delay_robust",
    "score",
)


def _cell(value: float | int | str) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class TuningPoint:
    """One grid point: its setup and what its two runs gave."""

    structure: ControllerStructure
    changes: Changes
    status: str  # "ok", "diverged" or "invalid"
    metrics: Mapping[str, tuple[float, float, float]]  # scenario -> (RMSE, MAE, MAPE)
    inv_b_ratio: float  # identified over true 1/B_n at the end of the tracking run
    score: float
    delay_robust: bool = False  # survives DELAY_CHECK with one sample of extra delay
    message: str = ""

    def row(self) -> dict[str, str]:
        values = dict(self.changes)
        size = getattr(self.structure, _SIZE_FIELD[self.structure.approximator])
        row = {"approximator": self.structure.approximator, "size": str(size)}
        row.update({name: _cell(values[name]) for name, _ in TUNING_GRID.common})
        row["status"] = self.status
        for scenario in SCENARIOS:
            got = self.metrics.get(scenario, (math.nan,) * 3)
            for label, value in zip(_METRICS, got, strict=True):
                row[f"{scenario}_{label}"] = f"{value:.6g}"
        row["inv_b_ratio"] = f"{self.inv_b_ratio:.6g}"
        row["delay_robust"] = str(self.delay_robust).lower()
        row["score"] = f"{self.score:.6g}"
        return row


def point_from_row(row: Mapping[str, str]) -> TuningPoint:
    """The :class:`TuningPoint` of a row of :func:`write_table` (without its message)."""
    a = row["approximator"]
    structure = ControllerStructure(approximator=a, **{_SIZE_FIELD[a]: int(row["size"])})
    # each value back to the type of the grid's values of its axis
    changes = (
        *COMPARISON_SETTINGS,
        *((name, type(values[0])(row[name])) for name, values in TUNING_GRID.common),
    )
    metrics = {
        name: tuple(float(row[f"{name}_{m}"]) for m in _METRICS)
        for name in SCENARIOS
        if not math.isnan(float(row[f"{name}_rmse"]))
    }
    return TuningPoint(
        structure,
        changes,
        row["status"],
        metrics,  # type: ignore[arg-type]
        float(row["inv_b_ratio"]),
        float(row["score"]),
        row["delay_robust"] == "true",
    )


def evaluate(
    structure: ControllerStructure,
    changes: Changes,
    stop_times: Mapping[str, float] | None = None,
) -> TuningPoint:
    """Run both scenarios for one setup (optionally shortened by ``stop_times``)."""
    try:
        tuning = Tuning(structure, changes)
    except ValueError as exc:
        return TuningPoint(structure, changes, "invalid", {}, math.nan, math.inf, message=str(exc))
    params = tuning.parameters()
    metrics: dict[str, tuple[float, float, float]] = {}
    inv_b_ratio = math.nan
    for name, scenario in SCENARIOS.items():
        controller = MTNController(structure, params)
        stop = (stop_times or {}).get(name, scenario.stop_time)
        try:
            result = simulate_closed_loop(controller, HydraulicServo(), scenario.reference, stop)
        except (ControllerDivergedError, NonFiniteInputError) as exc:
            return TuningPoint(
                structure,
                changes,
                "diverged",
                metrics,
                math.nan,
                math.inf,
                message=f"{name}: {exc}",
            )
        m = result.metrics()
        metrics[name] = (m.rmse, m.mae, m.mape)
        if name == "tracking":
            inv_b_ratio = float(result["inv_b_hat"][-1]) * HydraulicParameters().f23
    score = comparison_score({name: TrackingMetrics(*v) for name, v in metrics.items()})
    robust = all(survives_delay(structure, params, s) for s in SCENARIOS.values())
    return TuningPoint(structure, changes, "ok", metrics, inv_b_ratio, score, robust)


def survives_delay(
    structure: ControllerStructure, params: MTNParameters, scenario: Scenario
) -> bool:
    """Whether the loop survives the first :data:`DELAY_CHECK` seconds of ``scenario`` with
    one extra sample of measurement delay."""
    controller = MTNController(structure, params)
    try:
        simulate_closed_loop(
            controller, HydraulicServo(), scenario.reference, DELAY_CHECK, measurement_delay=1
        )
    except (ControllerDivergedError, NonFiniteInputError):
        return False
    return True


def _evaluate_task(
    task: tuple[ControllerStructure, Changes, Mapping[str, float] | None],
) -> TuningPoint:
    return evaluate(*task)


def search(
    approximators: Sequence[str] = tuple(APPROXIMATORS),
    workers: int = 2,
    stop_times: Mapping[str, float] | None = None,
    progress: bool = False,
) -> list[TuningPoint]:
    """Evaluate every point of :data:`TUNING_GRID` for each approximator, in ``workers``
    processes (1: in this process)."""
    tasks = [
        (structure, changes, stop_times)
        for a in approximators
        for structure, changes in TUNING_GRID.points(a)
    ]
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    start = time.perf_counter()
    points: list[TuningPoint] = []
    with ProcessPoolExecutor(workers) if workers > 1 else nullcontext() as pool:
        results = (pool.map if pool is not None else map)(_evaluate_task, tasks)
        for i, point in enumerate(results, 1):
            points.append(point)
            _report(progress, i, len(tasks), point, start)
    return points


def _report(on: bool, i: int, total: int, point: TuningPoint, start: float) -> None:
    if on:
        row = point.row()
        axes = " ".join(f"{name}={row[name]}" for name, _ in TUNING_GRID.common)
        print(
            f"[{i}/{total}, {time.perf_counter() - start:.0f} s] {row['approximator']} "
            f"size={row['size']} {axes}: {point.status} score={row['score']}",
            flush=True,
        )


def best(points: Iterable[TuningPoint]) -> dict[str, TuningPoint]:
    """The chosen converged point of each approximator: the smallest
    :func:`mtn_fmu.paper.selection_key` (the first of equals, in grid order)."""
    groups: dict[str, list[TuningPoint]] = {}
    for point in points:
        if point.status == "ok":
            groups.setdefault(point.structure.approximator, []).append(point)
    return {
        a: min(group, key=lambda p: selection_key(p.delay_robust, p.inv_b_ratio, p.score))
        for a, group in groups.items()
    }


def write_table(path: str | Path, points: Iterable[TuningPoint]) -> Path:
    """The search table as CSV (the columns of :data:`COLUMNS`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for point in points:
            writer.writerow(point.row())
    return path


def read_table(path: str | Path) -> list[TuningPoint]:
    """The points of a table written by :func:`write_table`."""
    with Path(path).open(newline="") as f:
        return [point_from_row(row) for row in csv.DictReader(f)]


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, default=Path("out/tuning.csv"))
    parser.add_argument("--approximator", action="append", choices=tuple(APPROXIMATORS))
    args = parser.parse_args(argv)
    points = search(args.approximator or tuple(APPROXIMATORS), args.workers, progress=True)
    write_table(args.output, points)
    for a, point in best(points).items():
        print(f"best {APPROXIMATORS[a]}: {point.row()}")
    print(f"written to {args.output}")


if __name__ == "__main__":
    main()
