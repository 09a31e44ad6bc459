"""The check of a design in co-simulation against the plant FMU (:func:`check`): a step of
``y_step`` (its error after settling within 1 % of it), a sine of ``0.4 y_step`` at the
plant's time scale (its error after the transient within 10 % of its amplitude), ``u`` at
its limit on at most 1 % of the samples where the reference moves, and the robustness
cases: measurement noise, a sample of extra delay, the input gain times 0.5 and 2."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.commissioning.clock import Clock
from mtn_fmu.commissioning.design import (
    CHECK_NOISE,
    LOOP_SHARE,
    SINE_AMPLITUDE,
    SINE_PHASE,
    SINE_SHARE,
    Design,
    plant_time_scale,
)
from mtn_fmu.commissioning.identification import (
    Findings,
)
from mtn_fmu.commissioning.plant import PlantFailureError
from mtn_fmu.commissioning.request import (
    CHECK_SAMPLES,
    TuneRequest,
)
from mtn_fmu.cosim import CosimulationError, cosimulate
from mtn_fmu.reference import SineReference, StepReference
from mtn_fmu.shaping import minimum_time

__all__ = [
    "CHECK_SAMPLES",
    "SATURATION_JUDGED",
    "SATURATION_SETTLE",
    "SATURATION_TARGET",
    "SINE_SAMPLES",
    "SINE_TARGET",
    "STEP_TARGET",
    "CheckRun",
    "SinePlan",
    "check",
    "judged_part",
    "sine_plan",
]


@dataclass(frozen=True)
class CheckRun:
    """One co-simulation of the check."""

    name: str
    passed: bool
    failures: tuple[str, ...]
    metrics: dict[str, float]
    stopped_at: float | None = None
    #: time, y_ref, the plant output and u at every point (what the run recorded)
    trace: NDArray[np.void] | None = field(default=None, repr=False, compare=False)


#: The longest sine run of the check [samples] (the longest step run: CHECK_SAMPLES).
SINE_SAMPLES = 100_000

#: The check's targets: the step's error after settling (over the run's last 10 %), a
#: fraction of the step; the sine's after the transient (over its last period), a fraction
#: of its amplitude.
STEP_TARGET = 0.01
SINE_TARGET = 0.1

#: The saturation criterion: the share of the samples at which ``u`` sits at its clip (the
#: controller clips the command exactly to ``u_min`` or ``u_max``, so a sample there is one
#: at which the command left the range: the FMU's ``saturated``), over the part of the run
#: where the reference moves: the step's shaped move and :data:`SATURATION_SETTLE` loop time
#: constants after it, the sine's judged period. At most this share on the step and the
#: sine (what the user will run); printed for every run.
SATURATION_TARGET = 0.01

#: Loop time constants after the step's shaped move that the saturation criterion covers.
SATURATION_SETTLE = 10.0


@dataclass(frozen=True)
class SinePlan:
    """The check's sine: what the user will run at the plant's own time scale."""

    omega: float  #: [rad/s]
    offset: float
    amplitude: float
    transient: int  #: samples before the error is judged
    samples: int
    why: str  #: what set ``omega``
    target: float = math.nan  #: the plant's time scale [rad/s] (``omega`` if not slowed)


def sine_plan(design: Design, findings: Findings, request: TuneRequest) -> SinePlan:
    """The sine of the check: amplitude ``0.4 y_step`` around the middle of the move, at the
    plant's time scale (:func:`plant_time_scale`: the frequency of the slowest identified
    pole or a third of the loop bandwidth, the lower); slower where the input range cannot
    drive it: where the shaping's limits, sized so that a step of ``y_step`` keeps ``u`` in
    its room with half the least identified gain (:func:`shaping_limits`), pass only a
    slower sine with :data:`SINE_SHARE` of them (or, without shaping, where its peak
    ``d^n y/dt^n`` with half the least identified gain leaves the room around the input
    that holds the middle). It starts at its lowest point, at rest (:data:`SINE_PHASE`)."""
    h, n = findings.sample_time, findings.order
    target = plant_time_scale(findings, design.bandwidth)
    if target < LOOP_SHARE * design.bandwidth:
        why = "the slowest identified pole"
    else:
        why = f"{LOOP_SHARE:.3g} of the loop bandwidth"
    omega = target
    amplitude = SINE_AMPLITUDE * design.y_step
    middle = findings.y0 + 0.5 * design.y_step
    if design.max_accel > 0 or design.max_rate > 0:  # what the shaping lets through
        share = SINE_SHARE * (1.0 + 1e-9)  # the design's own sine, not below it by rounding
        drivable = min(
            share * design.max_rate / amplitude if design.max_rate > 0 else math.inf,
            math.sqrt(share * design.max_accel / amplitude) if design.max_accel > 0 else math.inf,
        )
    else:
        u_mid = findings.holding_input(middle)
        room = 0.5 * min(request.u_max - u_mid, u_mid - request.u_min)
        b_low = min(
            [p.input_gain for p in findings.points if p.input_gain > 0],
            default=findings.input_gain,
        )
        drivable = (room * 0.5 * b_low / amplitude) ** (1.0 / n) if room > 0 else 0.0
    if drivable < omega:
        omega = drivable
        why = (
            f"the input range: {drivable / target:.2f} of the plant's time scale, "
            f"{target:.4g} rad/s ({why})"
        )
    transient = _step_samples(design, findings)
    period = 2.0 * math.pi / omega / h if omega > 0 else math.inf
    samples = min(SINE_SAMPLES, transient + math.ceil(2.0 * period))
    return SinePlan(omega, middle, amplitude, transient, samples, why, target)


def _move_time(design: Design) -> float:
    """How long the shaped reference takes to move by ``y_step`` (0 unshaped)."""
    if design.max_accel > 0 or design.max_rate > 0:
        return minimum_time(design.y_step, design.max_rate, design.max_accel)
    return 0.0


def _step_samples(design: Design, findings: Findings) -> int:
    """The step runs' length: 100 time constants of the slower of the loop and the
    prefilter, at least 500 samples, at most :data:`CHECK_SAMPLES`."""

    h = findings.sample_time
    slower = min(design.bandwidth, design.reference_bandwidth)
    return int(min(max(round((_move_time(design) + 100.0 / slower) / h), 500), CHECK_SAMPLES))


def _check_runs(
    design: Design, findings: Findings, plan: SinePlan
) -> list[tuple[str, Any, float, dict[str, Any]]]:
    """``(name, reference, stop time, cosimulate options)`` of the check, its sine from
    ``plan``."""

    y0, dy = findings.y0, design.y_step
    h = findings.sample_time
    steps = _step_samples(design, findings)
    step_time = h * steps
    step = StepReference(y0 + dy)
    sine = SineReference(plan.offset, plan.amplitude, plan.omega, SINE_PHASE)
    noise = np.random.default_rng(1).standard_normal(steps + 1) * CHECK_NOISE * dy
    return [
        ("step", step, step_time, {}),
        ("sine", sine, h * plan.samples, {}),
        ("input gain x0.5", step, step_time, {"drive_scale": 0.5}),
        ("input gain x2", step, step_time, {"drive_scale": 2.0}),
        ("noise 1e-4 of the step", step, step_time, {"measurement_noise": noise}),
        ("1 sample of delay", step, step_time, {"measurement_delay": 1}),
    ]


#: A co-simulation stopped by a call that failed (``fmi2Error``, ``fmi2Fatal``; FMI 3.0
#: alike), not one that an FMU refused (``fmi2Discard``: a diverging loop).
_FAILED_CALL = re.compile(r"status [34] \((error|fatal)\)")

#: The controller refusing a non-finite input: the plant's output (its only FMU input).
_NON_FINITE = re.compile(r"controller: .*non-finite input")

#: The runs the saturation criterion judges (it is printed for all).
SATURATION_JUDGED = ("step", "sine")


def judged_part(signal: NDArray[np.float64], plan: SinePlan, h: float) -> NDArray[np.float64]:
    """The sine run's judged part of ``signal``: its last period, after the transient."""
    period = max(1, round(2.0 * math.pi / plan.omega / h))
    return signal[max(plan.transient, len(signal) - period) :]


def _move_samples(design: Design, findings: Findings) -> int:
    """The samples of a step run the saturation criterion covers: the shaped move and
    :data:`SATURATION_SETTLE` loop time constants after it."""

    move = _move_time(design) + SATURATION_SETTLE / design.bandwidth
    return max(1, math.ceil(move / findings.sample_time))


def check(
    design: Design,
    findings: Findings,
    request: TuneRequest,
    controller_fmu: Path,
    clock: Clock | None = None,
) -> list[CheckRun]:
    """Co-simulate the design against the plant FMU on the check's runs. A step run passes
    if it does not diverge and its error over its last 10 % stays within :data:`STEP_TARGET`
    of the step; the sine if its error over its last period (after the transient) stays
    within :data:`SINE_TARGET` of its amplitude; the step and the sine, moreover, if ``u``
    sits at its limit on at most :data:`SATURATION_TARGET` of the samples where the
    reference moves (``saturated_ratio``, printed for every run). ``clock``: the run's
    wall-time budget, checked before each co-simulation (a progress line each)."""

    values = design.values()
    plan = sine_plan(design, findings, request)
    out = []
    for name, reference, stop, options in _check_runs(design, findings, plan):
        if clock is not None:
            clock.check()
            clock.say(f"  the check's run {name!r} ({stop:.4g} s of plant time) ...")
            clock.plant_time += stop
        try:
            result = cosimulate(
                controller_fmu,
                request.plant_fmu,
                reference,
                stop,
                findings.sample_time,
                plant_to_controller={request.output: "y"},
                controller_to_plant={"u": request.input},
                controller_parameters=values,
                plant_parameters=dict(request.plant_parameters),
                record_controller=("u", "inv_b_hat"),
                plant_interface=request.plant_interface,
                plant_me_settings=request.me_settings,
                **options,
            )
        except CosimulationError as exc:
            at = float(exc.partial["time"][-1]) if exc.partial is not None else None
            if _FAILED_CALL.search(str(exc)):  # fmi2Error/fmi2Fatal: an FMU failed, not the loop
                raise PlantFailureError(
                    f"an FMU failed in the check's run {name!r}: {exc}"
                ) from exc
            partial = exc.partial
            if _NON_FINITE.search(str(exc)) or (
                partial is not None
                and len(partial)
                and not np.all(np.isfinite(partial[request.output]))
            ):  # the plant's output went non-finite: the plant failed, the loop did not diverge
                raise PlantFailureError(
                    f"the plant FMU returned a non-finite {request.output} in the check's run "
                    f"{name!r}: {exc}"
                ) from exc
            out.append(CheckRun(name, False, (f"diverged ({exc})",), {}, at, exc.partial))
            continue
        y, r, u = result[request.output], result["y_ref"], result["u"]
        bad = np.flatnonzero(~np.isfinite(y))
        if len(bad):
            raise PlantFailureError(
                f"the plant FMU returned {request.output} = {float(y[bad[0]])!r} in the check's "
                f"run {name!r} at t = {float(result['time'][bad[0]]):.6g} s of plant time"
            )
        error = np.abs(y - r)
        metrics = {
            "rmse": result.metrics().rmse,
            "final_error": float(error[-1]),
            "u_min": float(np.min(u)),
            "u_max": float(np.max(u)),
            "inv_b_ratio": float(result["inv_b_hat"][-1] * findings.input_gain),
        }
        failures = []
        if name == "sine":
            judged = judged_part(error, plan, findings.sample_time)
            metrics["tracking_error"] = float(np.max(judged))
            metrics["tracking_ratio"] = metrics["tracking_error"] / plan.amplitude
            metrics["omega"] = plan.omega
            metrics["omega_target"] = plan.target
            if not metrics["tracking_ratio"] <= SINE_TARGET:
                failures.append(
                    f"sine error {metrics['tracking_error']:.3g} > {SINE_TARGET:.0%} of its "
                    f"amplitude {plan.amplitude:.3g} at {plan.omega:.3g} rad/s"
                )
        else:
            settled = float(np.max(error[len(error) - max(1, len(error) // 10) :]))
            metrics["settled_error"] = settled
            metrics["settled_ratio"] = settled / design.y_step
            if not settled <= STEP_TARGET * design.y_step:
                failures.append(
                    f"error after settling {settled:.3g} > {STEP_TARGET:.0%} of the step "
                    f"{design.y_step:.3g}"
                )
        window = (
            judged_part(u, plan, findings.sample_time)
            if name == "sine"
            else u[: _move_samples(design, findings)]
        )
        clipped = (window <= request.u_min) | (window >= request.u_max)
        metrics["saturated_ratio"] = float(np.mean(clipped)) if len(window) else 0.0
        if name in SATURATION_JUDGED and not metrics["saturated_ratio"] <= SATURATION_TARGET:
            failures.append(
                f"u at its limit on {metrics['saturated_ratio']:.1%} of the samples "
                f"> {SATURATION_TARGET:.0%} (the command leaves the input range)"
            )
        out.append(CheckRun(name, not failures, tuple(failures), metrics, None, result.data))
    return out
