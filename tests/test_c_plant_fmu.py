"""The hand-written C plant FMU ``ServoPlantC`` (``tests/fmus/servo_plant_c``).

It is a fixture for the co-simulation runner: an FMI 2.0 Co-Simulation FMU of the
servo-hydraulic plant (53) that is not made by the project's own exporter and whose
variables are not called ``u``/``y``. These tests check the FMU itself against an
independent reference: the exact zero-order-hold discretisation of the same linear system.

Measured (gcc, x86-64): against the exact ZOH solution over 0.2 s with
``u = 1e-3 sin(50 t)`` held over 1e-4 s, the largest error relative to the largest value is
about 6e-14 for ``piston_pos``, 6e-13 for ``piston_vel`` and 2e-12 for ``force_term``.
Communication steps 1e-4 and 5e-5 give bit-identical outputs (both integrate with
sub-steps of exactly 1e-5); 1e-4/3 (sub-steps of 1e-4/12) agrees to about 1e-12.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmi_callbacks import LogRecord, recording_callbacks
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Error,
)
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu
from fmus.build_c_plant import MODEL_IDENTIFIER, SOURCE_DIR, build_c_plant_fmu
from numpy.typing import NDArray
from scipy.signal import cont2discrete

# the paper's values, as in the model description
PARAMS = {
    "m": 38.0,
    "k_s": 1.425e4,
    "c": 1.425e3,
    "V_t": 5.6e-5,
    "beta_e": 600e6,
    "omega": 2.8e-4,
    "C_t": 4e-13,
    "chi": 1e-2,
}
OUTPUTS = ("piston_pos", "piston_vel", "force_term")
H = 1e-4  # communication step = hold interval of the input samples
N_STEPS = 2000  # 0.2 s


def _state_space(p: dict[str, float]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B)`` of (53) written out from the parameters (independent of the C code)."""
    m, k_s, c, V_t = p["m"], p["k_s"], p["c"], p["V_t"]
    beta_e, omega, C_t, chi = p["beta_e"], p["omega"], p["C_t"], p["chi"]
    f11, f12 = k_s / m, c / m
    f21 = 4 * beta_e * omega**2 / (V_t * m)
    f22 = 4 * beta_e * C_t / (V_t * m)
    f23 = 4 * beta_e * omega * chi / (V_t * m)
    a = np.array([[0.0, 1.0, 0.0], [-f11, -f12, 1.0], [0.0, -f21, -f22]])
    b = np.array([[0.0], [0.0], [f23]])
    return a, b


def _zoh_reference(
    u: NDArray[np.float64], h: float, x0: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Exact states at ``k h`` for ``u[k]`` held over ``[k h, (k+1) h)``: shape (len(u)+1, 3)."""
    a, b = _state_space(PARAMS)
    ad, bd, *_ = cont2discrete((a, b, np.eye(3), np.zeros((3, 1))), h, "zoh")
    x = np.zeros((len(u) + 1, 3))
    if x0 is not None:
        x[0] = x0
    for k, uk in enumerate(u):
        x[k + 1] = ad @ x[k] + bd[:, 0] * uk
    return x


def _rel_err(actual: NDArray[np.float64], expected: NDArray[np.float64]) -> float:
    """Largest absolute deviation over the largest absolute reference value."""
    return float(np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))


def _sine_samples(n: int = N_STEPS, h: float = H) -> tuple[NDArray[np.float64], NDArray]:
    t = np.arange(n + 1) * h
    return t, 1e-3 * np.sin(50.0 * t)


# --------------------------------------------------------------------------------------
# fixtures and helpers
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler 'cc' on PATH")
    return build_c_plant_fmu(tmp_path_factory.mktemp("c_plant"))


@pytest.fixture(scope="module")
def model_description(fmu_path: Path) -> ModelDescription:
    return fmpy.read_model_description(fmu_path, validate=True)


@pytest.fixture(scope="module")
def unzipdir(fmu_path: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    return fmpy.extract(fmu_path, unzipdir=tmp_path_factory.mktemp("c_plant_unzipped"))


@pytest.fixture(scope="module")
def vr(model_description: ModelDescription) -> dict[str, int]:
    return {v.name: v.valueReference for v in model_description.modelVariables}


@pytest.fixture
def make_slave(
    model_description: ModelDescription, unzipdir: str
) -> Callable[..., tuple[FMU2Slave, list[LogRecord]]]:
    """Factory: an instantiated slave and its log; every instance is freed at teardown."""
    made: list[FMU2Slave] = []

    def make(logging_on: bool = False) -> tuple[FMU2Slave, list[LogRecord]]:
        records: list[LogRecord] = []
        slave = FMU2Slave(
            guid=model_description.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=model_description.coSimulation.modelIdentifier,
            instanceName=f"plant{len(made)}",
        )
        slave.instantiate(callbacks=recording_callbacks(records), loggingOn=logging_on)
        made.append(slave)
        return slave, records

    yield make
    for slave in made:
        slave.freeInstance()


def _initialize(slave: FMU2Slave, vr: dict[str, int], **start: float) -> None:
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    if start:
        slave.setReal([vr[k] for k in start], list(start.values()))
    slave.exitInitializationMode()


def _run(
    slave: FMU2Slave, vr: dict[str, int], u: NDArray[np.float64], h: float, substeps: int = 1
) -> NDArray[np.float64]:
    """Hold ``u[k]`` over ``[k h, (k+1) h)`` in ``substeps`` doSteps; outputs at ``k h``."""
    outs = [vr[name] for name in OUTPUTS]
    dh = h / substeps
    y = [slave.getReal(outs)]
    for k, uk in enumerate(u):
        slave.setReal([vr["valve_cmd"]], [float(uk)])
        for j in range(substeps):
            slave.doStep(currentCommunicationPoint=k * h + j * dh, communicationStepSize=dh)
        y.append(slave.getReal(outs))
    return np.array(y)


# --------------------------------------------------------------------------------------
# 1. build and validation
# --------------------------------------------------------------------------------------


def test_fmu_builds_and_validates(fmu_path: Path, model_description: ModelDescription) -> None:
    assert fmu_path.name == "ServoPlantC.fmu" and fmu_path.is_file()
    assert validate_fmu(str(fmu_path)) == []

    md = model_description
    assert md.fmiVersion == "2.0"
    assert md.coSimulation is not None and md.modelExchange is None
    assert md.coSimulation.modelIdentifier == MODEL_IDENTIFIER
    assert md.defaultExperiment.stopTime == "1" and float(md.defaultExperiment.stepSize) == 1e-4
    by_name = {v.name: v for v in md.modelVariables}
    assert "u" not in by_name and "y" not in by_name
    assert by_name["valve_cmd"].causality == "input"
    assert [o.variable.name for o in md.outputs] == list(OUTPUTS)
    assert [u.variable.name for u in md.initialUnknowns] == list(OUTPUTS)
    assert {u.name for u in md.unitDefinitions} >= {"kg", "N/m", "N.s/m", "m3", "Pa", "m2"}
    for name, value in PARAMS.items():
        v = by_name[name]
        assert (v.causality, v.variability) == ("parameter", "fixed")
        assert float(v.start) == value and v.unit is not None
    for name in ("x1_0", "x2_0", "x3_0"):
        assert float(by_name[name].start) == 0.0


def test_the_validator_is_not_vacuous(tmp_path: Path) -> None:
    """The same description without InitialUnknowns is rejected, so ``[]`` above means something."""
    text = (SOURCE_DIR / "modelDescription.xml").read_text()
    start, end = text.index("<InitialUnknowns>"), text.index("</InitialUnknowns>")
    (tmp_path / "modelDescription.xml").write_text(
        text[:start] + text[end + len("</InitialUnknowns>") :]
    )
    problems = validate_fmu(str(tmp_path))
    assert len(problems) == 1 and "InitialUnknowns" in problems[0]


# --------------------------------------------------------------------------------------
# 2. open loop against the exact ZOH solution
# --------------------------------------------------------------------------------------


def test_reference_system_has_the_papers_poles() -> None:
    a, b = _state_space(PARAMS)
    poles = sorted(np.linalg.eigvals(a), key=lambda z: z.real, reverse=True)
    assert poles[0] == pytest.approx(-0.0019, abs=5e-5)
    assert poles[1].real == pytest.approx(-19.0, abs=0.1)
    assert abs(poles[1].imag) == pytest.approx(297.4, abs=0.1)
    assert b[2, 0] == pytest.approx(3.158e6, rel=1e-4)


def test_simulate_fmu_matches_exact_zoh_solution(fmu_path: Path) -> None:
    t, u = _sine_samples()
    signal = np.zeros(len(t), dtype=[("time", np.float64), ("valve_cmd", np.float64)])
    signal["time"], signal["valve_cmd"] = t, u
    result = fmpy.simulate_fmu(
        str(fmu_path), stop_time=0.2, output_interval=H, step_size=H, input=signal
    )
    assert len(result) == N_STEPS + 1
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-12)

    x = _zoh_reference(u[:-1], H)
    assert np.max(np.abs(x[:, 0])) > 1e-3  # a real, non-trivial response (about 1.4 mm)
    # measured: 6e-14, 6e-13, 2e-12 (RK4 on 1e-5 sub-steps is exact to round-off here)
    assert _rel_err(result["piston_pos"], x[:, 0]) < 1e-11
    assert _rel_err(result["piston_vel"], x[:, 1]) < 1e-10
    assert _rel_err(result["force_term"], x[:, 2]) < 1e-10


def test_initial_state_parameters_and_reset(make_slave, vr: dict[str, int]) -> None:
    slave, _ = make_slave()
    x0 = np.array([2e-3, -0.05, 3.0])
    u = np.full(500, 2e-4)

    # in initialization mode the outputs show the start state
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["x1_0"], vr["x2_0"], vr["x3_0"]], list(x0))
    assert slave.getReal([vr[n] for n in OUTPUTS]) == list(x0)
    slave.exitInitializationMode()
    first = _run(slave, vr, u, H)
    assert _rel_err(first[:, 0], _zoh_reference(u, H, x0)[:, 0]) < 1e-11
    assert slave.getReal([vr["time"]]) == [pytest.approx(500 * H, abs=1e-15)]

    # fmi2Reset: back to the defaults (x0 = 0), and the run is repeatable
    slave.terminate()
    slave.reset()
    assert slave.getReal([vr["x1_0"], vr["m"], vr["time"]]) == [0.0, 38.0, 0.0]
    _initialize(slave, vr, x1_0=x0[0], x2_0=x0[1], x3_0=x0[2])
    np.testing.assert_array_equal(_run(slave, vr, u, H), first)


# --------------------------------------------------------------------------------------
# 3. the result depends on the communication step only through the hold
# --------------------------------------------------------------------------------------


def test_step_size_independence(make_slave, vr: dict[str, int]) -> None:
    _, u = _sine_samples()
    u = u[:-1]
    runs = {}
    for substeps in (1, 2, 3):
        slave, _ = make_slave()
        _initialize(slave, vr)
        runs[substeps] = _run(slave, vr, u, H, substeps)

    coarse, fine, odd = runs[1], runs[2], runs[3]
    assert np.max(np.abs(coarse[:, 0])) > 1e-3
    # 1e-4 and 5e-5 both integrate on sub-steps of 1e-5: measured bit-identical
    for i in range(3):
        assert _rel_err(fine[:, i], coarse[:, i]) < 1e-13
    # 1e-4/3 -> 4 sub-steps of 1e-4/12 per doStep: different RK4 grid, same hold
    for i in range(3):
        assert _rel_err(odd[:, i], coarse[:, i]) < 1e-10


# --------------------------------------------------------------------------------------
# 4. bad input
# --------------------------------------------------------------------------------------


def test_invalid_parameter_fails_initialization(make_slave, vr: dict[str, int]) -> None:
    slave, records = make_slave()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["m"]], [-1.0])
    with pytest.raises(FMICallException) as info:
        slave.exitInitializationMode()
    assert info.value.function == "fmi2ExitInitializationMode"
    assert info.value.status == fmi2Error
    errors = [r for r in records if r[0] == fmi2Error]
    assert len(errors) == 1
    _, category, message = errors[0]
    assert category == "logStatusError"
    assert "parameter m must be finite and > 0" in message and "-1" in message
    # the instance is in the error state: no stepping
    with pytest.raises(FMICallException):
        slave.doStep(0.0, H)
    # ... but fmi2Reset recovers it, and the defaults initialize fine
    slave.reset()
    _initialize(slave, vr)
    slave.doStep(0.0, H)


@pytest.mark.parametrize(
    ("name", "value"), [("k_s", 0.0), ("beta_e", math.inf), ("chi", math.nan), ("x2_0", math.inf)]
)
def test_other_invalid_parameters(make_slave, vr: dict[str, int], name: str, value: float) -> None:
    slave, records = make_slave()
    with pytest.raises(FMICallException):
        _initialize(slave, vr, **{name: value})
    assert any(f"parameter {name} must be finite" in r[2] for r in records)


def test_invalid_parameter_through_simulate_fmu(fmu_path: Path, capsys) -> None:
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        fmpy.simulate_fmu(str(fmu_path), stop_time=0.01, start_values={"m": -1.0})
    # fmpy's default logger prints the FMU's message; the host process carries on
    assert "parameter m must be finite and > 0" in capsys.readouterr().out


def test_nan_input_makes_do_step_fail(make_slave, vr: dict[str, int]) -> None:
    slave, records = make_slave()
    _initialize(slave, vr)
    u = np.full(50, 1e-3)
    before = _run(slave, vr, u, H)[-1]
    assert np.all(before != 0.0)

    slave.setReal([vr["valve_cmd"]], [math.nan])
    with pytest.raises(FMICallException) as info:
        slave.doStep(50 * H, H)
    assert info.value.function == "fmi2DoStep" and info.value.status == fmi2Error
    assert any(
        r[0] == fmi2Error and r[1] == "logStatusError" and "valve_cmd must be finite" in r[2]
        for r in records
    )
    # state and time untouched
    np.testing.assert_array_equal(slave.getReal([vr[n] for n in OUTPUTS]), before)
    assert slave.getReal([vr["time"]]) == [pytest.approx(50 * H, abs=1e-15)]


def test_do_step_rejects_wrong_time_and_step(make_slave, vr: dict[str, int]) -> None:
    slave, records = make_slave()
    _initialize(slave, vr)
    with pytest.raises(FMICallException):
        slave.doStep(1.0, H)  # the FMU is at t = 0
    assert "expected currentCommunicationPoint" in records[-1][2]
    with pytest.raises(FMICallException):
        slave.doStep(0.0, -H)
    assert "communicationStepSize must be finite and > 0" in records[-1][2]


def test_fixed_parameters_cannot_change_after_initialization(
    make_slave, vr: dict[str, int]
) -> None:
    slave, records = make_slave()
    _initialize(slave, vr)
    with pytest.raises(FMICallException):
        slave.setReal([vr["m"]], [40.0])
    assert "fixed parameter" in records[-1][2]
    assert slave.getReal([vr["m"]]) == [38.0]
    with pytest.raises(FMICallException):
        slave.setReal([vr["piston_pos"]], [1.0])


# --------------------------------------------------------------------------------------
# logging categories
# --------------------------------------------------------------------------------------


def test_debug_logging_categories(make_slave, vr: dict[str, int]) -> None:
    slave, records = make_slave(logging_on=False)
    slave.setupExperiment(startTime=0.0)
    assert records == []  # logEvents is off
    slave.setDebugLogging(True, ["logEvents"])
    slave.enterInitializationMode()
    assert records and all(r[1] == "logEvents" for r in records)

    # switching logStatusError off silences errors (the call still fails)
    slave.setDebugLogging(False, ["logStatusError"])
    records.clear()
    slave.setReal([vr["m"]], [-1.0])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert all(r[1] != "logStatusError" for r in records)

    slave.setDebugLogging(True, ["logAll"])
    with pytest.raises(FMICallException):
        slave.setDebugLogging(True, ["logNoSuchCategory"])
    assert 'unknown log category "logNoSuchCategory"' in records[-1][2]


def test_unsupported_functions_fail_with_a_message(make_slave, vr: dict[str, int]) -> None:
    slave, records = make_slave()
    _initialize(slave, vr)
    with pytest.raises(FMICallException):
        slave.getFMUstate()
    assert "canGetAndSetFMUstate is false" in records[-1][2]
    with pytest.raises(FMICallException):
        slave.getDirectionalDerivative([vr["piston_pos"]], [vr["valve_cmd"]], [1.0])
    assert "not supported" in records[-1][2]
