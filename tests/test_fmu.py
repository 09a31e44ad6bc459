"""The FMUs: the slave classes in-process, the built FMUs through FMPy, the co-simulation."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from controller_fmu.controller_slave import MTNControllerSlave
from controller_fmu.variables import controller_spec, parameters_from_values
from mtn_fmu import (
    ControllerStructure,
    MTNController,
    MTNParameters,
    SineReference,
    StepReference,
    simulate_closed_loop,
)
from mtn_fmu.build import variable_docs
from mtn_fmu.cosim import cosimulate
from plant_models import HydraulicServo
from plant_models.hydraulic_fmu import HydraulicServoSlave, plant_spec

H = 1e-4


# -- the variable table -----------------------------------------------------------------------


def test_table_covers_the_contract():
    names = {v.name for v in controller_spec().variables}
    for required in ("y", "y_ref", "u", "nu", "e", "inv_b_hat", "a_over_b_hat", "w_norm"):
        assert required in names
    assert {f"z_hat[{i}]" for i in range(1, 5)} <= names
    # every tuning quantity is a parameter with a description
    params = [v for v in controller_spec().variables if v.causality == "parameter"]
    assert len(params) > 20
    assert all(v.description for v in params)
    assert {"filter.theta", "estimator.beta_f", "estimator.ell", "estimator.beta_s"} <= names
    assert {"control.Lambda[1]", "control.Lambda[2]", "sample_time"} <= names


def test_table_defaults_rebuild_the_default_parameters():
    spec = controller_spec()
    values = {v.name: v.start for v in spec.variables}
    params = parameters_from_values(values, ControllerStructure())
    ref = MTNParameters()
    assert params.filter == ref.filter
    # the vector parameters are resolved for the structure in the table
    assert dataclasses.replace(params.estimator, a_over_b_init=None) == ref.estimator
    assert params.estimator.a_over_b(3) == ref.estimator.a_over_b(3)
    assert params.control.coefficients(3) == ref.control.coefficients(3)
    assert params.scaling.sigmas(3) == ref.scaling.sigmas(3)


def test_structure_changes_the_variable_set():
    small = {v.name for v in controller_spec(ControllerStructure(n=2, t=1)).variables}
    assert "z_hat[3]" in small and "z_hat[4]" not in small
    assert "control.Lambda[1]" in small and "control.Lambda[2]" not in small
    assert controller_spec(ControllerStructure(n=2, t=1)).build_options == {
        "n": 2,
        "t": 1,
        "approximator": "mtn",
        "centres": 3,
        "hidden": 20,
    }


# -- the slave classes in-process --------------------------------------------------------------


def _slave(cls, **values):
    slave = cls(instance_name="test")
    for name, value in values.items():
        slave.values[slave.vr[name]] = value
    slave.exit_initialization_mode()
    return slave


def test_controller_slave_steps_like_the_core():
    slave = _slave(MTNControllerSlave)
    core = MTNController()
    vr = slave.vr
    for k in range(200):
        y = 0.001 * k
        slave.set_real([vr["y"], vr["y_ref"]], [y, 1.0])
        assert slave.do_step(k * H, H)
        assert slave.get_real([vr["u"]]) == [core.step(y, 1.0)]
    assert slave.get_real([vr["nu"]]) == [core.outputs.nu]


def test_controller_slave_samples_once_per_sample_time():
    """Steps of h / 4 from t = 0: a sample at each instant with the inputs then, the
    outputs held between; a step longer than h is refused, naming the fix."""
    slave = _slave(MTNControllerSlave)
    core = MTNController()
    vr = slave.vr
    for k in range(10):
        for j in range(4):
            slave.set_real([vr["y"], vr["y_ref"]], [0.02 * k + j, 1.0])
            assert slave.do_step((4 * k + j) * H / 4, H / 4)
            if j == 0:
                core.step(0.02 * k, 1.0)
            assert slave.get_real([vr["u"]]) == [core.outputs.u]
    assert not slave.do_step(10 * H, 1.5 * H)
    message = slave.log_queue[-1].msg
    assert "longer than sample_time = 0.0001 s" in message
    assert "mtn-fmu tune --sample-time 0.00015" in message


def test_controller_slave_bad_parameter_is_reported_not_raised():
    slave = _slave(MTNControllerSlave, **{"filter.theta": -1.0})
    assert "filter.theta" in slave.failure
    assert not slave.do_step(0.0, H)
    assert "filter.theta" in slave.log_queue[-1].msg


def test_fixed_parameter_after_initialisation_is_refused():
    slave = _slave(MTNControllerSlave)
    vr = slave.vr["sample_time"]
    slave.set_real([vr], [0.5])
    assert slave.values[vr] == MTNParameters().sample_time
    assert "fixed parameter" in slave.log_queue[-1].msg


def test_plant_slave_matches_the_plant():
    slave = _slave(HydraulicServoSlave, **{"x0[1]": 0.1})
    plant = HydraulicServo(x0=np.array([0.1, 0.0, 0.0]))
    vr = slave.vr
    for _ in range(50):
        slave.set_real([vr["u"]], [1e-3])
        assert slave.do_step(0.0, 1e-3)
        plant.step(1e-3, 1e-3)
    assert slave.get_real([vr["y"], vr["x[2]"]]) == [plant.state[0], plant.state[1]]
    assert {v.unit for v in plant_spec().variables} >= {"kg", "N/m", "Pa", "m"}


def test_slave_state_round_trip_in_process():
    slave = _slave(MTNControllerSlave)
    vr = slave.vr
    for k in range(100):
        slave.set_real([vr["y"], vr["y_ref"]], [0.001 * k, 1.0])
        slave.do_step(k * H, H)
    state = slave._get_fmu_state()
    first = []
    for k in range(100, 150):
        slave.set_real([vr["y"], vr["y_ref"]], [0.1, 1.0])
        slave.do_step(k * H, H)
        first.append(slave.get_real([vr["u"]])[0])
    other = _slave(MTNControllerSlave)
    other._set_fmu_state(MTNControllerSlave._fmu_state_from_bytes(state))
    again = []
    for k in range(100, 150):
        other.set_real([vr["y"], vr["y_ref"]], [0.1, 1.0])
        other.do_step(k * H, H)
        again.append(other.get_real([vr["u"]])[0])
    assert first == again
    broken = _slave(MTNControllerSlave)
    broken._set_fmu_state(b"not a state")
    assert "could not be restored" in broken.failure


# -- the built FMUs --------------------------------------------------------------------------


def test_built_fmus_pass_fmpy_validation(built_fmus):
    for path in built_fmus:
        assert validate_fmu(str(path)) == []
        md = read_model_description(str(path), validate=True)
        assert md.fmiVersion == "2.0" and md.coSimulation.canGetAndSetFMUstate


def test_model_description_says_how_it_was_built(built_fmus):
    with zipfile.ZipFile(built_fmus[0]) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
        names = z.namelist()
    options = {o.get("name"): o.get("value") for o in root.iter("Option")}
    assert options == {"n": "3", "t": "1", "approximator": "mtn", "centres": "3", "hidden": "20"}
    assert root.find("ModelStructure/InitialUnknowns") is not None
    assert root.find("DefaultExperiment").get("stepSize") == repr(MTNParameters().sample_time)
    assert "binaries/linux64/MTNController.so" in names
    assert "resources/mtn_fmu/controller.py" in names  # the core is bundled
    # and the native loop's source, for worker processes that import the bundled copies
    assert "resources/controller_fmu/native/host/cosim_loop.c" in names
    theta = next(v for v in root.iter("ScalarVariable") if v.get("name") == "filter.theta")
    assert theta.find("Real").get("unit") == "s"


_UNZIPPED: dict[str, str] = {}


@pytest.fixture(scope="module", autouse=True)
def _unzip_root(tmp_path_factory):
    """Extract each FMU once into pytest's temporary folder (nothing left in /tmp)."""
    _UNZIPPED["root"] = str(tmp_path_factory.mktemp("unzipped"))
    yield
    _UNZIPPED.clear()


def _unzipped(path) -> str:
    key = str(path)
    if key not in _UNZIPPED:
        target = Path(_UNZIPPED["root"]) / f"{len(_UNZIPPED)}_{Path(path).stem}"
        _UNZIPPED[key] = extract(key, unzipdir=str(target))
    return _UNZIPPED[key]


def _instance(path, name="inst"):
    md = read_model_description(str(path))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=_unzipped(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _loop(ctrl, cv, plant, pv, start, steps):
    us = []
    for k in range(start, start + steps):
        y = plant.getReal([pv["y"]])[0]
        ctrl.setReal([cv["y"], cv["y_ref"]], [y, 1.0])
        ctrl.doStep(k * H, H)
        u = ctrl.getReal([cv["u"]])[0]
        plant.setReal([pv["u"]], [u])
        plant.doStep(k * H, H)
        us.append(u)
    return us


def test_cosimulation_reproduces_the_pure_python_loop(built_fmus):
    for reference, stop in ((StepReference(), 2.0), (SineReference(), 1.0)):
        fmu = cosimulate(*built_fmus, reference, stop)
        pure = simulate_closed_loop(MTNController(), HydraulicServo(), reference, stop)
        assert len(fmu.time) == len(pure.time)
        for name in ("y", "u", "nu", "inv_b_hat", "w_norm"):
            scale = max(1.0, float(np.abs(pure[name]).max()))
            assert np.abs(fmu[name] - pure[name]).max() <= 1e-9 * scale, name
        assert fmu.metrics() == pure.metrics()


def test_roll_back_and_continue_bit_for_bit(built_fmus):
    ctrl, cv = _instance(built_fmus[0], "c")
    plant, pv = _instance(built_fmus[1], "p")
    _loop(ctrl, cv, plant, pv, 0, 300)
    saved = (ctrl.getFMUstate(), plant.getFMUstate())
    first = _loop(ctrl, cv, plant, pv, 300, 200)
    ctrl.setFMUstate(saved[0])
    plant.setFMUstate(saved[1])
    again = _loop(ctrl, cv, plant, pv, 300, 200)
    assert first == again
    # serialised and deserialised: the same again
    blobs = [f.serializeFMUstate(s) for f, s in zip((ctrl, plant), saved, strict=True)]
    restored = [f.deSerializeFMUstate(b) for f, b in zip((ctrl, plant), blobs, strict=True)]
    ctrl.setFMUstate(restored[0])
    plant.setFMUstate(restored[1])
    assert _loop(ctrl, cv, plant, pv, 300, 200) == first
    for f, s, r in zip((ctrl, plant), saved, restored, strict=True):
        f.freeFMUstate(s)
        f.freeFMUstate(r)
    for f in (ctrl, plant):
        f.terminate()
        f.freeInstance()


def test_reset_and_independent_instances(built_fmus):
    ctrl_a, cv = _instance(built_fmus[0], "a")
    plant_a, pv = _instance(built_fmus[1], "pa")
    ctrl_b, _ = _instance(built_fmus[0], "b")
    plant_b, _ = _instance(built_fmus[1], "pb")
    # interleaved, the two loops do not disturb each other
    runs_a, runs_b = [], []
    for start in range(0, 200, 50):
        runs_a += _loop(ctrl_a, cv, plant_a, pv, start, 50)
        runs_b += _loop(ctrl_b, cv, plant_b, pv, start, 50)
    assert runs_a == runs_b
    # reset gives a fresh instance
    for f in (ctrl_a, plant_a):
        f.reset()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
    assert _loop(ctrl_a, cv, plant_a, pv, 0, 200) == runs_a
    for f in (ctrl_a, plant_a, ctrl_b, plant_b):
        f.terminate()
        f.freeInstance()


def test_plant_fmu_result_does_not_depend_on_the_step(built_fmus):
    def run(h, steps):
        plant, pv = _instance(built_fmus[1], f"p{h}")
        plant.setReal([pv["u"]], [2e-3])
        for k in range(steps):
            plant.doStep(k * h, h)
        y = plant.getReal([pv["y"], pv["x[3]"]])
        plant.terminate()
        plant.freeInstance()
        return y

    np.testing.assert_allclose(run(1e-3, 20), run(5e-4, 40), rtol=1e-11)


def test_cosimulation_with_a_plant_fmu_written_in_c(built_fmus, c_plant_fmu):
    result = cosimulate(
        built_fmus[0],
        c_plant_fmu,
        StepReference(),
        1.0,
        plant_to_controller={"piston_pos": "y"},
        controller_to_plant={"u": "valve_cmd"},
        record_plant=("piston_vel",),
    )
    e = np.abs(result["piston_pos"] - result["y_ref"])
    assert result.output_column == "piston_pos"
    assert e[-1] < 2e-3  # measured 9.3e-4 at 1 s
    assert result.metrics().rmse < 0.1  # measured 0.0893 over 1 s
    # the C plant integrates by RK4 sub-steps, the Python one exactly: measured 4.3e-12 apart
    pure = cosimulate(*built_fmus, StepReference(), 1.0)
    assert np.abs(result["piston_pos"] - pure["y"]).max() < 1e-9


BUNDLE_CHECK = textwrap.dedent(
    """
    import sys
    # hide the project's own (editable) installation: only the FMU's bundled copy remains
    sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
    root = {root!r}
    sys.path = [
        p for p in sys.path
        if not (p == root or (p.startswith(root + "/") and "site-packages" not in p))
    ]
    for name in list(sys.modules):
        if name.split(".")[0] in ("mtn_fmu", "controller_fmu", "plant_models"):
            del sys.modules[name]
    from fmpy import simulate_fmu
    r = simulate_fmu({fmu!r}, stop_time=0.01, output_interval=1e-4,
                     start_values={{"y_ref": 1.0}}, output=["u", "nu"])
    import mtn_fmu
    print(mtn_fmu.__file__)
    print(len(r), float(r["u"][-1]))
    """
)


def test_fmu_runs_from_its_bundled_core(built_fmus):
    root = str(Path(__file__).resolve().parent.parent)
    code = BUNDLE_CHECK.format(root=root, fmu=str(built_fmus[0]))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/"
    )
    assert out.returncode == 0, out.stderr
    module_file, summary = out.stdout.strip().splitlines()[-2:]
    assert not module_file.startswith(root)
    assert "resources" in module_file
    rows, u_last = summary.split()
    assert int(rows) == 101 and np.isfinite(float(u_last))


def test_variable_docs_are_generated_from_the_tables():
    committed = Path(__file__).resolve().parent.parent / "docs" / "fmu-variables.md"
    assert committed.read_text("utf-8") == variable_docs(), "run: mtn-fmu docs"


def test_tunable_parameter_changes_between_steps(built_fmus):
    md = read_model_description(str(built_fmus[0]))
    kinds = {v.name: v.variability for v in md.modelVariables if v.causality == "parameter"}
    assert kinds["control.k"] == "tunable" and kinds["sample_time"] == "fixed"
    ctrl, cv = _instance(built_fmus[0], "tune")
    plant, pv = _instance(built_fmus[1], "tune_plant")
    _loop(ctrl, cv, plant, pv, 0, 100)
    core_state = ctrl.getFMUstate()
    plant_x = plant.getReal([pv["x[1]"], pv["x[2]"], pv["x[3]"]])
    ctrl.setReal([cv["control.k"]], [1.0])
    tuned = _loop(ctrl, cv, plant, pv, 100, 50)
    # the same from the core: restore the state, retune, step with the same plant
    core = MTNController()
    ctrl.setFMUstate(core_state)
    blob = ctrl.serializeFMUstate(core_state)
    import base64
    import json

    from mtn_fmu.controller import ControllerState

    saved = json.loads(bytes(blob).decode())
    core.set_state(ControllerState.from_bytes(base64.b64decode(saved["state"])))
    core.set_parameters(
        parameters_from_values({"control.k": 1.0, **_starts()}, ControllerStructure())
    )
    p = HydraulicServo(x0=np.array(plant_x))
    expected = []
    for _ in range(50):
        u = core.step(p.output, 1.0)
        p.step(u, H)
        expected.append(u)
    assert tuned == expected
    # a state-shaping parameter cannot change after initialisation: logged and ignored
    ctrl.setReal([cv["sample_time"]], [2e-4])
    assert ctrl.getReal([cv["sample_time"]]) == [MTNParameters().sample_time]
    ctrl.freeFMUstate(core_state)
    for f in (ctrl, plant):
        f.terminate()
        f.freeInstance()


def _starts() -> dict:
    return {
        v.name: v.start
        for v in controller_spec().variables
        if v.causality == "parameter" and v.name != "control.k"
    }


def test_a_parameters_file_names_an_enumerations_item(tmp_path):
    """``mtn-fmu build --parameters FILE.toml`` with ``differentiator.kind = "levant"``
    (a name, as the tuner writes them) or ``= 2`` (its integer): the FMU's start value is
    item 2 and it runs as the core with the Levant differentiator; an unknown name is
    refused naming the items."""
    from controller_fmu.variables import parameters_from_file_values
    from mtn_fmu.cli import main

    runs = []
    for label, text in (("name", '"levant"'), ("integer", "2")):
        toml = tmp_path / f"{label}.toml"
        toml.write_text(f'[parameters]\n"differentiator.kind" = {text}\n')
        out = tmp_path / label
        args = ["build", "--no-native", "--output-dir", str(out), "--parameters", str(toml)]
        args.append("--plants")  # with --parameters the plant FMUs only when asked for
        assert main(args) == 0
        controller, plant = out / "MTNController.fmu", out / "HydraulicServo.fmu"
        md = read_model_description(str(controller))
        (kind,) = [v for v in md.modelVariables if v.name == "differentiator.kind"]
        assert kind.type == "Enumeration" and kind.start == "2"
        config = zipfile.ZipFile(controller).read("resources/mtn_build.json")
        assert b'"differentiator.kind": "levant"' in config
        runs.append(cosimulate(controller, plant, StepReference(), 0.005)["u"])
    core = simulate_closed_loop(
        MTNController(params=MTNParameters().replace({"differentiator.kind": "levant"})),
        HydraulicServo(),
        StepReference(),
        0.005,
    )["u"]
    np.testing.assert_array_equal(runs[0], runs[1])
    scale = max(1.0, float(np.abs(core).max()))  # as the test of the default loop above
    assert np.abs(runs[0] - core).max() <= 1e-9 * scale
    default = cosimulate(
        controller.parent.parent / "name" / "MTNController.fmu",
        plant,
        StepReference(),
        0.005,
        controller_parameters={"differentiator.kind": 1},
    )
    assert not np.array_equal(default["u"], core)  # the choice matters in these 5 ms
    params = parameters_from_file_values({"differentiator.kind": 2}, ControllerStructure())
    assert params.differentiator.kind == "levant"
    with pytest.raises(ValueError, match=r"'Levant' is not one of its items 'linear' \(1\)"):
        parameters_from_file_values({"differentiator.kind": "Levant"}, ControllerStructure())


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_build_options_are_written_and_read_in_one_place(fmi_version):
    """The build options (what the binary was built for) round-trip through the one writer
    and reader, at FMI 2.0's and FMI 3.0's place; a model description without them reads
    as empty."""
    from xml.etree.ElementTree import Element, tostring

    from controller_fmu.export import read_build_options, write_build_options

    root = Element("fmiModelDescription")
    write_build_options(root, {"n": 2, "t": 4, "approximator": "rbf"}, fmi_version)
    assert read_build_options(tostring(root)) == {"n": "2", "t": "4", "approximator": "rbf"}
    assert read_build_options(tostring(Element("fmiModelDescription"))) == {}
