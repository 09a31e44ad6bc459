"""The FMUs in a third-party master: OSP libcosim (``libcosimpy`` 0.0.6, libcosim 0.11.2).

libcosim's fixed-step algorithm couples in Jacobi order: the controller reads ``y(t_k)``,
the plant holds the ``u`` computed at ``t_{k-1}`` (at rest over the first step). What is
checked, and measured:

* that coupling, exactly: the loop of the native FMUs in libcosim is
  ``simulate_closed_loop(..., measurement_delay=1)`` one sample later (``y[k + 1]`` here is
  ``y[k]`` there) to 1.3e-13 over the full 10 s step; the C servo plant's loop to 1.2e-12
  (its RK4 sub-steps); the Python FMUs (0.2 s here, the full runs in
  ``examples/libcosim_step.py``) to 8.9e-14 over 1 s;
* the paper's Table 1 bound in libcosim (full 10 s, h = 1e-4): RMSE 0.028247 <= 0.0336;
* what the delay does, against the Gauss-Seidel loop (``mtn_fmu.cosim.cosimulate`` and the
  pure-Python loop, RMSE 0.0282537, MAE 0.0013637): RMSE 0.0282472 (-0.023 %), MAE
  0.0018459 (+35.4 %). ``measurement_delay=1`` gives RMSE 0.0280696 and MAE 0.0018359: the
  same trajectory one sample earlier, without libcosim's extra sample of error 1 at
  ``t = 0`` (1 / 100 001 of the squared RMSE and of the MAE);
* re-instantiation: a second execution in the same process, with the same FMU files,
  repeats the first bit for bit (native and Python FMUs);
* several instances: two loops of the same FMUs in one execution, stepped by libcosim's
  worker threads, each bit for bit its solo run;
* libcosim calls neither ``fmi2Reset`` nor the FMU-state functions, and libcosimpy exposes
  neither (``examples/libcosim_step.py --trace-fmi-calls`` lists the calls), so those are
  checked with FMPy and the C host (``tests/test_fmu.py``, ``tests/test_native_fmu.py``);
* bad input: a missing FMU, an unknown variable, an invalid parameter, a diverging loop
  give a clear error and no crash.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from agreement import assert_agrees
from tools import missing

from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from mtn_fmu.cosim import CosimulationError, FmuLoadError
from mtn_fmu.paper import PAPER_TABLES, SCENARIOS
from plant_models import HydraulicServo

if sys.version_info < (3, 11):
    pytest.skip("libcosimpy needs Python >= 3.11", allow_module_level=True)
try:
    import libcosimpy  # noqa: F401  # mtn_fmu.cosim.libcosim imports it only when it runs
except ImportError as exc:  # the test extra installs it
    missing(f"libcosimpy is not installed ({exc}; pip install -e '.[test]')")

from mtn_fmu.cosim.libcosim import LibcosimLoop, cosimulate_libcosim, libcosim_version, run_libcosim

H = SCENARIOS["step"].step_size
FULL = SCENARIOS["step"].stop_time
SHORT = 0.2  # the Python FMUs: 10 s take 8-20 s each in libcosim
SERVO = {"plant_to_controller": {"piston_pos": "y"}, "controller_to_plant": {"u": "valve_cmd"}}


@pytest.fixture(scope="module")
def fmus(built_fmus, native_fmus, c_plant_fmu):
    """``{label: path}`` of the controllers and plants."""
    return {
        "python controller": built_fmus[0],
        "python plant": built_fmus[1],
        "native controller": native_fmus[("MTNController", 2)],
        "native plant": native_fmus[("HydraulicServo", 2)],
        "servo plant": c_plant_fmu,
    }


@pytest.fixture(scope="module")
def delayed_core():
    """The pure-Python loop with one sample of measurement delay, the full step."""
    return simulate_closed_loop(
        MTNController(), HydraulicServo(), StepReference(1.0), FULL, measurement_delay=1
    )


def _one_sample_later(y: np.ndarray, delayed: np.ndarray, quantity: str = "closed_loop_y") -> float:
    """Assert ``y[k + 1]`` is ``delayed[k]`` to the cross-implementation tolerance
    ``quantity`` (absolute: ``y`` settles at 1); ``y[1]`` must be the plant still at rest."""
    assert y[0] == y[1] == 0.0
    return assert_agrees(quantity, y[1:], delayed[: len(y) - 1], scale=1.0, label="y")


@pytest.fixture(scope="module")
def native_full(fmus):
    """The native controller and plant in libcosim, the full 10 s step."""
    return cosimulate_libcosim(fmus["native controller"], fmus["native plant"], FULL, H)


@pytest.fixture(scope="module")
def servo_full(fmus):
    """The native controller and the C servo plant in libcosim, the full 10 s step."""
    return cosimulate_libcosim(fmus["native controller"], fmus["servo plant"], FULL, H, **SERVO)


def test_libcosim_version():
    assert libcosim_version() == "0.11.2"


# --------------------------------------------------------------------------------------
# the coupling: one step of delay on u
# --------------------------------------------------------------------------------------


@pytest.mark.slow  # the full 10 s step in libcosim
def test_native_loop_is_the_delayed_core_one_sample_later(native_full, delayed_core):
    assert len(native_full["y"]) == len(delayed_core["y"]) == round(FULL / H) + 1
    _one_sample_later(native_full["y"], delayed_core["y"])  # measured 1.3e-13
    # the controller's outputs as libcosim observes them: at t_k, those computed at t_(k-1),
    # from the same measurements as the delayed core's at t_(k-1)
    assert native_full["u"][0] == 0.0
    assert_agrees("closed_loop", native_full["u"][1:], delayed_core["u"][:-1], label="u")
    # the metrics: the same trajectory, and one more sample of error 1 at t = 0
    n, last = len(native_full["y"]), delayed_core["y"][-1] - 1.0
    lib, core = native_full.metrics(), delayed_core.metrics()
    assert lib.rmse**2 == pytest.approx(core.rmse**2 + (1.0 - last**2) / n, rel=1e-9)
    assert lib.mae == pytest.approx(core.mae + (1.0 - abs(last)) / n, rel=1e-9)


@pytest.mark.slow  # the full 10 s step in libcosim
def test_servo_plant_loop_is_the_delayed_core_one_sample_later(servo_full, delayed_core):
    # the C servo plant integrates by RK4 sub-steps: another model, measured 1.2e-12
    _one_sample_later(servo_full["piston_pos"], delayed_core["y"], "servo_plant_y")


@pytest.mark.parametrize(
    "controller, plant",
    [
        ("python controller", "python plant"),
        ("python controller", "native plant"),
        ("python controller", "servo plant"),
        ("native controller", "python plant"),
    ],
)
def test_python_fmus_in_libcosim(fmus, delayed_core, controller, plant):
    connections = SERVO if plant == "servo plant" else {}
    result = cosimulate_libcosim(fmus[controller], fmus[plant], SHORT, H, **connections)
    steps = round(SHORT / H)
    y = result[result.output_column]
    assert len(y) == steps + 1
    quantity = "servo_plant_y" if plant == "servo plant" else "closed_loop_y"
    _one_sample_later(y, delayed_core["y"], quantity)


@pytest.mark.slow  # the full 10 s steps in libcosim
def test_libcosim_meets_table_1(native_full, servo_full):
    """The paper's MTN RMSE of the unit step (Table 1) in libcosim's fixed-step master."""
    paper_rmse = PAPER_TABLES["step"]["mtn"][0]
    for result in (native_full, servo_full):
        assert result.metrics().rmse <= paper_rmse


def test_the_delay_against_gauss_seidel(native_full, delayed_core, hydraulic_step):
    """What one step of delay does to the metrics (the Gauss-Seidel loop: the session's
    pure-Python run, which ``cosimulate`` reproduces)."""
    jacobi, seidel = native_full.metrics(), hydraulic_step.metrics()
    delayed = delayed_core.metrics()
    assert delayed.rmse == pytest.approx(0.027049948175027, rel=1e-9)
    assert delayed.mae == pytest.approx(0.001022643432379, rel=1e-9)
    assert jacobi.rmse == pytest.approx(0.027234162301651, rel=1e-9)
    assert jacobi.mae == pytest.approx(0.001032643328665, rel=1e-9)
    assert seidel.rmse == pytest.approx(0.027113073951465, rel=1e-9)
    assert seidel.mae == pytest.approx(0.001013500995869, rel=1e-9)
    # the default design barely feels the delay (version 0.1's defaults: RMSE -0.02 %,
    # MAE +35 %)
    assert jacobi.rmse / seidel.rmse - 1 == pytest.approx(4.4661e-3, rel=1e-3)
    assert jacobi.mae / seidel.mae - 1 == pytest.approx(1.8887e-2, rel=1e-3)


# --------------------------------------------------------------------------------------
# the FMUs' behaviour under libcosim
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["native", "python"])
def test_reinstantiation_repeats_the_run(fmus, kind):
    controller, plant = fmus[f"{kind} controller"], fmus[f"{kind} plant"]
    first = cosimulate_libcosim(controller, plant, 0.05, H, record_controller=("u", "w_norm"))
    second = cosimulate_libcosim(controller, plant, 0.05, H, record_controller=("u", "w_norm"))
    for name in ("y", "u", "w_norm"):
        assert np.array_equal(first[name], second[name]), name


@pytest.mark.parametrize("kind", ["native", "python"])
def test_several_instances_in_one_execution(fmus, kind):
    controller, plant = fmus[f"{kind} controller"], fmus[f"{kind} plant"]
    loops = [
        LibcosimLoop(controller, plant),
        LibcosimLoop(controller, plant, y_ref=0.5, controller_parameters={"control.k": 2.5}),
    ]
    together = run_libcosim(loops, 0.05, H)
    for loop, result in zip(loops, together, strict=True):
        (alone,) = run_libcosim([loop], 0.05, H)
        assert np.array_equal(result["y"], alone["y"])
        assert np.array_equal(result["u"], alone["u"])
    assert not np.array_equal(together[0]["y"], together[1]["y"])


# --------------------------------------------------------------------------------------
# bad input: a clear error, the process goes on
# --------------------------------------------------------------------------------------


def test_missing_fmu_and_unknown_variable(fmus, tmp_path):
    with pytest.raises(FmuLoadError, match="FMU not found"):
        cosimulate_libcosim(tmp_path / "none.fmu", fmus["native plant"], 0.01, H)
    with pytest.raises(FmuLoadError, match=r"has no variable 'position' \(plant output\)"):
        cosimulate_libcosim(
            fmus["native controller"],
            fmus["native plant"],
            0.01,
            H,
            plant_to_controller={"position": "y"},
        )
    with pytest.raises(ValueError, match="whole number of steps"):
        cosimulate_libcosim(fmus["native controller"], fmus["native plant"], 0.01005, H)


@pytest.mark.parametrize("kind", ["native", "python"])
def test_invalid_parameter_stops_the_run_with_the_fmus_message(fmus, kind):
    """The native controller refuses at ``exitInitializationMode`` (libcosim itself would
    abort the process there: the runner checks the initialisation first), the Python one
    at its first step."""
    with pytest.raises(CosimulationError) as exc:
        cosimulate_libcosim(
            fmus[f"{kind} controller"],
            fmus["native plant"],
            0.01,
            H,
            controller_parameters={"filter.theta": -1.0},
        )
    expected = "refuses to initialise" if kind == "native" else "libcosim stopped at t = 0 s"
    assert expected in str(exc.value)
    if kind == "native":
        assert "filter.theta must be a finite number > 0, got -1.0" in str(exc.value)


@pytest.mark.parametrize("kind", ["native", "python"])
def test_an_enumeration_start_value_is_refused_saying_what_to_do(fmus, kind):
    """libcosim 0.11 ignores FMI 2.0 enumeration variables (it warns "FMI 2.0 Enumeration
    variable type not supported", and the variable is not in its list): a start value for
    one is refused before the run, naming the way that works (the FMU's start value)."""
    with pytest.raises(ValueError) as exc:
        cosimulate_libcosim(
            fmus[f"{kind} controller"],
            fmus["native plant"],
            0.01,
            H,
            controller_parameters={"differentiator.kind": "levant"},
        )
    assert str(exc.value) == (
        "MTNController: differentiator.kind is an FMI enumeration, which this host (OSP "
        "libcosim 0.11) ignores and cannot set: build the FMU with that start value "
        "(mtn-fmu build --parameters FILE.toml) or run the loop with mtn-fmu cosim"
    )


def test_a_diverging_loop_stops_with_an_error(fmus):
    """A nu-loop pole at ``k * rate = 1e5`` rad/s, beyond what 0.1 ms samples can hold: the
    controller refuses the step (discard), and libcosim stops the run."""
    with pytest.raises(CosimulationError, match=r"libcosim stopped at t = 0\.0"):
        cosimulate_libcosim(
            fmus["native controller"],
            fmus["native plant"],
            0.1,
            H,
            controller_parameters={"control.k": 1000.0, "estimator.w_norm_max": 1e3},
        )
