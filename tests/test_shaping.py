"""The derivative-limited reference shaping: the filter against analytic results, the
bounds on x_d through the prefilter, its parameters, and its place in the controller."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, dlsim

from mtn_fmu import ControllerState, MTNController, MTNParameters, ReferenceParameters
from mtn_fmu.parameters import hurwitz_from_pole
from mtn_fmu.shaping import (
    TrajectoryShaper,
    derivative_bounds,
    impulse_response_norms,
    input_bound,
    minimum_time,
)

H = 1e-4

STEPS = [
    # (max_rate, max_accel, distance): trapezoidal, triangular, acceleration only,
    # rate only, a negative move, an acceleration the rate limit caps (max_rate / h)
    (1.0, 10.0, 1.0),
    (1.0, 10.0, 0.05),
    (0.0, 10.0, 1.0),
    (1.0, 0.0, 1.0),
    (2.0, 50.0, -0.7),
    (0.5, 2e4, 1.0),
]


@pytest.mark.parametrize(("rate", "accel", "distance"), STEPS)
def test_step_follows_the_minimum_time_profile(rate, accel, distance):
    shaper = TrajectoryShaper(rate, accel, H)
    cap = min(accel, rate / H) if rate > 0 and accel > 0 else accel
    t_min = minimum_time(distance, rate, cap)
    samples = int(2 * t_min / H) + 100
    x, v = shaper.run(np.full(samples, distance), start=0.0)
    d = abs(distance)
    # never beyond the limits (the sample-to-sample acceleration of the exact update)
    a = np.diff(v) / H
    if rate > 0:
        assert np.max(np.abs(v)) <= rate * (1 + 1e-12)
    if accel > 0:
        assert np.max(np.abs(a)) <= cap * (1 + 1e-9)
    # no overshoot: x moves monotonically towards the target (to rounding, 2.5e-14)
    assert np.all(np.diff(x) * math.copysign(1.0, distance) >= -1e-12 * d)
    assert np.max(x * math.copysign(1.0, distance)) <= d * (1 + 1e-12)
    # at the target (and at rest) within one sample of the minimum time
    off = np.flatnonzero(np.abs(x - distance) > 1e-12 * d)
    reached = (off[-1] + 1) * H
    assert t_min - H <= reached <= t_min + H
    assert abs(v[-1]) <= 1e-9 * d


def test_ramp_within_the_rate_is_followed_after_the_catch_up():
    rate, accel, c = 1.0, 10.0, 0.5
    t = np.arange(int(3.0 / H)) * H
    x, v = TrajectoryShaper(rate, accel, H).run(c * t, start=0.0)
    lag = c * t - x
    # from rest to the ramp's rate at max_accel: the lag peaks at c^2 / (2 A) (one sample)
    assert np.max(lag) <= c**2 / (2 * accel) + c * H
    assert np.max(lag) >= c**2 / (2 * accel) - c * H
    # then follows it exactly (measured 4e-16)
    late = t > 2 * c / accel + 0.1
    assert np.max(np.abs(lag[late])) <= 1e-12
    assert np.max(np.abs(v[late] - c)) <= 1e-9


@pytest.mark.parametrize(("amplitude", "omega"), [(0.2, 3.0), (0.5, 1.9), (0.05, 12.0)])
def test_sine_within_the_limits_is_followed_closely(amplitude, omega):
    rate, accel = 1.0, 10.0
    assert amplitude * omega < rate and amplitude * omega**2 < accel
    t = np.arange(int(4.0 / H)) * H
    r = amplitude * np.cos(omega * t)  # starts at rest, as the filter does
    x, _ = TrajectoryShaper(rate, accel, H).run(r)
    # within 1 % of what a lag of one sample would be (measured 0.05-0.25 %)
    assert np.max(np.abs(x - r)) <= 0.01 * omega * H * amplitude


def test_sine_beyond_the_limits_is_bounded_by_them():
    rate, accel = 0.5, 2.0
    t = np.arange(int(6.0 / H)) * H
    _, v = TrajectoryShaper(rate, accel, H).run(np.sin(3.0 * t))
    assert np.max(np.abs(v)) <= rate * (1 + 1e-12)
    assert np.max(np.abs(np.diff(v))) <= accel * H * (1 + 1e-9)


@pytest.mark.parametrize(("rate", "accel"), [(1.0, 10.0), (5.0, 200.0)])
def test_noise_on_the_reference_is_not_amplified(rate, accel):
    """The reference's rate is estimated with its change limited to max_accel h per sample:
    noise of 1e-3 on a step of 0.5 moves the output by about that much (with the plain
    backward difference: an overshoot of 0.31 and 0.12, and 0.19 off the target)."""
    rng = np.random.default_rng(3)
    r = np.r_[np.zeros(100), np.full(39_900, 0.5)] + 1e-3 * rng.standard_normal(40_000)
    x, v = TrajectoryShaper(rate, accel, H).run(r)
    late = np.arange(len(r)) * H > 3.0
    # measured: 1.1e-3, 3.4e-3 overshoot; 5.2e-4, 1.1e-3 off the target after the move
    assert np.max(x) - 0.5 <= 5e-3
    assert np.max(np.abs(x[late] - 0.5)) <= 2e-3
    assert np.max(np.abs(v)) <= rate * (1 + 1e-12)


def test_minimum_time_and_norms_against_closed_forms():
    assert minimum_time(1.0, 1.0, 10.0) == pytest.approx(1.1, rel=1e-15)
    assert minimum_time(0.05, 1.0, 10.0) == pytest.approx(2 * math.sqrt(0.005), rel=1e-15)
    assert minimum_time(-2.0, 4.0, 0.0) == pytest.approx(0.5, rel=1e-15)
    with pytest.raises(ValueError, match="max_rate or max_accel"):
        minimum_time(1.0, 0.0, 0.0)
    # ||g||_1 = 1; a unimodal g has ||g'||_1 = 2 max g: 2/e (m = 2), 9 e^-3 (m = 4)
    c2, c4 = impulse_response_norms(2), impulse_response_norms(4)
    assert c2[0] == pytest.approx(1.0, rel=1e-8)
    assert c2[1] == pytest.approx(2 / math.e, rel=1e-7)
    assert c4[0] == pytest.approx(1.0, rel=1e-8)
    assert c4[1] == pytest.approx(9 * math.exp(-3), rel=1e-7)
    # m = 1: g = e^-tau, ||g||_1 = 1
    assert impulse_response_norms(1) == pytest.approx((1.0,), rel=1e-8)


def test_input_bound_of_the_chain_model():
    # u = (x_d^(3) - a1 x_d - a2 x_d' - a3 x_d'') / B: |a1| 2 + |a2| 3 + |a3| 5 + |1/B| 7
    assert input_bound((-1.0, 2.0, -0.5), 0.1, -2.0, (3.0, 5.0, 7.0)) == pytest.approx(11.2)
    with pytest.raises(ValueError, match="n = 3"):
        input_bound((1.0, 2.0, 3.0), 1.0, 1.0, (1.0,))


def _prefilter(order: int, w: float, u: np.ndarray) -> np.ndarray:
    """The controller's prefilter w^m/(s + w)^m, exact ZOH, run by SciPy: all m states."""
    a = np.zeros((order, order))
    a[:-1, 1:] = np.eye(order - 1)
    a[-1, :] = [-c for c in hurwitz_from_pole(order + 1, w)]
    b = np.zeros((order, 1))
    b[-1, 0] = w**order
    ad, bd, cd, dd, _ = cont2discrete((a, b, np.eye(order), np.zeros((order, 1))), H, "zoh")
    _, states, _ = dlsim((ad, bd, cd, dd, H), u, x0=np.r_[u[0], np.zeros(order - 1)])
    return states


def _reference_run(changes: dict, r: np.ndarray) -> np.ndarray:
    ctrl = MTNController(params=MTNParameters().replace(changes))
    out = []
    for rk in r.tolist():
        ctrl.step(0.0, rk)
        out.append(ctrl.outputs.x_d)
    return np.array(out)


def test_controller_feeds_the_shaped_reference_to_its_prefilter():
    changes = {"reference.max_rate": 5.0, "reference.max_accel": 200.0}
    r = np.r_[np.zeros(10), np.ones(3000), np.full(3000, -0.5)]
    x_d = _reference_run({**changes, "reference.start": "reference"}, r)
    shaped, _ = TrajectoryShaper(5.0, 200.0, H).run(r)
    expected = _prefilter(4, 400.0, shaped)
    scale = np.max(np.abs(expected), axis=0)
    assert np.max(np.abs(x_d - expected) / scale) <= 1e-10


@pytest.mark.parametrize(
    "changes",
    [
        {"reference.max_rate": 5.0, "reference.max_accel": 200.0},
        {"reference.max_rate": 5.0},
        {"reference.max_accel": 100.0},
        {"reference.max_rate": 5.0, "reference.max_accel": 200.0, "reference.order": 3},
        {"reference.max_rate": 2.0, "reference.max_accel": 3000.0, "reference.bandwidth": 100.0},
    ],
)
def test_reference_derivatives_within_the_bounds(changes):
    params = MTNParameters().replace(changes)
    ref = params.reference
    r = np.r_[np.zeros(10), np.ones(4000), np.full(4000, -0.5)]
    peaks = np.max(np.abs(_reference_run(changes, r)), axis=0)[1:]
    bounds = derivative_bounds(ref.max_rate, ref.max_accel, ref.bandwidth, ref.order or 4, 3)
    # continuous-time bounds; sampling adds at most w h (the staircase into the ZOH
    # prefilter; measured: 4e-9 on the rate, 3e-7 on the acceleration, 1.4 % on the jerk)
    slack = 1 + ref.bandwidth * H
    for peak, bound in zip(peaks, bounds, strict=True):
        assert peak <= bound * slack
    if ref.max_accel > 0 and (ref.max_rate == 0 or ref.max_rate / ref.max_accel > 0.01):
        # and tight where the acceleration lasts (V / A) longer than 10 ms (4 time constants)
        assert peaks[1] >= 0.99 * ref.max_accel


@pytest.mark.parametrize("lead", [0, 1, 2])
@pytest.mark.parametrize(("w", "omega"), [(100.0, 5.0), (400.0, 20.0), (200.0, 30.0)])
def test_lead_makes_up_for_the_prefilter_lag_as_its_frequency_response_says(lead, w, omega):
    limits = {"reference.max_rate": 10.0, "reference.max_accel": 500.0}
    changes = {**limits, "reference.bandwidth": w, "reference.lead": lead}
    t = np.arange(int(2.0 / H)) * H
    amplitude = 0.2  # rate 1-6 and acceleration 5-180: within the limits
    r = amplitude * np.cos(omega * t)
    x_d = _reference_run({**changes, "reference.start": "reference"}, r)[:, 0]
    error = np.max(np.abs(x_d - r)[t > 1.0]) / amplitude
    # |1 - G(j omega) L(j omega)|, L = 1 + c1 s + c2 s^2 the lead's first terms of (1 + s/w)^4
    s_ = 1j * omega
    lead_terms = [1.0, 4 / w * s_, 6 / w**2 * s_**2][: lead + 1]
    expected = abs(1 - (w / (s_ + w)) ** 4 * sum(lead_terms))
    # measured within 0.5 % (the sampling); 0.20, 0.015, 5e-4 of the amplitude at w/omega = 20
    assert error == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("lead", [1, 2])
@pytest.mark.parametrize("w", [100.0, 400.0])
def test_lead_overshoot_on_a_step_within_its_bound(lead, w):
    changes = {"reference.max_rate": 5.0, "reference.max_accel": 200.0}
    changes.update({"reference.bandwidth": w, "reference.lead": lead})
    x_d = _reference_run(changes, np.ones(8000))
    # the input x_s + c1 v + c2 a peaks A (c1^2 / 2 - c2) above the target, and the
    # prefilter (a non-negative impulse response of unit area) cannot exceed its input
    c1, c2 = 4 / w, (6 / w**2 if lead == 2 else 0.0)
    overshoot = np.max(x_d[:, 0]) - 1.0
    assert 0 < overshoot <= 200.0 * (c1**2 / 2 - c2)
    assert x_d[-1, 0] == pytest.approx(1.0, abs=1e-9)
    ref = MTNParameters().replace(changes).reference
    bounds = derivative_bounds(5.0, 200.0, w, 4, 3, lead)
    for peak, bound in zip(np.max(np.abs(x_d), axis=0)[1:], bounds, strict=True):
        assert peak <= bound * (1 + ref.bandwidth * H)


def test_bad_lead_is_refused():
    for bad in (3, -1, True, 1.0):
        with pytest.raises(ValueError, match=r"reference\.lead must be 0, 1 or 2"):
            ReferenceParameters(lead=bad, max_accel=1.0)
    with pytest.raises(ValueError, match=r"reference\.lead .* needs reference\.max_accel > 0"):
        ReferenceParameters(lead=1, max_rate=1.0)
    with pytest.raises(ValueError, match="lead must be"):
        derivative_bounds(1.0, 0.0, 100.0, 4, 3, lead=1)


@pytest.mark.parametrize("name", ["max_rate", "max_accel"])
@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, True, "1"])
def test_bad_limits_name_the_parameter(name, bad):
    with pytest.raises(ValueError, match=f"reference.{name}"):
        ReferenceParameters(**{name: bad})
    with pytest.raises(ValueError, match=f"reference.{name}"):
        MTNParameters().replace({f"reference.{name}": bad})
    with pytest.raises(ValueError, match=f"reference.{name}"):
        TrajectoryShaper(**{name: bad})


def test_limits_need_the_filtered_reference():
    with pytest.raises(ValueError, match=r"reference\.max_rate.*external"):
        ReferenceParameters(mode="external", max_rate=1.0)
    assert ReferenceParameters(mode="external").max_accel == 0.0


def test_without_limits_nothing_is_shaped():
    params = MTNParameters()
    assert (params.reference.max_rate, params.reference.max_accel) == (0.0, 0.0)
    assert not TrajectoryShaper(0.0, 0.0, H).active
    r = np.r_[np.zeros(10), np.ones(500)]
    x_d = _reference_run({"reference.start": "reference"}, r)
    expected = _prefilter(4, 400.0, r)
    explicit = {"reference.start": "reference", "reference.max_rate": 0.0, "reference.lead": 0}
    assert np.array_equal(x_d, _reference_run(explicit, r))
    assert np.max(np.abs(x_d - expected) / np.max(np.abs(expected), axis=0)) <= 1e-12


def test_state_save_and_restore_cover_the_shaping():
    params = MTNParameters().replace({"reference.max_rate": 5.0, "reference.max_accel": 200.0})
    ctrl = MTNController(params=params)
    for _ in range(200):  # mid-move: the shaping's velocity is not zero
        ctrl.step(0.0, 1.0)
    saved = ctrl.get_state()
    shape = saved.vector[ctrl.layout.shape]
    assert shape[1] > 0 and 0 < shape[0] < 1 and shape[2] == 1.0
    first = [ctrl.step(0.0, 1.0) for _ in range(300)]
    first_xd = ctrl.outputs.x_d
    restored = MTNController(params=params)
    restored.set_state(ControllerState.from_bytes(saved.to_bytes()))
    again = [restored.step(0.0, 1.0) for _ in range(300)]
    assert again == first and restored.outputs.x_d == first_xd
    # and the shaping's state is what carries the move: without it the output differs
    vector = saved.vector.copy()
    vector[ctrl.layout.shape] = [1.0, 0.0, 1.0, 0.0]
    other = MTNController(params=params)
    other.set_state(ControllerState(saved.structure, vector))
    restored.set_state(saved)
    for _ in range(2):  # the prefilter's input now, its output a sample later
        other.step(0.0, 1.0)
        restored.step(0.0, 1.0)
    assert other.outputs.x_d != restored.outputs.x_d


def test_limits_set_while_running_start_from_the_reference():
    ctrl = MTNController()
    for _ in range(3000):
        ctrl.step(0.0, 0.3)
    before = ctrl.outputs.x_d[0]
    ctrl.set_parameters(
        MTNParameters().replace({"reference.max_rate": 1.0, "reference.max_accel": 50.0})
    )
    x0 = []
    for _ in range(12000):
        ctrl.step(0.0, 1.3)
        x0.append(ctrl.outputs.x_d[0])
    # no jump at the switch; then the move of 1 at the limits (1 / 1 + 1 / 50 = 1.02 s)
    assert abs(x0[0] - before) <= 1e-6
    assert np.max(np.abs(np.diff(x0))) <= 1.0 * H * (1 + 1e-6)
    assert x0[-1] == pytest.approx(1.3, abs=1e-3)


# -- the Python FMU in-process -----------------------------------------------------------------

LIMITS = {"reference.max_rate": 5.0, "reference.max_accel": 200.0}


def _slave(**values):
    from controller_fmu.controller_slave import MTNControllerSlave

    slave = MTNControllerSlave(instance_name="test")
    for name, value in values.items():
        slave.values[slave.vr[name]] = value
    slave.exit_initialization_mode()
    return slave


def _slave_run(slave, y_ref: float, start: int, steps: int) -> list[float]:
    vr = slave.vr
    out = []
    for k in range(start, start + steps):
        slave.set_real([vr["y"], vr["y_ref"]], [0.0, y_ref])
        assert slave.do_step(k * H, H)
        out.append(slave.get_real([vr["u"], vr["x_d[1]"], vr["x_d[2]"], vr["x_d[3]"]]))
    return out


def test_fmu_table_has_the_limits_as_tunable_parameters():
    from controller_fmu.variables import controller_spec, parameter_values

    table = {v.name: v for v in controller_spec().variables}
    for name in LIMITS:
        var = table[name]
        assert (var.causality, var.variability, var.type, var.start) == (
            "parameter",
            "tunable",
            "Real",
            0.0,
        )
    params = MTNParameters().replace(LIMITS)
    assert parameter_values(params, changed=True) == LIMITS


def test_fmu_shapes_like_the_core():
    slave = _slave(**LIMITS)
    core = MTNController(params=MTNParameters().replace(LIMITS))
    got = _slave_run(slave, 1.0, 0, 800)
    expected = []
    for _ in range(800):
        u = core.step(0.0, 1.0)
        expected.append([u, *core.outputs.x_d[:3]])
    assert got == expected
    assert got[-1][2] == pytest.approx(5.0, rel=1e-6)  # cruising at max_rate


def test_fmu_limits_tuned_between_steps_and_refused_when_invalid():
    slave = _slave()
    vr = slave.vr
    _slave_run(slave, 0.0, 0, 100)
    slave.set_real([vr["reference.max_rate"]], [2.0])
    rates = [row[2] for row in _slave_run(slave, 1.0, 100, 3000)]
    assert max(rates) == pytest.approx(2.0, rel=1e-6)
    slave.set_real([vr["reference.max_accel"]], [-1.0])
    assert not slave.do_step(3100 * H, H)
    assert "reference.max_accel" in slave.log_queue[-1].msg
    # the old limits stay until a valid value comes
    slave.set_real([vr["reference.max_accel"]], [0.0])
    assert slave.do_step(3100 * H, H)
    bad = _slave(**{"reference.max_rate": math.nan})
    assert "reference.max_rate" in bad.failure


def test_fmu_state_carries_the_shaping():
    from controller_fmu.controller_slave import MTNControllerSlave

    slave = _slave(**LIMITS)
    _slave_run(slave, 1.0, 0, 150)
    state = slave._get_fmu_state()
    first = _slave_run(slave, 1.0, 150, 200)
    other = _slave(**LIMITS)
    other._set_fmu_state(MTNControllerSlave._fmu_state_from_bytes(state))
    assert _slave_run(other, 1.0, 150, 200) == first


# -- the example -------------------------------------------------------------------------------


@pytest.mark.slow  # the demo's runs, about 9 s
def test_shaping_demo_on_the_hydraulic_plant(capsys):
    from examples import shaping_demo

    rows = {
        r.name.split(" ")[0] + str(r.changes.get("reference.lead", "")): r
        for r in shaping_demo.run(omegas=(10.0,))
    }
    default, slow = rows["default"], rows["slow"]
    lead0, lead2 = rows["shaped0"], rows["shaped2"]
    # measured: 3.6657; the slow prefilter 39.7 rad/s; the shaped ones scaled to 0.248
    assert default.step_peak_u == pytest.approx(3.6657, rel=1e-3)
    assert slow.changes["reference.bandwidth"] == pytest.approx(39.7, rel=0.02)
    for row in (slow, lead0, lead2):
        assert 0.24 <= row.step_peak_u <= shaping_demo.U_MAX
    # the lead-0 bound holds (measured 0.310 against 0.248)
    assert lead0.step_peak_u <= lead0.u_bound <= 1.3 * lead0.step_peak_u
    # 10 rad/s: the slow prefilter lags by 90 %, the shaped by the fast prefilter's 10 %,
    # with the lead by 0.0086 %
    assert slow.sine_error[0] == pytest.approx(0.90, rel=0.02)
    assert lead0.sine_error[0] == pytest.approx(0.100, rel=0.02)
    assert default.sine_error[0] == pytest.approx(0.100, rel=0.02)
    assert lead2.sine_error[0] <= 2e-4
    assert max(r.sine_peak_u[0] for r in rows.values()) <= shaping_demo.U_MAX
    # the steps: settled within 1 % in 131 ms shaped, 253 ms slow; overshoot 0.40 % with the
    # lead, 0.018 % without
    assert lead0.step_settle == pytest.approx(0.1314, abs=2e-3)
    assert slow.step_settle == pytest.approx(0.2533, abs=3e-3)
    assert lead0.step_overshoot <= 5e-4 and 0 < lead2.step_overshoot <= 6e-3
    print(shaping_demo.table(list(rows.values()), (10.0,)))
    assert "| shaped V=" in capsys.readouterr().out
