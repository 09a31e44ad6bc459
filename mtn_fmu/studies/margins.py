"""Robustness margins of a controller setup on a plant FMU (``mtn-fmu margins``).

An adaptive controller is judged by how much plant change, sensor imperfection and loop
delay it takes before it stops tracking. :func:`run_margins` co-simulates a controller FMU
(with a parameter set) against a plant FMU over the cases of :func:`margin_cases`, each on
every scenario of the study (the paper's unit step and sine by default):

========== ===========================================================================
group      cases
========== ===========================================================================
nominal    the plant as it is
plant      each plant constant alone times 0.5, 0.67, 1.5 and 2
monte      all constants at once, each uniform within +-30 % (200 seeded variants)
noise      white Gaussian noise on the measured output, std 1e-6, 1e-5, 1e-4
quantise   the measured output rounded to 16 bits over the travel
delay      1, 2 and 3 extra samples of loop delay
u_limit    ``u`` limited to +-0.5 (a valve's range)
========== ===========================================================================

Each run gives the metrics of :func:`mtn_fmu.studies.scenario.scenario_metrics` (RMSE, final error,
mean error and ``u`` ripple over the second half, peak ``|u|``) or the time at which it
stopped (diverged), and is judged by :class:`MarginTargets` against the nominal run of its
scenario. The runs go through the sweep machinery (:func:`mtn_fmu.studies.sweep.run_tasks`: local
worker processes or a Dask cluster; a run whose worker crashes or that overruns its timeout
misses its targets, the others go on). Written to the output directory: ``margins.csv``
(every run), ``margins.md`` (the summary by group and scenario, then every failing run)
and ``margins.png``, atomically; the previous ones are removed when a study starts.

The output directory is locked for the study (a second one into it refuses) and keeps a
journal (``margins.json``, ``runs.jsonl``, :class:`mtn_fmu.studies.journal.Journal`): the
same study again resumes, redoing only the runs not done (and those that crashed or timed
out); another study there starts afresh. Interrupted (SIGINT, SIGTERM), the study writes
``margins.csv`` of the runs done and a ``margins.md`` saying it is incomplete, no verdict.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import math
import os
import re
import signal
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mtn_fmu.cosim.loader import read_description
from mtn_fmu.errors import InputError
from mtn_fmu.outputs import OutputLock, atomic_write_text, remove_outputs
from mtn_fmu.paper import Scenario as StudyScenario
from mtn_fmu.parameter_file import read_parameter_file
from mtn_fmu.parameters import ParameterValue
from mtn_fmu.reference import SineReference, StepReference
from mtn_fmu.studies.journal import Journal
from mtn_fmu.studies.margins_records import (
    GROUPS,
    MarginCase,
    MarginRow,
    MarginSpec,
    MarginsResult,
    MarginTargets,
)
from mtn_fmu.studies.margins_report import (
    _plot,
    _rows,
    _summary,
    _write_csv,
)
from mtn_fmu.studies.runs import (
    FAILED,
    RunOutcome,
    RunTask,
    StudyInterrupted,
    SweepRun,
    check_run_timeout,
    run_tasks,
)
from mtn_fmu.studies.scenario import (
    Connections,
    FmuSetup,
    MeasurementSpec,
    NoiseSpec,
    RunSettings,
    Scenario,
)
from mtn_fmu.studies.scenario import plant_interface as scenario_interface

__all__ = [
    "GROUPS",
    "MarginCase",
    "MarginRow",
    "MarginSpec",
    "MarginTargets",
    "MarginsResult",
    "TunedStudy",
    "margin_cases",
    "plant_constants",
    "run_margins",
    "tuned_study",
]


def _initial_state(name: str) -> bool:
    """Whether a parameter's name says it is an initial state (``x0..``, ``.._0``,
    ``.._start``, ``theta0``-like), not a physical constant."""

    return bool(
        name.startswith("x0") or name.endswith(("_0", "_start")) or re.fullmatch(r"[a-z]+0", name)
    )


def plant_constants(plant_fmu: str | Path) -> dict[str, float]:
    """The plant's physical constants: its Real parameters with a finite, non-zero start
    value, without the initial state (names starting ``x0``, ending ``_0`` or ``_start``,
    or a lower-case word and ``0``)."""

    md = read_description(plant_fmu)  # a refused archive or no FMU: FmuLoadError
    out = {}
    for v in md.modelVariables:
        real = v.type in ("Real", "Float64")  # FMI 2.0, FMI 3.0
        if v.causality != "parameter" or not real or _initial_state(v.name):
            continue
        value = float(v.start) if v.start is not None else math.nan
        if math.isfinite(value) and value != 0.0:
            out[v.name] = value
    return out


def margin_cases(spec: MarginSpec, constants: Mapping[str, float]) -> list[MarginCase]:
    """The cases of the study, in table order (see the module docstring)."""
    cases = [MarginCase("nominal", "nominal")]
    for name, value in constants.items():
        for f in spec.factors:
            cases.append(MarginCase("plant", f"{name} x{f:g}", ((name, value * f),)))
    rng = np.random.default_rng(spec.seed)
    for i in range(spec.monte_carlo_runs):
        draws = rng.uniform(1 - spec.spread, 1 + spec.spread, len(constants))
        values = tuple((n, v * d) for (n, v), d in zip(constants.items(), draws, strict=True))
        cases.append(MarginCase("monte_carlo", f"variant {i}", values))
    for j, std in enumerate(spec.noise_levels):
        cases.append(
            MarginCase("noise", f"noise std {std:g}", noise_std=std, noise_seed=spec.seed + j + 1)
        )
    cases.append(
        MarginCase(
            "quantisation",
            f"{spec.quantization_bits} bits over {spec.travel:g}",
            quantization=spec.quantization,
        )
    )
    for d in spec.delays:
        cases.append(MarginCase("delay", f"{d} sample(s) of delay", delay=d))
    if spec.u_range is not None:
        lo, hi = spec.u_range
        cases.append(
            MarginCase(
                "u_limit",
                f"u in [{lo:.4g}, {hi:.4g}]",
                controller_parameters=(("control.u_min", lo), ("control.u_max", hi)),
            )
        )
        return cases
    limit = spec.u_limit
    cases.append(
        MarginCase(
            "u_limit",
            f"|u| <= {limit:g}",
            controller_parameters=(("control.u_min", -limit), ("control.u_max", limit)),
        )
    )
    return cases


def _base_scenario(
    study: StudyScenario,
    controller_fmu: Path,
    plant_fmu: Path,
    controller_parameters: Mapping[str, ParameterValue],
    plant_parameters: Mapping[str, ParameterValue],
    connections: Connections,
    plant_interface: str | None = None,
    me_tolerance: float | None = None,
) -> Scenario:
    control = connections.controller_to_plant[0][0]
    return Scenario(
        name=study.name,
        controller=FmuSetup(
            "controller",
            path=controller_fmu,
            parameters=tuple(controller_parameters.items()),
            record=(control,),
        ),
        plant=FmuSetup("plant", path=plant_fmu, parameters=tuple(plant_parameters.items())),
        reference=study.reference,
        run=RunSettings(
            stop_time=study.stop_time,
            step_size=study.step_size,
            plant_interface=plant_interface,
            me_tolerance=me_tolerance,
        ),
        connections=connections,
    )


def run_margins(
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    *,
    spec: MarginSpec | None = None,
    targets: MarginTargets | None = None,
    controller_parameters: Mapping[str, ParameterValue] | None = None,
    plant_parameters: Mapping[str, ParameterValue] | None = None,
    connections: Connections | None = None,
    constants: Mapping[str, float] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    output_dir: str | Path | None = None,
    progress: bool = False,
    title: str = "",
    run_timeout: float | None = None,
    overwrite: bool = False,
    note: Callable[[str], None] | None = None,
    plant_interface: str | None = None,
    me_tolerance: float | None = None,
) -> MarginsResult:
    """Run the study and judge every run.

    Parameters
    ----------
    controller_fmu, plant_fmu : path
        FMI 2.0 or 3.0 co-simulation FMUs (the native ones run in cosimulate's native loop,
        many times faster).
    spec, targets : MarginSpec, MarginTargets, optional
        What to vary and what each run must meet (defaults: the full study).
    controller_parameters, plant_parameters : mapping, optional
        Start values, by variable name (the setup under study); the cases' own values
        (a plant constant, the ``u`` limit) are set on top.
    connections : mtn_fmu.studies.scenario.Connections, optional
        By variable name; default ``y -> y``, ``u -> u``, ``y_ref``.
    constants : mapping, optional
        The plant constants to vary and their nominal values (default: every physical
        constant of the plant FMU, :func:`plant_constants`, with ``plant_parameters``
        applied).
    workers, scheduler : int, str, optional
        As :func:`mtn_fmu.studies.sweep.run_tasks`.
    output_dir : path, optional
        Where ``margins.csv``, ``margins.md`` and ``margins.png`` go, and the journal that
        lets the same study resume (none if ``None``). Locked for the study.
    progress : bool
        A progress bar (``tqdm``).
    title : str
        The heading of ``margins.md`` (a model-exchange plant's interface appended).
    run_timeout : float, optional
        Seconds a run may take before it is killed (it then misses its targets); default
        :func:`mtn_fmu.studies.runs.default_run_timeout`.
    overwrite : bool
        Discard the runs an earlier study kept in ``output_dir`` (else the same study
        resumes, another one starts afresh).
    note : callable, optional
        Called with a sentence when runs are taken from the journal or redone, or another
        study's journal is discarded.
    plant_interface, me_tolerance : optional
        How the plant runs (``"cs"``, ``"me"``; default co-simulation where the plant FMU
        has it) and CVODE's relative tolerance for a model-exchange plant, as a scenario's
        ``[run]`` table takes them.

    Raises
    ------
    ValueError, mtn_fmu.cosim.FmuLoadError
        An FMU is missing or unusable, a name is unknown (raised by the nominal run, before
        the study).
    mtn_fmu.errors.InputError
        The output directory is not writable or is in use by another run.
    StudyInterrupted
        SIGINT or SIGTERM, after the runs done were written (``kept`` says where).
    """

    spec = spec or MarginSpec()
    targets = targets or MarginTargets()
    check_run_timeout(run_timeout)
    controller_fmu, plant_fmu = Path(controller_fmu), Path(plant_fmu)
    for path in (controller_fmu, plant_fmu):
        if not path.is_file():
            raise InputError(f"FMU not found: {path}")
    connections = connections or Connections()
    plant_parameters = dict(plant_parameters or {})
    if constants is None:
        constants = {**plant_constants(plant_fmu)}
        constants.update(
            {k: float(v) for k, v in plant_parameters.items() if k in constants}  # type: ignore[arg-type]
        )
    cases = margin_cases(spec, constants)
    bases = {
        s.name: _base_scenario(
            s,
            controller_fmu,
            plant_fmu,
            dict(controller_parameters or {}),
            plant_parameters,
            connections,
            plant_interface,
            me_tolerance,
        )
        for s in spec.scenarios
    }
    ran = scenario_interface(next(iter(bases.values())), plant_fmu)
    if ran.startswith("model"):
        title = f"{title} (the plant through {ran})"
    tasks = []
    index = 0
    for case in cases:
        for base in bases.values():
            scenario = base.with_changes(
                controller_parameters=dict(case.controller_parameters),
                plant_parameters=dict(case.plant_parameters),
                noise=NoiseSpec(std=case.noise_std, seed=case.noise_seed),
                measurement=MeasurementSpec(delay=case.delay, quantization=case.quantization),
            )
            run = SweepRun(index, (("case", index),))
            tasks.append(RunTask(scenario, run, str(controller_fmu), str(plant_fmu)))
            index += 1
    with contextlib.ExitStack() as stack:
        journal = None
        outcomes: dict[int, RunOutcome] = {}
        if output_dir is not None:
            out = Path(output_dir)
            stack.enter_context(OutputLock(out))  # checks that it is writable first
            journal = Journal(out, "margins.json", "margins study")
            fingerprint = _fingerprint(tasks, controller_fmu, plant_fmu)
            manifest = {"controller": str(controller_fmu), "plant": str(plant_fmu), "title": title}
            outcomes = journal.open(fingerprint, manifest, overwrite=overwrite, restart_other=True)
            stack.enter_context(journal)
            if note is not None and journal.restarted:
                note(f"{out} held another margins study's journal: starting afresh")
            if note is not None and outcomes:
                note(
                    f"resuming: {len(outcomes)} of {len(tasks)} runs kept in {journal.path} "
                    "(--overwrite to start afresh)"
                )
            if note is not None and journal.redo:
                note(journal.redo_note())
            remove_outputs(*(out / name for name in REPORTS))  # no stale verdict survives
        return _run_study(
            tasks,
            cases,
            list(bases),
            outcomes,
            journal,
            spec=spec,
            targets=targets,
            workers=workers,
            scheduler=scheduler,
            run_timeout=run_timeout,
            progress=progress,
            title=title,
        )


#: The reports of a study, removed when one starts.
REPORTS = ("margins.csv", "margins.md", "margins.png")


def _fmu_digest(path: Path) -> str:
    """What an FMU is, for the journal: its files' contents, without what a rebuild of the
    same sources changes (the zip's dates, the model description's date and GUID)."""
    h = hashlib.sha256()
    try:
        with zipfile.ZipFile(path) as z:
            for name in sorted(z.namelist()):
                data = z.read(name)
                if name == "modelDescription.xml":
                    data = re.sub(
                        rb'\s(generationDateAndTime|guid|instantiationToken)="[^"]*"', b"", data
                    )
                h.update(name.encode() + b"\0" + data + b"\0")
    except (OSError, zipfile.BadZipFile):
        h.update(path.read_bytes())
    return h.hexdigest()


def _fingerprint(tasks: Sequence[RunTask], controller: Path, plant: Path) -> str:
    """The study's runs, the FMUs by content (a rebuild into another directory resumes)."""
    text = repr([(t.run, t.scenario) for t in tasks])
    for path in (controller, plant):
        text = text.replace(repr(path), _fmu_digest(path)).replace(str(path), "")
    return hashlib.sha256(text.encode()).hexdigest()


def _run_study(
    tasks: Sequence[RunTask],
    cases: Sequence[MarginCase],
    scenarios: Sequence[str],
    outcomes: dict[int, RunOutcome],
    journal: Journal | None,
    *,
    spec: MarginSpec,
    targets: MarginTargets,
    workers: int | None,
    scheduler: str | None,
    run_timeout: float | None,
    progress: bool,
    title: str,
) -> MarginsResult:
    """Run the tasks not in ``outcomes`` (the nominal ones first), judge, write."""
    t0 = time.perf_counter()
    first = len(scenarios)
    bar = tqdm(
        total=len(tasks), initial=len(outcomes), unit="run", disable=None if progress else True
    )

    def sink(outcome: RunOutcome) -> None:
        if journal is not None:
            journal.append(outcome)
        outcomes[outcome.index] = outcome
        bar.update(1)

    def todo(part: Sequence[RunTask]) -> list[RunTask]:
        return [t for t in part if t.run.index not in outcomes]

    interrupted: KeyboardInterrupt | None = None
    try:
        # the nominal runs first, in worker processes: an unusable FMU or name raises here
        run_tasks(todo(tasks[:first]), sink, workers=workers, run_timeout=run_timeout)
        for task in tasks[:first]:
            outcome = outcomes[task.run.index]
            if outcome.status == FAILED and outcome.stopped_at is None:
                raise InputError(
                    f"margins: the nominal {task.scenario.name} run failed: {outcome.message}"
                )
        run_tasks(
            todo(tasks[first:]), sink, workers=workers, scheduler=scheduler, run_timeout=run_timeout
        )
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM through stop_on_signals
        interrupted = exc
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    out = journal.directory if journal is not None else None
    if interrupted is not None:
        finished = [t for t in tasks if t.run.index in outcomes]
        kept = f"{len(finished)} of {len(tasks)} runs done"
        if out is not None:
            rows = _rows(finished, cases, scenarios, outcomes, targets, spec.u_bound)
            _write_csv(out / "margins.csv", rows)
            atomic_write_text(
                out / "margins.md",
                f"# Margins{': ' + title if title else ''}\n\n**Incomplete**: interrupted "
                f"after {kept}; no verdict. The runs done are in margins.csv; run the same "
                "command again to resume.\n",
            )
            kept += f", kept in {out / 'runs.jsonl'} and margins.csv (margins.md: incomplete)"
        signum = getattr(interrupted, "signum", signal.SIGINT)
        raise StudyInterrupted(
            signum,
            f"interrupted ({signal.Signals(signum).name}): {kept}; run the same command again "
            "to resume" + ("" if out is not None else " (with an output directory)"),
        ) from None

    rows = _rows(tasks, cases, scenarios, outcomes, targets, spec.u_bound)
    summary = _summary(rows, spec, targets, title)
    used = 1 if len(tasks) <= first + 1 else (workers or _cpu_count())
    result = MarginsResult(tuple(rows), summary, None, wall, used)
    if out is not None:
        _write_csv(out / "margins.csv", rows)
        _plot(out / "margins.png", rows, targets, title)
        atomic_write_text(out / "margins.md", summary)
        result = dataclasses.replace(result, output_dir=out)
    return result


@dataclass(frozen=True)
class TunedStudy:
    """The margins study of a plant commissioned by ``mtn-fmu tune``, from its file."""

    spec: MarginSpec
    targets: MarginTargets
    controller_parameters: dict[str, ParameterValue]
    structure: Any  #: mtn_fmu.parameters.ControllerStructure
    connections: Connections
    plant: str  #: the plant FMU's file name, as the file records it


def tuned_study(path: str | Path, quick: bool = False) -> TunedStudy:
    """The study for the plant a parameters file of ``mtn-fmu tune`` was made for: its
    controller values and structure, its connections, and cases scaled to the plant:

    * the scenarios are the check's step of ``y_step`` from the output at rest and its sine
      (0.4 ``y_step`` around the middle of the move at the frequency it was checked at),
      at the file's sample time;
    * noise of 1e-6, 1e-5, 1e-4 times ``y_step``; 16 bits over ``4 y_step``;
    * the ``u`` limit case: the input range narrowed by 12.5 % of its span at each end;
    * targets in proportion: final and mean errors within 4 % of ``y_step`` (the check's
      sine target, 10 % of its amplitude; its step target is 1 %), ``u`` ripples in
      proportion to the input span (the hydraulic study's over its span of 10).

    ``quick``: as :meth:`MarginSpec.quick` (two factors, four variants, two noise levels,
    the largest delay), the sine one period after its transient.

    Raises
    ------
    ValueError
        The file is not a parameters file of ``mtn-fmu tune`` (no ``[tune]`` table with
        the step, the output at rest, the sample time and the input range).
    """
    path = Path(path)
    tuned = read_parameter_file(path)
    table = tuned.record
    need = ("y_step", "output_at_rest", "sample_time", "u_limits", "connections")
    missing = [k for k in need if k not in table]
    if missing or tuned.structure is None:
        raise InputError(
            f"{path} is not a file of mtn-fmu tune (its [tune] table lacks "
            f"{', '.join(missing) or '[structure]'}); --parameters needs one"
        )
    y_step, y0, h = (
        float(table["y_step"]),
        float(table["output_at_rest"]),
        float(table["sample_time"]),
    )
    lo, hi = (float(v) for v in table["u_limits"])
    step_time = float(table.get("step_time", 100.0 / float(table.get("bandwidth", 1.0 / h))))
    omega = float(table.get("sine_omega", float(table.get("bandwidth", 1.0)) / 12.0))
    phase = float(table.get("sine_phase", 0.0))  # the check's: from its lowest point, at rest
    period = 2.0 * math.pi / omega
    sine_time = float(table.get("sine_time", step_time + 2.0 * period))
    if quick:
        sine_time = min(sine_time, step_time + period)
    whole = lambda t: h * max(1, round(t / h))  # noqa: E731 - whole samples
    scenarios = (
        StudyScenario(
            "step", f"step of {y_step:g}", StepReference(y0 + y_step), whole(step_time), h
        ),
        StudyScenario(
            "tracking",
            f"sine 0.4 x {y_step:g} at {omega:.3g} rad/s",
            SineReference(y0 + 0.5 * y_step, 0.4 * y_step, omega, phase),
            whole(sine_time),
            h,
        ),
    )
    span = hi - lo
    base = MarginSpec.quick() if quick else MarginSpec()
    spec = dataclasses.replace(
        base,
        noise_levels=tuple(level * y_step for level in base.noise_levels),
        travel=4.0 * y_step,
        scenarios=scenarios,
        u_range=(lo + 0.125 * span, hi - 0.125 * span),
        u_limit=max(abs(lo), abs(hi)),
    )
    defaults = MarginTargets()
    targets = MarginTargets(
        final_error=0.04 * y_step,
        plant_rmse_ratio=defaults.plant_rmse_ratio,
        nominal_ripple=defaults.nominal_ripple * span / 10.0,
        moderate_noise=defaults.moderate_noise * y_step,
        noise_rmse_ratio=defaults.noise_rmse_ratio,
        noise_ripple=defaults.noise_ripple * span / 10.0,
        mean_error=0.04 * y_step,
    )
    out_name, in_name = _connection_names(table["connections"])
    connections = Connections(
        plant_to_controller=((out_name, "y"),), controller_to_plant=(("u", in_name),)
    )
    return TunedStudy(
        spec, targets, dict(tuned.values), tuned.structure, connections, str(table.get("plant", ""))
    )


def _connection_names(pairs: Sequence[str]) -> tuple[str, str]:
    """``(plant output, plant input)`` of the file's ``["out -> y", "u -> in"]``."""
    try:
        out_name = pairs[0].split("->")[0].strip()
        in_name = pairs[1].split("->")[1].strip()
    except (IndexError, AttributeError) as exc:
        raise InputError(f"the file's connections {pairs!r} are not 'out -> y', 'u -> in'") from exc
    return out_name, in_name


def _cpu_count() -> int:
    return os.cpu_count() or 1
