"""Benchmark: sweep throughput (runs per minute) with 1 and with 2 worker processes
(a script, not a test). Target: 2 workers >= 1.8x the rate of 1.

The study: Monte Carlo runs of the unit-step scenario (plant constants within +-20 %),
``--runs`` runs of ``--stop-time`` seconds each (default 16 of 2 s). The time counted is
``SweepResult.wall_time``: starting the workers, loading the FMUs of every run, running,
writing the journal (not the table, the summary and its plots, written afterwards). The
serial and the parallel sweeps alternate ``--repeats`` times; the best of each is
compared (the machine is shared: single runs vary by +-20 %).

Run: ``python benchmarks/bench_sweep.py [--runs 16] [--stop-time 2] [--repeats 3]
[--scheduler ADDR]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from mtn_fmu.studies.scenario import load_scenario
from mtn_fmu.studies.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[1]


def study(tmp: Path, runs: int, stop_time: float) -> Path:
    """A Monte Carlo study over the unit-step scenario, written into ``tmp``."""
    path = tmp / "bench.toml"
    path.write_text(
        f'extends = "{(ROOT / "scenarios" / "paper_step.toml").as_posix()}"\n'
        f"[run]\nstop_time = {stop_time!r}\n"
        f'[sweep]\nkind = "monte_carlo"\nruns = {runs}\nseed = 1\n'
        '[sweep.parameters]\n"plant.m" = { relative = 0.2 }\n"plant.k_s" = { relative = 0.2 }\n',
        "utf-8",
    )
    return path


def timed(path: Path, out: Path, **kw) -> tuple[float, bytes]:
    """Runs per minute of one sweep, and its table."""
    result = run_sweep(
        load_scenario(path), out, progress=False, check_thresholds=False, plots=False, **kw
    )
    if not result.complete or result.failed:
        raise RuntimeError(result.headline())
    return result.runs_per_minute, (out / "results.csv").read_bytes()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--stop-time", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scheduler", default=None, help="also time a Dask cluster")
    args = parser.parse_args(argv)
    modes = {"1 worker process": {"workers": 1}, "2 local worker processes": {"workers": 2}}
    if args.scheduler:
        modes[f"Dask {args.scheduler}"] = {"scheduler": args.scheduler}
    rates: dict[str, list[float]] = {label: [] for label in modes}
    tables = set()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        path = study(tmp, args.runs, args.stop_time)
        for i in range(args.repeats):
            for j, (label, kw) in enumerate(modes.items()):
                rate, table = timed(path, tmp / f"{i}-{j}", **kw)
                rates[label].append(rate)
                tables.add(table)
    print(f"{args.runs} runs of {args.stop_time:g} s (communication step 0.1 ms), runs/min:")
    for label, values in rates.items():
        print(
            f"  {label:26s} best {max(values):6.1f}  median {statistics.median(values):6.1f}"
            f"  (all: {', '.join(f'{v:.1f}' for v in values)})"
        )
    serial, local = rates["1 worker process"], rates["2 local worker processes"]
    print(
        f"  speed-up with 2 workers    best {max(local) / max(serial):.2f}x  "
        f"median {statistics.median(local) / statistics.median(serial):.2f}x  (target >= 1.8x)"
    )
    print(f"  tables identical           {len(tables) == 1}")


if __name__ == "__main__":
    main()
