"""``mtn-fmu tune`` fails fast and clearly, and commissions first-order plants (issue 26).

* n = 1: the prefilter's bandwidth from the maths (no lead at n = 1: the lag is
  ``2 sine / w``, not ``C(2, 3) = 0``), against the analytic optimum and the exact lag of
  ``1/(1 + s/w)^2``; a first-order tank (``plant_models/c/drain_tank``) commissioned end to
  end;
* a move the input range cannot hold is refused right after the step test; ``--max-time``
  bounds the run; an output that does not settle needs ``--y-min``/``--y-max``, and every
  experiment stops before the output reaches them;
* a plant that fails during an experiment (``fmi2Error``, NaN) is named as such: the call,
  the experiment, the plant time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import re
import time

import numpy as np
import pytest

from mtn_fmu.cli import main
from mtn_fmu.commissioning import TuneError, TuneInputError, TuneRequest, tune
from mtn_fmu.commissioning.design import (
    bandwidth_floor,
    design,
    prefilter_bandwidth,
    prefilter_errors,
)
from mtn_fmu.commissioning.identification import Findings, OperatingPoint, StepTest
from plant_models.c_plants import C_SOURCE_DIR, build_c_fmu


def _cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def _cli_fd(capfd: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """:func:`_cli` through the file descriptors: tune's experiments run in a child process,
    whose progress lines reach the descriptors, not this process's ``sys.stderr`` object."""
    capfd.readouterr()
    code = main(list(args))
    out, err = capfd.readouterr()
    return code, out, err


# --------------------------------------------------------------------------------------
# n = 1: the prefilter (pure maths)


@pytest.mark.parametrize(("h", "omega", "sine"), [(0.02, 0.75, 0.1), (1e-3, 15.0, 5.0)])
def test_the_prefilter_at_n1_is_the_analytic_optimum(h, omega, sine):
    """At n = 1 the shaping is a rate limiter (no lead), the prefilter ``w^2/(s + w)^2``: its
    lag of a sine is ``2 sine/w`` (the first term of ``(1 + s/w)^2``; ``C(2, 3) = 0`` made it
    0 and the optimum ``w = 0``), its sampling bias ``w^2 h^2 sine/(16 omega)``; their sum is
    least at ``w^3 = 16 omega / h^2``, capped at ``0.25/h``."""
    from scipy.optimize import minimize_scalar

    w = prefilter_bandwidth(1, h, omega, sine)
    analytic = min((16.0 * omega / h**2) ** (1.0 / 3.0), 0.25 / h)
    assert w == pytest.approx(analytic, rel=1e-12) and w > 0
    # the least of the modelled sum, found numerically, over a wide bracket
    total = lambda x: sum(prefilter_errors(1, h, omega, sine, math.exp(x)))  # noqa: E731
    found = minimize_scalar(total, bounds=(math.log(1e-3 * sine), math.log(1e3 / h)))
    unbounded = math.exp(found.x)
    assert unbounded == pytest.approx((16.0 * omega / h**2) ** (1.0 / 3.0), rel=1e-4)
    lag, bias = prefilter_errors(1, h, omega, sine, unbounded)
    assert lag / bias == pytest.approx(2.0, rel=1e-3)  # m : p = 2 : 1 at the optimum
    # the modelled lag is the exact one of 1/(1 + s/w)^2 at sine << w (within 1 %)
    exact = abs(1.0 - 1.0 / (1.0 + 1j * sine / w) ** 2)
    assert prefilter_errors(1, h, omega, sine, w)[0] == pytest.approx(exact, rel=0.01)


def _first_order_findings() -> Findings:
    """A tank's findings at n = 1 (dy/dt = -0.2 y + 0.1 u; the step test settled), made by
    hand: the design alone, no FMU."""
    step = StepTest(0.6, True, 0.09, 3.0, 12.0, 20.0)
    points = (
        OperatingPoint(0.1, 0.63, 1, 0.1, (-0.3,), ((-0.3 + 0j),), 0.01, (0.3, 1.0)),
        OperatingPoint(0.3, 1.1, 1, 0.1, (-0.18,), ((-0.18 + 0j),), 0.01, (0.3, 1.0)),
    )
    return Findings(
        sample_time=0.02, y0=0.0, u_rest=0.0, order=1, input_gain=0.1, chain=(-0.24,),
        poles=((-0.24 + 0j),), noise_std=0.0, fit_error={1: 0.01}, doublet=(0.3, 1.0),
        restore="instance", runs=10, step_test=step, move=0.4, points=points,
        holding=((0.0, 0.0), (0.1, 0.63), (0.3, 1.1)),
    )  # fmt: skip


def test_a_first_order_design_has_a_prefilter(tmp_path):
    """The design at n = 1 (it failed: ``reference.bandwidth must be a finite number > 0,
    got 0.0``): the prefilter at the optimum of its two errors, a rate limit, no lead."""
    f = _first_order_findings()
    d = design(f, TuneRequest(tmp_path / "tank.fmu", u_min=0.0, u_max=2.0, y_step=0.4))
    assert d.structure.n == 1 and d.bandwidth == pytest.approx(0.75)  # 0.015 / h
    assert d.reference_bandwidth == pytest.approx(12.5)  # 0.25 / h: the optimum is above it
    assert d.max_rate > 0 and d.max_accel == 0.0
    assert d.params.reference.order == 2 and d.params.reference.lead == 0
    assert bandwidth_floor(f) == pytest.approx(1.0 / 3.0)  # the step test's rise time


def test_no_design_step_simulates_more_than_the_check(monkeypatch):
    """``shaped_demand`` at a slow shaping (the bisection's low end; the lead-screw stage's
    design hung there, millions of samples in Python per step) simulates at most the
    check's step run, :data:`CHECK_SAMPLES` samples, and still measures the move's peak
    demand (it is at its start: the full rate at once, for a rate limiter)."""
    import mtn_fmu.commissioning.design as design_module
    from mtn_fmu.commissioning.request import CHECK_SAMPLES

    steps = []

    class Counting(design_module.TrajectoryShaper):
        def step(self, *args, **kwargs):
            steps.append(1)
            return super().step(*args, **kwargs)

    monkeypatch.setattr(design_module, "TrajectoryShaper", Counting)
    f = _first_order_findings()
    slow = design_module.shaped_demand(f, 12.5, 1e-6, 0.0, 0.4)  # 4e5 s: 2e7 samples
    assert len(steps) == CHECK_SAMPLES
    assert slow == pytest.approx(1e-6, rel=0.01)  # B_1 (u - u_hold) = the rate, at once
    steps.clear()
    fast = design_module.shaped_demand(f, 12.5, 0.1, 0.0, 0.4)  # 4 s: 200 samples and more
    assert len(steps) < 1000 and fast == pytest.approx(0.1, rel=0.01)


def test_an_unstable_loop_of_the_model_does_not_lower_the_bandwidth(monkeypatch, tmp_path):
    """The noise's bound lowers the bandwidth while the ``u`` ripple is too large; a loop of
    the identified model that is unstable (ripple ``inf``; the lead-screw stage) is no
    noise bound: the design stays at its top at once (it lowered by 0.9 steps to 1e-3 of
    it), and the check judges. A ripple too large everywhere stops at the plant's floor."""
    import mtn_fmu.commissioning.design as design_module

    f = _first_order_findings()
    request = TuneRequest(tmp_path / "tank.fmu", u_min=0.0, u_max=2.0, y_step=0.4)
    calls = []

    def unstable(*args, **kwargs):
        calls.append(1)
        return math.inf

    monkeypatch.setattr(design_module, "u_noise", unstable)
    d = design(f, request)
    assert len(calls) == 1 and d.bandwidth == pytest.approx(0.75) and "noise" not in d.limits
    monkeypatch.setattr(design_module, "u_noise", lambda *args, **kwargs: 1e9)
    d = design(f, request)
    assert d.limits["noise"] == pytest.approx(bandwidth_floor(f)) == d.bandwidth


# --------------------------------------------------------------------------------------
# a first-order plant FMU, end to end


@pytest.fixture(scope="module")
def tank(tmp_path_factory):
    """``plant_models/c/drain_tank`` (n = 1, pump in [0, 2] L/s, drains with it off)."""
    return build_c_fmu(C_SOURCE_DIR / "drain_tank", tmp_path_factory.mktemp("tank"))


TANK = {"output": "level", "input": "pump_flow", "u_min": 0.0, "u_max": 2.0}


@pytest.fixture(scope="module")
def tuned_tank(tank):
    return tune(TuneRequest(tank, y_step=0.2, **TANK))


def test_a_first_order_tank_is_commissioned(tuned_tank):
    """n = 1 found, ``B_1 = 1/(1000 A) = 0.1`` m/L at both points of the move, the check
    passed, and the built loop (the native controller FMU against the tank) tracks the step
    to 0.2 m within 1 % and the sine within 10 % (measured 5.5 %), the pump within its range."""
    r = tuned_tank
    f = r.findings
    assert r.passed, r.report()
    assert f.order == 1 and f.step_test is not None and f.step_test.settled
    for point in f.points:
        assert point.input_gain == pytest.approx(0.1, rel=0.05)
    assert r.design.reference_bandwidth > 0 and r.design.structure.n == 1
    by = {c.name: c for c in r.checks}
    step = by["step"].trace
    assert step["level"][-1] == pytest.approx(0.2, rel=0.01)
    assert np.all(step["u"] >= 0.0) and np.all(step["u"] <= 2.0)
    assert by["sine"].metrics["tracking_ratio"] <= 0.1
    text = r.report()
    assert "attempt 1 at" in text and "passed" in text


def test_the_safe_output_range_is_reported_and_written(tuned_tank, tmp_path):
    """``y_min``/``y_max`` and ``max_time`` in the report and the ``[tune]`` table, with
    every attempt's bandwidth."""
    from mtn_fmu.commissioning import write_tuned_parameters

    request = dataclasses.replace(tuned_tank.request, y_min=-0.05, y_max=0.9, max_time=300.0)
    result = dataclasses.replace(tuned_tank, request=request)
    assert "safe output range [-0.05, 0.9]" in result.report()
    text = write_tuned_parameters(result, tmp_path / "tank.toml").read_text()
    assert "y_limits = [-0.05, 0.9]" in text and "max_time = 300.0" in text
    assert f"attempts_bandwidth = [{tuned_tank.design.bandwidth!r}]" in text


# --------------------------------------------------------------------------------------
# fail fast


def test_a_move_the_input_range_cannot_hold_is_refused_at_once(tmp_path, capfd):
    """The motor link with ``u`` in [-0.01, 0.01] V and a step of 0.5 rad (it ran 582 s and
    printed only ``checking at ...``): refused right after the step test, exit 1, saying
    what the range holds (the static gain 0.0877 rad/V: at most about 0.0009 rad) and what
    to change."""
    from plant_models.c_plants import build_example_plant

    plant = build_example_plant("motor_link", tmp_path)
    start = time.perf_counter()
    code, out, err = _cli_fd(
        capfd,
        "tune", "--plant", str(plant), "--feedback", "angle->y", "--drive", "u->voltage",
        "--u-min", "-0.01", "--u-max", "0.01", "--y-step", "0.5",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    took = time.perf_counter() - start
    assert code == 1, err
    assert took < 60.0
    assert "holds the output at most 0.000" in err and "static gain 0.08" in err
    assert "--y-step of at most" in err and "--u-min/--u-max" in err
    assert "\n  the step test ... [plant time 0.256 s, wall time" in err  # its progress line
    assert "the step test to the end of the input range ..." in err  # what it then measured
    assert "plant time" in err and "wall time" in err
    assert not (tmp_path / "x.toml").exists() and out == ""


def test_max_time_bounds_the_run(tank, tmp_path, capfd):
    """``--max-time``: past it the run stops, exit 1, naming the stage it had reached."""
    code, _, err = _cli_fd(
        capfd,
        "tune", "--plant", str(tank), "--feedback", "level->y", "--drive", "u->pump_flow",
        "--u-min", "0", "--u-max", "2", "--y-step", "0.2", "--max-time", "0.05",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    assert code == 1
    # where 0.05 s ends depends on the machine: the stage named is one that began
    found = re.search(r"\(--max-time 0\.05 s\) in (.+), [0-9.e+]+ s of plant time run", err)
    assert found, err
    assert re.search(rf"^\s*{re.escape(found.group(1))}\b.* \[plant time", err, re.M), err
    assert "s of plant time run: give a larger --max-time" in err
    assert not (tmp_path / "x.toml").exists()
    with pytest.raises(TuneInputError, match="max_time must be a finite number > 0"):
        TuneRequest(tank, max_time=0.0)


@pytest.mark.slow  # a second commissioning with three checks, about 30 s
def test_the_retries_stop_at_what_the_plant_needs(tuned_tank, monkeypatch):
    """Each failed check is retried at 0.6 times the bandwidth, but never below what the
    identified plant needs (``bandwidth_floor``: here the tank's own time scale); the report
    lists every attempt, the last one too, and why the retries ended. (The check is made to
    fail each time, after running: the retry loop is what is tested.)"""
    import mtn_fmu.commissioning.procedure as procedure

    real = procedure.check

    def failing(*args, **kwargs):
        runs = real(*args, **kwargs)
        return [dataclasses.replace(runs[0], passed=False, failures=("made to fail",)), *runs[1:]]

    monkeypatch.setattr(procedure, "check", failing)
    r = tune(dataclasses.replace(tuned_tank.request))
    floor = bandwidth_floor(r.findings)
    assert not r.passed and len(r.attempts) >= 2
    assert all(omega >= floor for omega, _ in r.attempts)
    assert r.attempts[-1][0] * 0.6 < floor  # stopped: the next one would be below
    text = r.report()
    for i, (omega, _) in enumerate(r.attempts, start=1):
        assert f"attempt {i} at {omega:.4g} rad/s failed: step" in text
    assert "below what the identified plant needs" in text


# --------------------------------------------------------------------------------------
# an output that does not settle (an integrator): a safe output range


def test_an_integrator_without_a_range_or_a_step_is_refused(c_plant_fmu, tmp_path):
    """The servo plant (a hydraulic cylinder: an integrator) with neither ``--y-step`` nor
    ``--y-min``/``--y-max``: its step test does not settle; exit 1 at once asking for a safe
    output range (the lead-screw stage was driven 2.16 m)."""
    code, _, err = _cli(
        "tune", "--plant", str(c_plant_fmu), "--feedback", "piston_pos->y",
        "--drive", "u->valve_cmd", "--u-min", "-5", "--u-max", "5",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    assert code == 1
    assert "does not settle at a constant input" in err and "--y-min/--y-max" in err


def test_the_experiments_keep_to_the_safe_output_range(c_plant_fmu):
    """With ``y_min``/``y_max`` every experiment stops before the output comes within 5 %
    of the range of a limit: the step test ends there (without the range it ran to 2
    ``y_step``); the range is in the report."""
    from mtn_fmu.commissioning import PlantRunner, identify

    request = TuneRequest(
        c_plant_fmu, output="piston_pos", input="valve_cmd", u_min=-5.0, u_max=5.0,
        y_step=0.5, y_min=-0.2, y_max=1.0,
    )  # fmt: skip
    with PlantRunner(request, 1e-4) as runner:
        f = identify(runner, request)
    test = f.step_test
    assert test is not None and not test.settled
    guard = 1.0 - 0.05 * 1.2
    peak = float(np.max(f.y0 + test.response))
    assert guard <= peak < guard + 0.02  # ended at the guard (checked every 64 samples)
    assert float(np.max(np.abs(f.response))) <= 0.25 + 1e-9  # the doublets: within half
    with pytest.raises(TuneInputError, match="leaves the safe output range"):
        with PlantRunner(dataclasses.replace(request, y_step=1.0), 1e-4) as runner:
            identify(runner, dataclasses.replace(request, y_step=1.0))
    with pytest.raises(TuneInputError, match="y_min must be below y_max"):
        TuneRequest(c_plant_fmu, y_min=1.0, y_max=0.0)


# --------------------------------------------------------------------------------------
# a plant that fails during an experiment


@pytest.fixture(scope="module")
def fault_plant(tmp_path_factory):
    from fmus.build_fault_plant import build_fault_plant_fmu

    return build_fault_plant_fmu(tmp_path_factory.mktemp("fault"))


@pytest.mark.parametrize(
    ("mode", "at", "says"),
    [
        (1, 0.01, "in the rest run at t = 0.01 s of plant time: fmi2DoStep: fmi2DoStep failed "
         "with status 3 (error). ([ERROR] plant0: fmi2DoStep: fault mode 1"),
        (2, 0.05, "returned piston_pos = nan in the doublets of 1.5 around u = 0 at t = 0.0501 "
         "s of plant time (fmi2GetReal)"),
    ],
)  # fmt: skip
def test_a_plant_failure_is_named_not_diverged(fault_plant, tmp_path, mode, at, says):
    """``FaultPlantC`` failing (``fmi2Error`` from ``fmi2DoStep`` at 10 ms, in the rest run
    of 25.6 ms; NaN outputs from 50 ms, in the doublets: the step test reached twice the
    step before): exit 1 naming the call, the experiment and the plant time, the FMU's own
    message quoted; no "diverged", no advice to change ``--y-step`` (the experiments were
    cut short and the checks said "diverged")."""
    code, out, err = _cli(
        "tune", "--plant", str(fault_plant), "--feedback", "piston_pos->y",
        "--drive", "u->valve_cmd", "--u-min", "-5", "--u-max", "5", "--y-step", "1",
        "--set-plant", f"fault_mode={mode}", "--set-plant", f"fault_time={at}",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    assert code == 1, err
    message = err.split("mtn-fmu tune: ")[-1]
    assert message.startswith("the plant FMU ") and says in message
    assert "diverged" not in err and "--y-step" not in message
    assert out == "" and not (tmp_path / "x.toml").exists()


def test_a_plant_failure_raises_from_the_library(fault_plant):
    request = TuneRequest(
        fault_plant, output="piston_pos", input="valve_cmd", u_min=-5.0, u_max=5.0,
        y_step=1.0, plant_parameters=(("fault_mode", 2.0), ("fault_time", 0.0)),
    )  # fmt: skip
    with pytest.raises(TuneError, match=r"in the rest run at t = 0\.0001 s"):
        tune(request)


@pytest.mark.slow  # the experiments, the controller's build and one check: about 20 s
@pytest.mark.parametrize(
    ("mode", "says"),
    [
        (1, "an FMU failed in the check's run 'step': co-simulation stopped at t = 0.5"),
        (2, "the plant FMU returned a non-finite piston_pos in the check's run 'step'"),
    ],
)
def test_a_plant_failure_in_the_check_is_named_not_diverged(fault_plant, mode, says):
    """The fault at 0.5 s, after every experiment's end (each runs from t = 0, the longest
    0.3 s): the check's first run meets it, and the run stops there naming it, instead of
    five retries of "diverged" runs and the advice of a smaller --y-step."""
    request = TuneRequest(
        fault_plant, output="piston_pos", input="valve_cmd", u_min=-5.0, u_max=5.0,
        y_step=1.0, plant_parameters=(("fault_mode", float(mode)), ("fault_time", 0.5)),
    )  # fmt: skip
    with pytest.raises(TuneError) as caught:
        tune(request)
    assert says in str(caught.value) and "fault mode" in str(caught.value)


# --------------------------------------------------------------------------------------
# an integrator at n = 1: the lead-screw stage


def test_an_integrator_is_fitted_at_n1_without_its_static_term():
    """``dy/dt = B u`` (a pole at the origin): fitted at n = 1 with ``a_1`` fixed at 0 (what
    ``_refine`` does with an unstable pole too slow to have shown), ``B`` is found; it was
    left 0 (no coefficient to keep, no fit), and the design refused "the identified input
    gain is 0.0"."""
    from mtn_fmu.commissioning.identification import _doublet, _fit_chain

    h, b, count = 1e-3, 0.0078, 2000
    v = _doublet(count, 7.2, 6 * count)
    d = np.concatenate([[0.0], np.cumsum(b * h * v)])  # exact for the held input
    chain, gain, error = _fit_chain(d, v, 1, h, 4.0 / (count * h), static=False)
    assert chain == (0.0,) and gain == pytest.approx(b, rel=1e-6) and error < 1e-6


@pytest.fixture(scope="module")
def lead_screw(tmp_path_factory):
    """``tests/fmus/lead_screw_c``: a stage on a lead screw, a DC motor, Coulomb friction, no
    end stops (0.056 m/s at 7.2 V)."""
    from pathlib import Path

    source = Path(__file__).resolve().parent / "fmus" / "lead_screw_c"
    return build_c_fmu(source, tmp_path_factory.mktemp("screw"))


@pytest.mark.slow  # the doublets around rest run 16 s of a 1 ms plant: about 80 s
def test_the_lead_screw_stage_within_a_safe_range(lead_screw):
    """The lead-screw stage with ``--y-step 2`` hung in the design (the noise loop lowered
    the bandwidth to 1e-3 of its top, ``shaped_demand`` simulated millions of samples).
    With a safe range of [-0.5, 2.5] m: identified as an integrator at the loop's time
    scale (n = 1, its pole at 0), no experiment past the range's guard, the check passed."""
    request = TuneRequest(
        lead_screw, output="position", input="voltage", u_min=-24.0, u_max=24.0, y_step=2.0,
        y_min=-0.5, y_max=2.5,
    )  # fmt: skip
    start = time.perf_counter()
    r = tune(request)
    assert time.perf_counter() - start < request.max_time
    f = r.findings
    assert r.passed, r.report()
    assert f.order == 1 and f.poles == (0j,) and f.input_gain == pytest.approx(0.00776, rel=0.01)
    test = f.step_test
    assert test is not None and not test.settled
    assert float(np.max(test.response)) < 2.5 - 0.05 * 3.0 + 0.01  # ended at the guard
