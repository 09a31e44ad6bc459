"""Reference shaping on the hydraulic plant: a step within the input's headroom without
lagging slow references (``reference.max_rate``, ``reference.max_accel``,
``reference.lead``; :mod:`mtn_fmu.shaping`).

The plant and the controller are the defaults (the paper's servo-hydraulic plant, its
prior model); the actuator is taken to allow ``|u| <= U_MAX`` around the step's
``Y_STEP``. Four designs of the reference, each run on a step of ``Y_STEP`` and on sines
``Y_STEP/2 - 0.4 Y_STEP cos(omega t)`` (from rest at a turning point):

* the default prefilter (400 rad/s, no limits): its step needs far more than ``U_MAX``;
* the slow prefilter: the fastest bandwidth whose step stays within ``U_MAX`` (found by
  bisection on the closed loop), which then lags every sine by ``~ m omega / w``;
* shaped: the prefilter at 400 rad/s fed through the rate- and acceleration-limited filter;
  the ratio of the limits from the prior model ``u = (x_d^(n) - A_n) / B_n`` and the bounds
  of :func:`mtn_fmu.shaping.derivative_bounds` (80 % of the headroom to the rate term),
  both scaled by bisection until the step's ``max |u|`` is ``U_MAX`` (as the slow
  prefilter's bandwidth); the bound itself is printed;
* shaped with ``reference.lead = 2``: the same, with the prefilter's lag made up for.

``python -m examples.shaping_demo`` prints the table; :func:`run` returns it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from mtn_fmu import MTNController, MTNParameters, simulate_closed_loop
from mtn_fmu.parameters import HYDRAULIC_A_OVER_B, HYDRAULIC_INV_B
from mtn_fmu.reference import SineReference, StepReference
from mtn_fmu.shaping import derivative_bounds, input_bound
from plant_models import HydraulicServo

U_MAX = 0.25  #: the actuator's headroom |u| <= U_MAX taken for the demo
Y_STEP = 1.0  #: the step (the paper's unit step)
STEP_AT = 0.01  #: s: the observer settles first
OMEGAS = (1.0, 5.0, 10.0)  #: rad/s, the sines
SINE_SETTLE = 1.0  #: s: each sine is judged over one period after this
STEP_SECONDS = 1.0


@dataclass(frozen=True)
class Row:
    """One design's figures."""

    name: str
    changes: dict[str, Any]
    step_peak_u: float  #: max |u| on the step
    step_overshoot: float  #: max(y) - Y_STEP, relative to Y_STEP
    step_settle: float  #: s after STEP_AT until |y - Y_STEP| <= 1 % of Y_STEP for good
    sine_error: tuple[float, ...]  #: max |y - y_ref| after SINE_SETTLE / amplitude, per omega
    sine_peak_u: tuple[float, ...]  #: max |u| on each sine
    u_bound: float  #: the prior model's bound on max |u| (shaped designs; else nan)


def _params(changes: dict[str, Any]) -> MTNParameters:
    return MTNParameters().replace(changes)


def step_run(changes: dict[str, Any], seconds: float = STEP_SECONDS) -> tuple[float, float, float]:
    """Peak ``|u|``, overshoot and settling time of the step of ``Y_STEP``."""
    ref = StepReference(Y_STEP, STEP_AT, 0.0)
    res = simulate_closed_loop(
        MTNController(params=_params(changes)), HydraulicServo(), ref, seconds
    )
    t, y, u = res["time"], res["y"], res["u"]
    outside = np.flatnonzero(np.abs(y - Y_STEP) > 0.01 * Y_STEP)
    settle = t[outside[-1] + 1] - STEP_AT if len(outside) and outside[-1] + 1 < len(t) else np.inf
    return float(np.max(np.abs(u))), float((np.max(y) - Y_STEP) / Y_STEP), float(settle)


def sine_run(changes: dict[str, Any], omega: float) -> tuple[float, float]:
    """Tracking error after the transient (relative to the amplitude) and peak ``|u|``."""
    amplitude = 0.4 * Y_STEP
    # from a turning point, the plant at rest there: what is judged is the lag, not a start
    ref = SineReference(0.5 * Y_STEP, amplitude, omega, -0.5 * np.pi)
    ctrl = MTNController(params=_params({**changes, "reference.start": "reference"}))
    plant = HydraulicServo(x0=np.array([0.5 * Y_STEP - amplitude, 0.0, 0.0]))
    seconds = round((SINE_SETTLE + 2 * np.pi / omega) / 1e-2) * 1e-2
    res = simulate_closed_loop(ctrl, plant, ref, seconds)
    late = res["time"] > SINE_SETTLE
    error = np.max(np.abs(res["y"][late] - res["y_ref"][late])) / amplitude
    return float(error), float(np.max(np.abs(res["u"])))


def slow_bandwidth(u_max: float = U_MAX, low: float = 1.0, high: float = 400.0) -> float:
    """The fastest prefilter bandwidth whose step keeps ``|u| <= u_max`` (bisection, 1 %)."""
    while high / low > 1.01:
        mid = (low * high) ** 0.5
        if step_run({"reference.bandwidth": mid}, 0.3)[0] <= u_max:
            low = mid
        else:
            high = mid
    return low


def u_bound(max_rate: float, max_accel: float, lead: int, bandwidth: float = 400.0) -> float:
    """The prior model's bound on ``|u|`` for the shaped step (:func:`input_bound`)."""
    bounds = derivative_bounds(max_rate, max_accel, bandwidth, 4, 3, lead)
    return input_bound(HYDRAULIC_A_OVER_B, HYDRAULIC_INV_B, Y_STEP, bounds)


def shaped_limits(lead: int, u_max: float = U_MAX) -> tuple[float, float]:
    """``(max_rate, max_accel)``: their ratio from the bound (80 % of the headroom to the
    rate term, the rest to the acceleration and jerk terms), scaled by bisection until the
    step's ``max |u|`` is ``u_max`` (1 %)."""
    a1, a2, a3 = (abs(a) for a in HYDRAULIC_A_OVER_B)
    room = u_max - a1 * Y_STEP
    jerk_per_accel = derivative_bounds(0.0, 1.0, 400.0, 4, 3)[2]
    rate = 0.8 * room / a2
    accel = 0.2 * room / (a3 + abs(HYDRAULIC_INV_B) * jerk_per_accel)
    low, high = 0.01, 100.0
    while high / low > 1.01:
        mid = (low * high) ** 0.5
        changes = {"reference.max_rate": rate * mid, "reference.max_accel": accel * mid}
        if step_run({**changes, "reference.lead": lead}, 0.3)[0] <= u_max:
            low = mid
        else:
            high = mid
    return rate * low, accel * low


def designs() -> list[tuple[str, dict[str, Any]]]:
    """The four designs of the reference, as parameter changes."""
    w_slow = slow_bandwidth()
    out = [
        ("default prefilter 400 rad/s", {}),
        (f"slow prefilter {w_slow:.1f} rad/s", {"reference.bandwidth": w_slow}),
    ]
    for lead in (0, 2):
        rate, accel = shaped_limits(lead)
        changes = {"reference.max_rate": rate, "reference.max_accel": accel}
        out.append(
            (f"shaped V={rate:.3g} A={accel:.3g} lead {lead}", {**changes, "reference.lead": lead})
        )
    return out


def run(omegas: tuple[float, ...] = OMEGAS) -> list[Row]:
    """Every design on the step and the sines."""
    rows = []
    for name, changes in designs():
        peak, overshoot, settle = step_run(changes)
        sines = [sine_run(changes, omega) for omega in omegas]
        rows.append(
            Row(
                name,
                changes,
                peak,
                overshoot,
                settle,
                tuple(s[0] for s in sines),
                tuple(s[1] for s in sines),
                _bound(changes),
            )
        )
    return rows


def _bound(changes: dict[str, Any]) -> float:
    if "reference.max_rate" not in changes:
        return float("nan")
    rate, accel = changes["reference.max_rate"], changes["reference.max_accel"]
    return u_bound(rate, accel, changes["reference.lead"])


def table(rows: list[Row], omegas: tuple[float, ...] = OMEGAS) -> str:
    """The figures as a Markdown table."""
    head = "| design | step: max abs(u) (bound) | overshoot | settled (1 %) |"
    head += "".join(f" sine {w:g} rad/s: error, max abs(u) |" for w in omegas)
    lines = [head, "|" + "---|" * (4 + len(omegas))]
    for r in rows:
        bound = "" if np.isnan(r.u_bound) else f" ({r.u_bound:.3f})"
        cells = [r.name, f"{r.step_peak_u:.4f}{bound}", f"{100 * r.step_overshoot:.3f} %"]
        cells.append(f"{r.step_settle * 1e3:.1f} ms")
        cells += [
            f"{100 * e:.3g} %, {u:.4f}" for e, u in zip(r.sine_error, r.sine_peak_u, strict=True)
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.parse_args(argv)
    print(f"hydraulic plant, step of {Y_STEP:g}, sines {Y_STEP / 2:g} - {0.4 * Y_STEP:g} cos(w t);")
    print(
        f"headroom |u| <= {U_MAX:g}; sine error: max |y - y_ref| over the period after "
        f"{SINE_SETTLE:g} s, relative to the amplitude"
    )
    print(table(run()))


if __name__ == "__main__":
    main()
