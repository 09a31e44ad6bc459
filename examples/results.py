"""The README's results table: the package defaults on the paper's two scenarios, in the
pure-Python loop and through the native FMUs, and a hand tuning on the motor-driven link.

Run ``python -m examples.results`` (about half a minute); it prints the table.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

from mtn_fmu import MTNController, MTNParameters, simulate_closed_loop
from mtn_fmu.paper import PAPER_TABLES, SCENARIOS
from mtn_fmu.reference import SineReference, StepReference
from plant_models import (
    HydraulicParameters,
    HydraulicServo,
    ManipulatorParameters,
    motor_driven_link,
)

__all__ = ["main", "manipulator_parameters", "rows"]


def manipulator_parameters() -> MTNParameters:
    """A hand tuning for the motor-driven link at 1 ms (the default design, its own time
    scales and prior 1/B_n): prefilter and error poles 30 rad/s, derivative scales 30^i,
    the linear differentiator at 300 rad/s, u_scale = sigma_4 / B_3, no prior A_3/B_3."""
    b = ManipulatorParameters().input_gain
    return MTNParameters().replace(
        {
            "sample_time": 1e-3,
            "differentiator.bandwidth": 300.0,
            "reference.bandwidth": 30.0,
            "filter.theta": 0.02,
            "control.error_pole": 30.0,
            "scaling.rate": 30.0,
            "scaling.u_scale": 30.0**3 / b,
            "estimator.inv_b_init": 1.0 / b,
            "estimator.a_over_b_init": (0.0, 0.0, 0.0),
        }
    )


def _row(label: str, y: np.ndarray, r: np.ndarray, inv_b: float | None) -> tuple:
    from mtn_fmu.metrics import tracking_metrics

    m = tracking_metrics(y, r)
    return (label, m.rmse, m.mae, m.mape, float(abs(y[-1] - r[-1])), inv_b)


def rows() -> list[tuple]:
    """``(scenario, RMSE, MAE, MAPE %, final error, identified/true 1/B_n)`` of each run."""
    from controller_fmu.native.toolchain import LINUX64
    from mtn_fmu.build import build_native_fmus
    from mtn_fmu.cosim import cosimulate

    true_inv_b = 1.0 / HydraulicParameters().f23
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        controller, plant = build_native_fmus(tmp, None, (2,), (LINUX64,))
        for name in ("step", "tracking"):
            s = SCENARIOS[name]
            loop = simulate_closed_loop(MTNController(), HydraulicServo(), s.reference, s.stop_time)
            out.append(
                _row(f"{s.title}, {s.stop_time:g} s", loop["y"], loop["y_ref"],
                     loop["inv_b_hat"][-1] / true_inv_b)
            )  # fmt: skip
            fmu = cosimulate(controller, plant, s.reference, s.stop_time, s.step_size)
            out.append(
                _row("the same, native FMUs (cosimulate)", fmu["y"], fmu["y_ref"],
                     fmu["inv_b_hat"][-1] / true_inv_b)
            )  # fmt: skip
    inv_b = 1.0 / ManipulatorParameters().input_gain
    for label, ref, stop in (
        ("motor-driven link, step to 0.5 rad, 10 s", StepReference(0.5), 10.0),
        ("motor-driven link, 0.5 + 0.2 sin t, 20 s", SineReference(0.5, 0.2, 1.0), 20.0),
    ):
        loop = simulate_closed_loop(
            MTNController(params=manipulator_parameters()),
            motor_driven_link(ManipulatorParameters()),
            ref,
            stop,
        )
        out.append(_row(label, loop["y"], loop["y_ref"], loop["inv_b_hat"][-1] / inv_b))
    return out


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    print("| scenario | RMSE | MAE | MAPE % | final error | identified 1/B_n / true |")
    print("|---|---|---|---|---|---|")
    for label, rmse, mae, mape, final, inv_b in rows():
        print(f"| {label} | {rmse:.5f} | {mae:.5f} | {mape:.3f} | {final:.1e} | {inv_b:.3f} |")
    step, sine = PAPER_TABLES["step"]["mtn"], PAPER_TABLES["tracking"]["mtn"]
    print(f"\nthe paper's MTN: step RMSE {step[0]}, MAE {step[1]}; tracking {sine[0]}, {sine[1]}")


if __name__ == "__main__":
    main()
