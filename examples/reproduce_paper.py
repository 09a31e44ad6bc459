"""Reproduce the paper's comparison through the FMUs: Tables 1 and 2, Figures 3 and 4.

Six co-simulations through FMPy (three controller FMUs that differ only in the
approximator, one hydraulic plant FMU, two scenarios from :mod:`mtn_fmu.paper`), then:

* ``table1.csv``/``table1.md`` and ``table2.csv``/``table2.md``: our RMSE, MAE, MAPE beside
  the paper's printed figures;
* ``figure3.png`` (unit step) and ``figure4.png`` (tracking): the three outputs and ``y_ref``;
* ``inv_b_hat.png``: the identified ``1/B_n`` of each method against the true ``1/f23``;
* ``runs/<scenario>_<approximator>.csv``: every run, decimated to every 100th point.

Tuning effort, the same for all three: each method runs with its best point of the same
12-point search (:data:`mtn_fmu.paper.TUNING_GRID`, ``examples/tune_paper.py``: the shared
settings times the method's own hyperparameters), from the same starting point
(:data:`mtn_fmu.paper.COMPARISON_SETTINGS`: no prior model of ``A_n/B_n``, half the true
``1/B_n``); the chosen setups are :data:`mtn_fmu.paper.PAPER_TUNING`. ``--setups defaults``
runs the package defaults instead, whose prior is the plant's exact model. Run with
``python -m examples.reproduce_paper [--output-dir out/paper] [--setups defaults]``.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

from controller_fmu.build import build_controller_fmu
from controller_fmu.variables import parameter_values
from mtn_fmu.build import build_plant_fmu
from mtn_fmu.cosim import CosimulationResult, cosimulate
from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.paper import APPROXIMATORS, PAPER_TABLES, PAPER_TUNING, SCENARIOS, Scenario, Tuning
from mtn_fmu.parameters import ControllerStructure
from plant_models import HydraulicParameters

#: Every how many communication points the run CSVs keep a row.
DECIMATION = 100
RECORDED = ("u", "inv_b_hat", "nu", "w_norm")


@dataclass(frozen=True)
class PaperReproduction:
    """What :func:`run` produced."""

    metrics: dict[str, dict[str, TrackingMetrics]]  # scenario -> approximator -> metrics
    files: dict[str, Path]
    runs: dict[tuple[str, str], CosimulationResult]


#: The package defaults for each method (its default structure, no changes): with the
#: defaults' prior model, the comparison's control (``--setups defaults``).
DEFAULT_SETUPS: dict[str, Tuning] = {
    a: Tuning(ControllerStructure(approximator=a)) for a in APPROXIMATORS
}


def build_fmus(
    fmu_dir: Path, approximators: Sequence[str], setups: Mapping[str, Tuning] = PAPER_TUNING
) -> tuple[dict[str, Path], Path]:
    """One controller FMU per approximator, with the structure of its setup (each in its
    own folder), and the plant FMU."""
    controllers = {a: build_controller_fmu(fmu_dir / a, setups[a].structure) for a in approximators}
    return controllers, build_plant_fmu(fmu_dir / "plant")


def run_scenario(
    controller: Path,
    plant: Path,
    scenario: Scenario,
    stop_time: float | None = None,
    tuning: Tuning | None = None,
) -> CosimulationResult:
    """One co-simulation of ``scenario`` (optionally shortened to ``stop_time``), with the
    parameter values of ``tuning`` given to the controller FMU as start values."""
    return cosimulate(
        controller,
        plant,
        scenario.reference,
        stop_time or scenario.stop_time,
        scenario.step_size,
        controller_parameters=(
            parameter_values(tuning.parameters(), tuning.structure, changed=True)
            if tuning is not None
            else None
        ),
        record_controller=RECORDED,
    )


def _stop(name: str, stop_times: Mapping[str, float] | None) -> float:
    return (stop_times or {}).get(name, SCENARIOS[name].stop_time)


def _run_task(
    task: tuple[Path, Path, Scenario, float, Tuning],
) -> CosimulationResult:
    controller, plant, scenario, stop, tuning = task
    return run_scenario(controller, plant, scenario, stop, tuning)


def write_table(
    path_stem: Path,
    scenario: Scenario,
    ours: Mapping[str, TrackingMetrics],
    stop_time: float,
) -> list[Path]:
    """``<stem>.csv`` and ``<stem>.md`` with our metrics and the paper's beside them."""
    rows = []
    for approximator, label in APPROXIMATORS.items():
        if approximator not in ours:
            continue
        m, p = ours[approximator], PAPER_TABLES[scenario.name][approximator]
        rows.append([label, m.rmse, m.mae, m.mape, *p])
    header = ["method", "RMSE", "MAE", "MAPE %", "paper RMSE", "paper MAE", "paper MAPE"]
    csv_path = path_stem.with_suffix(".csv")
    with csv_path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in rows:
            writer.writerow([row[0], *(f"{v:.6g}" for v in row[1:])])
    lines = [
        f"Table {scenario.table}. {scenario.title}, [0, {stop_time:g}] s, every 0.1 ms, against "
        "the raw y_ref (ours | the paper's).",
        "",
        "| method | RMSE | MAE | MAPE % | paper RMSE | paper MAE | paper MAPE |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r[0]} | {r[1]:.6f} | {r[2]:.6f} | {r[3]:.5f} | {r[4]:.5f} | {r[5]:.5f} | {r[6]:.5g} |"
        for r in rows
    ]
    md_path = path_stem.with_suffix(".md")
    md_path.write_text("\n".join(lines) + "\n", "utf-8")
    return [csv_path, md_path]


def _plot_outputs(path: Path, scenario: Scenario, runs: Mapping[str, CosimulationResult]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    first = next(iter(runs.values()))
    for ax, window in zip(axes, (None, 0.1), strict=True):
        t = first.time
        keep = slice(None) if window is None else t <= window
        ax.plot(t[keep], first["y_ref"][keep], "k--", lw=1, label="y_ref")
        for approximator, result in runs.items():
            ax.plot(t[keep], result["y"][keep], lw=1, label=APPROXIMATORS[approximator])
        ax.set_xlabel("time [s]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.set_title(scenario.title + ("" if window is None else f", first {window} s"))
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_inv_b(path: Path, runs: Mapping[str, CosimulationResult]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    true = 1.0 / HydraulicParameters().f23
    fig, ax = plt.subplots(figsize=(8, 4))
    for approximator, result in runs.items():
        ax.plot(result.time, result["inv_b_hat"], lw=1, label=APPROXIMATORS[approximator])
    # dotted and on top, so that a method that lies on it stays visible
    ax.axhline(true, color="k", ls=":", lw=1.5, zorder=5, label="true 1/B_n = 1/f23")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("inv_b_hat")
    ax.set_title("Identified 1/B_n, tracking scenario")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_run_csv(path: Path, result: CosimulationResult) -> Path:
    """Every :data:`DECIMATION`-th row of a run, with FMPy's ``write_csv``."""
    from fmpy.util import write_csv

    path.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(path), result.data[::DECIMATION])
    return path


def run(
    output_dir: str | Path = "out/paper",
    approximators: Sequence[str] = tuple(APPROXIMATORS),
    stop_times: Mapping[str, float] | None = None,
    show_plot: bool = False,
    setups: Mapping[str, Tuning] = PAPER_TUNING,
    workers: int = 2,
) -> PaperReproduction:
    """Build the FMUs, run the six co-simulations, write the tables and figures.

    ``setups`` are the methods' setups: :data:`PAPER_TUNING` (the search's choices, from
    the comparison's starting point) or :data:`DEFAULT_SETUPS` (the package defaults, with
    their prior model). ``stop_times`` shortens scenarios (for quick checks); the paper's
    horizons otherwise. The six co-simulations run in ``workers`` processes (1: in this
    one).
    ``show_plot`` is accepted for the examples' common signature; figures are always
    written as PNG files.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    controllers, plant = build_fmus(out / "fmus", approximators, setups)
    metrics: dict[str, dict[str, TrackingMetrics]] = {}
    files: dict[str, Path] = {}
    keys = [(name, a) for name in SCENARIOS for a in approximators]
    tasks = [
        (controllers[a], plant, SCENARIOS[name], _stop(name, stop_times), setups[a])
        for name, a in keys
    ]
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    # the six runs are independent: each in a process of its own (FMPy loads each FMU there)
    with ProcessPoolExecutor(workers) if workers > 1 else nullcontext() as pool:
        results = list((pool.map if pool is not None else map)(_run_task, tasks))
    runs = dict(zip(keys, results, strict=True))
    for name, scenario in SCENARIOS.items():
        stop = _stop(name, stop_times)
        per_method = {a: runs[name, a] for a in approximators}
        for a, result in per_method.items():
            files[f"run_{name}_{a}"] = write_run_csv(out / "runs" / f"{name}_{a}.csv", result)
        metrics[name] = {a: r.metrics() for a, r in per_method.items()}
        for path in write_table(out / f"table{scenario.table}", scenario, metrics[name], stop):
            files[path.name] = path
        files[f"figure{scenario.figure}"] = _plot_outputs(
            out / f"figure{scenario.figure}.png", scenario, per_method
        )
        if name == "tracking":
            files["inv_b_hat"] = _plot_inv_b(out / "inv_b_hat.png", per_method)
    return PaperReproduction(metrics, files, runs)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=Path("out/paper"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--setups",
        choices=("searched", "defaults"),
        default="searched",
        help="the search's choices from the comparison's starting point (default), or the "
        "package defaults with their prior model",
    )
    args = parser.parse_args(argv)
    setups = PAPER_TUNING if args.setups == "searched" else DEFAULT_SETUPS
    result = run(args.output_dir, setups=setups, workers=args.workers)
    for name in ("table1.md", "table2.md"):
        print(result.files[name].read_text("utf-8"))
    true = 1.0 / HydraulicParameters().f23
    for a in APPROXIMATORS:
        inv_b = result.runs["tracking", a]["inv_b_hat"][-1]
        print(f"{APPROXIMATORS[a]}: inv_b_hat at 20 s = {inv_b:.4g} ({inv_b / true:.3f} of 1/B_n)")
    print(f"written to {args.output_dir}")


if __name__ == "__main__":
    main()
