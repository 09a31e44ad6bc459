"""Closed loop in pure Python: the paper's two hydraulic scenarios and a nonlinear plant."""

from __future__ import annotations

import numpy as np
import pytest

from examples.results import manipulator_parameters
from mtn_fmu import (
    MTNController,
    SineReference,
    StepReference,
    simulate_closed_loop,
)
from mtn_fmu.paper import PAPER_TABLES
from plant_models import (
    HydraulicParameters,
    HydraulicServo,
    ManipulatorParameters,
    motor_driven_link,
)


def _bounded(result):
    for name in result.data.dtype.names:
        assert np.all(np.isfinite(result[name])), name
    assert np.abs(result["u"]).max() < 10.0
    assert np.abs(result["y"]).max() < 1.5


# Measured with the package defaults (the figures of docs/algorithm.md's results table, printed by
# ``python -m examples.hydraulic_step``). The default design is smooth: the pins hold to
# relative 1e-6 across BLAS builds (the C controller, with its own Cholesky, agrees to
# 2.5e-14 in y; tests/test_native_fmu.py). A 5 % change of control.k moves the step RMSE
# by 6.6e-5 relative, 66 times the tolerance.
PIN = 1e-6
STEP = {
    "rmse": 0.027113073951,
    "mae": 0.0010135009959,
    "final": 7.1176227e-08,
    "after_1s": 8.1376848e-07,
}
SINE = {
    "rmse": 0.019198213981,
    "mae": 0.0011479886090,
    "final": 4.1359419e-04,
    "loop": 4.0667108e-05,
}


def test_hydraulic_unit_step(hydraulic_step):
    r = hydraulic_step
    _bounded(r)
    e = np.abs(r["y"] - r["y_ref"])
    m = r.metrics()
    assert m.rmse == pytest.approx(STEP["rmse"], rel=PIN)
    assert m.mae == pytest.approx(STEP["mae"], rel=PIN)
    assert e[-1] == pytest.approx(STEP["final"], rel=1e-4)  # a difference of nearly equal numbers
    assert e[r.time >= 1.0].max() == pytest.approx(STEP["after_1s"], rel=1e-4)
    assert r["inv_b_hat"][-1] * HydraulicParameters().f23 == pytest.approx(0.99374798, rel=PIN)
    assert r.time[-1] == pytest.approx(10.0, abs=1e-12)
    assert len(r.time) == 100_001


def test_hydraulic_unit_step_meets_table_1(hydraulic_step):
    m = hydraulic_step.metrics()
    assert m.rmse <= PAPER_TABLES["step"]["mtn"][0]  # 0.0336
    assert m.mae <= PAPER_TABLES["step"]["mtn"][1]


def test_hydraulic_sine_tracking(hydraulic_sine):
    r = hydraulic_sine
    _bounded(r)
    e = np.abs(r["y"] - r["y_ref"])
    m = r.metrics()
    assert m.rmse == pytest.approx(SINE["rmse"], rel=PIN)
    assert m.mae == pytest.approx(SINE["mae"], rel=PIN)
    # the error at the end is the prefilter's lag of the sine (4th order at 400 rad/s) ...
    assert e[-1] == pytest.approx(SINE["final"], rel=PIN)
    # ... against the prefiltered reference the loop error is 10 times smaller
    loop = np.abs(r["y"] - r["y_d"])[r.time >= 1.0].max()
    assert loop == pytest.approx(SINE["loop"], rel=1e-4)


def test_hydraulic_sine_tracking_meets_table_2(hydraulic_sine):
    m = hydraulic_sine.metrics()
    assert m.rmse <= PAPER_TABLES["tracking"]["mtn"][0]  # 0.01997
    assert m.mae <= PAPER_TABLES["tracking"]["mtn"][1]


@pytest.mark.parametrize(
    ("reference", "stop", "expected"),
    [
        (StepReference(0.5), 10.0, (0.0523843473, 1.6066295e-05, 1.0092719e-04)),
        (SineReference(0.5, 0.2, 1.0), 20.0, (0.0429293364, 1.2691322e-02, 1.273336e-03)),
    ],
)
def test_nonlinear_plant(reference, stop, expected):
    """RMSE, final error and the largest loop error |y - y_d| after 2 s (measured; the
    final error of the sine is the prefilter's lag of it, at 30 rad/s)."""
    mp = ManipulatorParameters()
    r = simulate_closed_loop(
        MTNController(params=manipulator_parameters()), motor_driven_link(mp), reference, stop
    )
    for name in r.data.dtype.names:
        assert np.all(np.isfinite(r[name])), name
    e = np.abs(r["y"] - r["y_ref"])
    rmse, final, loop = expected
    assert r.metrics().rmse == pytest.approx(rmse, rel=PIN)
    assert e[-1] == pytest.approx(final, rel=1e-5)
    assert np.abs(r["y"] - r["y_d"])[r.time >= 2.0].max() == pytest.approx(loop, rel=1e-5)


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
