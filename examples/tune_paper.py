"""The equal-effort tuning search behind the paper's comparison (``mtn_fmu.paper``).

Every method (MTN, RBF, BPNN) gets the same search from the same starting point
(:data:`mtn_fmu.paper.COMPARISON_SETTINGS`: no prior model of ``A_n/B_n``, half the true
``1/B_n``): the 12 points of :data:`mtn_fmu.paper.TUNING_GRID`, the shared settings (the
prefilter pole, 300 or 400 rad/s, and two or three filter stages) times three points of the
method's own hyperparameters (its default and two changes that move each of them). Each
point runs both of the paper's scenarios in the pure-Python loop, which the FMU
co-simulation reproduces (``tests/test_paper_regression.py``), and is scored by
:func:`mtn_fmu.paper.comparison_score`. A point whose loop diverges scores ``inf``; a point
the parameter checks refuse is listed as ``invalid``. Each converged point is also run with
one extra sample of loop delay (:data:`mtn_fmu.paper.DELAY_CHECK`). The ranking, the same
for every method, is :func:`mtn_fmu.paper.selection_key`: robust to that delay first, then
identifying ``1/B_n`` within 5 % at the end of the tracking run, then the lower score. The
first of each method is :data:`mtn_fmu.paper.CHOSEN_POINTS`.
``examples/reference/tuning.csv`` is the committed table of the whole search.

Run with ``python -m examples.tune_paper [--workers 2] [--output out/tuning.csv]`` (about
35 minutes on two cores: the RBF and BPNN points take twice the MTN's), or
``python -m examples.tune_paper --table examples/reference/tuning.csv`` to print the
summary of the committed search without running it.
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
    DELAY_CHECK,
    SCENARIOS,
    TUNING_GRID,
    Scenario,
    Tuning,
    comparison_score,
    identifies,
    selection_key,
)
from mtn_fmu.parameters import ControllerStructure, FieldValue, MTNParameters
from mtn_fmu.simulation import simulate_closed_loop
from plant_models import HydraulicParameters, HydraulicServo

Changes = tuple[tuple[str, FieldValue], ...]
_METRICS = ("rmse", "mae", "mape")
#: Every own axis of every method, in order (a row leaves the other methods' blank).
OWN_AXES = tuple(dict.fromkeys(n for a in APPROXIMATORS for n in TUNING_GRID.own_axes(a)))

#: The columns of the search table, in order: derived from the grid and the scenarios.
COLUMNS = (
    "approximator",
    *OWN_AXES,
    *(name for name, _ in TUNING_GRID.shared),
    "status",
    *(f"{scenario}_{m}" for scenario in SCENARIOS for m in _METRICS),
    "inv_b_ratio",
    "delay_robust",
    "score",
)


def _cell(value: FieldValue) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _own_cells(structure: ControllerStructure, changes: Changes) -> dict[str, str]:
    """The own axes of the point's method, as the table writes them."""
    return {n: _cell(v) for n, v in TUNING_GRID.own_values(structure, changes).items()}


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
        row = dict.fromkeys(COLUMNS, "")
        row["approximator"] = self.structure.approximator
        row.update(_own_cells(self.structure, self.changes))
        row.update({name: _cell(values[name]) for name, _ in TUNING_GRID.shared})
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
    """The :class:`TuningPoint` of a row of :func:`write_table` (without its message): the
    grid point whose own and shared values the row gives."""
    a = row["approximator"]
    wanted = {name: row[name] for name in (*TUNING_GRID.own_axes(a), *dict(TUNING_GRID.shared))}
    for structure, changes in TUNING_GRID.points(a):
        cells = _own_cells(structure, changes)
        cells.update({name: _cell(dict(changes)[name]) for name, _ in TUNING_GRID.shared})
        if cells == wanted:
            break
    else:
        raise ValueError(f"no point of the grid has {wanted}")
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
        names = (*TUNING_GRID.own_axes(point.structure.approximator), *dict(TUNING_GRID.shared))
        axes = " ".join(f"{name}={row[name]}" for name in names)
        print(
            f"[{i}/{total}, {time.perf_counter() - start:.0f} s] {row['approximator']} "
            f"{axes}: {point.status} score={row['score']}",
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


def _own_label(point: TuningPoint) -> str:
    cells = _own_cells(point.structure, point.changes)
    return ", ".join(f"{name.rpartition('.')[2]} = {cells[name]}" for name in cells)


def summary_table(points: Sequence[TuningPoint]) -> str:
    """Markdown: per method, how its points fared and what the rule chose (the README's
    table of the search)."""
    chosen = best(points)
    shared = [name for name, _ in TUNING_GRID.shared]
    lines = [
        "| method | points: converged / robust to the delay / identify 1/B_n | best score "
        "| chosen: own | chosen: " + ", ".join(shared) + " | chosen: score | chosen: "
        "`inv_b_hat` / `1/B_n` at 20 s |",
        "|---|---|---|---|---|---|---|",
    ]
    for a, label in APPROXIMATORS.items():
        mine = [p for p in points if p.structure.approximator == a]
        ok = [p for p in mine if p.status == "ok"]
        robust = [p for p in ok if p.delay_robust]
        ident = [p for p in robust if identifies(p.inv_b_ratio)]
        if a not in chosen:
            lines.append(f"| {label} | {len(mine)}: 0 / 0 / 0 | - | - | - | - | - |")
            continue
        c = chosen[a]
        values = dict(c.changes)
        lines.append(
            f"| {label} | {len(mine)}: {len(ok)} / {len(robust)} / {len(ident)} "
            f"| {min(p.score for p in ok):.5f} | {_own_label(c)} "
            f"| {', '.join(_cell(values[n]) for n in shared)} | {c.score:.5f} "
            f"| {c.inv_b_ratio:.3f} |"
        )
    return "\n".join(lines)


def findings(points: Sequence[TuningPoint]) -> list[str]:
    """The README's statements about the search, as lines: each method's best score against
    the MTN's, its best-scoring point, and the identified ``1/B_n`` of each own point over
    the shared settings."""
    ok = [p for p in points if p.status == "ok"]
    top = {
        a: min((p for p in ok if p.structure.approximator == a), key=lambda p: p.score)
        for a in APPROXIMATORS
        if any(p.structure.approximator == a for p in ok)
    }
    lines = []
    for a, p in top.items():
        versus = f" ({100 * (p.score / top['mtn'].score - 1):+.1f} % against the MTN's)"
        lines.append(
            f"best score {APPROXIMATORS[a]}: {p.score:.5f}"
            f"{versus if 'mtn' in top and a != 'mtn' else ''}; "
            f"step RMSE {p.metrics['step'][0]:.4f}, tracking RMSE {p.metrics['tracking'][0]:.4f}, "
            f"inv_b_hat / 1/B_n {p.inv_b_ratio:.3f} ({_own_label(p)}, "
            + ", ".join(f"{n} {_cell(dict(p.changes)[n])}" for n, _ in TUNING_GRID.shared)
            + ")"
        )
    # the points of each own point (grid order: own points outer, shared settings inner)
    groups: dict[tuple[str, str], list[TuningPoint]] = {}
    for p in ok:
        groups.setdefault((APPROXIMATORS[p.structure.approximator], _own_label(p)), []).append(p)
    for (label, own), mine in groups.items():
        # a ratio projected onto the lower bound 0 may print as -0.000: shown as 0
        ratios = sorted(max(p.inv_b_ratio, 0.0) for p in mine)
        at_zero = sum(r < 1e-3 for r in ratios)
        lines.append(
            f"inv_b_hat / 1/B_n at 20 s, {label} {own}: "
            f"{ratios[0]:.3f} to {ratios[-1]:.3f} over the {len(ratios)} shared settings"
            + (f" ({at_zero} at 0)" if at_zero else "")
            + f"; closest to 1: {min(ratios, key=lambda r: abs(r - 1)):.3f}"
        )
    return lines


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, default=Path("out/tuning.csv"))
    parser.add_argument("--approximator", action="append", choices=tuple(APPROXIMATORS))
    parser.add_argument(
        "--table",
        type=Path,
        help="summarise a table written before (e.g. examples/reference/tuning.csv) "
        "instead of searching",
    )
    args = parser.parse_args(argv)
    if args.table is not None:
        points = read_table(args.table)
    else:
        points = search(args.approximator or tuple(APPROXIMATORS), args.workers, progress=True)
        write_table(args.output, points)
    print(summary_table(points))
    print("\n".join(findings(points)))
    for a, point in best(points).items():
        index = list(TUNING_GRID.points(a)).index((point.structure, point.changes))
        print(f"chosen {APPROXIMATORS[a]}: grid point {index} ({_own_label(point)})")
    if args.table is None:
        print(f"written to {args.output}")


if __name__ == "__main__":
    main()
