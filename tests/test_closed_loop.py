"""Closed loop in pure Python: the paper's two hydraulic scenarios and a nonlinear plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtn_fmu import (
    ControlParameters,
    DifferentiatorParameters,
    EstimatorParameters,
    FilterParameters,
    MTNController,
    MTNParameters,
    ReferenceParameters,
    ScalingParameters,
    SineReference,
    StepReference,
    simulate_closed_loop,
)
from plant_models import HydraulicServo, ManipulatorParameters, motor_driven_link


def _bounded(result):
    for name in result.data.dtype.names:
        assert np.all(np.isfinite(result[name])), name
    assert np.abs(result["u"]).max() < 10.0
    assert np.abs(result["y"]).max() < 1.5


def test_hydraulic_unit_step(hydraulic_step):
    r = hydraulic_step
    _bounded(r)
    e = np.abs(r["y"] - r["y_ref"])
    m = r.metrics()
    # measured: RMSE 0.02825, MAE 0.00136, |e(10 s)| 3.6e-5
    assert m.rmse <= 0.0336  # the paper's MTN figure (Table 1)
    assert m.mae <= 0.04857
    assert e[r.time >= 1.0].max() < 2e-3
    assert e[-1] < 1e-4
    assert r.time[-1] == pytest.approx(10.0, abs=1e-12)
    assert len(r.time) == 100_001


def test_hydraulic_sine_tracking(hydraulic_sine):
    r = hydraulic_sine
    _bounded(r)
    e = np.abs(r["y"] - r["y_ref"])
    m = r.metrics()
    # measured: RMSE 0.02001, MAE 0.00139; the rest after 1 s is mostly the prefilter's lag
    assert m.rmse <= 0.0205
    assert e[r.time >= 1.0].max() < 3e-3
    # against the prefiltered reference the loop error is much smaller still
    assert np.abs(r["y"] - r["y_d"])[r.time >= 1.0].max() < 2e-3  # measured 9.7e-4


def manipulator_parameters() -> MTNParameters:
    """Tuning for the motor-driven link at 1 ms (same structure and law, other scales)."""
    return MTNParameters(
        sample_time=1e-3,
        differentiator=DifferentiatorParameters(L=1e7),
        reference=ReferenceParameters(bandwidth=30.0),
        filter=FilterParameters(theta=0.02),
        estimator=EstimatorParameters(inv_b_init=1e-3, gain=10.0, beta_s=1.0),
        control=ControlParameters(k=10.0, error_pole=30.0),
        scaling=ScalingParameters(rate=30.0, u_scale=10.0),
    )


@pytest.mark.parametrize(
    ("reference", "stop", "rmse_max", "final_max", "loop_max"),
    [
        # measured: RMSE 0.0550, |e(10)| 3.3e-5, |y - y_d| <= 1.2e-4 after 2 s
        (StepReference(0.5), 10.0, 0.07, 1e-3, 2e-3),
        # measured: RMSE 0.0465, |e(20)| 0.013, |y - y_d| <= 9.8e-3 after 2 s
        (SineReference(0.5, 0.2, 1.0), 20.0, 0.06, 0.05, 0.02),
    ],
)
def test_nonlinear_plant(reference, stop, rmse_max, final_max, loop_max):
    mp = ManipulatorParameters()
    r = simulate_closed_loop(
        MTNController(params=manipulator_parameters()), motor_driven_link(mp), reference, stop
    )
    for name in r.data.dtype.names:
        assert np.all(np.isfinite(r[name])), name
    e = np.abs(r["y"] - r["y_ref"])
    assert r.metrics().rmse < rmse_max
    assert e[-1] < final_max
    # the loop follows its prefiltered reference closely (the rest is the prefilter's lag)
    assert np.abs(r["y"] - r["y_d"])[r.time >= 2.0].max() < loop_max
    assert math.isfinite(r["inv_b_hat"][-1])


def test_measurement_delay_feeds_the_controller_older_samples():
    """``measurement_delay=d``: the controller reads ``y_(k-d)`` (the initial output before
    ``t_0``), exactly as a hand-written loop does; ``d = 0`` is the ordinary loop."""
    stop = 0.01
    plain = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), stop)
    zero = simulate_closed_loop(
        MTNController(), HydraulicServo(), StepReference(1.0), stop, measurement_delay=0
    )
    assert np.array_equal(plain.data, zero.data)
    for d in (1, 3):
        result = simulate_closed_loop(
            MTNController(), HydraulicServo(), StepReference(1.0), stop, measurement_delay=d
        )
        ctrl, plant = MTNController(), HydraulicServo()
        ys, us = [plant.output], []
        for k in range(round(stop / ctrl.h) + 1):
            us.append(ctrl.step(ys[max(k - d, 0)], 1.0))
            ys.append(plant.step(us[-1], ctrl.h))
        assert np.array_equal(result["u"], us)
        assert np.array_equal(result["y"], ys[:-1])  # the recorded y is the plant's own
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="measurement_delay"):
            simulate_closed_loop(
                MTNController(), HydraulicServo(), StepReference(1.0), stop, measurement_delay=bad
            )
