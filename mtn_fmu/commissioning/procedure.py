"""The whole procedure (:func:`tune`): experiments, design, check; a failed check retried
at a lower bandwidth; the design that passed most runs kept."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from controller_fmu.native.build import build_native_fmu, controller_model
from controller_fmu.native.toolchain import LINUX64
from mtn_fmu.commissioning.check import (
    CheckRun,
    check,
)
from mtn_fmu.commissioning.clock import Clock
from mtn_fmu.commissioning.design import (
    Design,
    bandwidth_floor,
    design,
)
from mtn_fmu.commissioning.experiments import (
    MAX_SAMPLES,
    SampleTimeTooShortError,
    identify,
)
from mtn_fmu.commissioning.identification import (
    Findings,
)
from mtn_fmu.commissioning.plant import (
    PlantRunner,
)
from mtn_fmu.commissioning.report import (
    TuneResult,
)
from mtn_fmu.commissioning.request import (
    SAMPLE_RATIO,
    UNSTABLE_MARGIN,
    TuneError,
    TuneInputError,
    TuneRequest,
)
from mtn_fmu.cosim.loader import FmuLoadError, read_description

__all__ = [
    "tune",
]


def _step_size(request: TuneRequest) -> float:
    if request.sample_time is not None:
        return request.sample_time
    try:
        md = read_description(request.plant_fmu)
    except FmuLoadError as exc:  # not a zip, a refused archive, no or a bad description
        raise TuneInputError(str(exc)) from exc
    ex = md.defaultExperiment
    return float(ex.stepSize) if ex is not None and ex.stepSize else 1e-3


def _identify_at(request: TuneRequest, h: float, clock: Clock) -> Findings:
    """:func:`identify` at the sample time ``h``, or at 8 and 64 times it for a plant too
    slow to settle within :data:`MAX_SAMPLES` samples (unless the user chose ``h``)."""
    for attempt in range(3):
        with PlantRunner(request, h) as runner:
            runner.clock = clock
            try:
                return identify(runner, request)
            except SampleTimeTooShortError as exc:
                if request.sample_time is not None or attempt == 2:
                    raise TuneError(
                        f"the output does not settle within {MAX_SAMPLES} samples "
                        f"({float(exc.args[0]):.4g} s of plant time) at the sample time {h:g} "
                        "s: give a longer sample_time"
                    ) from exc
        h *= 8.0
        clock.enter(f"the plant is slow: the experiments again, sampling at {h:g} s")
    raise AssertionError("unreachable")


def tune(
    request: TuneRequest,
    *,
    retries: int = 4,
    work_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> TuneResult:
    """Experiments, design, check; at a lower bandwidth (times 0.6) after a failed check,
    up to ``retries`` times, never below what the identified plant needs
    (:func:`~mtn_fmu.commissioning.design.bandwidth_floor`). Every stage prints a progress
    line (the stage, the plant time so far, the wall time); the whole run is bounded by
    ``request.max_time`` of wall time.

    Raises
    ------
    TuneInputError
        Unusable input (exit 2).
    TuneError
        The experiments did not identify the plant, the plant failed, the input range cannot
        hold the move, or the run took longer than ``max_time`` (exit 1).
    """
    clock = Clock(request.max_time, progress)
    t0 = time.perf_counter()
    if not request.plant_fmu.is_file():
        raise TuneInputError(f"FMU not found: {request.plant_fmu}")
    h = _step_size(request)
    clock.enter("experiments: the rest run, the step test, the doublets ...")
    findings = _identify_at(request, h, clock)
    h = findings.sample_time
    needed = UNSTABLE_MARGIN * findings.unstable_rate
    if request.sample_time is None and needed > SAMPLE_RATIO / h:
        # the unstable pole needs a faster loop than the FMU's step allows: sample faster
        h = SAMPLE_RATIO / (2.0 * needed)
        clock.enter(
            f"unstable pole at {findings.unstable_rate:.3g} 1/s: the experiments again, "
            f"sampling at {h:.3g} s"
        )
        with PlantRunner(request, h) as runner:
            runner.clock = clock
            findings = identify(runner, request)
    clock.enter("the design ...")
    base = design(findings, request)
    if findings.move_derived:
        clock.say(f"the move, derived from the plant: {findings.move:.4g}")
    floor = bandwidth_floor(findings)
    with tempfile.TemporaryDirectory(prefix="mtn-fmu-tune-", dir=work_dir) as tmp:
        clock.enter(f"building the native controller for n = {findings.order} ...")
        controller = build_native_fmu(
            controller_model(base.structure), tmp, 2, platforms=(LINUX64,)
        )
        attempts: list[tuple[float, tuple[str, ...]]] = []
        current = base
        best: tuple[Design, list[CheckRun]] | None = None
        note = ""
        for attempt in range(retries + 1):
            clock.enter(f"the check at {current.bandwidth:.4g} rad/s (attempt {attempt + 1}) ...")
            runs = check(current, findings, request, controller, clock)
            failed = tuple(r.name for r in runs if not r.passed)
            attempts.append((current.bandwidth, failed))
            # the design kept is the one that passed most runs (the faster, of equals)
            if best is None or sum(r.passed for r in runs) > sum(r.passed for r in best[1]):
                best = (current, runs)
            if not failed:
                break
            if attempt == retries:
                note = f"no retry left ({retries} retries)"
                break
            lower = current.bandwidth * 0.6
            if lower < floor:
                note = (
                    f"not retried below {current.bandwidth:.4g} rad/s: {lower:.4g} rad/s is "
                    f"below what the identified plant needs ({floor:.4g} rad/s)"
                )
                break
            try:
                current = design(findings, request, lower)
            except TuneError as exc:  # no design at the lower bandwidth: the best so far stands
                note = f"no design at {lower:.4g} rad/s: {exc}"
                break
    current, runs = best
    return TuneResult(
        request,
        findings,
        current,
        tuple(runs),
        tuple(attempts),
        time.perf_counter() - t0,
        note,
    )
