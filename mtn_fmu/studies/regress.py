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

A golden file is checked before anything runs (:func:`mtn_fmu.studies.golden.read_golden`:
its columns, finite values, increasing times on the run's grid, every point kept, else an
error naming the file, the column and the row), and a point is inside its band only if
``d <= allowed`` holds, so a NaN on either side is outside it.

Each co-simulation runs in a supervised worker process (:mod:`mtn_fmu.studies.regress_runs`):
a crash of its FMU (``crashed (SIGSEGV)``) or a run past its timeout (``timeout``) fails that
scenario only. SIGINT or SIGTERM stops the batch: the reports are written for the scenarios
run, the others ``skipped``, the summary marked incomplete (exit 130/143).

Outcome of a scenario: ``passed``; ``failed`` (a threshold or a band is violated, the
co-simulation stopped or raised, its worker crashed or timed out: its message, the
exception's type and the partial result are kept); ``error`` (unusable input: a bad
scenario or golden file, a missing FMU, an unknown variable); ``skipped`` (not run because
another file of the batch is unusable, or the batch was interrupted).
Every scenario and golden file of a batch is read and checked first: if any is unusable,
nothing runs (the others are reported ``skipped``) and the exit code is 2, so that a typo in
one file never costs the time of the others' runs only to fail anyway.
Exit code of the whole run: 2 if any scenario is an error, else 1 if any failed or a report
could not be written, else 0.

The reports (``summary.md``, ``junit.xml``) and each scenario's records of an earlier run
are removed before the run starts, the report directory is locked for the run
(:class:`mtn_fmu.outputs.OutputLock`), and every file is written atomically: a run that
stops half-way, or a full disk, never leaves an earlier ``junit.xml`` to be read as this
run's, nor a truncated file.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import platform
import signal
import tempfile
import time
import traceback
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.cosim import CosimulationError
from mtn_fmu.cosim.labels import signal_units
from mtn_fmu.cosim.loader import describe_interface
from mtn_fmu.errors import InputError
from mtn_fmu.outputs import (
    OutputError,
    OutputLock,
    atomic_write_text,
    check_writable,
    markdown_cell,
    remove_outputs,
    save_figure,
)
from mtn_fmu.studies.golden import (
    SignalCheck,
    check_golden,
    golden_columns,
    read_golden,
    validate_golden,
)
from mtn_fmu.studies.regress_plot import plot_difference
from mtn_fmu.studies.regress_runs import RunLostError, finish, run_each, run_in_worker
from mtn_fmu.studies.runs import check_run_timeout
from mtn_fmu.studies.scenario import (
    FmuBuilder,
    Scenario,
    load_scenario,
    resolve_fmus,
    run_scenario,  # noqa: F401 (the worker calls regress.run_scenario: tests replace it)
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
    "read_golden",
    "run_regression",
    "validate_golden",
]

PASSED, FAILED, ERROR, SKIPPED = "passed", "failed", "error", "skipped"
#: What a run writes into the report directory for a scenario ``name`` that fails.
ARTIFACT_SUFFIXES = (".csv", ".partial.csv", ".png")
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
    cause: str = ""
    trace: tuple[str, ...] = ()
    #: how the plant ran (``describe_interface``); empty where it did not run
    plant_interface: str = ""

    def __post_init__(self) -> None:
        if self.status not in (PASSED, FAILED, ERROR, SKIPPED):
            raise InputError(
                f"status must be passed, failed, error or skipped, got {self.status!r}"
            )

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
    #: Why the reports could not be written (an :class:`~mtn_fmu.outputs.OutputError`).
    output_error: str = ""
    #: The signal that stopped the batch (SIGINT, SIGTERM), 0 if none: then incomplete.
    interrupted: int = 0

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)

    @property
    def exit_code(self) -> int:
        """128 + signal if interrupted, 2 for unusable input, 1 for any failure, else 0."""
        if self.interrupted:
            return 128 + self.interrupted
        if self.count(ERROR):
            return EXIT_USAGE
        return EXIT_FAILED if self.count(FAILED) or self.output_error else EXIT_OK

    def headline(self) -> str:
        skipped = f", {self.count(SKIPPED)} not run" if self.count(SKIPPED) else ""
        if self.interrupted:
            skipped += f" (INCOMPLETE: interrupted by {signal.Signals(self.interrupted).name})"
        return (
            f"{self.count(PASSED)} passed, {self.count(FAILED)} failed, "
            f"{self.count(ERROR)} errors{skipped} in {self.duration:.1f} s"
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
            result = {
                PASSED: "passed",
                FAILED: "**FAILED**",
                ERROR: "**ERROR**",
                SKIPPED: "not run",
            }[o.status]
            row = [f"`{o.name}`", result, f"{o.duration:.2f}", *cells]
            lines.append("| " + " | ".join(markdown_cell(c) for c in row) + " |")
        for o in self.outcomes:
            ran = f"; plant through {o.plant_interface}" if o.plant_interface else ""
            lines += ["", f"## `{o.name}`: {o.status}", "", f"File: `{o.path}`{ran}", ""]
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
            skipped=str(self.count(SKIPPED)),
            time=f"{self.duration:.3f}",
            timestamp=self.timestamp,
            hostname=platform.node(),
        )
        if self.interrupted:  # the cases not run are skipped; say why the suite is short
            why = f"interrupted by {signal.Signals(self.interrupted).name}"
            props = ET.SubElement(suite, "properties")
            ET.SubElement(props, "property", name="incomplete", value=why)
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
                kind = o.cause or ("CosimulationError" if o.crashed else "regression")
                el = ET.SubElement(case, "failure", message=_first_problem(o), type=kind)
                el.text = text + ("\n\n" + "\n".join(o.trace) if o.trace else "")
            elif o.status == ERROR:
                el = ET.SubElement(case, "error", message=o.message, type="unusable input")
                el.text = text
            elif o.status == SKIPPED:
                ET.SubElement(case, "skipped", message=o.message)
            out = ET.SubElement(case, "system-out")
            out.text = text + ("\n\nFMU log:\n" + "\n".join(o.log) if o.log else "")
        ET.indent(suites)
        return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, "unicode") + "\n"

    def write(self, report_dir: str | Path) -> tuple[Path, Path]:
        """Write ``summary.md`` and ``junit.xml`` into ``report_dir``; return both paths.

        Each is written atomically; if either cannot be written, neither is left.

        Raises
        ------
        mtn_fmu.outputs.OutputError
            A report could not be written (a full disk, a read-only directory).
        """
        report_dir = Path(report_dir)
        md, junit = report_dir / "summary.md", report_dir / "junit.xml"
        try:
            report_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_text(md, self.markdown())
            atomic_write_text(junit, self.junit_xml())
        except OSError as exc:  # the directory; atomic_write raises OutputError itself
            remove_outputs(md, junit)
            raise OutputError(f"could not write {report_dir}: {exc.strerror or exc}") from exc
        except OutputError:
            remove_outputs(md, junit)  # a summary without its junit.xml is not a report
            raise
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


def expand_paths(paths: Iterable[str | Path]) -> list[Path]:
    """Files as given; a directory stands for its ``*.toml`` files (not recursive).

    Raises
    ------
    InputError
        A directory holds no ``*.toml`` file (a gate that checks nothing must not pass).
    """
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("*.toml"))
            if not found:
                raise InputError(f"{p} holds no scenario file (*.toml)")
            out += found
        else:
            out.append(p)
    return out


@dataclass(frozen=True)
class _Prepared:
    """A scenario file read and checked: ready to run, or its ``error`` outcome (then
    ``scenario`` is what could be read of it, for the input files to protect)."""

    path: Path
    name: str
    scenario: Scenario | None
    golden: dict[str, NDArray[np.float64]] | None = field(default=None, compare=False)
    error: ScenarioOutcome | None = None

    def inputs(self) -> set[Path]:
        """The scenario file and its golden file, resolved."""
        out = {self.path.resolve()}
        if self.scenario is not None and self.scenario.golden is not None:
            out.add(self.scenario.golden.file.resolve())
        return out

    def refused(self, message: str) -> _Prepared:
        """The same file as an unusable input."""
        outcome = ScenarioOutcome(self.name, self.path, ERROR, message=message)
        return dataclasses.replace(self, golden=None, error=outcome)


def _prepare(path: Path, name: str | None, update_golden: bool) -> _Prepared:
    """Read the scenario and its golden file; an ``error`` if either is unusable."""
    t0 = time.perf_counter()

    def error(message: str, name: str, scenario: Scenario | None = None) -> _Prepared:
        outcome = ScenarioOutcome(
            name, path, ERROR, message=message, duration=time.perf_counter() - t0
        )
        return _Prepared(path, name, scenario, error=outcome)

    try:
        scenario = load_scenario(path)
    except InputError as exc:
        return error(str(exc), name or path.stem)
    name = name or scenario.name
    golden = None
    if scenario.golden is not None and not update_golden:
        file = scenario.golden.file
        if not file.exists():
            return error(
                f"golden file not found: {file} (create it with --update-golden)", name, scenario
            )
        try:
            golden = read_golden(scenario)
        except InputError as exc:
            return error(str(exc), name, scenario)
    return _Prepared(path, name, scenario, golden)


def _artifacts(report_dir: Path, name: str) -> list[Path]:
    return [report_dir / f"{name}{suffix}" for suffix in ARTIFACT_SUFFIXES]


def _keep(write: Callable[[], Path], what: str) -> tuple[tuple[Path, ...], str]:
    """Run ``write`` (returning the path written); a failure is a note, not the verdict."""
    try:
        return (write(),), ""
    except Exception as exc:  # the verdict stands without it
        return (), f"{what} not kept: {type(exc).__name__}: {exc}"


def _run_one(
    prep: _Prepared,
    builder: FmuBuilder,
    report_dir: Path,
    update_golden: bool,
    timeout: float | None = None,
) -> ScenarioOutcome:
    """Run one checked scenario; whatever it raises is its failure, with the cause."""
    t0 = time.perf_counter()
    try:
        return _run_checks(prep, builder, report_dir, update_golden, t0, timeout)
    except Exception as exc:  # any failure is this scenario's; the others run
        return ScenarioOutcome(
            name=prep.name,
            path=prep.path,
            status=FAILED,
            message=f"the run raised {type(exc).__name__}: {exc}",
            duration=time.perf_counter() - t0,
            crashed=True,
            cause=type(exc).__name__,
            trace=tuple("".join(traceback.format_exception(exc)).splitlines()),
        )


def _run_checks(
    prep: _Prepared,
    builder: FmuBuilder,
    report_dir: Path,
    update_golden: bool,
    t0: float,
    timeout: float | None,
) -> ScenarioOutcome:
    scenario, golden, name = prep.scenario, prep.golden, prep.name
    if scenario is None or prep.error is not None:  # never: run_regression runs none then
        raise InputError(f"{name}: an unusable scenario file cannot run")

    def outcome(status: str, **kw) -> ScenarioOutcome:
        return ScenarioOutcome(
            name=name, path=prep.path, status=status, duration=time.perf_counter() - t0, **kw
        )

    try:
        controller, plant = resolve_fmus(scenario, builder)
        result = run_in_worker(scenario, str(controller), str(plant), timeout)
    except RunLostError as exc:  # its worker crashed, it timed out, it raised
        kw = {"cause": exc.kind, "trace": exc.trace}
        return outcome(FAILED, message=exc.message, crashed=True, **kw)
    except InputError as exc:  # a missing FMU, an unknown variable, a step size it refuses
        return outcome(ERROR, message=str(exc))
    except CosimulationError as exc:
        artifacts: tuple[Path, ...] = ()
        note = ""
        partial = exc.partial
        if partial is not None and len(partial):
            artifacts, note = _keep(
                lambda: write_signal_csv(
                    report_dir / f"{name}.partial.csv",
                    {n: partial[n] for n in partial.dtype.names},
                ),
                "partial record",
            )
        return outcome(
            FAILED,
            message="; ".join(filter(None, (str(exc), note))),
            artifacts=artifacts,
            log=tuple(exc.log),
            crashed=True,
            cause="CosimulationError",
        )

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
    problem = ""  # a refused or failed update of the golden file
    if scenario.golden is not None:
        if not update_golden:
            if golden is None:  # never: _prepare read it; never pass without it
                raise InputError(f"{name}: the golden file was not read")
            signals = tuple(check_golden(scenario, data, golden))
        elif all(c.passed for c in thresholds):
            columns = golden_columns(scenario, data)
            bad = [n for n, c in columns.items() if not np.all(np.isfinite(c))]
            if bad:  # a golden file must be able to judge the next run
                problem = f"golden file not rewritten: {', '.join(bad)} not finite in this run"
            else:
                try:
                    write_signal_csv(scenario.golden.file, columns)
                    updated = True
                except OutputError as exc:
                    problem = f"golden file not rewritten: {exc}"
        else:  # never bake a regression into the golden file
            problem = "golden file not rewritten: a threshold is violated"
    message = problem
    if scenario.golden is None and not scenario.thresholds:
        message = "nothing to check: the scenario has neither [thresholds] nor [golden]"
    ok = not problem and all(c.passed for c in (*thresholds, *signals))
    artifacts = ()
    notes = []
    if not ok:  # keep what the run recorded, for a look at the difference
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
        kept, note = _keep(
            lambda: write_signal_csv(report_dir / f"{name}.csv", {c: data[c] for c in keep}),
            "record",
        )
        artifacts += kept
        notes.append(note)
        if any(not c.passed for c in signals):
            units = signal_units(
                controller,
                plant,
                dict(scenario.connections.plant_to_controller),
                dict(scenario.connections.controller_to_plant),
                scenario.connections.reference_input,
            )
            title = f"{name}: {Path(controller).name} on {Path(plant).name}"
            kept, note = _keep(
                lambda: _plot_difference(
                    name, data, golden or {}, signals, report_dir, title, units
                ),
                "plot",
            )
            artifacts += kept
            notes.append(note)
    return outcome(
        PASSED if ok else FAILED,
        message="; ".join(filter(None, (message, *notes))),
        metrics=tuple(metrics.items()),
        thresholds=thresholds,
        signals=signals,
        artifacts=artifacts,
        log=result.log,
        golden_updated=updated,
        plant_interface=describe_interface(result.plant_interface, scenario.run.me_settings),
    )


def _plot_difference(*args, **kwargs) -> Path:
    """:func:`~mtn_fmu.studies.regress_plot.plot_difference`, saved by ``save_figure``."""
    return plot_difference(*args, save=save_figure, **kwargs)


def run_regression(
    paths: Iterable[str | Path],
    report_dir: str | Path = "out/regress",
    *,
    update_golden: bool = False,
    build_dir: str | Path | None = None,
    write_reports: bool = True,
    run_timeout: float | None = None,
) -> RegressionReport:
    """Run scenario files and check them; write ``summary.md`` and ``junit.xml``.

    Every scenario file and golden file is read and checked first; if any is unusable,
    nothing runs (the others are reported ``skipped``, exit code 2). The report directory
    is checked for writing and locked for the run; the earlier reports and the records of
    these scenarios are removed before it, and everything is written atomically.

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
    run_timeout : float, optional
        Seconds a scenario's run may take before its worker is killed (``timeout``);
        default :func:`~mtn_fmu.studies.runs.default_run_timeout` of its length.

    Returns
    -------
    RegressionReport
        ``exit_code`` is 0, 1 or 2 as ``mtn-fmu regress`` returns it; ``output_error``
        says why the reports could not be written (a full disk), if so.

    Raises
    ------
    InputError
        The report directory is not writable or is in use by another run, a directory
        given holds no scenario file, or an earlier report cannot be removed.
    mtn_fmu.studies.runs.StudyInterrupted
        SIGINT or SIGTERM: the reports were written for the scenarios run (``kept``).
    """

    check_run_timeout(run_timeout)
    report_dir = check_writable(report_dir)
    stop = 0
    files = expand_paths(paths)
    stems = [p.stem for p in files]
    t0 = time.perf_counter()
    with OutputLock(report_dir):
        if write_reports:
            remove_outputs(report_dir / "summary.md", report_dir / "junit.xml")
        prepared = []
        for path in files:
            # two files of one name in different folders: tell them apart by the folder
            name = f"{path.parent.name}/{path.stem}" if stems.count(path.stem) > 1 else None
            prepared.append(_prepare(path, name, update_golden))
        inputs = set().union(*(p.inputs() for p in prepared))
        prepared = [_refuse_overwriting(p, report_dir, inputs) for p in prepared]
        unusable = [p.error for p in prepared if p.error is not None]
        outcomes: list[ScenarioOutcome] = []
        if unusable:  # nothing runs, nothing is written but the reports
            why = f"not run: {len(unusable)} of the {len(prepared)} scenario files are unusable"
            for p in prepared:
                outcomes.append(p.error or ScenarioOutcome(p.name, p.path, SKIPPED, message=why))
        else:
            # the records of these scenarios from an earlier run (never an input file)
            stale = [a for p in prepared for a in _artifacts(report_dir, p.name)]
            remove_outputs(*(a for a in stale if a.resolve() not in inputs))
            with tempfile.TemporaryDirectory(prefix="mtn-fmu-regress-") as tmp:
                builder = FmuBuilder(build_dir or tmp)
                outcomes, stop = run_each(
                    prepared,
                    lambda p: _run_one(p, builder, report_dir, update_golden, run_timeout),
                    lambda p, why: ScenarioOutcome(p.name, p.path, SKIPPED, message=why),
                )
        report = RegressionReport(tuple(outcomes), time.perf_counter() - t0, interrupted=stop)
        return finish(report, report_dir if write_reports else None, SKIPPED)


def _refuse_overwriting(p: _Prepared, report_dir: Path, inputs: set[Path]) -> _Prepared:
    """``p`` refused if its record would overwrite an input file of the batch (a golden
    file in the report directory under the scenario's name: a failed run would make its
    own result the golden one)."""
    if p.error is not None:
        return p
    clash = [a for a in _artifacts(report_dir, p.name) if a.resolve() in inputs]
    if not clash:
        return p
    return p.refused(
        f"the report directory {report_dir} would receive this run's record as {clash[0]}, "
        "an input file; choose another --report-dir"
    )
