"""The identification law (20)-(26) open loop: W_hat converges to the exact W* (the
experiment and docs/algorithm.md's table: ``examples/identification.py``)."""

from __future__ import annotations

import pytest

from examples import identification
from mtn_fmu import EstimatorParameters, MTNController, MTNParameters
from plant_models import HydraulicServo

# Measured (``python -m examples.identification``, docs/algorithm.md's table): the relative weight
# error at 1, 2, 3 s and the identified 1/B_n over the true one at 3 s. Levant's sign
# function makes the last bits of BLAS and libm matter, so its pins hold to PLATFORM_REL;
# the linear observer's to 1e-6.
PLATFORM_REL = 1e-3
MEASURED = {
    ("gradient", 1): ((0.085267, 0.013237, 0.011845), 0.985158),
    ("gradient", 2): ((0.410993, 0.272367, 0.231742), 0.934948),
    ("least_squares", 1): ((0.011423, 0.011404, 0.011698), 0.985159),
    ("least_squares", 2): ((0.012158, 0.010801, 0.010138), 0.995084),
}


@pytest.fixture(scope="module")
def runs():
    out = {}
    for law, gain, degree, kind, stop in identification.RUNS:
        out[law, degree, kind] = identification.run(
            degree, identification.estimator(law, gain), stop, kind
        )
    return out


@pytest.mark.parametrize(("law", "degree"), list(MEASURED))
def test_levant_observer_identifies_the_exact_w_star(runs, law, degree):
    errors, ctrl = runs[law, degree, "levant"]
    assert errors[0] == pytest.approx(1.0)
    expected, ratio = MEASURED[law, degree]
    assert [errors[1], errors[2], errors[3]] == pytest.approx(expected, rel=PLATFORM_REL)
    assert identification.inv_b_ratio(ctrl) == pytest.approx(ratio, rel=PLATFORM_REL)


def test_least_squares_law_converges_where_the_gradient_crawls(runs):
    """``estimator.law = 'least_squares'``: every excited direction of W converges at the
    rate gain * beta_s, whatever the spread of P's eigenvalues; the paper's gradient law is
    7.5 (t = 1) and 34 (t = 2) times further at 1 s."""
    for degree, factor in ((1, 7), (2, 30)):
        gradient = runs["gradient", degree, "levant"][0][1]
        assert gradient / runs["least_squares", degree, "levant"][0][1] > factor


def test_identify_needs_the_output_observer():
    with pytest.raises(ValueError, match=r"differentiator\.input"):
        MTNController().identify(0.0, 0.0)


def test_linear_observer_lags_near_its_bandwidth_open_loop(runs):
    """Open loop the observer differentiates y itself, whose multisine reaches 410 rad/s:
    the linear differentiator's estimate of d2y/dt2 lags by (410/2500)^2 ~ 3 % there, and
    the identification is biased (measured: 11.3 % weight error, 1/B_n at 0.869 of the
    truth, against 1.2 % and 0.985 with Levant's). In closed loop it observes the tracking
    error, whose content is small (tests/test_closed_loop.py)."""
    errors, ctrl = runs["least_squares", 1, "linear"]
    assert [errors[1], errors[2], errors[3]] == pytest.approx(
        [0.11214540, 0.11307729, 0.11330008], rel=1e-6
    )
    assert identification.inv_b_ratio(ctrl) == pytest.approx(0.86908817, rel=1e-6)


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
