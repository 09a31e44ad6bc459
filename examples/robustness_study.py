"""Robustness study: the paper's unit step on plant variants, for each approximator.

For every approximator asked for, one controller FMU is built
(``build_all(dir, ControllerStructure(approximator=a))``) and the Monte Carlo study of
``scenarios/sweeps/plant_robustness.toml`` (plant constants within +-20 %, measurement
noise with a seed per run) is run with it through :func:`mtn_fmu.studies.sweep.run_sweep`; a table
compares the approximators. Every approximator runs in the Python FMU (the native FMU
implements the MTN only), so that the three differ in nothing else.

Run: ``python -m examples.robustness_study [--approximators mtn rbf bpnn] [--runs 8
--stop-time 1]``; results in ``out/robustness/<approximator>/``. Each approximator's sweep
resumes if interrupted.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mtn_fmu.build import build_all
from mtn_fmu.parameters import APPROXIMATORS, ControllerStructure
from mtn_fmu.studies.scenario import load_scenario
from mtn_fmu.studies.sweep import SweepResult, run_sweep

STUDY = Path(__file__).resolve().parents[1] / "scenarios" / "sweeps" / "plant_robustness.toml"


def run(
    approximators: Sequence[str] = ("mtn",),
    *,
    scenario_file: str | Path = STUDY,
    output_dir: str | Path = "out/robustness",
    runs: int | None = None,
    stop_time: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
) -> dict[str, SweepResult]:
    """Run the study once per approximator; ``{approximator: result}`` of those that ran.

    Parameters
    ----------
    approximators : sequence of str
        Approximator names for :class:`~mtn_fmu.ControllerStructure` (``mtn``, ``rbf``,
        ``bpnn``); an unknown name raises ``ValueError`` before anything runs.
    scenario_file : path
        A scenario file with a ``[sweep]`` table.
    output_dir : path
        One subdirectory per approximator (FMUs, results, summary, plots).
    runs, stop_time : optional
        Override the number of Monte Carlo runs and the stop time (a quick look; the
        thresholds are then not judged).
    workers, scheduler, progress
        As :func:`mtn_fmu.studies.sweep.run_sweep`.
    """
    import dataclasses

    base = load_scenario(scenario_file)
    if runs is not None and base.sweep is not None:
        base = dataclasses.replace(base, sweep=dataclasses.replace(base.sweep, runs=runs))
    if stop_time is not None:
        base = base.with_changes(stop_time=stop_time)
    structures = {name: ControllerStructure(approximator=name) for name in approximators}
    results: dict[str, SweepResult] = {}
    for name, structure in structures.items():
        out = Path(output_dir) / name
        controller, plant = build_all(out / "fmus", structure)
        scenario = base.with_changes(controller_fmu=controller, plant_fmu=plant)
        print(f"{name}: {scenario.sweep.runs if scenario.sweep else 0} runs -> {out}")
        results[name] = run_sweep(
            scenario,
            out,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            check_thresholds=stop_time is None,
        )
    return results


def comparison_table(results: dict[str, SweepResult]) -> str:
    """Markdown: one row per approximator, the RMSE distribution and the failures."""
    lines = [
        "| approximator | runs | failed | outside thresholds | RMSE median | RMSE max "
        "| final error max |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        ok = [row for row in r.rows if row["status"] == "ok"]
        rmse = np.array([row["RMSE"] for row in ok]) if ok else np.array([math.nan])
        final = np.array([row["final_error"] for row in ok]) if ok else np.array([math.nan])
        lines.append(
            f"| {name} | {r.done} | {r.failed} | {r.violated} | {np.median(rmse):.5f} "
            f"| {np.max(rmse):.5f} | {np.max(final):.2e} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> dict[str, SweepResult]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--approximators", nargs="+", default=["mtn"], choices=APPROXIMATORS)
    parser.add_argument("--scenario", type=Path, default=STUDY)
    parser.add_argument("--output-dir", type=Path, default=Path("out/robustness"))
    parser.add_argument("--runs", type=int, default=None)
    parser.add_argument("--stop-time", type=float, default=None)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    args = parser.parse_args(argv)
    results = run(
        args.approximators,
        scenario_file=args.scenario,
        output_dir=args.output_dir,
        runs=args.runs,
        stop_time=args.stop_time,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    print(comparison_table(results))
    return results


if __name__ == "__main__":
    main()
