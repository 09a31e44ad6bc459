"""Regression runs: scenarios against their metric thresholds and golden results.

:func:`run_regression` runs each scenario file through the FMPy runner
(:func:`mtn_fmu.studies.scenario.run_scenario`), checks the metrics against the file's
``[thresholds]`` and the recorded signals against the golden CSV of ``[golden]``, and
writes a Markdown summary and a JUnit XML report (``mtn-fmu regress``).

The golden comparison is a tolerance band around each golden signal at the golden file's
time points (communication points of the run, so no interpolation):
``|actual - golden| <= atol + rtol |golden|``, per signal. It is the pointwise form of
FMPy's ``fmpy.util.validate_result``; FMPy's band is 10 % of each signal's range widened
over 2 % of the time span, which lets a 5 % change of the controller gain pass, hence the
per-signal bands of ``scenarios/README.md``, sized from measured round-off sensitivity.

How to set a band: a golden file is one machine's run, and another machine computes the
same scenario to rounding only (other BLAS kernels, libm variants, compilers, the native
FMUs in place of the Python ones). So a band stands on the *spread* of that rounding, not on
zero: make the scenario's results move by round-off (the plant's ``m`` by 2^-51 of itself,
or the native FMUs in place of the Python ones: ``python -m examples.scenario_figures``
measures both), take a band 1000 times or more above the largest deviation, and check that
the smallest change that matters (``control.k`` by one part in a million, a plant constant
by 1 %) still leaves it. An exact golden (``atol = 0``) holds only on the machine that
wrote it.

Outcome of a scenario: ``passed``; ``failed`` (a threshold or a band is violated, or the
co-simulation stopped: its message and the partial result are kept); ``error`` (unusable
input: a bad scenario file, a missing FMU or golden file, an unknown variable).
Exit code of the whole run: 2 if any scenario is an error, else 1 if any failed, else 0.
"""

from __future__ import annotations

import datetime
import math
import platform
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.cosim import CosimulationError, FmuLoadError
from mtn_fmu.cosim.labels import signal_units
from mtn_fmu.errors import InputError
from mtn_fmu.outputs import markdown_cell, save_figure
from mtn_fmu.plotting import axis_label, subplots
from mtn_fmu.studies.scenario import (
    FmuBuilder,
    Scenario,
    ScenarioError,
    load_scenario,
    read_signal_csv,
    resolve_fmus,
    run_scenario,
    scenario_metrics,
    write_signal_csv,
)

__all__ = [
    "RegressionReport",
    "ScenarioOutcome",
    "SignalCheck",
    "ThresholdCheck",
    "check_golden",
    "expand_paths",
    "run_regression",
]

PASSED, FAILED, ERROR = "passed", "failed", "error"
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


@dataclass(frozen=True)
class ThresholdCheck:
    """One metric against its bounds."""

    metric: str
    value: float
    bound: str
    passed: bool

    def describe(self) -> str:
        mark = "ok" if self.passed else "VIOLATED"
        return f"{self.metric} = {self.value:.6g} (must be {self.bound}): {mark}"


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


@dataclass(frozen=True)
class ScenarioOutcome:
    """What happened to one scenario file."""

    name: str
    path: Path
    status: str
    message: str = ""
    duration: float = 0.0
    metrics: tuple[tuple[str, float], ...] = ()
    thresholds: tuple[ThresholdCheck, ...] = ()
    signals: tuple[SignalCheck, ...] = ()
    artifacts: tuple[Path, ...] = ()
    log: tuple[str, ...] = ()
    golden_updated: bool = False
    crashed: bool = False

    def __post_init__(self) -> None:
        if self.status not in (PASSED, FAILED, ERROR):
            raise InputError(f"status must be passed, failed or error, got {self.status!r}")

    def details(self) -> list[str]:
        """One line per check, then the artifacts."""
        lines = [self.message] if self.message else []
        lines += [c.describe() for c in self.thresholds]
        lines += [c.describe() for c in self.signals]
        if self.golden_updated:
            lines.append("golden file rewritten (--update-golden)")
        lines += [f"written: {p}" for p in self.artifacts]
        return lines


@dataclass(frozen=True)
class RegressionReport:
    """All outcomes of one ``regress`` invocation, with the Markdown and JUnit renderings."""

    outcomes: tuple[ScenarioOutcome, ...]
    duration: float
    timestamp: str = field(
        default_factory=lambda: datetime.datetime.now().isoformat(timespec="seconds")
    )

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)

    @property
    def exit_code(self) -> int:
        """2 for unusable input anywhere, else 1 for any failure, else 0."""
        if self.count(ERROR):
            return EXIT_USAGE
        return EXIT_FAILED if self.count(FAILED) else EXIT_OK

    def headline(self) -> str:
        return (
            f"{self.count(PASSED)} passed, {self.count(FAILED)} failed, "
            f"{self.count(ERROR)} errors in {self.duration:.1f} s"
        )

    def markdown(self) -> str:
        """The summary as Markdown: a table of scenarios, then the details of each."""
        lines = [
            f"# mtn-fmu regress: {self.headline()}",
            "",
            "| scenario | result | time [s] | RMSE | MAE | MAPE [%] | final error |",
            "|---|---|---|---|---|---|---|",
        ]
        for o in self.outcomes:
            m = dict(o.metrics)
            cells = [_fmt(m.get(k)) for k in ("RMSE", "MAE", "MAPE", "final_error")]
            result = {PASSED: "passed", FAILED: "**FAILED**", ERROR: "**ERROR**"}[o.status]
            row = [f"`{o.name}`", result, f"{o.duration:.2f}", *cells]
            lines.append("| " + " | ".join(markdown_cell(c) for c in row) + " |")
        for o in self.outcomes:
            lines += ["", f"## `{o.name}`: {o.status}", "", f"File: `{o.path}`", ""]
            lines += [f"- {line}" for line in o.details()]
            if o.status == FAILED and o.log:
                lines += ["", "FMU log (last lines):", "", "```"]
                lines += list(o.log[-20:])
                lines.append("```")
        return "\n".join(lines) + "\n"

    def junit_xml(self) -> str:
        """The report as JUnit XML: one test case per scenario, one test suite."""
        suites = ET.Element(
            "testsuites",
            name="mtn-fmu regress",
            tests=str(len(self.outcomes)),
            failures=str(self.count(FAILED)),
            errors=str(self.count(ERROR)),
            time=f"{self.duration:.3f}",
        )
        suite = ET.SubElement(
            suites,
            "testsuite",
            name="mtn-fmu regress",
            tests=str(len(self.outcomes)),
            failures=str(self.count(FAILED)),
            errors=str(self.count(ERROR)),
            skipped="0",
            time=f"{self.duration:.3f}",
            timestamp=self.timestamp,
            hostname=platform.node(),
        )
        for o in self.outcomes:
            case = ET.SubElement(
                suite,
                "testcase",
                classname="mtn_fmu.studies.regress",
                name=o.name,
                file=str(o.path),
                time=f"{o.duration:.3f}",
            )
            text = "\n".join(o.details())
            if o.status == FAILED:
                kind = "CosimulationError" if o.crashed else "regression"
                el = ET.SubElement(case, "failure", message=_first_problem(o), type=kind)
                el.text = text
            elif o.status == ERROR:
                el = ET.SubElement(case, "error", message=o.message, type="unusable input")
                el.text = text
            out = ET.SubElement(case, "system-out")
            out.text = text + ("\n\nFMU log:\n" + "\n".join(o.log) if o.log else "")
        ET.indent(suites)
        return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, "unicode") + "\n"

    def write(self, report_dir: str | Path) -> tuple[Path, Path]:
        """Write ``summary.md`` and ``junit.xml`` into ``report_dir``; return both paths."""
        report_dir = Path(report_dir)
        report_dir.mkdir(parents=True, exist_ok=True)
        md = report_dir / "summary.md"
        md.write_text(self.markdown(), "utf-8")
        junit = report_dir / "junit.xml"
        junit.write_text(self.junit_xml(), "utf-8")
        return md, junit


def _fmt(value: float | None) -> str:
    if value is None:
        return ""
    return "undefined" if not math.isfinite(value) else f"{value:.5g}"


def _first_problem(o: ScenarioOutcome) -> str:
    if o.message:
        return o.message
    for check in (*o.thresholds, *o.signals):
        if not check.passed:
            return check.describe()
    return "failed"


# --------------------------------------------------------------------------------------


def check_golden(
    scenario: Scenario,
    data: NDArray[np.void],
    golden: dict[str, NDArray[np.float64]],
) -> list[SignalCheck]:
    """Compare a result with the golden columns, signal by signal.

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
    ValueError
        The golden file does not fit the scenario: no ``time`` column, a missing signal,
        or times that are not communication points of the run (regenerate it).
    """
    spec = scenario.golden
    if spec is None:
        raise InputError("the scenario has no [golden] table")
    if "time" not in golden:
        raise InputError(f"{spec.file}: no 'time' column")
    missing = [s for s in spec.names if s not in golden]
    if missing:
        raise InputError(
            f"{spec.file}: no column {', '.join(map(repr, missing))}; "
            "regenerate it with --update-golden"
        )
    run = scenario.run
    t_gold = golden["time"]
    k = np.rint((t_gold - run.start_time) / run.step_size).astype(np.int64)
    times = run.times()
    on_grid = (k >= 0) & (k <= run.steps)
    on_grid[on_grid] &= np.abs(times[k[on_grid]] - t_gold[on_grid]) <= 1e-6 * run.step_size
    if not np.all(on_grid):
        bad = float(t_gold[~on_grid][0])
        raise InputError(
            f"{spec.file}: time {bad:.9g} is not a communication point of the run "
            f"([{run.start_time:g}, {run.stop_time:g}] in steps of {run.step_size:g} s); "
            "regenerate it with --update-golden"
        )
    if len(data) != run.steps + 1:
        raise InputError(f"the result has {len(data)} rows, the run {run.steps + 1} points")
    checks = []
    for tol in spec.signals:
        g = golden[tol.signal]
        actual = np.asarray(data[tol.signal], dtype=float)[k]
        dev = np.abs(actual - g)
        dev = np.where(np.isfinite(dev), dev, np.inf)
        allowed = tol.allowed(g)
        outside = dev > allowed
        worst = int(np.argmax(dev - allowed))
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


def expand_paths(paths: Iterable[str | Path]) -> list[Path]:
    """Files as given; a directory stands for its ``*.toml`` files (not recursive)."""
    out: list[Path] = []
    for p in map(Path, paths):
        out += sorted(p.glob("*.toml")) if p.is_dir() else [p]
    return out


def _run_one(
    path: Path, builder: FmuBuilder, report_dir: Path, update_golden: bool, name: str | None
) -> ScenarioOutcome:

    t0 = time.perf_counter()

    def outcome(status: str, **kw) -> ScenarioOutcome:
        return ScenarioOutcome(
            name=kw.pop("name", name or path.stem),
            path=path,
            status=status,
            duration=time.perf_counter() - t0,
            **kw,
        )

    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        return outcome(ERROR, message=str(exc))
    name = name or scenario.name
    golden: dict[str, NDArray[np.float64]] | None = None
    if scenario.golden is not None and not update_golden:
        try:
            golden = read_signal_csv(scenario.golden.file)
        except FileNotFoundError:
            return outcome(
                ERROR,
                message=f"golden file not found: {scenario.golden.file} "
                "(create it with --update-golden)",
            )
        except ValueError as exc:
            return outcome(ERROR, message=f"golden file unusable: {exc}")
    try:
        controller, plant = resolve_fmus(scenario, builder)
        result = run_scenario(scenario, controller, plant)
    except FmuLoadError as exc:
        return outcome(ERROR, message=str(exc))
    except CosimulationError as exc:
        artifacts: tuple[Path, ...] = ()
        if exc.partial is not None and len(exc.partial):
            out = report_dir / f"{name}.partial.csv"
            write_signal_csv(out, {n: exc.partial[n] for n in exc.partial.dtype.names})
            artifacts = (out,)
        return outcome(
            FAILED, message=str(exc), artifacts=artifacts, log=tuple(exc.log), crashed=True
        )
    except ValueError as exc:  # e.g. a step size the controller's sample time does not divide
        return outcome(ERROR, message=str(exc))

    data = result.data
    metrics = scenario_metrics(
        data, result.output_column, result.reference_column, scenario.control_output
    )
    thresholds = tuple(
        ThresholdCheck(t.metric, metrics[t.metric], t.describe(), t.holds(metrics[t.metric]))
        for t in scenario.thresholds
    )
    signals: tuple[SignalCheck, ...] = ()
    updated = False
    problem = ""  # a golden file that does not fit, or a refused update
    if scenario.golden is not None:
        if not update_golden:
            try:
                signals = tuple(check_golden(scenario, data, golden or {}))
            except ValueError as exc:
                problem = f"golden result does not fit the scenario: {exc}"
        elif all(c.passed for c in thresholds):
            write_signal_csv(scenario.golden.file, golden_columns(scenario, data))
            updated = True
        else:  # never bake a regression into the golden file
            problem = "golden file not rewritten: a threshold is violated"
    message = problem
    if scenario.golden is None and not scenario.thresholds:
        message = "nothing to check: the scenario has neither [thresholds] nor [golden]"
    ok = not problem and all(c.passed for c in (*thresholds, *signals))
    artifacts = ()
    if not ok:  # keep what the run recorded, for a look at the difference
        out = report_dir / f"{name}.csv"
        keep = list(
            dict.fromkeys(
                [
                    "time",
                    *(scenario.golden.names if scenario.golden else ()),
                    result.reference_column,
                    result.output_column,
                ]
            )
        )
        artifacts = (write_signal_csv(out, {c: data[c] for c in keep}),)
        if any(not c.passed for c in signals):
            units = signal_units(
                controller,
                plant,
                dict(scenario.connections.plant_to_controller),
                dict(scenario.connections.controller_to_plant),
                scenario.connections.reference_input,
            )
            title = f"{name}: {Path(controller).name} on {Path(plant).name}"
            artifacts += (
                _plot_difference(name, data, golden or {}, signals, report_dir, title, units),
            )
    return outcome(
        PASSED if ok else FAILED,
        name=name,
        message=message,
        metrics=tuple(metrics.items()),
        thresholds=thresholds,
        signals=signals,
        artifacts=artifacts,
        log=result.log,
        golden_updated=updated,
    )


def _plot_difference(
    name: str,
    data: NDArray[np.void],
    golden: dict[str, NDArray[np.float64]],
    checks: Sequence[SignalCheck],
    report_dir: Path,
    title: str = "",
    units: Mapping[str, str] | None = None,
) -> Path:
    """``<name>.png``: for each failed signal, its deviation from the golden and the band
    (``atol + rtol |golden|``), the points outside it marked; titled with what ran, the
    deviations in the signals' units."""

    failed = [c for c in checks if not c.passed]
    fig, axes = subplots(len(failed), 1, sharex=True, figsize=(9, 2.4 * len(failed) + 0.9))
    axes = np.atleast_1d(axes)
    t = golden["time"]
    k = np.searchsorted(np.asarray(data["time"]), t)
    for ax, check in zip(axes, failed, strict=True):
        g = golden[check.signal]
        d = np.asarray(data[check.signal], dtype=float)[k] - g
        band = check.atol + check.rtol * np.abs(g)
        out = np.abs(d) > band
        ax.fill_between(
            t,
            -band,
            band,
            color="tab:green",
            alpha=0.25,
            lw=0,
            label=f"allowed band (atol {check.atol:.3g}, rtol {check.rtol:.3g})",
        )
        ax.plot(t, d, lw=0.8, color="tab:blue", label="this run - golden")
        ax.plot(t[out], d[out], "r.", ms=3, label=f"outside ({check.outside} of {check.points})")
        ax.set_ylabel(axis_label(f"d {check.signal}", unit=(units or {}).get(check.signal, "")))
        ax.set_title(
            f"{check.signal}: worst {check.max_deviation:.3g} at {check.worst_time:.4g} s",
            fontsize=8,
        )
        ax.legend(loc="best", fontsize=7)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        f"{title or name}\ndeviation from the golden result: {len(failed)} signal(s) outside "
        "their band",
        fontsize=10,
    )
    fig.tight_layout()
    path = report_dir / f"{name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=100)
    return path


def run_regression(
    paths: Iterable[str | Path],
    report_dir: str | Path = "out/regress",
    *,
    update_golden: bool = False,
    build_dir: str | Path | None = None,
    write_reports: bool = True,
) -> RegressionReport:
    """Run scenario files and check them; write ``summary.md`` and ``junit.xml``.

    Parameters
    ----------
    paths : paths
        Scenario files; a directory stands for its ``*.toml`` files.
    report_dir : path
        Receives the reports and, for a failed scenario, what it recorded
        (``<name>.csv``, ``<name>.partial.csv`` after a crash, ``<name>.png``).
    update_golden : bool
        Rewrite each scenario's golden file from this run instead of comparing with it
        (thresholds are still checked).
    build_dir : path, optional
        Where FMUs asked for with ``build`` are built (default: a temporary directory).
    write_reports : bool
        Write the two report files.

    Returns
    -------
    RegressionReport
        ``exit_code`` is 0, 1 or 2 as ``mtn-fmu regress`` returns it.
    """

    report_dir = Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    files = expand_paths(paths)
    stems = [p.stem for p in files]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mtn-fmu-regress-") as tmp:
        builder = FmuBuilder(build_dir or tmp)
        outcomes = []
        for path in files:
            # two files of one name in different folders: tell them apart by the folder
            name = f"{path.parent.name}/{path.stem}" if stems.count(path.stem) > 1 else None
            outcomes.append(_run_one(path, builder, report_dir, update_golden, name))
    report = RegressionReport(tuple(outcomes), time.perf_counter() - t0)
    if write_reports:
        report.write(report_dir)
    return report
