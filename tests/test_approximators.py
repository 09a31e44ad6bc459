"""The comparison approximators: RBF basis values, BPNN gradients, closed loops, FMUs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from numpy.testing import assert_allclose

from mtn_fmu import (
    ControllerState,
    ControllerStructure,
    MTNController,
    StepReference,
    simulate_closed_loop,
)
from mtn_fmu.approximators import RBFBasis, bpnn_features, bpnn_initial_weights
from plant_models import HydraulicServo


def test_rbf_basis_values():
    basis = RBFBasis(n=2, centres=3, width=0.5, span=1.0)
    assert basis.size == 10
    assert basis.grid[0] == (-1.0, -1.0) and basis.grid[4] == (0.0, 0.0)
    z = [0.2, -0.4]
    phi = basis.evaluate_scaled(z)
    assert phi[0] == 1.0
    d2 = (0.2 - 0.0) ** 2 + (-0.4 - 0.0) ** 2
    assert phi[1 + 4] == pytest.approx(math.exp(-d2 / (2 * 0.25)), rel=1e-15)
    assert_allclose(basis.evaluate(np.array(z)), phi, rtol=1e-14)
    with pytest.raises(ValueError, match="width"):
        RBFBasis(n=2, centres=3, width=0.0)


def test_bpnn_features_and_reproducible_initial_weights():
    w = bpnn_initial_weights(3, 5, 0.5, seed=7)
    assert_allclose(w, bpnn_initial_weights(3, 5, 0.5, seed=7), rtol=0)
    v, b = w[:15].reshape(5, 3), w[15:]
    z = np.array([0.1, -0.2, 0.3])
    assert_allclose(bpnn_features(z, v, b), np.r_[1.0, np.tanh(v @ z + b)], rtol=1e-15)


def test_bpnn_back_propagation_follows_the_gradient():
    """The hidden-layer step is h*rate*nu times d(W'Phi)/dV (checked by finite differences)."""
    ctrl = MTNController(ControllerStructure(approximator="bpnn", hidden=4))
    ctrl._w[:] = np.random.default_rng(0).normal(size=ctrl._w.size)
    zs = np.array([0.3, -0.1, 0.2])
    ctrl._zs[:] = zs
    v0, b0 = ctrl._hidden_v.copy(), ctrl._hidden_b.copy()
    c1, nu_s = 0.7, 0.05

    def output(v, b):
        eta = bpnn_features(zs, v, b)
        return c1 * ctrl._w1 @ eta + ctrl._w2 @ eta

    eta = bpnn_features(zs, v0, b0)
    ctrl._back_propagate(eta, c1, nu_s)
    step = ctrl._bp_rate * nu_s
    eps = 1e-7
    for j in range(4):
        dv = np.zeros_like(v0)
        dv[j, 1] = eps
        grad = (output(v0 + dv, b0) - output(v0 - dv, b0)) / (2 * eps)
        assert ctrl._hidden_v[j, 1] - v0[j, 1] == pytest.approx(step * grad, rel=1e-6)
        db = np.zeros_like(b0)
        db[j] = eps
        grad_b = (output(v0, b0 + db) - output(v0, b0 - db)) / (2 * eps)
        assert ctrl._hidden_b[j] - b0[j] == pytest.approx(step * grad_b, rel=1e-6)


@pytest.mark.parametrize("approximator", ["rbf", "bpnn"])
def test_comparison_controllers_track_the_step(approximator):
    structure = ControllerStructure(approximator=approximator)
    r = simulate_closed_loop(MTNController(structure), HydraulicServo(), StepReference(), 1.0)
    for name in r.data.dtype.names:
        assert np.all(np.isfinite(r[name])), name
    # measured over 1 s: RMSE 0.0884 (rbf), 0.0884 (bpnn); final error < 1e-3
    assert r.metrics().rmse < 0.1
    assert abs(r["y"][-1] - 1.0) < 2e-3


def test_bpnn_state_round_trip_includes_the_hidden_layer():
    ctrl, plant = MTNController(ControllerStructure(approximator="bpnn")), HydraulicServo()
    for _ in range(200):
        plant.step(ctrl.step(plant.output, 1.0), ctrl.h)
    state = ControllerState.from_bytes(ctrl.get_state().to_bytes())
    assert state.structure == ctrl.structure
    other = MTNController(ControllerStructure(approximator="bpnn"))
    other.set_state(state)
    assert_allclose(other._hidden_v, ctrl._hidden_v, rtol=0)
    assert other.step(0.5, 1.0) == ctrl.step(0.5, 1.0)


@pytest.mark.fmu
@pytest.mark.parametrize("approximator", ["rbf", "bpnn"])
def test_comparison_fmus_build_and_validate(tmp_path, approximator):
    from controller_fmu.build import build_controller_fmu

    path = build_controller_fmu(tmp_path, ControllerStructure(approximator=approximator))
    assert validate_fmu(str(path)) == []
