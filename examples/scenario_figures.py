"""The figures of ``scenarios/README.md``: the shipped scenarios' metrics against their
thresholds, and their golden bands against round-off and against real changes.

Each shipped scenario is run as ``mtn-fmu regress`` runs it (the Python FMUs it builds,
:func:`mtn_fmu.studies.scenario.run_scenario`), then again with one thing changed, and each run's
recorded signals are compared with the golden file at its points
(:func:`mtn_fmu.studies.regress.check_golden`): the largest ``|actual - golden|`` per signal.

* **round-off**: the plant's ``m`` moved by 2^-51 of itself (2 or 3 ulp), which stands for
  another build of the same arithmetic (another BLAS, compiler or CPU); and the native
  FMUs (C, ``controller_fmu/native``) in place of the Python FMUs, a real second
  implementation of the same operations;
* **changes**: ``control.k`` by 5 %, and six parameters by 1 % each (``control.k``,
  ``control.Lambda[1]``, ``filter.theta``, ``estimator.gain``,
  ``differentiator.bandwidth``, the plant's ``m``). These run with the native FMUs
  (10 times faster; their own difference from the Python FMUs is the round-off row's).

Run ``python -m examples.scenario_figures`` (the full scenarios, ``scenarios/*.toml``;
about 2 minutes) or ``--ci`` (the CI variants, ``scenarios/ci/*.toml``).
"""

from __future__ import annotations

import argparse
import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mtn_fmu.studies.regress import check_golden
from mtn_fmu.studies.scenario import (
    METRICS,
    ControllerBuild,
    FmuBuilder,
    Scenario,
    load_scenario,
    read_signal_csv,
    resolve_fmus,
    run_scenario,
    scenario_metrics,
)

__all__ = [
    "CHANGES",
    "ROUND_OFF",
    "Change",
    "Measured",
    "band_table",
    "main",
    "measure",
    "metrics_table",
    "scenario_files",
    "verdict_table",
]

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


@dataclass(frozen=True)
class Change:
    """One run's difference from the scenario file: parameters scaled by factors
    (``controller.<name>`` or ``plant.<name>``), and whether it runs on the native FMUs."""

    label: str
    factors: tuple[tuple[str, float], ...] = ()
    native: bool = False


#: The round-off stand-ins: 2 ulp of the plant's mass; the other implementation.
ROUND_OFF: tuple[Change, ...] = (
    Change("m x (1 + 2^-51)", (("plant.m", 1.0 + 2.0**-51),)),
    Change("native FMUs", native=True),
)

#: The changes the bands must catch: 5 % and 1 ppm of the gain, 1 % of six parameters.
CHANGES: tuple[Change, ...] = (
    Change("control.k x 1.05", (("controller.control.k", 1.05),), native=True),
    Change("control.k x (1 + 1e-6)", (("controller.control.k", 1.0 + 1e-6),), native=True),
    *(
        Change(f"{name.partition('.')[2]} x 1.01", ((name, 1.01),), native=True)
        for name in (
            "controller.control.k",
            "controller.control.Lambda[1]",
            "controller.filter.theta",
            "controller.estimator.gain",
            "controller.differentiator.bandwidth",
            "plant.m",
        )
    ),
)


@dataclass(frozen=True)
class Measured:
    """One run of one scenario: its metrics and the largest deviation of each golden
    signal (``inf`` when the run stopped)."""

    scenario: str
    change: str
    metrics: dict[str, float]
    deviations: dict[str, float]
    bands: dict[str, float]

    @property
    def outside(self) -> tuple[str, ...]:
        """The signals with a point outside their band."""
        return tuple(s for s, d in self.deviations.items() if not d <= self.bands[s])


def scenario_files(ci: bool = False) -> list[Path]:
    """The shipped scenario files: ``scenarios/*.toml`` or the CI variants."""
    return sorted((SCENARIO_DIR / "ci" if ci else SCENARIO_DIR).glob("*.toml"))


def _start_value(fmu: Path, variable: str) -> float:
    from fmpy import read_model_description

    for v in read_model_description(str(fmu)).modelVariables:
        if v.name == variable:
            return float(v.start)
    raise KeyError(f"{fmu.name} has no variable {variable!r}")


def _changed(scenario: Scenario, change: Change, fmus: Mapping[str, Path]) -> Scenario:
    """The scenario with ``change`` applied; ``fmus``: the Python and native FMU files."""
    values: dict[str, dict[str, float]] = {"controller": {}, "plant": {}}
    for name, factor in change.factors:
        role, _, variable = name.partition(".")
        setup = scenario.controller if role == "controller" else scenario.plant
        nominal = setup.parameter_dict().get(variable)
        if nominal is None:
            nominal = _start_value(fmus[f"python {role}"], variable)
        values[role][variable] = float(nominal) * factor
    kind = "native" if change.native else "python"
    return scenario.with_changes(
        controller_parameters=values["controller"],
        plant_parameters=values["plant"],
        controller_fmu=fmus[f"{kind} controller"],
        plant_fmu=fmus[f"{kind} plant"],
    )


def _measure_one(scenario: Scenario, label: str) -> Measured:
    from mtn_fmu.cosim import CosimulationError

    if scenario.golden is None:
        raise ValueError(f"{scenario.name}: no [golden] table to compare with")
    golden = read_signal_csv(scenario.golden.file)
    bands = {s.signal: s.atol for s in scenario.golden.signals}
    try:
        result = run_scenario(scenario, scenario.controller.path, scenario.plant.path)
    except CosimulationError:
        nan = dict.fromkeys(METRICS, math.nan)
        return Measured(scenario.name, label, nan, dict.fromkeys(bands, math.inf), bands)
    metrics = scenario_metrics(
        result.data, result.output_column, result.reference_column, scenario.control_output
    )
    deviations = {c.signal: c.max_deviation for c in check_golden(scenario, result.data, golden)}
    return Measured(scenario.name, label, metrics, deviations, bands)


def measure(
    paths: Sequence[Path],
    changes: Sequence[Change],
    native: Mapping[str, Path],
    build_dir: Path | None = None,
    python: Mapping[str, Path] | None = None,
) -> list[Measured]:
    """Each scenario as shipped (label ``as shipped``), then with each change.

    Parameters
    ----------
    paths : sequence of Path
        Scenario files.
    changes : sequence of Change
        The changes to run.
    native : mapping
        The native FMI 2.0 FMUs, ``{"controller": path, "plant": path}``.
    build_dir : Path, optional
        Where the scenarios' Python FMUs are built (as ``mtn-fmu regress`` builds them).
    python : mapping, optional
        Or the Python FMUs of the default build, ``{"controller": path, "plant": path}``,
        for scenarios that build the default controller and the hydraulic plant.
    """
    if (build_dir is None) == (python is None):
        raise ValueError("give exactly one of build_dir and python")
    builder = FmuBuilder(build_dir) if build_dir is not None else None
    out = []
    for path in paths:
        scenario = load_scenario(path)
        if builder is not None:
            python_controller, python_plant = resolve_fmus(scenario, builder)
        elif scenario.controller.build == ControllerBuild() and scenario.plant.build is not None:
            python_controller, python_plant = python["controller"], python["plant"]  # type: ignore[index]
        else:
            raise ValueError(f"{scenario.name} does not run the default build's FMUs")
        fmus = {
            "python controller": python_controller,
            "python plant": python_plant,
            "native controller": native["controller"],
            "native plant": native["plant"],
        }
        shipped = _changed(scenario, Change("as shipped"), fmus)
        out.append(_measure_one(shipped, "as shipped"))
        out += [_measure_one(_changed(scenario, c, fmus), c.label) for c in changes]
    return out


def _number(value: float) -> str:
    if value == 0.0:
        return "0"
    if not math.isfinite(value):
        return str(value)
    return f"{value:.2g}" if value < 1e-3 else f"{value:.5f}"


def metrics_table(found: Sequence[Measured]) -> str:
    """Each scenario as shipped: every metric, and its threshold when it has one."""
    lines = [
        "| scenario | " + " | ".join(METRICS) + " |",
        "|---|" + "---|" * len(METRICS),
    ]
    for m in found:
        if m.change != "as shipped":
            continue
        thresholds = {t.metric: t for t in load_scenario(_path_of(m.scenario)).thresholds}
        cells = []
        for metric in METRICS:
            value = m.metrics[metric]
            cell = "-" if math.isnan(value) else _number(value)
            if metric in thresholds:
                cell += f" (<= {thresholds[metric].maximum:g})"
            cells.append(cell)
        lines.append(f"| `{m.scenario}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _path_of(name: str) -> Path:
    for path in (*scenario_files(False), *scenario_files(True)):
        if path.stem == name:
            return path
    raise KeyError(name)


def band_table(found: Sequence[Measured]) -> str:
    """Per golden signal: its band, the largest deviation of each round-off run and the
    smallest deviation of each change (over the scenarios; the 1 % changes together)."""
    signals = list(dict.fromkeys(s for m in found for s in m.deviations))
    columns: list[tuple[str, str, list[str]]] = [
        *((f"{c.label}: largest", "max", [c.label]) for c in ROUND_OFF),
        *(
            (f"{c.label}: smallest", "min", [c.label])
            for c in CHANGES
            if not c.label.endswith("x 1.01")
        ),
        ("1 % changes: smallest", "min", [c.label for c in CHANGES if c.label.endswith("x 1.01")]),
    ]
    lines = [
        "| signal | band (`atol`) | " + " | ".join(title for title, _, _ in columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for signal in signals:
        having = [m for m in found if signal in m.deviations]
        cells = [f"`{signal}`", f"{having[0].bands[signal]:g}"]
        for _, which, labels in columns:
            runs = [m for m in having if m.change in labels]
            pick = max if which == "max" else min
            chosen = pick(runs, key=lambda m: m.deviations[signal])
            cell = _number(chosen.deviations[signal])
            if len(labels) > 1:
                cell += f" ({chosen.change.partition(' x')[0]}, `{chosen.scenario}`)"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def verdict_table(found: Sequence[Measured]) -> str:
    """Per run: in how many scenarios a golden signal leaves its band (what ``mtn-fmu
    regress`` fails on), and which signals do in every one of them."""
    scenarios = list(dict.fromkeys(m.scenario for m in found))
    lines = ["| run | scenarios failed | signals outside the band |", "|---|---|---|"]
    for change in dict.fromkeys(m.change for m in found):
        runs = [m for m in found if m.change == change]
        failed = [m for m in runs if m.outside]
        union = list(dict.fromkeys(s for m in failed for s in m.outside))
        every = [s for s in union if all(s in m.outside or s not in m.deviations for m in failed)]
        some = [s for s in union if s not in every]
        text = ", ".join(f"`{s}`" for s in every) or "none"
        if some:
            text += " (in some: " + ", ".join(f"`{s}`" for s in some) + ")"
        lines.append(f"| {change} | {len(failed)} of {len(scenarios)} | {text} |")
    return "\n".join(lines)


def run_study(ci: bool) -> list[Measured]:
    """:func:`measure` of the shipped scenarios (or their CI variants), every change."""
    from controller_fmu.native.toolchain import LINUX64
    from mtn_fmu.build import build_native_fmus

    with tempfile.TemporaryDirectory(prefix="scenario_figures_") as tmp:
        controller, plant = build_native_fmus(Path(tmp) / "native", None, (2,), (LINUX64,))
        return measure(
            scenario_files(ci),
            (*ROUND_OFF, *CHANGES),
            {"controller": controller, "plant": plant},
            Path(tmp) / "build",
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ci", action="store_true", help="the CI variants (scenarios/ci)")
    args = parser.parse_args(argv)
    found = run_study(args.ci)
    print(metrics_table(found))
    print()
    print(band_table(found))
    print()
    print(verdict_table(found))
    round_off = [m for m in found if m.change in {c.label for c in ROUND_OFF}]
    worst = max(d / m.bands[s] for m in round_off for s, d in m.deviations.items())
    shipped = max(
        d / m.bands[s] for m in found if m.change == "as shipped" for s, d in m.deviations.items()
    )
    print(f"\nround-off: at most {worst:.1e} of a band; as shipped: {shipped:.1e} of a band")


if __name__ == "__main__":
    main()
