"""Model Exchange plants stepped by CVODE (mtn_fmu.cosim.model_exchange) against the same
model's Co-Simulation interface and against the exact solution.

The fixture ``StopMass`` (tests/fmus/stop_mass) has both interfaces over one set of equations:
its CS side integrates them itself (RK4 sub-steps of at most 1e-4 s, the stop located by
bisection to 1e-13 s), its ME side is integrated here. Measured on an AMD EPYC with the
default tolerance 1e-10 (3 s of 1 ms steps): the position of ME and CS within 6.1e-8 with
u = 5 N (eleven impacts, then contact), 1.1e-8 with a sine, 6.3e-8 with tau = 1e-6 (stiff);
the first impact 6.6e-9 s from the exact one; the limits below are ten times those or more.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import expm
from scipy.optimize import brentq

from mtn_fmu.cosim.model_exchange import ModelExchangeSettings, ModelExchangeStepper
from mtn_fmu.errors import InputError

H = 1e-3


@pytest.fixture(scope="module")
def stop_mass(tmp_path_factory):
    from fmpy import extract, read_model_description
    from fmus.build_stop_mass import build_stop_mass_fmu

    path = build_stop_mass_fmu(tmp_path_factory.mktemp("stop_mass"))
    md = read_model_description(str(path))
    return md, extract(str(path), unzipdir=tmp_path_factory.mktemp("stop_mass_x"))


def _refs(md):
    return {v.name: v.valueReference for v in md.modelVariables}


def run_me(stop_mass, u, stop_time, params=None, tolerance=None):
    """The ME interface stepped as a co-simulation: (x, v, contact) per step, the stepper."""
    from fmpy.fmi2 import FMU2Model

    md, unzipped = stop_mass
    vr = _refs(md)
    fmu = FMU2Model(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier="StopMass", instanceName="me"
    )
    fmu.instantiate()
    for name, value in (params or {}).items():
        fmu.setReal([vr[name]], [value])
    settings = ModelExchangeSettings() if tolerance is None else ModelExchangeSettings(tolerance)
    stepper = ModelExchangeStepper(fmu, md, settings)
    fmu.setReal([vr["u"]], [u(0.0)])
    stepper.initialize(0.0)
    out = []
    for k in range(round(stop_time / H)):
        fmu.setReal([vr["u"]], [u(k * H)])
        stepper.do_step(k * H, H)
        out.append(fmu.getReal([vr["x"], vr["v"], vr["contact"]]))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(out), stepper


def run_cs(stop_mass, u, stop_time, params=None):
    """The CS interface of the same FMU: (x, v, contact) per step."""
    from fmpy.fmi2 import FMU2Slave

    md, unzipped = stop_mass
    vr = _refs(md)
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier="StopMass", instanceName="cs"
    )
    fmu.instantiate()
    for name, value in (params or {}).items():
        fmu.setReal([vr[name]], [value])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    out = []
    for k in range(round(stop_time / H)):
        fmu.setReal([vr["u"]], [u(k * H)])
        fmu.doStep(k * H, H)
        out.append(fmu.getReal([vr["x"], vr["v"], vr["contact"]]))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(out)


def _free_motion(u: float, t: float, tau: float = 0.01) -> np.ndarray:
    """The exact state (x, v, f) of the free mass at ``t`` from rest, u held (m = 1, k = 10,
    c = 1: the FMU's defaults)."""
    a = np.array([[0.0, 1.0, 0.0], [-10.0, -1.0, 1.0], [0.0, 0.0, -1.0 / tau]])
    m = np.zeros((4, 4))
    m[:3, :3] = a
    m[2, 3] = 1.0 / tau
    return (expm(m * t) @ np.array([0.0, 0.0, 0.0, u]))[:3]


def test_me_and_cs_of_one_model_agree_through_impacts_and_contact(stop_mass):
    push = 5.0  # rests against the stop at 0.1 after a series of impacts
    me, stepper = run_me(stop_mass, lambda t: push, 1.0)
    cs = run_cs(stop_mass, lambda t: push, 1.0)
    assert stepper.events >= 8  # impacts, then the mass sticks
    assert me[-1, 2] == 1.0 and cs[-1, 2] == 1.0
    assert me[:, 0].max() <= 0.1 + 1e-9  # never through the stop
    assert np.abs(me[:, 0] - cs[:, 0]).max() < 1e-6


def test_me_follows_a_varying_input_like_cs(stop_mass):
    def u(t):
        return 1.5 + 1.5 * np.sin(3.0 * t)

    me, _ = run_me(stop_mass, u, 1.5)
    cs = run_cs(stop_mass, u, 1.5)
    assert np.abs(me[:, 0] - cs[:, 0]).max() < 1e-6


def test_the_state_event_is_located_at_the_exact_impact(stop_mass):
    push = 5.0
    t_impact = brentq(lambda t: _free_motion(push, t)[0] - 0.1, 0.05, 0.4, xtol=1e-15)
    _, stepper = run_me(stop_mass, lambda t: push, 0.3)
    assert stepper.event_times, "no event"
    # measured 6.6e-9 s: the position's integration error (about 6e-9 m at 0.88 m/s) moves
    # the crossing; the root itself is located to CVODE's 1e-14 s
    assert abs(stepper.event_times[0] - t_impact) < 1e-7


def test_a_stiff_plant_agrees_with_the_exact_solution(stop_mass):
    tau = 1e-6  # the actuator 1000 times faster than a step: stiff for an explicit method
    me, _ = run_me(stop_mass, lambda t: 0.5, 0.5, params={"tau": tau})
    exact = np.array([_free_motion(0.5, (k + 1) * H, tau)[0] for k in range(500)])
    assert_allclose(me[:, 0], exact, rtol=0, atol=1e-7)


def test_a_coarser_tolerance_moves_the_result_by_what_the_tolerance_says(stop_mass):
    # the tolerance is a real setting: 1e-6 errs by far more than the default (measured
    # 2.4e-4 against the exact solution over 3 s, the default 2e-7)
    exact = np.array([_free_motion(0.5, (k + 1) * H)[0] for k in range(1000)])
    fine, _ = run_me(stop_mass, lambda t: 0.5, 1.0)
    coarse, _ = run_me(stop_mass, lambda t: 0.5, 1.0, tolerance=1e-6)
    err_fine = np.abs(fine[:, 0] - exact).max()
    err_coarse = np.abs(coarse[:, 0] - exact).max()
    assert err_fine < 1e-6 < err_coarse


@pytest.mark.parametrize(
    ("field", "value"),
    [("relative_tolerance", 0.0), ("relative_tolerance", 0.1), ("max_step", -1.0),
     ("max_steps_per_interval", 0)],
)  # fmt: skip
def test_settings_are_validated(field, value):
    with pytest.raises(InputError, match=field):
        ModelExchangeSettings(**{field: value})


# --------------------------------------------------------------------------------------
# an ME plant in the tools: the closed loop through cosimulate and the CLI


@pytest.fixture(scope="module")
def me_only_plant(tmp_path_factory):
    from fmus.build_stop_mass import build_stop_mass_fmu

    folder = tmp_path_factory.mktemp("stop_mass_me")
    return build_stop_mass_fmu(folder, me_only=True), build_stop_mass_fmu(folder)


def _closed_loop(controller, plant, interface, stop_time=0.5):
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    return cosimulate(
        controller, plant, StepReference(0.05), stop_time, H,
        plant_to_controller={"x": "y"}, controller_to_plant={"u": "u"},
        controller_parameters={"sample_time": H}, loop="python", plant_interface=interface,
    )  # fmt: skip


@pytest.mark.cosim
def test_an_me_only_plant_closes_the_loop_like_the_cs_twin(native_fmus, me_only_plant):
    # measured over 2 s: x within 8e-9 m, u within 1.8e-6 (its peak 2.2)
    controller = native_fmus[("MTNController", 2)]
    me_only, both = me_only_plant
    me = _closed_loop(controller, me_only, None)  # the only interface it has
    cs = _closed_loop(controller, both, "cs")
    assert (me.plant_interface, cs.plant_interface) == ("me", "cs")
    assert me.loop == "python"
    assert np.abs(me.data["x"] - cs.data["x"]).max() < 1e-7
    assert np.abs(me.data["u"] - cs.data["u"]).max() < 1e-4 * np.abs(cs.data["u"]).max()


@pytest.mark.cosim
def test_the_interface_asked_for_must_exist(native_fmus, me_only_plant):
    # (loop="native" with an ME plant: tests/test_native_me.py)
    from mtn_fmu.cosim import FmuLoadError

    controller = native_fmus[("MTNController", 2)]
    me_only, _ = me_only_plant
    with pytest.raises(FmuLoadError, match="no co-simulation interface"):
        _closed_loop(controller, me_only, "cs")


@pytest.mark.cosim
def test_cosim_cli_takes_an_me_only_plant(native_fmus, me_only_plant, tmp_path, capsys):
    from mtn_fmu.cli import main

    me_only, _ = me_only_plant
    code = main([
        "cosim", "--controller", str(native_fmus[("MTNController", 2)]), "--plant",
        str(me_only), "--feedback", "x->y", "--drive", "u->u", "--stop-time", "0.2",
        "--step-size", "1e-3", "--set-controller", "sample_time=1e-3", "--reference", "step",
        "--step-value", "0.05", "--csv", str(tmp_path / "me.csv"), "--plot", "",
    ])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    assert (tmp_path / "me.csv").is_file()
