"""The identification law (20)-(26) open loop: W_hat converges to the exact W*.

For the linear hydraulic plant (notes, section 3) ``1/B_3 = 1/f23`` and
``A_3/B_3 = (a . z) / f23``, so in the controller's scaled units
``w1* = [sigma_4 / (u_scale f23), 0, ..]`` and ``w2* = [0, a_i sigma_i / (u_scale f23), 0, ..]``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtn_fmu import (
    ControllerStructure,
    DifferentiatorParameters,
    EstimatorParameters,
    FilterParameters,
    MTNController,
    MTNParameters,
    ScalingParameters,
)
from plant_models import HydraulicParameters, HydraulicServo

AMPS = (0.03, 0.03, 0.05, 0.2, 0.3, 0.5)
FREQS = (1.3, 3.1, 17.0, 61.0, 163.0, 410.0)  # rad/s: a persistently exciting input


def exact_weights(controller: MTNController, hp: HydraulicParameters) -> np.ndarray:
    a, b = hp.chain_coefficients()
    sig = controller.params.scaling.sigmas(3)
    u_scale = controller.params.scaling.u_scale
    nn = controller.basis.size
    w = np.zeros(2 * nn)
    w[0] = sig[3] / (u_scale * b)
    w[nn + 1 : nn + 4] = a * np.asarray(sig[:3]) / (u_scale * b)
    return w


def open_loop_identification(
    degree: int, estimator: EstimatorParameters, stop_time: float
) -> tuple[dict[int, float], MTNController]:
    """The plant driven by the multisine, the controller identifying: the relative weight
    error at every whole second."""
    params = MTNParameters(
        differentiator=DifferentiatorParameters(L=1e10, input="output"),
        filter=FilterParameters(order=1),
        estimator=estimator,
        # scales near the RMS of z_1, z_2, z_3, dz_3/dt and u of this experiment
        scaling=ScalingParameters(z_scale=(1.0, 20.0, 5e3, 2e6), u_scale=0.5),
    )
    ctrl = MTNController(ControllerStructure(t=degree), params)
    hp = HydraulicParameters()
    plant = HydraulicServo(hp)
    w_star = exact_weights(ctrl, hp)
    h = ctrl.h
    errors = {}
    for k in range(round(stop_time / h) + 1):
        t = k * h
        u = sum(A * math.sin(f * t) for A, f in zip(AMPS, FREQS, strict=True))
        ctrl.identify(plant.output, u)
        plant.step(u, h)
        if k % round(1.0 / h) == 0:
            errors[round(t)] = np.linalg.norm(ctrl.weights - w_star) / np.linalg.norm(w_star)
    return errors, ctrl


@pytest.mark.parametrize("degree", [1])
def test_weights_converge_to_the_exact_w_star(degree):
    estimator = EstimatorParameters(gain=1.0, beta_s=1e3, ell=1.0, inv_b_init=0.0)
    errors, ctrl = open_loop_identification(degree, estimator, 3.0)
    # measured (t = 1): 7.8 % at 1 s, 1.0 % at 2 s and 3 s. Degree 2 (20 weights) is slower
    # with this input: 41 % at 1 s, 23 % at 3 s.
    assert errors[0] == pytest.approx(1.0)
    assert errors[3] < 0.03, errors
    assert errors[3] < errors[1] or errors[1] < 0.03, errors
    inv_b = ctrl.outputs.inv_b_hat
    assert inv_b == pytest.approx(1 / HydraulicParameters().f23, rel=0.03)


def test_identify_needs_the_output_observer():
    with pytest.raises(ValueError, match=r"differentiator\.input"):
        MTNController().identify(0.0, 0.0)


@pytest.mark.parametrize("degree", [1, 2])
def test_least_squares_law_converges_where_the_gradient_crawls(degree):
    """Same experiment, ``estimator.law = 'least_squares'``: every excited direction of W
    converges at the rate gain * beta_s, whatever the spread of P's eigenvalues."""
    estimator = EstimatorParameters(
        gain=0.1, beta_s=1e3, ell=1.0, inv_b_init=0.0, law="least_squares"
    )
    errors, ctrl = open_loop_identification(degree, estimator, 1.0)
    # measured at 1 s: 1.14 % (t = 1) and 1.22 % (t = 2), where the gradient law is at
    # 7.8 % and 41 %; 1/B_n within 1.5 % and 0.2 %
    assert errors[1] < 0.02, errors
    assert ctrl.outputs.inv_b_hat == pytest.approx(1 / HydraulicParameters().f23, rel=0.02)


def test_projection_keeps_the_identified_inverse_gain_above_its_bound():
    """An initial 1/B_n below ``inv_b_min`` is lifted onto the bound by the first sample,
    along eta (the smallest change of w1), and stays there or above."""
    bound = 3e-7
    params = MTNParameters(estimator=EstimatorParameters(inv_b_init=-1e-6, inv_b_min=bound))
    ctrl = MTNController(params=params)
    ctrl.step(0.0, 1.0)
    eta = ctrl._eta_now
    scale = ctrl._u_scale_inv_b()
    assert float(ctrl._w1 @ eta) / scale == pytest.approx(bound, rel=1e-12)
    plant = HydraulicServo()
    y = plant.step(ctrl.outputs.u, ctrl.h)
    for _ in range(200):
        u = ctrl.step(y, 1.0)
        assert float(ctrl._w1 @ ctrl._eta_now) / scale >= bound * (1 - 1e-12)
        y = plant.step(u, ctrl.h)
