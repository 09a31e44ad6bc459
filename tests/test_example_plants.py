"""The example plant FMUs in C (``plant_models/c``): build, validation, the equations, FMI.

Each FMU is checked against an independent reference written here from its README's
equations, integrated over every held interval by SciPy's ``solve_ivp`` (DOP853, rtol 1e-12):
the motor-driven link against the project's Python plant ``motor_driven_link`` itself; the
actuator arm against a model that takes its torque from the anchor positions (a cross
product), not from the moment-arm formula of the C code; the pendulum, the oven, the gravity
arm and the conical tank against their READMEs' equations.

Measured (gcc 12.2, x86-64, SciPy 1.17), largest error over the run relative to the largest
value of each state (asserted: 1e-12), the input held over 1 ms:

* ``motor_link``, ``voltage = 6 + 2 sin 5t`` for 1 s: 6.8e-15, 1.5e-14, 3.7e-14 (angle,
  rate, current);
* ``n2_nonlinear``, ``force_cmd = 35 + 15 sin 3t`` for 2 s: 1.9e-14, 3.2e-14 (angle, rate),
  6.0e-15 (actuator length);
* ``pendulum_motor``, ``voltage = 0.2 sin 20t`` from ``theta0 = 0.01`` for 0.5 s: 1.1e-14,
  1.8e-14, 5.2e-14 (angle, rate, current).
* ``thermal_oven``, ``power = 1000 + 1500 sin 0.01t`` (clipped by the heater) held over 1 s
  for 1200 s: 3.9e-15, 2.9e-15 (chamber, element);
* ``gravity_arm``, ``voltage = 8 + 3 sin 4t`` for 2 s: 2.7e-15, 1.1e-14, 1.0e-13 (angle, rate,
  current);
* ``conical_tank``, ``pump_voltage = 5 + 3 sin 0.2t`` held over 10 ms for 60 s: 8.3e-15,
  3.2e-14 (level, flow).

The motor link against ``motor_driven_link`` stepped alongside: 7.1e-15 rad, 4.3e-14 rad/s,
1.3e-14 A. Each held interval in 2 doSteps: bit for bit the same (the same RK4 sub-steps);
in 3: at most 4.9e-14 of the peak. ``B_n`` of the registry equals the finite difference of
the reference's ``dz_n/dt`` in ``u`` to 5e-13; the pendulum's linearisation has one
unstable pole, 8.8825 1/s.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import shutil
import struct
import zipfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmi_callbacks import LogRecord, recording_callbacks
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Discard, fmi2Error, fmi2LastSuccessfulTime
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mtn_fmu import MTNParameters, StepReference
from mtn_fmu.cli import main
from mtn_fmu.cosim import CosimulationResult, cosimulate
from plant_models import HydraulicParameters, ManipulatorParameters, motor_driven_link
from plant_models.c_plants import (
    EXAMPLE_PLANTS,
    build_c_fmu,
    build_example_plant,
)

Rhs = Callable[[float, NDArray[np.float64], float], NDArray[np.float64]]

# ----------------------------------------------------------------------------------------
# independent references, from the READMEs' equations
# ----------------------------------------------------------------------------------------


def motor_link_rhs(p: Mapping[str, float]) -> Rhs:
    """The project's own Python plant, with the FMU's parameters."""
    names = ("J", "m", "M0", "L0", "R0", "B0", "L_a", "R", "K_tau", "K_B", "G")
    return motor_driven_link(ManipulatorParameters(**{n: p[n] for n in names})).rhs


def arm_rhs(p: Mapping[str, float]) -> Rhs:
    """The actuator arm, with the actuator torque from the anchors' positions.

    Pivot at the origin, ``y`` up, the link at angle ``theta`` from hanging down (positive
    anticlockwise); the base anchor at ``anchor_angle`` on the other side of the hanging
    link. The torque is ``p_link x (F e)``, ``e`` the unit vector from base to link anchor.
    """
    a, b, phi0 = p["anchor_base"], p["anchor_link"], p["anchor_angle"]
    m_l, m_p, length, g = p["link_mass"], p["payload_mass"], p["link_length"], p["gravity"]
    inertia = m_l * length**2 / 3 + m_p * length**2
    base = a * np.array([-math.sin(phi0), -math.cos(phi0)])

    def rhs(t: float, x: NDArray[np.float64], force: float) -> NDArray[np.float64]:
        theta, omega = x
        down = np.array([math.sin(theta), -math.cos(theta)])  # along the link
        anchor = b * down
        e = (anchor - base) / np.linalg.norm(anchor - base)
        actuator = force * (anchor[0] * e[1] - anchor[1] * e[0])
        weight = -g * (m_l * length / 2 + m_p * length) * down[0]  # (l_c down) x (0, -m g)
        friction = p["viscous_friction"] * omega + p["coulomb_friction"] * math.tanh(
            omega / p["coulomb_velocity"]
        )
        return np.array([omega, (actuator + weight - friction) / inertia])

    return rhs


def arm_actuator_length(p: Mapping[str, float], theta: float) -> float:
    a, b, phi0 = p["anchor_base"], p["anchor_link"], p["anchor_angle"]
    base = a * np.array([-math.sin(phi0), -math.cos(phi0)])
    return float(np.linalg.norm(b * np.array([math.sin(theta), -math.cos(theta)]) - base))


def pendulum_rhs(p: Mapping[str, float]) -> Rhs:
    length = p["rod_length"]
    inertia = p["J_m"] + p["J_h"] + p["rod_mass"] * length**2 / 3 + p["tip_mass"] * length**2
    weight = (p["rod_mass"] * length / 2 + p["tip_mass"] * length) * p["g"]

    def rhs(t: float, x: NDArray[np.float64], voltage: float) -> NDArray[np.float64]:
        theta, omega, i = x
        return np.array(
            [
                omega,
                (weight * math.sin(theta) - p["b_v"] * omega + p["k_t"] * i) / inertia,
                (voltage - p["R_m"] * i - p["k_m"] * omega) / p["L_m"],
            ]
        )

    return rhs


def oven_rhs(p: Mapping[str, float]) -> Rhs:
    """The oven of its README: two heat capacities, walls and radiation, a clipped heater."""
    sigma = 5.670374419e-8

    def rhs(t: float, x: NDArray[np.float64], power: float) -> NDArray[np.float64]:
        chamber, element = x
        heat = float(np.clip(power, 0.0, p["P_max"]))
        radiation = (
            p["emissivity"]
            * sigma
            * p["area"]
            * ((chamber + 273.15) ** 4 - (p["T_amb"] + 273.15) ** 4)
        )
        flow = p["k_e"] * (element - chamber)
        loss = p["k_loss"] * (chamber - p["T_amb"]) + radiation
        return np.array([(flow - loss) / p["C"], (heat - flow) / p["C_e"]])

    return rhs


def gravity_arm_rhs(p: Mapping[str, float]) -> Rhs:
    """The arm of its README: gravity and the linkage's torque ratio k(q)."""

    def rhs(t: float, x: NDArray[np.float64], voltage: float) -> NDArray[np.float64]:
        q, w, i = x
        k = p["k_t"] * (1 + p["k_var"] * math.sin(q))
        torque = k * i - p["b"] * w - p["mass"] * p["G"] * p["l_c"] * math.sin(q)
        return np.array([w, torque / p["J"], (voltage - p["R"] * i - k * w) / p["L"]])

    return rhs


def tank_rhs(p: Mapping[str, float]) -> Rhs:
    """The conical tank of its README: Torricelli's outlet, a pump lag."""

    def rhs(t: float, x: NDArray[np.float64], voltage: float) -> NDArray[np.float64]:
        level, flow = max(x[0], 0.0), x[1]
        area = math.pi * (p["r_0"] + p["slope"] * level) ** 2
        out = p["c_out"] * math.sqrt(level)
        return np.array(
            [(flow + p["q_supply"] - out) / area, (p["K_p"] * voltage - flow) / p["tau_p"]]
        )

    return rhs


def drain_rhs(p: Mapping[str, float]) -> Rhs:
    """The drain tank of its README: a one-sided pump in L/s, Torricelli's outlet."""

    def rhs(t: float, x: NDArray[np.float64], flow: float) -> NDArray[np.float64]:
        inflow = min(max(flow, 0.0), p["q_max"]) / 1000.0
        return np.array([(inflow - p["c_out"] * math.sqrt(max(x[0], 0.0))) / p["area"]])

    return rhs


REFERENCES: dict[str, Callable[[Mapping[str, float]], Rhs]] = {
    "motor_link": motor_link_rhs,
    "n2_nonlinear": arm_rhs,
    "pendulum_motor": pendulum_rhs,
    "thermal_oven": oven_rhs,
    "gravity_arm": gravity_arm_rhs,
    "conical_tank": tank_rhs,
    "drain_tank": drain_rhs,
}

#: The states' start parameters and the outputs that show the states, per plant.
START_NAMES = {
    "motor_link": ("angle_0", "rate_0", "current_0"),
    "n2_nonlinear": ("joint_angle_start", "joint_rate_start"),
    "pendulum_motor": ("theta0", "omega0", "i0"),
    "thermal_oven": ("temperature_0", "element_temperature_0"),
    "gravity_arm": ("angle_0", "rate_0", "current_0"),
    "conical_tank": ("level_0", "pump_flow_0"),
    "drain_tank": ("level_0",),
}
STATE_OUTPUTS = {
    "motor_link": ("angle", "rate", "current"),
    "n2_nonlinear": ("joint_angle", "joint_rate"),
    "pendulum_motor": ("angle", "rate", "current"),
    "thermal_oven": ("temperature", "element_temperature"),
    "gravity_arm": ("angle", "rate", "current"),
    "conical_tank": ("level", "pump_flow"),
    "drain_tank": ("level",),
}

#: Open-loop experiments: start values, the input as a function of time, hold, length.
EXPERIMENTS: dict[str, tuple[dict[str, float], Callable[[NDArray], NDArray], float, float]] = {
    "motor_link": ({}, lambda t: 6.0 + 2.0 * np.sin(5.0 * t), 1e-3, 1.0),
    "n2_nonlinear": ({}, lambda t: 35.0 + 15.0 * np.sin(3.0 * t), 1e-3, 2.0),
    "pendulum_motor": ({"theta0": 0.01}, lambda t: 0.2 * np.sin(20.0 * t), 1e-3, 0.5),
    # the oven's heater is driven past both ends of its range (clipped to 0 .. 2000 W)
    "thermal_oven": (
        {"temperature_0": 20.0, "element_temperature_0": 20.0},
        lambda t: 1000.0 + 1500.0 * np.sin(0.01 * t),
        1.0,
        1200.0,
    ),
    "gravity_arm": ({}, lambda t: 8.0 + 3.0 * np.sin(4.0 * t), 1e-3, 2.0),
    "conical_tank": ({"level_0": 0.25}, lambda t: 5.0 + 3.0 * np.sin(0.2 * t), 1e-2, 60.0),
    "drain_tank": ({"level_0": 0.3}, lambda t: 1.6 + 0.3 * np.sin(0.5 * t), 1e-2, 20.0),
}


def zoh_reference(
    rhs: Rhs, x0: NDArray[np.float64], u: NDArray[np.float64], h: float
) -> NDArray[np.float64]:
    """States at ``k h`` for ``u[k]`` held over ``[k h, (k+1) h)``: shape (len(u)+1, n)."""
    x = np.empty((len(u) + 1, len(x0)))
    x[0] = x0
    for k, uk in enumerate(u):
        sol = solve_ivp(
            rhs, (k * h, (k + 1) * h), x[k], method="DOP853", rtol=1e-12, atol=1e-14, args=(uk,)
        )
        assert sol.success, sol.message
        x[k + 1] = sol.y[:, -1]
    return x


def rel_err(actual: NDArray[np.float64], expected: NDArray[np.float64]) -> float:
    """Largest absolute deviation over the largest absolute reference value."""
    return float(np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))


def chain_input_gain(rhs: Rhs, x: NDArray[np.float64], u: float, n: int) -> float:
    """``B_n = d(dz_n/dt)/du`` at ``(x, u)`` by finite differences of the reference model.

    ``z_1`` is ``x_1`` for ``n = 1`` (``B_1 = d(dx_1/dt)/du``); ``z_n`` is ``dx_1/dt`` for
    ``n = 2`` and ``dx_2/dt`` for ``n = 3`` (``x_2 = dx_1/dt`` there; neither depends on
    ``u``); ``dz_n/dt`` is its derivative along the flow, by a central difference along
    ``dx/dt``. ``dz_n/dt`` is affine in ``u``, so the difference in ``u`` is exact (inside
    the oven's heater range).
    """

    if n == 1:  # dz_1/dt = dx_1/dt itself (inside the drain tank's pump range)
        return float(rhs(0.0, x, u + 0.1)[0] - rhs(0.0, x, u - 0.1)[0]) / 0.2

    def z_n(state: NDArray[np.float64]) -> float:
        return float(rhs(0.0, state, 0.0)[0] if n == 2 else rhs(0.0, state, 0.0)[1])

    def dz_n(v: float) -> float:
        flow = rhs(0.0, x, v)
        eps = 1e-4 / max(1.0, float(np.max(np.abs(flow))))
        return (z_n(x + eps * flow) - z_n(x - eps * flow)) / (2 * eps)

    return (dz_n(u + 1.0) - dz_n(u - 1.0)) / 2.0


# ----------------------------------------------------------------------------------------
# fixtures and FMI helpers
# ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def plant_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler 'cc' on PATH")
    out = tmp_path_factory.mktemp("example_plants")
    return {name: build_example_plant(name, out) for name in EXAMPLE_PLANTS}


@pytest.fixture(scope="module")
def descriptions(plant_fmus: dict[str, Path]) -> dict[str, ModelDescription]:
    return {n: fmpy.read_model_description(p, validate=True) for n, p in plant_fmus.items()}


@pytest.fixture(scope="module")
def unzipped(
    plant_fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, str]:
    return {
        n: fmpy.extract(p, unzipdir=tmp_path_factory.mktemp(f"{n}_unzipped"))
        for n, p in plant_fmus.items()
    }


class Plant:
    """One instance of a plant FMU, driven by name, with its log."""

    def __init__(self, md: ModelDescription, unzipdir: str, name: str, index: int) -> None:
        self.records: list[LogRecord] = []
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"{name}{index}",
        )
        self.slave.instantiate(callbacks=recording_callbacks(self.records))
        self.input = EXAMPLE_PLANTS[name].input
        self.outputs = [v.variable.name for v in md.outputs]
        self.time = 0.0

    def initialize(self, **start: float) -> None:
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if start:
            self.slave.setReal([self.vr[k] for k in start], list(start.values()))
        self.slave.exitInitializationMode()
        self.time = 0.0

    def read(self) -> list[float]:
        return self.slave.getReal([self.vr[n] for n in self.outputs])

    def run(self, u: NDArray[np.float64], h: float, substeps: int = 1) -> NDArray[np.float64]:
        """Hold ``u[k]`` over ``k``-th interval in ``substeps`` doSteps; outputs at each point."""
        rows = [self.read()]
        dh = h / substeps
        k0 = round(self.time / h)
        for k, uk in enumerate(u, start=k0):
            self.slave.setReal([self.vr[self.input]], [float(uk)])
            for j in range(substeps):
                self.slave.doStep(k * h + j * dh, dh)
            rows.append(self.read())
        self.time = (k0 + len(u)) * h
        return np.array(rows)

    def errors(self) -> list[LogRecord]:
        return [r for r in self.records if r[0] >= fmi2Discard]


@pytest.fixture
def make(
    descriptions: dict[str, ModelDescription], unzipped: dict[str, str]
) -> Iterator[Callable[[str], Plant]]:
    """Factory: an instantiated plant; every instance is freed at teardown."""
    made: list[Plant] = []

    def factory(name: str) -> Plant:
        made.append(Plant(descriptions[name], unzipped[name], name, len(made)))
        return made[-1]

    yield factory
    for plant in made:
        plant.slave.freeInstance()


def rest_point(name: str) -> tuple[NDArray[np.float64], float]:
    """``(x, u)`` at rest at the nominal output, from the reference model.

    ``dx_n/dt`` is affine in ``u`` and (for ``n = 3``) ``dx_2/dt`` affine in ``x_3``: the
    current that holds the angle, then the input that holds the current, in closed form.
    """
    spec = EXAMPLE_PLANTS[name]
    rhs = REFERENCES[name](spec.parameters)
    if spec.rest is not None:  # the newer plants say where they rest; checked here
        state, u = spec.rest(spec.parameters, spec.nominal_output)
        np.testing.assert_allclose(rhs(0.0, np.array(state), u), 0.0, atol=1e-12)
        return np.array(state), float(u)
    x = np.zeros(spec.order)
    x[0] = spec.nominal_output
    last = np.zeros(spec.order)
    last[-1] = 1.0
    if spec.order == 3:
        a0, a1 = rhs(0.0, x, 0.0)[1], rhs(0.0, x + last, 0.0)[1]
        x[2] = -a0 / (a1 - a0)
    a0, a1 = rhs(0.0, x, 0.0)[-1], rhs(0.0, x, 1.0)[-1]
    u = -a0 / (a1 - a0)
    np.testing.assert_allclose(rhs(0.0, x, u), 0.0, atol=1e-12)
    return x, float(u)


ALL = list(EXAMPLE_PLANTS)

# ----------------------------------------------------------------------------------------
# 1. the registry and the builds
# ----------------------------------------------------------------------------------------


def test_registry_names_the_fmus_variables(descriptions: dict[str, ModelDescription]) -> None:
    for name, spec in EXAMPLE_PLANTS.items():
        md = descriptions[name]
        causality = {v.name: v.causality for v in md.modelVariables}
        assert md.coSimulation.modelIdentifier == spec.model_identifier
        assert causality[spec.input] == "input" and causality[spec.output] == "output"
        assert "u" not in causality and "y" not in causality  # a vendor's names
        assert [v.variable.name for v in md.outputs][: spec.order] == list(STATE_OUTPUTS[name])
        lo, hi = spec.operating_range
        assert lo <= spec.nominal_output <= hi
        assert spec.u_limits[0] < rest_point(name)[1] < spec.u_limits[1]


@pytest.mark.parametrize("name", ALL)
def test_start_values_are_the_models_defaults(make, name: str) -> None:
    """The description's start values (the registry's data) are what the C code starts with."""
    plant = make(name)
    spec = EXAMPLE_PLANTS[name]
    names = list(spec.parameters)
    assert plant.slave.getReal([plant.vr[n] for n in names]) == list(spec.parameters.values())
    plant.slave.setReal([plant.vr[names[0]]], [2 * spec.parameters[names[0]]])
    plant.slave.reset()  # and fmi2Reset restores them
    assert plant.slave.getReal([plant.vr[n] for n in names]) == list(spec.parameters.values())
    if name == "motor_link":  # the data of plant_models/manipulator.py, transcribed
        data = dataclasses.asdict(ManipulatorParameters())
        assert {n: spec.parameters[n] for n in data} == data


def test_every_fmu_builds_and_validates(plant_fmus: dict[str, Path], descriptions) -> None:
    for name, path in plant_fmus.items():
        assert path.name == f"{EXAMPLE_PLANTS[name].model_identifier}.fmu"
        assert validate_fmu(str(path)) == [], name
        md = descriptions[name]
        assert md.fmiVersion == "2.0" and md.modelExchange is None
        assert md.generationTool == "hand-written"
        assert float(md.defaultExperiment.stepSize) > 0
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
        ident = md.coSimulation.modelIdentifier
        assert {
            "modelDescription.xml",
            f"binaries/linux64/{ident}.so",
            "sources/model.c",
            "documentation/README.md",
        } <= names


def test_declared_fmi_features(descriptions: dict[str, ModelDescription]) -> None:
    """One plant cannot get/set its state, one can and serialises it, one only gets/sets."""
    cs = {n: md.coSimulation for n, md in descriptions.items()}
    assert not cs["motor_link"].canGetAndSetFMUstate
    assert cs["n2_nonlinear"].canGetAndSetFMUstate and cs["n2_nonlinear"].canSerializeFMUstate
    assert cs["pendulum_motor"].canGetAndSetFMUstate
    assert not cs["pendulum_motor"].canSerializeFMUstate
    noise = {v.name: v for v in descriptions["n2_nonlinear"].modelVariables}
    assert float(noise["noise_std"].start) == 0.0 and noise["noise_seed"].type == "Integer"
    steps = {n: float(md.defaultExperiment.stepSize) for n, md in descriptions.items()}
    assert steps == {
        "motor_link": 1e-3,
        "n2_nonlinear": 1e-3,
        "pendulum_motor": 1e-4,
        "thermal_oven": 0.5,
        "gravity_arm": 1e-3,
        "conical_tank": 1e-2,
        "drain_tank": 1e-2,
    }
    for name in ("thermal_oven", "gravity_arm", "conical_tank", "drain_tank"):  # no state
        assert not cs[name].canGetAndSetFMUstate and not cs[name].canSerializeFMUstate


def test_build_errors_are_clear(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(KeyError, match="motor_link, n2_nonlinear, pendulum_motor"):
        build_example_plant("no_such_plant", tmp_path)
    # a compilation error carries the compiler's stderr
    broken = tmp_path / "broken"
    shutil.copytree(EXAMPLE_PLANTS["motor_link"].source_dir, broken)
    (broken / "model.c").write_text((broken / "model.c").read_text() + "\nint oops = ;\n")
    with pytest.raises(RuntimeError, match=r"(?s)compiling MotorLink\.so failed.*error"):
        build_c_fmu(broken, tmp_path / "out")
    assert not (tmp_path / "out" / "MotorLink.fmu").exists()
    # no compiler
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(RuntimeError, match="no C compiler"):
        build_example_plant("motor_link", tmp_path / "out")
    monkeypatch.undo()
    # no FMI headers
    monkeypatch.setattr(fmpy, "__file__", str(tmp_path / "fmpy" / "__init__.py"))
    with pytest.raises(RuntimeError, match="FMI headers not found"):
        build_example_plant("motor_link", tmp_path / "out")


def test_mtn_fmu_build_example_plants(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler 'cc' on PATH")
    out = tmp_path / "dist"
    assert main(["build", "--output-dir", str(out), "--no-native", "--example-plants"]) == 0
    printed = capsys.readouterr().out.split()
    plants = [f"{spec.model_identifier}.fmu" for spec in EXAMPLE_PLANTS.values()]
    assert printed == [str(out / n) for n in ("MTNController.fmu", "HydraulicServo.fmu", *plants)]
    for path in printed[2:]:
        assert validate_fmu(path) == []


def test_mtn_fmu_build_example_plants_without_compiler(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    args = ["build", "--output-dir", str(tmp_path), "--no-native", "--example-plants"]
    assert main(args) == 1
    assert "example plants: linux64: no C compiler" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------
# 2. the equations: open loop against the references, the hold, B_n, the poles
# ----------------------------------------------------------------------------------------


def simulate_held(
    path: Path, name: str, outputs: list[str]
) -> tuple[NDArray[np.float64], NDArray[np.void]]:
    """``EXPERIMENTS[name]`` through ``fmpy.simulate_fmu``: the input samples and the result."""
    start, signal, h, stop = EXPERIMENTS[name]
    t = h * np.arange(round(stop / h) + 1)
    u = signal(t)
    input_name = EXAMPLE_PLANTS[name].input
    samples = np.zeros(len(t), dtype=[("time", np.float64), (input_name, np.float64)])
    samples["time"], samples[input_name] = t, u
    result = fmpy.simulate_fmu(
        str(path),
        stop_time=stop,
        step_size=h,
        output_interval=h,
        input=samples,
        start_values=start,
        output=outputs,
    )
    assert len(result) == len(t)
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-12)
    return u, result


@pytest.mark.parametrize("name", ALL)
def test_open_loop_matches_the_reference(plant_fmus: dict[str, Path], name: str) -> None:
    spec = EXAMPLE_PLANTS[name]
    start, _, h, _ = EXPERIMENTS[name]
    outputs = list(STATE_OUTPUTS[name])
    extra = ["actuator_length"] if name == "n2_nonlinear" else []
    u, result = simulate_held(plant_fmus[name], name, outputs + extra)

    x0 = np.array([start.get(s, 0.0) for s in START_NAMES[name]])
    x = zoh_reference(REFERENCES[name](spec.parameters), x0, u[:-1], h)
    lo, hi = spec.operating_range
    assert np.max(np.abs(x[:, 0])) > 0.5 * max(abs(lo), abs(hi))  # a real, large response
    for i, output in enumerate(outputs):
        assert rel_err(result[output], x[:, i]) < 1e-12, output
    if extra:
        length = [arm_actuator_length(spec.parameters, theta) for theta in x[:, 0]]
        assert rel_err(result["actuator_length"], np.array(length)) < 1e-12


def test_motor_link_agrees_with_the_python_plant(plant_fmus: dict[str, Path]) -> None:
    """The FMU is ``motor_driven_link`` with the same data: stepped side by side, 1 s."""
    outputs = ["angle", "rate", "current"]
    u, result = simulate_held(plant_fmus["motor_link"], "motor_link", outputs)
    h = EXPERIMENTS["motor_link"][2]
    plant = motor_driven_link()
    states = [plant.state]
    for uk in u[:-1]:
        plant.step(float(uk), h)
        states.append(plant.state)
    x = np.array(states)
    # measured: 7.1e-15 rad, 4.3e-14 rad/s, 1.3e-14 A
    for i, output in enumerate(outputs):
        assert np.max(np.abs(result[output] - x[:, i])) < 1e-12, output
    assert np.max(np.abs(x[:, 0])) > 1.0


@pytest.mark.parametrize("name", ALL)
def test_results_depend_on_the_step_only_through_the_hold(make, name: str) -> None:
    _, signal, h, _ = EXPERIMENTS[name]
    u = signal(h * np.arange(max(round(0.4 / h), 40)))
    runs = {}
    for substeps in (1, 2, 3):
        plant = make(name)
        plant.initialize(**EXPERIMENTS[name][0])
        runs[substeps] = plant.run(u, h, substeps)
    # halves: the same RK4 sub-steps, bit for bit; thirds: another grid, measured 4.9e-14
    np.testing.assert_array_equal(runs[2], runs[1])
    for i in range(runs[1].shape[1]):
        assert rel_err(runs[3][:, i], runs[1][:, i]) < 1e-12


def test_input_gains_at_the_nominal_points() -> None:
    """The registry's analytic ``B_n`` is the reference's ``d(dz_n/dt)/du``."""
    measured = {}
    for name, spec in EXAMPLE_PLANTS.items():
        x, u = rest_point(name)
        b_n = chain_input_gain(REFERENCES[name](spec.parameters), x, u, spec.order)
        assert b_n == pytest.approx(spec.input_gain, rel=1e-11), name
        measured[name] = b_n
    assert measured["motor_link"] == pytest.approx(623.054, rel=1e-6)
    assert measured["n2_nonlinear"] == pytest.approx(0.270922, rel=1e-6)
    assert measured["pendulum_motor"] == pytest.approx(37940.95, rel=1e-6)


def test_arm_gain_varies_with_the_angle() -> None:
    """``B_2 = r(theta)/J`` changes by a factor 2.5 over the operating range, stays > 0."""
    spec = EXAMPLE_PLANTS["n2_nonlinear"]
    rhs = REFERENCES["n2_nonlinear"](spec.parameters)
    lo, hi = spec.operating_range
    angles = np.linspace(lo, hi, 19)
    gains = np.array([chain_input_gain(rhs, np.array([a, 0.0]), 0.0, 2) for a in angles])
    assert np.all(np.diff(gains) > 0)  # monotone: the moment arm grows as the arm lifts
    assert gains[0] == pytest.approx(0.131895, rel=1e-5)
    assert gains[-1] == pytest.approx(0.332792, rel=1e-5)
    assert 2.0 <= gains[-1] / gains[0] <= 3.0


def test_input_gains_span_five_decades() -> None:
    """With the hydraulic plant's ``f23``, the input gains cover more than 5 decades."""
    gains = [spec.input_gain for spec in EXAMPLE_PLANTS.values()]
    gains.append(HydraulicParameters().f23)
    assert math.log10(max(gains) / min(gains)) >= 5.0  # measured 11.9 (the oven's 4e-6)


def linearised_poles(name: str) -> NDArray[np.complex128]:
    """Eigenvalues of the reference's Jacobian at the nominal rest point (central differences)."""
    rhs = REFERENCES[name](EXAMPLE_PLANTS[name].parameters)
    x, u = rest_point(name)
    columns = []
    for j in range(len(x)):
        dx = np.zeros(len(x))
        dx[j] = 1e-6
        columns.append((rhs(0.0, x + dx, u) - rhs(0.0, x - dx, u)) / 2e-6)
    return np.linalg.eigvals(np.array(columns).T)


def test_pendulum_is_open_loop_unstable() -> None:
    poles = linearised_poles("pendulum_motor")
    assert np.all(poles.imag == 0)
    unstable, mechanical, electrical = sorted(poles.real, reverse=True)
    # one unstable real pole, a stable mechanical and an electrical one (the README's)
    assert unstable == pytest.approx(8.88253, rel=1e-5)
    assert mechanical == pytest.approx(-9.13321, rel=1e-5)
    assert electrical == pytest.approx(-6521.49, rel=1e-5)


def test_the_other_plants_are_open_loop_stable() -> None:
    """The README's poles at the nominal point (the arm's with Coulomb friction at rest)."""
    motor = sorted(linearised_poles("motor_link"), key=lambda z: z.real)
    assert motor[0] == pytest.approx(-197.154, rel=1e-5)
    assert motor[1].real == pytest.approx(-1.56361, rel=1e-5)
    assert abs(motor[1].imag) == pytest.approx(5.40611, rel=1e-5)
    arm = sorted(linearised_poles("n2_nonlinear").real)
    assert arm == [pytest.approx(-19.7219, rel=1e-5), pytest.approx(-0.444770, rel=1e-5)]


def test_new_plants_linearisations_are_the_readmes() -> None:
    """``linearisation`` (the Jacobian of the registry's transcription) at the READMEs'
    points: ``B_n`` equals the analytic gain and the independent reference's; the poles."""
    from plant_models.c_plants import linearisation

    table = {
        "thermal_oven": (80.0, 905.277, 4e-6, [-0.0290, -0.00221]),
        "gravity_arm": (1.0, 9.26410, 167.0735, [-47.660, -1.2948, -1.2948]),
        "conical_tank": (1.05, 5.24695, 0.0134654, [-2.0, -0.032852]),
    }
    for name, (y, u, gain, poles) in table.items():
        spec = EXAMPLE_PLANTS[name]
        lin = linearisation(name, y)
        assert lin.input == pytest.approx(u, rel=1e-5), name
        assert lin.input_gain == pytest.approx(gain, rel=1e-5), name
        assert lin.input_gain == pytest.approx(spec.gain(spec.parameters, y), rel=1e-7)
        x, _ = spec.rest(spec.parameters, y)
        reference = chain_input_gain(REFERENCES[name](spec.parameters), np.array(x), u, spec.order)
        assert reference == pytest.approx(lin.input_gain, rel=1e-7), name
        assert sorted(p.real for p in lin.poles) == [pytest.approx(p, rel=2e-3) for p in poles]
    # the oven at rest at 20 degC sits on its input's lower end: the gain is the heater's
    assert linearisation("thermal_oven", 20.0).input_gain == pytest.approx(4e-6, rel=1e-6)
    # the tank's gain falls 2.69 times over its move; the arm's resonance drops to 3.73 rad/s
    tank = [linearisation("conical_tank", h).input_gain for h in (0.25, 1.05)]
    assert tank[0] / tank[1] == pytest.approx(2.6896, rel=1e-4)
    arm = max(p.imag for p in linearisation("gravity_arm", 1.0).poles)
    assert arm == pytest.approx(3.7315, rel=1e-4)


@pytest.mark.parametrize("name", ["thermal_oven", "gravity_arm", "conical_tank", "drain_tank"])
def test_the_rest_input_holds_the_fmu(make, name: str) -> None:
    """Started at the registry's rest state for the nominal output, with its input held,
    the FMU stays there (for 200 steps: 100 s of the oven, 0.2 s of the arm, 2 s of the tank)."""
    spec = EXAMPLE_PLANTS[name]
    x, u = spec.rest(spec.parameters, spec.nominal_output)
    h = EXPERIMENTS[name][2]
    plant = make(name)
    plant.initialize(**dict(zip(START_NAMES[name], x, strict=True)))
    run = plant.run(np.full(200, u), h)
    np.testing.assert_allclose(run[-1][: len(x)], x, rtol=1e-9, atol=1e-12)


# ----------------------------------------------------------------------------------------
# 3. FMI behaviour: bad input, reset, FMU states, noise
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_is_discarded_and_the_state_kept(make, name: str, bad: float) -> None:
    plant = make(name)
    plant.initialize()
    _, signal, h, _ = EXPERIMENTS[name]
    u = signal(h * np.arange(20))
    before = plant.run(u, h)[-1]
    plant.slave.setReal([plant.vr[plant.input]], [bad])
    with pytest.raises(FMICallException) as info:
        plant.slave.doStep(20 * h, h)
    assert info.value.function == "fmi2DoStep" and info.value.status == fmi2Discard
    status, category, message = plant.errors()[-1]
    assert (status, category) == (fmi2Discard, "logStatusDiscard")
    assert f"input {plant.input} must be finite" in message
    np.testing.assert_array_equal(plant.read(), before)
    assert plant.slave.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(20 * h, abs=1e-15)

    # the instance carries on; the refused step changed nothing
    after = plant.run(u[:5], h)
    fresh = make(name)
    fresh.initialize()
    fresh.run(u, h)
    np.testing.assert_array_equal(after, fresh.run(u[:5], h))


BAD_PARAMETERS = [
    ("motor_link", {"L_a": 0.0}, "parameter L_a must be finite and > 0"),
    ("motor_link", {"rate_0": math.inf}, "parameter rate_0 must be finite"),
    ("n2_nonlinear", {"coulomb_velocity": 0.0}, "coulomb_velocity must be finite and > 0"),
    ("n2_nonlinear", {"payload_mass": -1.0}, "parameter payload_mass must be finite and >= 0"),
    ("n2_nonlinear", {"anchor_link": 0.1}, "anchor_base and anchor_link must differ"),
    ("n2_nonlinear", {"noise_std": -1e-3}, "parameter noise_std must be finite and >= 0"),
    ("pendulum_motor", {"R_m": -7.5}, "parameter R_m must be finite and > 0"),
    ("pendulum_motor", {"theta0": math.nan}, "parameter theta0 must be finite"),
    ("thermal_oven", {"k_e": 0.0}, "parameter k_e must be finite and > 0"),
    ("thermal_oven", {"T_amb": math.nan}, "parameter T_amb must be finite, got"),
    ("thermal_oven", {"emissivity": 1.5}, "emissivity must be <= 1"),
    ("gravity_arm", {"L": -0.05}, "parameter L must be finite and > 0"),
    ("gravity_arm", {"k_var": 1.0}, "k_var must be < 1"),
    ("conical_tank", {"tau_p": 0.0}, "parameter tau_p must be finite and > 0"),
    ("conical_tank", {"level_0": math.inf}, "parameter level_0 must be finite"),
    ("drain_tank", {"area": 0.0}, "parameter area must be finite and > 0"),
    ("drain_tank", {"level_0": -0.1}, "parameter level_0 must be >= 0"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "values", "message"), BAD_PARAMETERS)
def test_bad_parameter_fails_initialisation(make, name, values, message) -> None:
    plant = make(name)
    with pytest.raises(FMICallException) as info:
        plant.initialize(**values)
    assert info.value.function == "fmi2ExitInitializationMode"
    assert info.value.status == fmi2Error
    assert [r[1] for r in plant.errors()] == ["logStatusError"]
    assert message in plant.errors()[0][2]
    with pytest.raises(FMICallException):  # the instance is in its error state
        plant.slave.doStep(0.0, 1e-3)
    plant.slave.reset()  # fmi2Reset recovers it, with the defaults
    plant.initialize()
    plant.slave.doStep(0.0, 1e-3)


@pytest.mark.parametrize("name", ALL)
def test_reset_repeats_the_run(make, name: str) -> None:
    start, signal, h, _ = EXPERIMENTS[name]
    u = signal(h * np.arange(50))
    plant = make(name)
    plant.initialize(**start)
    first = plant.run(u, h)
    plant.slave.terminate()
    plant.slave.reset()
    assert plant.slave.getReal([plant.vr["time"]]) == [0.0]
    plant.initialize(**start)
    np.testing.assert_array_equal(plant.run(u, h), first)


@pytest.mark.parametrize(
    "name", ["motor_link", "thermal_oven", "gravity_arm", "conical_tank", "drain_tank"]
)
def test_plants_without_fmu_state(make, name: str) -> None:
    plant = make(name)
    plant.initialize()
    with pytest.raises(FMICallException):
        plant.slave.getFMUstate()
    assert "canGetAndSetFMUstate is false" in plant.errors()[-1][2]


@pytest.mark.parametrize("name", ["n2_nonlinear", "pendulum_motor"])
def test_fmu_state_round_trip_continues_bit_for_bit(make, name: str) -> None:
    start, signal, h, _ = EXPERIMENTS[name]
    u = signal(h * np.arange(200))
    plant = make(name)
    start = {**start, "noise_std": 1e-3} if name == "n2_nonlinear" else start
    plant.initialize(**start)
    plant.run(u[:100], h)
    state = plant.slave.getFMUstate()
    ahead = plant.run(u[100:], h)
    plant.slave.setFMUstate(state)
    plant.time = 100 * h
    assert plant.slave.getReal([plant.vr["time"]]) == [pytest.approx(100 * h, abs=1e-15)]
    np.testing.assert_array_equal(plant.run(u[100:], h), ahead)  # noise counter included
    # fmi2GetFMUstate on an existing state overwrites it in place, as FMI 2.0 says
    handle = state.value
    plant.slave.fmi2GetFMUstate(plant.slave.component, ctypes.byref(state))
    assert state.value == handle
    plant.slave.setFMUstate(state)
    assert plant.slave.getReal([plant.vr["time"]]) == [pytest.approx(200 * h, abs=1e-15)]
    plant.slave.freeFMUstate(state)
    assert not state  # NULL after fmi2FreeFMUstate


def test_serialised_state_moves_to_a_fresh_instance(make) -> None:
    _, signal, h, _ = EXPERIMENTS["n2_nonlinear"]
    u = signal(h * np.arange(200))
    plant = make("n2_nonlinear")
    plant.initialize(noise_std=1e-3)
    plant.run(u[:100], h)
    state = plant.slave.getFMUstate()
    data = plant.slave.serializeFMUstate(state)
    plant.slave.freeFMUstate(state)
    ahead = plant.run(u[100:], h)

    other = make("n2_nonlinear")  # instantiated, never initialised
    restored = other.slave.deSerializeFMUstate(data)
    other.slave.setFMUstate(restored)
    other.slave.freeFMUstate(restored)
    other.time = 100 * h
    np.testing.assert_array_equal(other.run(u[100:], h), ahead)

    with pytest.raises(FMICallException):
        other.slave.deSerializeFMUstate(data[:-1])
    assert "not a serialised state of this build" in other.errors()[-1][2]
    with pytest.raises(FMICallException):
        other.slave.deSerializeFMUstate(b"\0" * len(data))


def test_pendulum_state_cannot_be_serialised(make) -> None:
    plant = make("pendulum_motor")
    plant.initialize()
    state = plant.slave.getFMUstate()
    with pytest.raises(FMICallException):
        plant.slave.serializeFMUstate(state)
    assert "canSerializeFMUstate is false" in plant.errors()[-1][2]
    plant.slave.freeFMUstate(state)


def splitmix64_gaussians(seed: int, count: int) -> NDArray[np.float64]:
    """The README's noise, written again: SplitMix64 numbers 2k, 2k+1, then Box-Muller."""
    mask = (1 << 64) - 1
    s = seed & 0xFFFFFFFF

    def number(j: int) -> int:
        z = (s + (j + 1) * 0x9E3779B97F4A7C15) & mask
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return z ^ (z >> 31)

    out = np.empty(count)
    for k in range(count):
        u1 = ((number(2 * k) >> 11) + 1) * 2.0**-53
        u2 = (number(2 * k + 1) >> 11) * 2.0**-53
        out[k] = math.sqrt(-2 * math.log(u1)) * math.cos(2 * math.pi * u2)
    return out


def test_measurement_noise_is_seeded_and_output_only(make) -> None:
    _, signal, h, _ = EXPERIMENTS["n2_nonlinear"]
    u = signal(h * np.arange(2000))
    runs = {}
    for key, std, seed in (
        ("clean", 0.0, 0),
        ("a", 2e-3, 7),
        ("a again", 2e-3, 7),
        ("b", 2e-3, -3),
    ):
        plant = make("n2_nonlinear")
        plant.slave.setInteger([plant.vr["noise_seed"]], [seed])
        plant.initialize(noise_std=std)
        assert plant.slave.getInteger([plant.vr["noise_seed"]]) == [seed]
        runs[key] = plant.run(u, h)
    angle, rate = 0, 1
    np.testing.assert_array_equal(runs["a"], runs["a again"])  # deterministic for a seed
    assert not np.array_equal(runs["a"][:, angle], runs["b"][:, angle])
    for key in ("a", "b"):  # the state, the rate and the length are noise-free
        np.testing.assert_array_equal(runs[key][:, rate:], runs["clean"][:, rate:])
    noise = (runs["a"][:, angle] - runs["clean"][:, angle]) / 2e-3
    np.testing.assert_allclose(noise, splitmix64_gaussians(7, len(noise)), rtol=0, atol=1e-9)
    assert abs(noise.mean()) < 0.05 and noise.std() == pytest.approx(1.0, abs=0.05)
    noise_b = (runs["b"][:, angle] - runs["clean"][:, angle]) / 2e-3
    np.testing.assert_allclose(noise_b, splitmix64_gaussians(-3, len(noise)), rtol=0, atol=1e-9)


def test_parameters_are_fixed_after_initialisation(make) -> None:
    plant = make("n2_nonlinear")
    plant.initialize()
    with pytest.raises(FMICallException):
        plant.slave.setReal([plant.vr["link_mass"]], [2.0])
    assert "fixed parameter" in plant.errors()[-1][2]
    with pytest.raises(FMICallException):
        plant.slave.setInteger([plant.vr["noise_seed"]], [1])
    with pytest.raises(FMICallException):
        plant.slave.setReal([plant.vr["joint_angle"]], [1.0])
    assert plant.slave.getReal([plant.vr["link_mass"]]) == [1.0]


# ----------------------------------------------------------------------------------------
# 4. in the project's runner, with the default (hydraulic) tuning
# ----------------------------------------------------------------------------------------


_GAIN = MTNParameters().estimator.gain  # at the default sample time, 1e-4 s


@pytest.mark.parametrize("name", ALL)
def test_loads_and_steps_in_the_cosimulation_runner(
    built_fmus: tuple[Path, Path], plant_fmus: dict[str, Path], name: str
) -> None:
    """Short closed loop through ``cosimulate``: it loads, steps and returns a result.

    The default tuning is the hydraulic plant's, so this is no tracking test (tuning is
    ``mtn-fmu tune``'s job); ``u`` sits on the controller's limit most of the time. The
    controller samples at the plant's step (a communication step longer than its
    ``sample_time`` is refused).
    """
    spec = EXAMPLE_PLANTS[name]
    h = float(fmpy.read_model_description(plant_fmus[name]).defaultExperiment.stepSize)
    result = cosimulate(
        built_fmus[0],
        plant_fmus[name],
        StepReference(spec.nominal_output or 0.1),
        stop_time=max(0.02, 10 * h),
        step_size=h,
        plant_to_controller={spec.output: "y"},
        controller_to_plant={"u": spec.input},
        # the gradient-law gain scaled with it (h gain beta_s < 2, the law's stability)
        controller_parameters={"sample_time": h, "estimator.gain": _GAIN * 1e-4 / h},
    )
    assert isinstance(result, CosimulationResult)
    assert len(result.time) == round(max(0.02, 10 * h) / h) + 1
    assert np.all(np.isfinite(result[spec.output])) and np.all(np.isfinite(result["u"]))
    assert np.max(np.abs(result[spec.output])) > 0  # the plant moved
    assert not [m for m in result.log if "[ERROR]" in m or "[DISCARD]" in m]


def test_struct_layout_of_the_serialised_arm_state(make) -> None:
    """The serialised state is the header and the instance's data, as the README says."""
    plant = make("n2_nonlinear")
    plant.initialize(joint_angle_start=0.25)
    state = plant.slave.getFMUstate()
    data = bytes(plant.slave.serializeFMUstate(state))
    plant.slave.freeFMUstate(state)
    assert data[:20] == b"ActuatorArm state v1" and len(data) == 24 + 17 * 8 + 8 + 4 + 4
    time, force, *rest = struct.unpack_from("<17d", data, 24)
    assert (time, force) == (0.0, 0.0) and rest[-3] == 0.25  # x[0] = the start angle
