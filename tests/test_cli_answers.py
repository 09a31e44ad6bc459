"""A user's mistakes get answers: exit 2 and a message that names the mistake, not a
traceback, a run that diverges, or a run on a design meant for another plant.

Issue 27, item 6, with the native FMUs (the default ``mtn-fmu cosim`` path, the C loop):

* a parameter the FMU refuses at initialisation: the FMU's own logged reason, exit 2;
* a connection from a plant input or to a plant output (or the controller's likewise, or an
  input connected twice): exit 2 naming the variable and its causality; an unknown name gets
  "did you mean";
* ``--step-size -1e-4`` parses (argparse took it for an option) and is refused as a value;
* the package defaults (the hydraulic design) on another plant: a warning on stderr;
* FMI 3.0 array variables: refused.

The CLI runs in-process through :func:`mtn_fmu.cli.main` for 0.05 s at most.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from mtn_fmu import StepReference
from mtn_fmu.cli import main
from mtn_fmu.cosim import cosimulate
from mtn_fmu.cosim.checks import ParameterRefusedError, initialize_reporting
from mtn_fmu.cosim.loader import load_fmu
from mtn_fmu.errors import InputError, RunError, did_you_mean

STOP = "0.05"


@pytest.fixture(scope="module")
def motor_link(tmp_path_factory) -> Path:
    """The example plant MotorLink (FMI 2.0, C): input ``voltage``, outputs ``angle``,
    ``rate``, ``current``; not the hydraulic servo."""
    from plant_models.c_plants import build_example_plant

    return build_example_plant("motor_link", tmp_path_factory.mktemp("motor"))


def _fmus(native_fmus, version: int) -> tuple[Path, Path]:
    return native_fmus[("MTNController", version)], native_fmus[("HydraulicServo", version)]


def _cosim(controller: Path, plant: Path, *extra: str) -> list[str]:
    return [
        "cosim",
        *("--controller", str(controller), "--plant", str(plant)),
        *("--stop-time", STOP, "--csv", "", "--plot", ""),
        *extra,
    ]


def _refused(capsys, args: list[str]) -> str:
    """Run ``args``; assert exit 2, nothing on stdout, one line on stderr; that line."""
    code = main(args)
    captured = capsys.readouterr()
    assert (code, captured.out) == (2, "")
    assert captured.err.count("\n") == 1 and captured.err.startswith("mtn-fmu cosim: ")
    return captured.err.rstrip("\n")


# --------------------------------------------------------------------------------------
# 1. a parameter refused at initialisation: the FMU's own reason, exit 2
# --------------------------------------------------------------------------------------

REFUSED_AT_INIT = [
    pytest.param(
        "--set-controller",
        "filter.theta=-1",
        "filter.theta must be a finite number > 0, got -1.0",
        id="theta",
    ),
    pytest.param(
        "--set-controller",
        "sample_time=-1e-4",
        "sample_time must be a finite number > 0, got -0.0001",
        id="sample_time",
    ),
    pytest.param("--set-plant", "m=-1", "m must be finite and > 0, got -1.0", id="plant-m"),
]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize(("option", "assignment", "reason"), REFUSED_AT_INIT)
def test_a_refused_parameter_is_exit_2_with_the_fmus_reason(
    native_fmus, capsys, version, option, assignment, reason
):
    controller, plant = _fmus(native_fmus, version)
    fmu, role = (controller, "controller") if option == "--set-controller" else (plant, "plant")
    err = _refused(capsys, _cosim(controller, plant, option, assignment))
    assert err == (
        f"mtn-fmu cosim: {fmu.name} ({role}): fmi{version}ExitInitializationMode failed "
        f"with status 3 (error): invalid parameters: {reason}"
    )


@pytest.mark.parametrize("loop", ["python", "native"])
def test_the_refusal_is_the_same_for_both_loops(native_fmus, capsys, loop):
    controller, plant = _fmus(native_fmus, 2)
    err = _refused(capsys, _cosim(controller, plant, "--set-controller", "filter.theta=-1"))
    args = _cosim(controller, plant, "--set-controller", "filter.theta=-1", "--loop", loop)
    assert _refused(capsys, args) == err


@pytest.mark.parametrize("version", [2, 3])
def test_a_value_the_setter_refuses_is_exit_2_with_the_fmus_reason(native_fmus, capsys, version):
    """``u`` is the controller's output: its setter returns an error status."""
    controller, plant = _fmus(native_fmus, version)
    err = _refused(capsys, _cosim(controller, plant, "--set-controller", "u=1"))
    setter = "fmi2SetReal" if version == 2 else "fmi3SetFloat64"
    assert re.fullmatch(
        rf"mtn-fmu cosim: {controller.name} \(controller\): {setter} failed with status 3 "
        rf"\(error\): {setter}: u \(valueReference \d+\) cannot be set as Real; ignored",
        err,
    ), err


def test_cosimulate_raises_an_input_error_and_the_host_runs_on(native_fmus):
    controller, plant = _fmus(native_fmus, 3)
    with pytest.raises(ParameterRefusedError) as exc:
        cosimulate(controller, plant, StepReference(1.0), 0.01, plant_parameters={"k_s": -2.0})
    assert isinstance(exc.value, InputError)
    assert isinstance(exc.value.__cause__, FMICallException) and exc.value.__cause__.status == 3
    # still FMPy's exception of the refused call, for a caller that catches that
    assert isinstance(exc.value, FMICallException)
    assert (exc.value.function, exc.value.status) == ("fmi3ExitInitializationMode", 3)
    assert str(exc.value).endswith("invalid parameters: k_s must be finite and > 0, got -2.0")
    result = cosimulate(controller, plant, StepReference(1.0), 0.01)
    assert len(result.data) == 101 and 0.0 < result["y"][-1] < 1.0


@pytest.mark.parametrize("version", [2, 3])
def test_the_fmus_log_reaches_the_message_from_either_loop(native_fmus, capsys, version):
    """A run that diverges (a nu-loop pole beyond what 0.1 ms samples hold) stops with the
    FMU's logged reason, the same from the C loop as from the Python one: the FMUs log
    through FMPy's callbacks whichever loop calls them."""
    controller, plant = _fmus(native_fmus, version)
    gains = ("--set-controller", "control.k=1000", "--set-controller", "estimator.w_norm_max=1e3")
    errors = []
    for loop in ("native", "python"):
        assert main(_cosim(controller, plant, *gains, "--loop", loop)) == 1
        captured = capsys.readouterr()
        assert captured.out == ""
        errors.append(captured.err)
    assert errors[0] == errors[1]
    assert errors[0].startswith(
        f"mtn-fmu cosim: co-simulation stopped at t = 0.0031 s: controller fmi{version}DoStep "
        "failed with status 2 (discard) ([DISCARD] controller: step at t=0.0031"
    )
    assert "refused: controller diverged at t=0.0031 s: u=" in errors[0]


def test_a_refusal_without_the_callers_values_is_a_run_error(native_fmus):
    """An FMU that refuses with none of the caller's values set (here: initialised twice)
    is not the caller's input: :class:`RunError`, with the FMU's reason."""
    log: list[str] = []
    fmu = load_fmu(native_fmus[("HydraulicServo", 2)], "plant", log)
    try:
        initialize_reporting(fmu, None, 0.0, 1.0, log, "plant")
        with pytest.raises(RunError) as exc:
            initialize_reporting(fmu, None, 0.0, 1.0, log, "plant")
        assert not isinstance(exc.value, InputError)
        assert str(exc.value) == (
            f"{fmu.path.name} (plant): fmi2SetupExperiment failed with status 3 (error): "
            "fmi2SetupExperiment: not allowed in state StepMode (with its own start values)"
        )
    finally:
        fmu.instance.terminate()
        fmu.instance.freeInstance()


# --------------------------------------------------------------------------------------
# 2. connections: causality, twice, unknown names
# --------------------------------------------------------------------------------------

CONNECTIONS = [
    pytest.param(
        "voltage->y",
        "u->voltage",
        "MotorLink.fmu: 'voltage' is an input, not an output (plant output fed back to the "
        "controller); its outputs are: angle, rate, current",
        id="feedback-from-a-plant-input",
    ),
    pytest.param(
        "angle->y",
        "u->angle",
        "MotorLink.fmu: 'angle' is an output, not an input (plant input driven by the "
        "controller); its inputs are: voltage",
        id="drive-into-a-plant-output",
    ),
    pytest.param(
        "angle->u",
        "u->voltage",
        "{controller}: 'u' is an output, not an input (controller input fed by the plant); "
        "its inputs are: y, y_ref",
        id="feedback-into-a-controller-output",
    ),
    pytest.param(
        "angle->y",
        "y->voltage",
        "{controller}: 'y' is an input, not an output (controller output driving the plant)",
        id="drive-from-a-controller-input",
    ),
    pytest.param(
        "angle->y_ref",
        "u->voltage",
        "{controller}: input 'y_ref' is connected twice, to the reference and to plant "
        "output 'angle'; connect each input once",
        id="feedback-into-the-reference",
    ),
    pytest.param(
        "angel->y",
        "u->voltage",
        "MotorLink.fmu has no variable 'angel' (plant output; did you mean 'angle'?); its "
        "inputs and outputs are: voltage, angle, rate, current",
        id="misspelt-output",
    ),
    pytest.param(
        "angle->y",
        "u->voltag",
        "MotorLink.fmu has no variable 'voltag' (plant input or recorded output; did you "
        "mean 'voltage'?)",
        id="misspelt-input",
    ),
]


@pytest.mark.parametrize(("feedback", "drive", "message"), CONNECTIONS)
def test_a_wrong_connection_is_exit_2_naming_the_variable(
    native_fmus, motor_link, capsys, feedback, drive, message
):
    controller = native_fmus[("MTNController", 2)]
    args = _cosim(controller, motor_link, "--feedback", feedback, "--drive", drive)
    err = _refused(capsys, args)
    assert err.startswith("mtn-fmu cosim: " + message.format(controller=controller.name)), err


def test_two_feedbacks_into_one_input_are_refused(native_fmus, motor_link, capsys):
    controller = native_fmus[("MTNController", 2)]
    args = _cosim(controller, motor_link, "--drive", "u->voltage")
    args += ["--feedback", "angle->y", "--feedback", "rate->y"]
    assert _refused(capsys, args) == (
        f"mtn-fmu cosim: {controller.name}: input 'y' is connected twice, to plant output "
        "'angle' and to plant output 'rate'; connect each input once"
    )


def test_fmi3_connections_are_checked_too(native_fmus, capsys):
    controller, plant = _fmus(native_fmus, 3)
    err = _refused(capsys, _cosim(controller, plant, "--feedback", "u->y"))
    assert err == (
        f"mtn-fmu cosim: {plant.name}: 'u' is an input, not an output (plant output fed back "
        "to the controller); its outputs are: y, x[1], x[2], x[3]"
    )


def test_a_misspelt_parameter_gets_did_you_mean(native_fmus, capsys):
    controller, plant = _fmus(native_fmus, 2)
    err = _refused(capsys, _cosim(controller, plant, "--set-controller", "control.kk=1"))
    assert err.startswith(
        f"mtn-fmu cosim: {controller.name} has no variable 'control.kk' (parameter override; "
        "did you mean 'control.k'?); its parameters are: sample_time, "
    )
    err = _refused(capsys, _cosim(controller, plant, "--set-plant", "betae=1"))
    assert "(parameter override; did you mean 'beta_e'?)" in err
    # nothing close: no guess
    err = _refused(capsys, _cosim(controller, plant, "--set-plant", "zzzz=1"))
    assert "has no variable 'zzzz' (parameter override); its parameters are: m, " in err


def test_the_hint_is_the_scenario_readers():
    assert did_you_mean("runn", ["run", "fmus", "golden"]) == " (did you mean 'run'?)"
    assert did_you_mean("zzzz", ["run", "fmus"]) == ""


# --------------------------------------------------------------------------------------
# 3. negative numbers, the design for another plant, array variables
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--step-size", "-1e-4"], "--step-size must be a finite number > 0, got -0.0001"),
        (["--step-size=-1e-4"], "--step-size must be a finite number > 0, got -0.0001"),
        (["--step-size", "-0.0001"], "--step-size must be a finite number > 0, got -0.0001"),
        (["--step-size", "0"], "--step-size must be a finite number > 0, got 0"),
        (["--step-size", "-inf"], "--step-size must be a finite number > 0, got -inf"),
        (["--step-size", "nan"], "--step-size must be a finite number > 0, got nan"),
        (["--stop-time", "-5e-2"], "--stop-time must be a finite number > 0, got -0.05"),
    ],
)
def test_a_negative_step_parses_and_is_refused_as_a_value(native_fmus, capsys, extra, message):
    assert _refused(capsys, _cosim(*_fmus(native_fmus, 2), *extra)) == f"mtn-fmu cosim: {message}"


def test_a_negative_value_in_exponent_notation_is_taken(native_fmus, tmp_path, capsys):
    """``--step-value -5e-1``: a step to -0.5, run as asked (argparse alone refused it)."""
    csv = tmp_path / "r.csv"
    args = _cosim(*_fmus(native_fmus, 2), "--step-value", "-5e-1")
    args[args.index("--csv") + 1] = str(csv)
    assert main(args) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out.startswith("RMSE ")
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert np.all(data["y_ref"] == -0.5) and data["y"][-1] < -0.1


def test_every_subcommand_takes_a_negative_value_in_exponent_notation(tmp_path, capsys):
    """``tune --u-min -1e1`` gets past the parser to the plant's check (argparse alone: exit
    2, "expected one argument")."""
    missing = tmp_path / "missing.fmu"
    args = ["tune", "--plant", str(missing), "--u-min", "-1e1", "--u-max", "1e1"]
    assert main([*args, "--output", str(tmp_path / "t.toml")]) == 2
    assert capsys.readouterr().err == f"mtn-fmu tune: FMU not found: {missing}\n"


def _warning(controller: Path, plant: Path) -> str:
    return (
        f"mtn-fmu cosim: warning: {controller.name} carries the package defaults, a design "
        f"for the hydraulic servo, and {plant.name} (MotorLink) is another plant: these "
        "results say nothing about a design for it; design one with 'mtn-fmu tune --plant "
        f"{plant} --u-min U --u-max U --output FILE.toml' and run with --parameters FILE.toml\n"
    )


@pytest.mark.parametrize("values", [[], ["--set-controller", "control.k=2"]], ids=["", "k=2"])
def test_the_hydraulic_defaults_on_another_plant_are_a_warning(
    native_fmus, motor_link, capsys, values
):
    """``control.k=2`` is the default: still the hydraulic design."""
    controller = native_fmus[("MTNController", 2)]
    args = _cosim(controller, motor_link, "--feedback", "angle->y", "--drive", "u->voltage")
    assert main([*args, *values]) == 0
    captured = capsys.readouterr()
    assert captured.err == _warning(controller, motor_link)
    assert captured.out.startswith("RMSE ")


def test_no_warning_for_a_changed_design_or_a_hydraulic_plant(
    native_fmus, motor_link, c_plant_fmu, tmp_path, capsys
):
    controller, plant = _fmus(native_fmus, 2)
    connected = ("--feedback", "angle->y", "--drive", "u->voltage")
    tuned = tmp_path / "tuned.toml"  # as mtn-fmu tune writes one, with one value
    tuned.write_text('[parameters]\n"control.k" = 3.0\n', "utf-8")
    runs = [
        _cosim(controller, motor_link, *connected, "--set-controller", "control.k=3"),
        _cosim(controller, motor_link, *connected, "--parameters", str(tuned)),
        _cosim(controller, plant),  # HydraulicServo
        _cosim(controller, plant, "--set-plant", "m=50"),  # another mass: still its design
        # the C twin of the tests: another model identifier, the hydraulic constants
        _cosim(controller, c_plant_fmu, "--feedback", "piston_pos->y", "--drive", "u->valve_cmd"),
    ]
    for args in runs:
        assert main(args) == 0
        captured = capsys.readouterr()
        assert captured.err == "" and captured.out.startswith("RMSE "), args


def _with_array(fmu: Path, variable: str, path: Path) -> Path:
    """``fmu`` (FMI 3.0) with ``variable`` declared an array of 3 (a ``<Dimension>``)."""
    with zipfile.ZipFile(fmu) as zi, zipfile.ZipFile(path, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info)
            if info.filename == "modelDescription.xml":
                text, count = re.subn(
                    rf'(<Float64\s+name="{re.escape(variable)}"[^>]*?)/>',
                    r'\1><Dimension start="3"/></Float64>',
                    data.decode(),
                    count=1,
                )
                assert count == 1
                data = text.encode()
            zo.writestr(info, data)
    return path


@pytest.mark.parametrize(("role", "variable"), [("plant", "x[2]"), ("controller", "w_norm")])
def test_fmi3_array_variables_are_refused(native_fmus, tmp_path, capsys, role, variable):
    controller, plant = _fmus(native_fmus, 3)
    if role == "plant":
        plant = _with_array(plant, variable, tmp_path / "ArrayPlant.fmu")
        named = plant
    else:
        controller = _with_array(controller, variable, tmp_path / "ArrayController.fmu")
        named = controller
    assert _refused(capsys, _cosim(controller, plant)) == (
        f"mtn-fmu cosim: {named.name} has array variables (FMI 3.0 dimensions), which "
        f"mtn-fmu does not support: {variable}"
    )
