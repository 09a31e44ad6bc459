"""The co-simulations of ``mtn-fmu regress`` in supervised worker processes.

Each scenario's co-simulation runs in a worker of :func:`mtn_fmu.studies.runs.run_tasks`
(one at a time, in the order of the batch): a plant FMU that segfaults or calls
``abort()`` takes only its worker down, one that hangs is killed past the run timeout
(``--run-timeout``, default :func:`~mtn_fmu.studies.runs.default_run_timeout` of the
scenario's length). The worker sends back the recorded result, or what the run raised;
the parent judges it, writes the goldens and the records (:mod:`mtn_fmu.studies.regress`).

SIGINT and SIGTERM (:func:`~mtn_fmu.studies.runs.stop_on_signals` in ``cmd_regress``) stop
the batch: the worker is killed (it ignores SIGINT, so a terminal's Ctrl-C never breaks a
PythonFMU slave half-way), the scenarios not judged are ``skipped``, the reports are
written for the others and :class:`~mtn_fmu.studies.runs.StudyInterrupted` says so.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import re
import signal
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mtn_fmu.cosim import CosimulationError
from mtn_fmu.errors import InputError, RunError
from mtn_fmu.outputs import OutputError, remove_outputs
from mtn_fmu.studies.runs import (
    CRASHED,
    FAILED,
    OK,
    TIMEOUT,
    RunOutcome,
    RunTask,
    StudyInterrupted,
    SweepRun,
    run_tasks,
)
from mtn_fmu.studies.scenario import Scenario

if TYPE_CHECKING:
    from mtn_fmu.cosim import CosimulationResult
    from mtn_fmu.studies.regress import RegressionReport

__all__ = ["RunLostError", "ScenarioRunTask", "finish", "run_each", "run_in_worker"]


class RunLostError(RunError):
    """A scenario's run gave no result: its worker crashed (``kind`` ``"crashed"``), it
    overran its timeout (``"timeout"``), or it raised an unexpected exception (``kind`` is
    the exception's type; ``trace`` its traceback in the worker)."""

    def __init__(self, kind: str, message: str, trace: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.trace = trace


@dataclass(frozen=True)
class _Returned:
    """What the worker sends back: the result, or what the run raised (``kind``:
    ``"input"``, ``"cosim"`` or the exception's type)."""

    result: Any = None
    kind: str = ""
    message: str = ""
    partial: Any = None
    log: tuple[str, ...] = ()
    trace: tuple[str, ...] = ()


@dataclass(frozen=True)
class ScenarioRunOutcome(RunOutcome):
    """A :class:`~mtn_fmu.studies.runs.RunOutcome` with what the run returned."""

    returned: _Returned | None = None


@dataclass(frozen=True)
class ScenarioRunTask(RunTask):
    """One scenario's co-simulation, as a worker runs it: the whole result comes back."""

    def execute(self) -> RunOutcome:
        """Run it (in the worker); whatever it raises is sent back, not raised."""
        from mtn_fmu.studies import regress  # looked up at each call (tests replace it)

        t0 = time.perf_counter()
        try:
            back = _Returned(
                result=regress.run_scenario(self.scenario, self.controller_fmu, self.plant_fmu)
            )
        except InputError as exc:  # an unknown variable, a step size the FMU refuses
            back = _Returned(kind="input", message=str(exc))
        except CosimulationError as exc:
            back = _Returned(
                kind="cosim", message=str(exc), partial=exc.partial, log=tuple(exc.log)
            )
        except Exception as exc:  # any error of the run is its outcome
            lines = "".join(traceback.format_exception(exc)).splitlines()
            back = _Returned(kind=type(exc).__name__, message=str(exc), trace=tuple(lines))
        return ScenarioRunOutcome(
            self.run.index,
            OK if back.result is not None else FAILED,
            wall_time=time.perf_counter() - t0,
            worker=f"{platform.node()}:{os.getpid()}",
            returned=back,
        )


def _lost(outcome: RunOutcome) -> RunLostError:
    if outcome.status == CRASHED:
        found = re.search(r"killed by (SIG\w+)", outcome.message)
        how = f"crashed ({found.group(1)})" if found else "crashed"
        return RunLostError("crashed", f"{how}: {outcome.message}")
    if outcome.status == TIMEOUT:
        return RunLostError("timeout", f"timeout: {outcome.message}")
    return RunLostError("failed", f"the run failed: {outcome.message}")


def run_in_worker(
    scenario: Scenario, controller: str, plant: str, run_timeout: float | None
) -> CosimulationResult:
    """Co-simulate ``scenario`` in a supervised worker process; its result.

    Returns
    -------
    mtn_fmu.cosim.CosimulationResult

    Raises
    ------
    InputError
        The run refused an input (an unknown variable, a step size).
    mtn_fmu.cosim.CosimulationError
        The co-simulation stopped (with its partial result and log).
    RunLostError
        The worker crashed, the run overran ``run_timeout`` (default: the scenario's
        length's), or it raised an unexpected exception.
    """
    task = ScenarioRunTask(scenario, SweepRun(0, ()), str(controller), str(plant))
    got: list[RunOutcome] = []
    run_tasks([task], got.append, workers=1, run_timeout=run_timeout)
    (outcome,) = got
    back = getattr(outcome, "returned", None)
    if back is None:  # crashed, timed out, or execute itself failed
        raise _lost(outcome)
    if back.result is not None:
        return back.result
    if back.kind == "input":
        raise InputError(back.message)
    if back.kind == "cosim":
        raise CosimulationError(back.message, back.partial, list(back.log))
    raise RunLostError(back.kind, f"the run raised {back.kind}: {back.message}", back.trace)


def run_each(
    items: Sequence[Any], run: Callable[[Any], Any], skipped: Callable[[Any, str], Any]
) -> tuple[list[Any], int]:
    """``run`` of each item in turn, and 0; on SIGINT or SIGTERM (a ``KeyboardInterrupt``)
    the outcomes so far, then ``skipped(item, why)`` for the item interrupted and those
    not run, and the signal's number."""
    outcomes: list[Any] = []
    try:
        for item in items:
            outcomes.append(run(item))
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, StudyInterrupted) else int(signal.SIGINT)
        name = signal.Signals(signum).name
        done = len(outcomes)
        for k, item in enumerate(items[done:]):
            why = "interrupted during its run: no verdict" if k == 0 else "not run"
            outcomes.append(skipped(item, f"{why} (interrupted by {name})"))
        return outcomes, signum
    return outcomes, 0


def finish(report: RegressionReport, report_dir: Path | None, skipped: str) -> RegressionReport:
    """Write ``report`` into ``report_dir`` (``None``: no reports); the report, with the
    reason if it could not be written (``output_error``).

    Raises
    ------
    mtn_fmu.studies.runs.StudyInterrupted
        The batch was interrupted (``report.interrupted``), once the reports are written:
        ``kept`` says how many scenarios ran and what was written. Or a signal came while
        the reports were being written: then none is left.
    """
    written = "summary.md and junit.xml written for them" if report_dir else "no reports"
    if report_dir is not None:
        try:
            report.write(report_dir)
        except OutputError as exc:
            report = dataclasses.replace(report, output_error=str(exc))
            written = f"no reports written: {exc}"
        except KeyboardInterrupt as exc:  # the first signal, as the reports were written
            remove_outputs(report_dir / "summary.md", report_dir / "junit.xml")
            signum = exc.signum if isinstance(exc, StudyInterrupted) else int(signal.SIGINT)
            raise StudyInterrupted(
                signum,
                f"interrupted ({signal.Signals(signum).name}) while writing the reports: "
                "none written; run the same command again",
            ) from None
    if report.interrupted:
        stop, total = report.interrupted, len(report.outcomes)
        done = total - report.count(skipped)
        raise StudyInterrupted(
            stop,
            f"interrupted ({signal.Signals(stop).name}): {done} of {total} scenarios run; "
            f"{written}",
        )
    return report
