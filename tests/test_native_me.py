"""Model Exchange plants in the native loop (CVODE in C, ``mtn_fmu.cosim.native_me``) against
the Python loop with the same plant and tolerance (``mtn_fmu.cosim.model_exchange``).

The fixture ``StopMass`` (tests/fmus/stop_mass, FMI 2.0; ``StopMass3Events``,
tests/fmus/stop_mass3_events,
the same model as FMI 3.0 with a time event and completedIntegratorStep) bounces against a
hard stop (a state event) and is stiff with tau = 1e-6. Measured on an AMD EPYC (Debian 12's
SUNDIALS 6.4.1 in C, FMPy's SUNDIALS 7 in Python): the two loops gave the same numbers to the
last bit (deviation 0) in the closed loop of 2 s, the stiff one and the FMI 3.0 one; the
impacts of 3 s with u = 5 N (and StopMass3's time event) at the same times to the last bit,
FMI 2.0 and 3.0. Both run CVODE's BDF with the same tolerances, restarts and events, so a
difference can only stem from another SUNDIALS release; the limits (``closed_loop_me``, 1e-9 s
for the event times) sit far above 0 and far below what a wrong event or restart moves (the
ME-against-CS difference of the same model, 8e-8 of the peak, ``tests/test_model_exchange.py``).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from agreement import assert_agrees

from mtn_fmu.cosim.native_me import unavailable_reason

H = 1e-3

_REASON = unavailable_reason()
#: Where SUNDIALS is missing these tests are skipped with the reason, except in CI (.ci/run
#: installs libsundials-dev), where they run and fail.
needs_cvode = pytest.mark.skipif(
    _REASON is not None and not os.environ.get("CI"), reason=str(_REASON)
)


@pytest.fixture(scope="module")
def stop_mass(tmp_path_factory):
    from fmus.build_stop_mass import build_stop_mass_fmu

    folder = tmp_path_factory.mktemp("stop_mass_native")
    return build_stop_mass_fmu(folder, me_only=True)


@pytest.fixture(scope="module")
def stop_mass3(tmp_path_factory):
    from fmus.build_stop_mass3 import build_stop_mass3_fmu

    return build_stop_mass3_fmu(tmp_path_factory.mktemp("stop_mass3_native"))


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def me_plant(request):
    """StopMass's Model Exchange interface, FMI 2.0 or 3.0."""
    return request.getfixturevalue("stop_mass" if request.param == 2 else "stop_mass3")


def _closed_loop(controller, plant, loop, stop_time, params=None):
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    return cosimulate(
        controller, plant, StepReference(0.05), stop_time, H,
        plant_to_controller={"x": "y"}, controller_to_plant={"u": "u"},
        controller_parameters={"sample_time": H}, plant_parameters=params or {}, loop=loop,
    )  # fmt: skip


@needs_cvode
@pytest.mark.parametrize(
    ("plant", "params", "stop_time"),
    [("stop_mass", {}, 2.0), ("stop_mass", {"tau": 1e-6}, 1.0), ("stop_mass3", {}, 1.0)],
    ids=["bounce", "stiff", "fmi3"],
)
def test_the_native_loop_steps_an_me_plant_as_the_python_loop(
    native_fmus, request, plant, params, stop_time
):
    controller = native_fmus[("MTNController", 2)]
    plant = request.getfixturevalue(plant)
    native = _closed_loop(controller, plant, "auto", stop_time, params)
    python = _closed_loop(controller, plant, "python", stop_time, params)
    assert (native.loop, native.plant_interface) == ("native", "me")
    assert (python.loop, python.plant_interface) == ("python", "me")
    if plant.name != "StopMass3Events.fmu":  # (its kick at 0.2505 s keeps the mass off the stop)
        assert native.data["x"].max() > 0.0999  # at the stop (x_stop = 0.1): impacts ran
    for name in native.data.dtype.names:
        assert_agrees("closed_loop_me", native.data[name], python.data[name], label=name)


def _stepped(path, native, u=5.0, stop_time=3.0, settings=None):
    """The ME plant under a held input ``u``: (x per step, event times), its steps in C
    (``native``) or by the Python stepper."""
    from mtn_fmu.cosim.loader import initialize, load_fmu
    from mtn_fmu.cosim.native_me import NativeModelExchangePlant

    fmu = load_fmu(path, "plant", [], interface="me")
    try:
        slave = fmu.instance
        if settings is not None:
            slave.stepper.settings = settings
        vr = fmu.value_references
        real = "Real" if fmu.version == 2 else "Float64"
        set_, get = getattr(slave, f"set{real}"), getattr(slave, f"get{real}")
        initialize(fmu)
        plant = NativeModelExchangePlant(slave) if native else None
        xs = []
        for k in range(round(stop_time / H)):
            set_([vr["u"]], [u])
            if plant is None:
                slave.doStep(k * H, H)
            else:
                status = plant.lib.mtn_me_do_step(plant.handle, k * H, H, 1)
                if status != 0:
                    return status, plant.message()
            xs.append(get([vr["x"]])[0])
        if plant is not None:
            plant.sync()
            assert slave.stepper.event_times == plant.event_times()
            plant.close()
        return np.array(xs), list(slave.stepper.event_times)
    finally:
        fmu.instance.terminate()
        fmu.instance.freeInstance()


@needs_cvode
def test_a_state_event_is_located_in_c_where_the_python_stepper_locates_it(me_plant):
    x_c, events_c = _stepped(me_plant, native=True)
    x_py, events_py = _stepped(me_plant, native=False)
    assert len(events_py) >= 5  # impacts on the stop, then contact
    assert len(events_c) == len(events_py)
    assert np.max(np.abs(np.subtract(events_c, events_py))) <= 1e-9
    if me_plant.name == "StopMass3.fmu":  # its time event (a kick) between two points
        assert 0.2505 in events_c
    assert_agrees("closed_loop_me", x_c, x_py, label="x")


@needs_cvode
def test_a_solver_failure_in_c_stops_the_step_with_cvodes_message(stop_mass):
    from mtn_fmu.cosim.model_exchange import ModelExchangeSettings

    settings = ModelExchangeSettings(max_steps_per_interval=2)
    status, message = _stepped(stop_mass, native=True, settings=settings)
    assert status == 3  # fmi2Error
    assert "the ME plant's solver failed at t = " in message
    assert "CVODE error" in message and "mxstep" in message.lower()


@needs_cvode
def test_a_solver_failure_in_the_native_loop_says_what_cvode_said(
    native_fmus, stop_mass, monkeypatch
):
    import functools

    from mtn_fmu.cosim import CosimulationError, model_exchange

    # two solver steps per communication interval: CVODE gives up in the first impact
    settings = functools.partial(model_exchange.ModelExchangeSettings, max_steps_per_interval=2)
    monkeypatch.setattr(model_exchange, "ModelExchangeSettings", settings)
    controller = native_fmus[("MTNController", 2)]
    stopped = {}
    for loop in ("native", "python"):
        with pytest.raises(CosimulationError) as info:
            _closed_loop(controller, stop_mass, loop, 0.5)
        stopped[loop] = str(info.value)
        assert (
            "the model-exchange integration (the ME plant's solver failed at t = "
            in (stopped[loop])
        )
        assert "mxstep" in stopped[loop]
    at = [m.split("co-simulation stopped at t = ")[1].split(" s")[0] for m in stopped.values()]
    assert at[0] == at[1]


def test_without_cvode_the_reason_is_stated_and_auto_runs_python(
    native_fmus, stop_mass, monkeypatch, tmp_path
):
    from mtn_fmu.cosim import native_me, runner
    from mtn_fmu.cosim.native_loop import LoopUnavailableError

    monkeypatch.setattr(native_me, "_prefixes", lambda: [tmp_path])
    with pytest.raises(LoopUnavailableError, match="libsundials-dev"):
        native_me.library_path()
    reason = "SUNDIALS' CVODE not found (apt-get install libsundials-dev)"
    monkeypatch.setattr(runner, "me_unavailable_reason", lambda: reason)
    controller = native_fmus[("MTNController", 2)]
    assert _closed_loop(controller, stop_mass, "auto", 0.01).loop == "python"
    with pytest.raises(LoopUnavailableError, match=r"loop='native': SUNDIALS' CVODE not found"):
        _closed_loop(controller, stop_mass, "native", 0.01)
