"""Reproduce the paper's comparison through the FMUs: Tables 1 and 2, Figures 3 and 4.

Six co-simulations through FMPy (three controller FMUs that differ only in the
approximator, one hydraulic plant FMU, two scenarios from :mod:`mtn_fmu.paper`), then:

* ``table1.csv``/``table1.md`` and ``table2.csv``/``table2.md``: our RMSE, MAE, MAPE beside
  the paper's printed figures;
* ``figure3.png`` (unit step) and ``figure4.png`` (tracking): the three outputs and ``y_ref``;
* ``inv_b_hat.png``: the identified ``1/B_n`` of each method against the true ``1/f23``;
* ``runs/<scenario>_<approximator>.csv``: every run, decimated to every 100th point.

Tuning effort, the same for all three: each method runs with its best point of the same
24-point search (:data:`mtn_fmu.paper.TUNING_GRID`, ``examples/tune_paper.py``), over the
shared :data:`mtn_fmu.paper.COMPARISON_SETTINGS`; the chosen setups are
:data:`mtn_fmu.paper.PAPER_TUNING`. Run with
``python examples/reproduce_paper.py [--output-dir out/paper]``.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from controller_fmu.build import build_controller_fmu, build_plant_fmu
from mtn_fmu.cosim import CosimulationResult, cosimulate
from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.paper import APPROXIMATORS, PAPER_TABLES, PAPER_TUNING, SCENARIOS, Scenario, Tuning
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


def build_fmus(fmu_dir: Path, approximators: Sequence[str]) -> tuple[dict[str, Path], Path]:
    """One controller FMU per approximator, with the structure of its
    :data:`PAPER_TUNING` (each in its own folder), and the plant FMU."""
    controllers = {
        a: build_controller_fmu(fmu_dir / a, PAPER_TUNING[a].structure) for a in approximators
    }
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
        controller_parameters=tuning.values if tuning is not None else None,
        record_controller=RECORDED,
    )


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
) -> PaperReproduction:
    """Build the FMUs, run the six co-simulations, write the tables and figures.

    ``stop_times`` shortens scenarios (for quick checks); the paper's horizons otherwise.
    ``show_plot`` is accepted for the examples' common signature; figures are always
    written as PNG files.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    controllers, plant = build_fmus(out / "fmus", approximators)
    metrics: dict[str, dict[str, TrackingMetrics]] = {}
    files: dict[str, Path] = {}
    runs: dict[tuple[str, str], CosimulationResult] = {}
    for scenario in SCENARIOS.values():
        stop = (stop_times or {}).get(scenario.name, scenario.stop_time)
        per_method = {
            a: run_scenario(controllers[a], plant, scenario, stop, PAPER_TUNING[a])
            for a in approximators
        }
        for a, result in per_method.items():
            runs[scenario.name, a] = result
            files[f"run_{scenario.name}_{a}"] = write_run_csv(
                out / "runs" / f"{scenario.name}_{a}.csv", result
            )
        metrics[scenario.name] = {a: r.metrics() for a, r in per_method.items()}
        for path in write_table(
            out / f"table{scenario.table}", scenario, metrics[scenario.name], stop
        ):
            files[path.name] = path
        files[f"figure{scenario.figure}"] = _plot_outputs(
            out / f"figure{scenario.figure}.png", scenario, per_method
        )
        if scenario.name == "tracking":
            files["inv_b_hat"] = _plot_inv_b(out / "inv_b_hat.png", per_method)
    return PaperReproduction(metrics, files, runs)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=Path("out/paper"))
    args = parser.parse_args(argv)
    result = run(args.output_dir)
    for name in ("table1.md", "table2.md"):
        print(result.files[name].read_text("utf-8"))
    true = 1.0 / HydraulicParameters().f23
    for a in APPROXIMATORS:
        inv_b = result.runs["tracking", a]["inv_b_hat"][-1]
        print(f"{APPROXIMATORS[a]}: inv_b_hat at 20 s = {inv_b:.4g} ({inv_b / true:.3f} of 1/B_n)")
    print(f"written to {args.output_dir}")


if __name__ == "__main__":
    main()
