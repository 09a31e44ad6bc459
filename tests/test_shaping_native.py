"""The reference shaping in the native (C99) controller FMU against the Python core.

The C transcription (``shape_step`` in ``controller_fmu/native/src/controller/model.c``)
is compared with a tolerance, not bit for bit: relative to each signal's peak, 1e-9.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_native_fmu import Native

from controller_fmu.variables import parameters_from_file_values
from mtn_fmu import (
    ControllerState,
    ControllerStructure,
    MTNController,
    StepReference,
    simulate_closed_loop,
)
from plant_models import HydraulicServo

H = 1e-4
OUTPUTS = ["u", *(f"x_d[{i}]" for i in range(1, 5)), "e", "nu", "inv_b_hat", "w_norm"]
#: |native - Python| / max|Python| of every output (measured: at most 9.6e-12, in u, from the
#: least-squares solve; the reference x_d at most 1.2e-13)
TOLERANCE = 1e-9

LIMITS = {"reference.max_rate": 5.0, "reference.max_accel": 200.0}
VARIANTS = [
    LIMITS,
    {"reference.max_rate": 5.0},
    {"reference.max_accel": 100.0},
    {**LIMITS, "reference.order": 3},
    {**LIMITS, "reference.start": "reference", "reference.bandwidth": 1000.0},
    {**LIMITS, "reference.lead": 2},
    {**LIMITS, "reference.lead": 1, "reference.bandwidth": 150.0, "reference.order": 5},
]


@pytest.fixture(scope="module")
def fmu(native_fmus, native_unzipped) -> dict[int, tuple[Path, Path]]:
    return {
        v: (native_fmus[("MTNController", v)], native_unzipped[("MTNController", v)])
        for v in (2, 3)
    }


@pytest.fixture
def make(fmu):
    made: list[Native] = []

    def factory(version: int = 2) -> Native:
        made.append(Native(*fmu[version], name=f"shaping{len(made)}"))
        return made[-1]

    yield factory
    for inst in made:
        inst.free()


@pytest.fixture(scope="module")
def loop() -> tuple[np.ndarray, np.ndarray]:
    """``(y, y_ref)`` of a Python closed loop with the limits: a step and a step back."""
    params = parameters_from_file_values(LIMITS, ControllerStructure())
    ref = StepReference(1.0, 0.01, 0.0)
    res = simulate_closed_loop(MTNController(params=params), HydraulicServo(), ref, 0.25)
    y, r = res["y"].copy(), res["y_ref"].copy()
    r[len(r) // 2 :] = -0.5
    return y, r


def _core(changes: dict[str, Any]) -> MTNController:
    return MTNController(params=parameters_from_file_values(changes, ControllerStructure()))


def _core_run(core: MTNController, y: np.ndarray, r: np.ndarray) -> np.ndarray:
    out = np.empty((len(y), len(OUTPUTS)))
    for k in range(len(y)):
        core.step(y[k], r[k])
        o = core.outputs
        out[k] = (o.u, *o.x_d, o.e, o.nu, o.inv_b_hat, o.w_norm)
    return out


def _assert_close(native: np.ndarray, python: np.ndarray) -> float:
    assert native.shape == python.shape
    worst = 0.0
    for j, name in enumerate(OUTPUTS):
        peak = float(np.max(np.abs(python[:, j]))) or 1.0
        diff = float(np.max(np.abs(native[:, j] - python[:, j]))) / peak
        assert diff <= TOLERANCE, (name, diff)
        worst = max(worst, diff)
    return worst


@pytest.mark.parametrize(
    "changes", VARIANTS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items())
)
def test_native_shapes_like_the_core(make, loop, changes):
    y, r = loop
    ctrl = make(2)
    assert ctrl.initialize(**changes) == 0
    native = ctrl.run({"y": y, "y_ref": r}, OUTPUTS)
    python = _core_run(_core(changes), y, r)
    _assert_close(native, python)
    # the shaping acted: x_d' reached the rate limit where one is set (the leads go beyond)
    if "reference.max_rate" in changes and not changes.get("reference.lead"):
        assert np.max(np.abs(native[:, 2])) == pytest.approx(
            changes["reference.max_rate"], rel=1e-6
        )


def test_native_fmi3_and_its_state_carry_the_shaping(make, loop):
    y, r = loop
    ctrl = make(3)
    assert ctrl.initialize(**LIMITS) == 0
    half = 600  # mid-move: the shaping's velocity is not zero
    native = ctrl.run({"y": y[:half], "y_ref": r[:half]}, OUTPUTS)
    core = _core(LIMITS)
    _assert_close(native, _core_run(core, y[:half], r[:half]))
    state = ControllerState.from_bytes(ctrl.portable_state())
    ours, theirs = state.vector[core.layout.shape], core.get_state().vector[core.layout.shape]
    assert theirs[1] > 0
    assert np.max(np.abs(ours - theirs)) <= TOLERANCE * np.max(np.abs(theirs))
    # the core takes over from the native state and goes on as the native FMU does
    taken = MTNController(params=core.params)
    taken.set_state(state)
    rest = ctrl.run({"y": y[half:], "y_ref": r[half:]}, OUTPUTS, k0=half)
    _assert_close(rest, _core_run(taken, y[half:], r[half:]))


def test_native_state_restore_continues(make, loop):
    y, r = loop
    ctrl = make(2)
    assert ctrl.initialize(**LIMITS) == 0
    ctrl.run({"y": y[:400], "y_ref": r[:400]}, OUTPUTS)
    saved = ctrl.slave.getFMUstate()
    first = ctrl.run({"y": y[400:900], "y_ref": r[400:900]}, OUTPUTS, k0=400)
    ctrl.slave.setFMUstate(saved)
    again = ctrl.run({"y": y[400:900], "y_ref": r[400:900]}, OUTPUTS, k0=400)
    ctrl.slave.freeFMUstate(saved)
    assert np.array_equal(first, again)  # the same code on both sides


def test_native_limits_tuned_between_steps(make, loop):
    y, r = loop
    ctrl = make(2)
    assert ctrl.initialize() == 0
    # before the step of y_ref at 0.01 s
    before = ctrl.run({"y": y[:50], "y_ref": r[:50]}, OUTPUTS)
    assert ctrl.set(**{"reference.max_rate": 2.0}) == 0
    after = ctrl.run({"y": y[50:], "y_ref": r[50:]}, OUTPUTS, k0=50)
    core = _core({})
    python_before = _core_run(core, y[:50], r[:50])
    core.set_parameters(parameters_from_file_values({"reference.max_rate": 2.0}, core.structure))
    _assert_close(
        np.vstack([before, after]), np.vstack([python_before, _core_run(core, y[50:], r[50:])])
    )
    assert np.max(np.abs(after[:, 2])) == pytest.approx(2.0, rel=1e-6)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"reference.max_rate": -1.0},
            "reference.max_rate must be a finite number >= 0 (0: no limit), got -1.0",
        ),
        (
            {"reference.max_accel": float("inf")},
            "reference.max_accel must be a finite number >= 0 (0: no limit), got inf",
        ),
        (
            {"reference.max_accel": 1.0, "reference.lead": 3},
            "reference.lead must be 0, 1 or 2, got 3",
        ),
        (
            {"reference.max_rate": 1.0, "reference.lead": 1},
            "reference.lead makes up for the prefilter's lag with the shaped reference's velocity "
            "and acceleration: it needs reference.max_accel > 0, got 1",
        ),
        (
            {"reference.mode": "external", "reference.max_accel": 3.0},
            "reference.max_accel shapes the filtered reference: it must be 0 with reference.mode "
            "'external', got 3.0",
        ),
    ],
)
def test_native_refuses_invalid_limits_with_the_core_s_message(make, changes, message):
    with pytest.raises(ValueError) as python:
        parameters_from_file_values(changes, ControllerStructure())
    assert message in str(python.value)
    ctrl = make(2)
    assert ctrl.initialize(**changes) != 0
    assert any(message in text for _, _, text in ctrl.records)


def test_built_fmus_cosimulate_the_shaped_loop(built_fmus, native_fmus):
    """The Python FMU and the native one, driven by FMPy with the hydraulic plant FMU, on
    the step of ``examples/shaping_demo.py`` against the pure-Python loop."""
    from mtn_fmu.cosim import cosimulate

    ref = StepReference(1.0, 0.01, 0.0)
    changes = {"reference.max_rate": 7.85, "reference.max_accel": 802.0, "reference.lead": 2}
    pure = simulate_closed_loop(_core(changes), HydraulicServo(), ref, 0.2)
    for controller in (built_fmus[0], native_fmus[("MTNController", 2)]):
        run = cosimulate(controller, built_fmus[1], ref, 0.2, controller_parameters=changes)
        assert len(run.time) == len(pure.time)
        for name in ("y", "u", "nu", "inv_b_hat", "w_norm"):
            scale = float(np.abs(pure[name]).max())
            assert np.abs(run[name] - pure[name]).max() <= TOLERANCE * scale, name
        assert np.max(np.abs(run["u"])) <= 0.25  # the demo's headroom


def test_native_follows_the_core_on_a_noisy_reference(make, loop):
    """The reference's rate estimate (its change limited to max_accel h per sample) on a
    reference with noise of 1e-3: every sample takes the estimate's clipped branch."""
    y, r = loop
    noisy = r + 1e-3 * np.random.default_rng(7).standard_normal(len(r))
    ctrl = make(2)
    assert ctrl.initialize(**LIMITS) == 0
    native = ctrl.run({"y": y, "y_ref": noisy}, OUTPUTS)
    _assert_close(native, _core_run(_core(LIMITS), y, noisy))
