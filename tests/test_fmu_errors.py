"""Every bad input of the FMU contract: the message, the FMI status, and the host keeps running.

``../shared/docs/fmu-interface.md``: "a non-finite ``y`` or ``y_ref``, a parameter out of its
domain (a non-Hurwitz ``Lambda``, ``theta <= 0``, ...), or a diverging state gives a logged
message and an FMI error or discard status, and the host process keeps running."

The FMUs are driven two ways: directly through FMPy's ``FMU2Slave`` (to see the status of
one call and the log record with its category), and through :func:`mtn_fmu.cosim.cosimulate`
(to see what a user of the runner gets: :class:`CosimulationError` with the log and the
partial result, or :class:`FmuLoadError`).

Measured behaviour (PythonFMU 0.7, FMPy 0.3):

* a bad parameter is logged at ``exitInitializationMode`` with status 3 (error) in category
  ``logStatusError``; that call returns OK, and every ``doStep`` then returns 2 (discard)
  with ``step refused: invalid parameters: ...`` in ``logStatusDiscard``;
* a non-finite input makes ``doStep`` return 2 with ``step at t=... refused: non-finite
  input: nan, 1.0``; the instance goes on as if the step had not been asked for;
* PythonFMU forwards a message only if its category is in the list given to
  ``fmi2SetDebugLogging`` (an empty list: every category), by exact name.
"""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from fmi_callbacks import LogRecord, recording_callbacks
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
)

from mtn_fmu import StepReference
from mtn_fmu.cosim import CosimulationError, FmuLoadError, cosimulate

DISCARD, ERROR = 2, 3
H = 1e-4  # the controller's default sample time and DefaultExperiment step


# --------------------------------------------------------------------------------------
# driving one FMU through FMPy
# --------------------------------------------------------------------------------------


class Driven:
    """One instantiated slave, its value references by name and the log it received."""

    def __init__(self, md, unzipdir: str, name: str, logging_on: bool) -> None:
        self.records: list[LogRecord] = []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self._callbacks = recording_callbacks(self.records)  # keep the ctypes callback alive
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)

    def initialize(self, **parameters: float) -> None:
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if parameters:
            self.set(**parameters)
        self.slave.exitInitializationMode()

    def set(self, **values: float) -> None:
        self.slave.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, names: list[str]) -> list[float]:
        return self.slave.getReal([self.vr[k] for k in names])

    def step(self, t: float, h: float = H) -> None:
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)


Factory = Callable[..., Driven]


def _factory(fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Factory]:
    md = read_model_description(str(fmu))
    unzipdir = extract(str(fmu), unzipdir=tmp_path_factory.mktemp(fmu.stem))
    made: list[Driven] = []

    def make(logging_on: bool = True) -> Driven:
        made.append(Driven(md, unzipdir, f"{fmu.stem}{len(made)}", logging_on))
        return made[-1]

    yield make
    for d in made:
        d.slave.freeInstance()


@pytest.fixture(scope="module")
def controller(built_fmus, tmp_path_factory) -> Iterator[Factory]:
    yield from _factory(Path(built_fmus[0]), tmp_path_factory)


@pytest.fixture(scope="module")
def plant(built_fmus, tmp_path_factory) -> Iterator[Factory]:
    yield from _factory(Path(built_fmus[1]), tmp_path_factory)


CTRL_OUT = ["u", "e", "nu", "inv_b_hat", "a_over_b_hat", "w_norm", "z_hat[1]", "z_hat[2]"]
CTRL_OUT += ["z_hat[3]", "z_hat[4]", "x_d[1]", "x_d[2]"]
PLANT_OUT = ["y", "x[1]", "x[2]", "x[3]"]

# a short, non-trivial input history (the plant output creeping up towards the step)
Y_HISTORY = (0.0, 1e-4, 4e-4, 9e-4)


def _drive(d: Driven, inputs: list[tuple[float, float]], h: float) -> list[float]:
    """``doStep`` at ``k h`` with ``(y, y_ref) = inputs[k]``; the outputs after the last."""
    for k, (y, y_ref) in enumerate(inputs):
        d.set(y=y, y_ref=y_ref)
        d.step(k * h, h)
    return d.get(CTRL_OUT)


def _assert_discarded(exc: pytest.ExceptionInfo[FMICallException], d: Driven, *words: str):
    assert exc.value.status == DISCARD
    status, category, message = d.records[-1]
    assert (status, category) == (DISCARD, "logStatusDiscard")
    for w in words:
        assert w in message, (w, message)
    return message


# --------------------------------------------------------------------------------------
# 1. non-finite inputs of the controller
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", ["y", "y_ref"])
def test_non_finite_input_is_discarded_and_the_state_is_untouched(controller, name, bad):
    h = H
    finite = [(y, 1.0) for y in Y_HISTORY]
    d = controller()
    d.initialize()
    before = _drive(d, finite[:-1], h)
    # the state is not the trivial initial one: u and the estimated velocity have moved
    assert before[CTRL_OUT.index("u")] != 0.0 and before[CTRL_OUT.index("z_hat[2]")] != 0.0

    k = len(finite) - 1
    d.set(**{"y": finite[k][0], "y_ref": finite[k][1], name: bad})
    with pytest.raises(FMICallException) as exc:
        d.step(k * h, h)
    message = _assert_discarded(exc, d, f"t={k * h!r}", "non-finite input")
    assert repr(bad) in message
    assert d.get(CTRL_OUT) == before  # the outputs of the last good step are still there

    # the same instance goes on; it is where a fresh one fed only the finite inputs is
    d.set(y=finite[k][0], y_ref=finite[k][1])
    d.step(k * h, h)
    after = d.get(CTRL_OUT)
    fresh = controller()
    fresh.initialize()
    assert after == _drive(fresh, finite, h)
    assert after != before
    assert all(math.isfinite(v) for v in after)
    # and it keeps going
    d.set(y=2e-3, y_ref=1.0)
    d.step((k + 1) * h, h)
    assert all(math.isfinite(v) for v in d.get(CTRL_OUT))


def test_a_diverged_controller_stays_diverged_through_any_step(controller):
    """A diverged controller refuses every step that takes a sample, a finer one too, and
    its saved state loads and is still refused (the native FMU's fuzzer found a roll back
    that cleared the mark)."""
    d = controller()
    d.initialize(**{"estimator.w_norm_max": 1e-12})  # the prior alone is beyond it
    d.set(y=0.0, y_ref=1.0)
    with pytest.raises(FMICallException) as exc:
        d.step(0.0, H)
    _assert_discarded(exc, d, "controller diverged at t=0 s")
    for h in (H / 4, H, H / 4):
        with pytest.raises(FMICallException) as exc:
            d.step(0.0, h)
        _assert_discarded(exc, d, "controller diverged earlier")
    state = d.slave.deSerializeFMUstate(d.slave.serializeFMUstate(d.slave.getFMUstate()))
    d.slave.setFMUstate(state)
    with pytest.raises(FMICallException) as exc:
        d.step(0.0, H / 4)
    _assert_discarded(exc, d, "controller diverged")


def test_non_finite_input_without_logging_is_still_a_discard(controller):
    d = controller(logging_on=False)
    d.initialize()
    d.set(y=math.nan, y_ref=1.0)
    with pytest.raises(FMICallException) as exc:
        d.step(0.0)
    assert exc.value.status == DISCARD
    assert d.records == []  # logging off: nothing forwarded, the status alone tells


# --------------------------------------------------------------------------------------
# 2. parameters out of their domain
# --------------------------------------------------------------------------------------


def _normal_run_works(built_fmus) -> None:
    r = cosimulate(*built_fmus, StepReference(1.0), 0.01)
    assert len(r.data) == 101 and r.time[-1] == pytest.approx(0.01)
    for col in r.data.dtype.names:
        assert np.all(np.isfinite(r[col])), col
    assert 0.0 < r["y"][-1] < 1.0 and r["u"][-1] > 0.0


BAD_PARAMETERS = [
    pytest.param({"filter.theta": -1.0}, "filter.theta must be a finite number > 0", id="theta<0"),
    pytest.param({"filter.theta": 0.0}, "filter.theta must be a finite number > 0", id="theta=0"),
    pytest.param({"control.Lambda[1]": -1.0}, "control.Lambda must be Hurwitz", id="Lambda"),
    pytest.param({"sample_time": 0.0}, "sample_time must be a finite number > 0", id="h=0"),
    pytest.param({"control.k": math.nan}, "control.k must be a finite number > 0", id="k=nan"),
    pytest.param({"control.k": math.inf}, "control.k must be a finite number > 0", id="k=inf"),
    pytest.param(
        {"estimator.law": "least_squares", "estimator.gain": 30.0},
        "estimator.gain too large for sample_time: h*gain*beta_s = 3 must be < 2, got 30.0",
        id="least-squares-bound",
    ),
]


@pytest.mark.parametrize(("parameters", "text"), BAD_PARAMETERS)
def test_out_of_domain_parameter_is_refused_with_its_name(built_fmus, parameters, text):
    with pytest.raises(CosimulationError) as exc:
        cosimulate(
            *built_fmus,
            StepReference(1.0),
            0.01,
            controller_parameters=parameters,
            debug_logging=True,
        )
    err = exc.value
    message = str(err)
    assert message.startswith("co-simulation stopped at t = 0 s")
    assert "status 2 (discard)" in message and text in message
    assert isinstance(err.__cause__, FMICallException) and err.__cause__.status == DISCARD
    # logged once as an error at initialisation, then as the reason of the refused step
    assert f"[ERROR] controller: invalid parameters: {text}" in "\n".join(err.log)
    assert any(
        m.startswith("[DISCARD] controller: step refused: invalid parameters") and text in m
        for m in err.log
    )
    assert "[OK] plant: HydraulicServo initialised" in err.log
    # the partial result: the one communication point reached, without controller outputs
    assert err.partial is not None and len(err.partial) == 1
    assert err.partial["time"][0] == 0.0 and err.partial["y"][0] == 0.0
    assert math.isnan(err.partial["u"][0])
    _normal_run_works(built_fmus)


def test_an_unknown_item_name_is_refused_before_the_run_naming_the_items(built_fmus):
    """``estimator.law`` is an FMI enumeration: ``cosimulate`` maps the names to its
    integers and refuses another word, naming the items, before the FMU sees it (the FMU's
    own refusal of an out-of-range integer: ``tests/test_toolchains.py``)."""
    with pytest.raises(ValueError) as exc:
        cosimulate(
            *built_fmus,
            StepReference(1.0),
            0.01,
            controller_parameters={"estimator.law": "newton"},
        )
    assert str(exc.value) == (
        "MTNController: estimator.law is an enumeration: 'newton' is not one of its items "
        "'gradient' (1), 'least_squares' (2) (give the name or its integer)"
    )
    _normal_run_works(built_fmus)


def test_bad_parameter_directly_logged_as_error_then_every_step_discarded(controller):
    d = controller()
    d.initialize(**{"filter.theta": -1.0})  # the call itself returns OK ...
    assert d.records == [
        (
            ERROR,
            "logStatusError",
            "invalid parameters: filter.theta must be a finite number > 0, got -1.0",
        )
    ]
    for k in range(2):  # ... and every step is refused with the reason
        d.set(y=0.0, y_ref=1.0)
        with pytest.raises(FMICallException) as exc:
            d.step(k * H)
        _assert_discarded(exc, d, "step refused: invalid parameters: filter.theta")
    assert d.get(["u"]) == [0.0]


# --------------------------------------------------------------------------------------
# 3. a diverging state
# --------------------------------------------------------------------------------------


def test_diverging_state_stops_the_run_with_a_partial_result(built_fmus):
    # a nu-loop pole at k * rate = 1e5 rad/s, beyond what 0.1 ms samples can hold, and a
    # small bound on |W_hat|: the loop runs away within a few ms
    with pytest.raises(CosimulationError) as exc:
        cosimulate(
            *built_fmus,
            StepReference(1.0),
            2.0,
            controller_parameters={"control.k": 1000.0, "estimator.w_norm_max": 1e3},
            debug_logging=True,
        )
    err = exc.value
    assert "diverged" in str(err) and "status 2 (discard)" in str(err)
    assert any("[DISCARD] controller: step at t=" in m and "diverged" in m for m in err.log)
    p = err.partial
    assert p is not None and p.dtype.names[:3] == ("time", "y_ref", "y")
    assert 10 < len(p) < 20_001  # stopped early, with the rows up to the failure
    np.testing.assert_allclose(p["time"], H * np.arange(len(p)), rtol=0, atol=1e-12)
    assert f"t = {p['time'][-1]:.6g} s" in str(err)
    rows = p[:-1]
    for col in p.dtype.names:
        assert np.all(np.isfinite(rows[col])), col
    assert np.isfinite(p["y"][-1])  # the plant output at the failing point was recorded
    assert math.isnan(p["u"][-1])  # the refused step produced no output
    assert np.abs(rows["u"]).max() > 1e5  # it really ran away before it was stopped
    _normal_run_works(built_fmus)


def test_after_divergence_the_instance_keeps_refusing(controller):
    d = controller()
    d.initialize(**{"control.k": 1000.0, "estimator.w_norm_max": 1e3})
    # hold y far off: the estimate runs away without a plant
    k = 0
    with pytest.raises(FMICallException) as exc:
        for k in range(20_000):
            d.set(y=-float(k), y_ref=1.0)
            d.step(k * H)
    _assert_discarded(exc, d, "diverged")
    u_before = d.get(["u"])
    d.set(y=0.0, y_ref=1.0)
    with pytest.raises(FMICallException) as again:
        d.step(k * H)
    _assert_discarded(again, d, "diverged earlier")
    assert d.get(["u"]) == u_before


# --------------------------------------------------------------------------------------
# 4. variables that do not exist
# --------------------------------------------------------------------------------------


def test_plant_without_the_default_variables(built_fmus, c_plant_fmu):
    ctrl = built_fmus[0]
    with pytest.raises(FmuLoadError) as exc:
        cosimulate(ctrl, c_plant_fmu, StepReference(1.0), 0.01)
    message = str(exc.value)
    assert "ServoPlantC.fmu has no variable 'y' (plant output)" in message
    assert all(n in message for n in ("piston_pos", "valve_cmd", "piston_vel", "force_term"))

    with pytest.raises(FmuLoadError, match=r"no variable 'u' \(plant input.*valve_cmd"):
        cosimulate(
            ctrl, c_plant_fmu, StepReference(1.0), 0.01, plant_to_controller={"piston_pos": "y"}
        )

    r = cosimulate(  # named correctly, the same plant runs
        ctrl,
        c_plant_fmu,
        StepReference(1.0),
        0.01,
        plant_to_controller={"piston_pos": "y"},
        controller_to_plant={"u": "valve_cmd"},
    )
    assert r.output_column == "piston_pos" and 0.0 < r["piston_pos"][-1] < 1.0


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (
            {"record_controller": ["nosuch"]},
            r"MTNController.fmu has no variable 'nosuch' \(controller output\)",
        ),
        (
            {"controller_parameters": {"nosuch": 1.0}},
            r"MTNController.fmu has no variable 'nosuch' \(parameter override\)",
        ),
        (
            {"plant_parameters": {"nosuch": 1.0}},
            r"HydraulicServo.fmu has no variable 'nosuch' \(parameter override\); its parameters "
            r"are: .*k_s",
        ),
        ({"plant_to_controller": {"y": "nosuch"}}, r"'nosuch' \(controller input\)"),
        ({"reference_input": "nosuch"}, r"'nosuch' \(controller input\)"),
        ({"record_plant": ["nosuch"]}, r"HydraulicServo.fmu has no variable 'nosuch'"),
    ],
    ids=[
        "record_controller",
        "controller_parameter",
        "plant_parameter",
        "feedback",
        "reference",
        "record_plant",
    ],
)
def test_unknown_names_give_fmu_load_error(built_fmus, kwargs, pattern):
    with pytest.raises(FmuLoadError, match=pattern) as exc:
        cosimulate(*built_fmus, StepReference(1.0), 0.01, **kwargs)
    assert " are: " in str(exc.value)


def test_unknown_controller_output_lists_the_outputs(built_fmus):
    with pytest.raises(FmuLoadError) as exc:
        cosimulate(*built_fmus, StepReference(1.0), 0.01, record_controller=["z_hat1"])
    listed = str(exc.value).split(" are: ", 1)[1].split(", ")
    assert {"u", "w_norm", "z_hat[1]", "y", "y_ref"} <= set(listed)


# --------------------------------------------------------------------------------------
# 5. files that are not FMUs
# --------------------------------------------------------------------------------------


def _corrupt(kind: str, where: Path, good_fmu: Path) -> Path:
    path = where / f"{kind}.fmu"
    if kind == "random":
        path.write_bytes(np.random.default_rng(1).bytes(4096))
    elif kind == "empty_zip":
        zipfile.ZipFile(path, "w").close()
    elif kind == "no_model_description":
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("resources/readme.txt", "no model description here")
    elif kind == "bad_xml":
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("modelDescription.xml", "<fmiModelDescription")
    elif kind == "model_exchange_only":
        with zipfile.ZipFile(good_fmu) as zi, zipfile.ZipFile(path, "w") as zo:
            for info in zi.infolist():
                data = zi.read(info)
                if info.filename == "modelDescription.xml":
                    text = data.decode()
                    start = text.index("<CoSimulation")
                    end = text.index("/>", start) + 2
                    me = '<ModelExchange modelIdentifier="HydraulicServo"/>'
                    data = (text[:start] + me + text[end:]).encode()
                zo.writestr(info, data)
    elif kind == "no_binaries":
        with zipfile.ZipFile(good_fmu) as zi, zipfile.ZipFile(path, "w") as zo:
            for info in zi.infolist():
                if not info.filename.startswith("binaries/"):
                    zo.writestr(info, zi.read(info))
    elif kind == "directory":
        path.mkdir()
    return path


CORRUPT = [
    ("random", "is not a valid FMU: File is not a zip file"),
    ("empty_zip", "is not a valid FMU: it has no modelDescription.xml"),
    ("no_model_description", "is not a valid FMU: it has no modelDescription.xml"),
    ("bad_xml", "is not a valid FMU"),
    # the controller must be a co-simulation FMU; a plant is taken through model exchange,
    # where this one's binary (a co-simulation one) lacks the functions
    ("model_exchange_only", "has no co-simulation interface (it offers model exchange)"),
    ("missing", "FMU not found"),
    ("directory", "FMU not found"),
]


@pytest.mark.parametrize("role", ["controller", "plant"])
@pytest.mark.parametrize(("kind", "text"), CORRUPT, ids=[c[0] for c in CORRUPT])
def test_corrupt_fmu_gives_fmu_load_error(built_fmus, tmp_path, role, kind, text):
    bad = _corrupt(kind, tmp_path, Path(built_fmus[1]))
    fmus = [bad, built_fmus[1]] if role == "controller" else [built_fmus[0], bad]
    with pytest.raises(FmuLoadError) as exc:
        cosimulate(*fmus, StepReference(1.0), 0.01)
    if kind == "model_exchange_only" and role == "plant":
        assert "cannot instantiate the FMU" in str(exc.value)
        assert "undefined symbol: fmi2CompletedIntegratorStep" in str(exc.value)
        return
    assert text in str(exc.value) and str(bad) in str(exc.value)


def test_fmu_without_binaries_gives_fmu_load_error(built_fmus, tmp_path):
    bad = _corrupt("no_binaries", tmp_path, Path(built_fmus[1]))
    with pytest.raises(FmuLoadError, match="shared library"):
        cosimulate(built_fmus[0], bad, StepReference(1.0), 0.01)


def test_pythonfmu_fmu_without_resources_does_not_kill_the_host(built_fmus, tmp_path):
    bad = tmp_path / "no_resources.fmu"
    with zipfile.ZipFile(built_fmus[1]) as zi, zipfile.ZipFile(bad, "w") as zo:
        for info in zi.infolist():
            if not info.filename.startswith("resources/"):
                zo.writestr(info, zi.read(info))
    code = (
        "import sys\n"
        "from mtn_fmu import StepReference\n"
        "from mtn_fmu.cosim import FmuLoadError, cosimulate\n"
        "try:\n"
        f"    cosimulate({str(built_fmus[0])!r}, {str(bad)!r}, StepReference(1.0), 0.01)\n"
        "except FmuLoadError as exc:\n"
        "    print('FmuLoadError', exc)\n"
        "    sys.exit(0)\n"
        "sys.exit(5)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, (run.returncode, run.stderr[-500:])
    assert "FmuLoadError" in run.stdout


def test_after_load_errors_the_host_still_runs(built_fmus, tmp_path):
    for kind, _ in CORRUPT:
        with pytest.raises(FmuLoadError):
            cosimulate(
                _corrupt(kind, tmp_path, Path(built_fmus[1])),
                built_fmus[1],
                StepReference(1.0),
                0.01,
            )
    _normal_run_works(built_fmus)


# --------------------------------------------------------------------------------------
# 6. logging categories
# --------------------------------------------------------------------------------------


def _bad_y_step(d: Driven) -> None:
    d.initialize()
    d.set(y=math.nan, y_ref=1.0)
    with pytest.raises(FMICallException) as exc:
        d.step(0.0)
    assert exc.value.status == DISCARD  # filtering the log never changes the status


INIT = (0, "logEvents", "MTNController initialised")
REFUSED = (DISCARD, "logStatusDiscard", "step at t=0.0 refused: non-finite input: nan, 1.0")


@pytest.mark.parametrize(
    ("categories", "expected"),
    [
        (None, [INIT, REFUSED]),  # loggingOn=True at instantiation, no filter
        ([], [INIT, REFUSED]),  # an empty list: every category
        (["logEvents"], [INIT]),
        (["logStatusDiscard"], [REFUSED]),
        (["logStatusError"], []),
        (["logEvents", "logStatusDiscard"], [INIT, REFUSED]),
        (["noSuchCategory"], []),
    ],
    ids=["default", "all", "events", "discard", "error", "events+discard", "unknown"],
)
def test_debug_logging_categories_filter_the_messages(controller, categories, expected):
    d = controller()
    if categories is not None:
        d.slave.setDebugLogging(True, categories)
    _bad_y_step(d)
    assert d.records == expected


def test_debug_logging_off_and_on_again(controller):
    d = controller()
    d.slave.setDebugLogging(False, [])
    _bad_y_step(d)
    assert d.records == []
    d.slave.setDebugLogging(True, ["logStatusDiscard"])
    d.set(y=math.inf, y_ref=1.0)
    with pytest.raises(FMICallException):
        d.step(0.0)
    assert d.records == [
        (DISCARD, "logStatusDiscard", "step at t=0.0 refused: non-finite input: inf, 1.0")
    ]


def test_logging_switched_on_after_instantiation_without_logging(controller):
    d = controller(logging_on=False)
    d.slave.setDebugLogging(True, ["logStatusDiscard"])
    _bad_y_step(d)
    assert d.records == [REFUSED]


def test_error_category_carries_the_parameter_error(controller):
    d = controller()
    d.slave.setDebugLogging(True, ["logStatusError"])
    d.initialize(**{"control.Lambda[1]": -1.0})
    d.set(y=0.0, y_ref=1.0)
    with pytest.raises(FMICallException) as exc:
        d.step(0.0)
    assert exc.value.status == DISCARD
    assert len(d.records) == 1  # the discard of the step is filtered out
    status, category, message = d.records[0]
    assert (status, category) == (ERROR, "logStatusError")
    assert "control.Lambda must be Hurwitz" in message


def test_log_categories_in_the_model_description(built_fmus):
    md = read_model_description(str(built_fmus[0]))
    names = {c.name for c in md.logCategories}
    assert names == {
        "logEvents",
        "logStatusWarning",
        "logStatusDiscard",
        "logStatusError",
        "logStatusFatal",
    }


# --------------------------------------------------------------------------------------
# 7. the plant FMU
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf], ids=["nan", "inf"])
def test_plant_non_finite_u_is_discarded_and_the_state_is_untouched(plant, bad):
    d = plant()
    d.initialize()
    d.set(u=1e-3)
    d.step(0.0)
    before = d.get(PLANT_OUT)
    assert before[0] == before[1] > 0.0 and before[3] > 0.0

    d.set(u=bad)
    with pytest.raises(FMICallException) as exc:
        d.step(H)
    _assert_discarded(exc, d, "step at t=0.0001 refused", f"non-finite input u = {bad!r}")
    assert d.get(PLANT_OUT) == before

    d.set(u=1e-3)
    d.step(H)
    fresh = plant()
    fresh.initialize()
    for k in range(2):
        fresh.set(u=1e-3)
        fresh.step(k * H)
    assert d.get(PLANT_OUT) == fresh.get(PLANT_OUT) != before


@pytest.mark.parametrize(
    ("parameters", "text"),
    [
        ({"m": -1.0}, "m must be finite and > 0, got -1.0"),
        ({"m": math.nan}, "m must be finite and > 0, got nan"),
        ({"x0[2]": math.nan}, "hydraulic state must be 3 finite numbers"),
    ],
    ids=["m<0", "m=nan", "x0=nan"],
)
def test_plant_bad_parameter_logged_then_steps_discarded(plant, parameters, text):
    d = plant()
    d.initialize(**parameters)
    assert len(d.records) == 1
    status, category, message = d.records[0]
    assert (status, category) == (ERROR, "logStatusError")
    assert message.startswith(f"invalid parameters: {text}")
    d.set(u=1e-3)
    with pytest.raises(FMICallException) as exc:
        d.step(0.0)
    _assert_discarded(exc, d, "step refused: invalid parameters", text)


def test_plant_outputs_readable_after_a_bad_parameter(plant):
    d = plant()
    d.initialize(m=-1.0)
    assert d.records[0][0] == ERROR
    try:
        values = d.get(PLANT_OUT)
    except FMICallException as exc:  # an FMI status would do as well
        assert exc.status in (DISCARD, ERROR)
    else:
        assert all(math.isfinite(v) for v in values)


def test_plant_bad_parameter_through_cosimulate(built_fmus):
    with pytest.raises(CosimulationError) as exc:
        cosimulate(
            *built_fmus,
            StepReference(1.0),
            0.01,
            plant_parameters={"m": -1.0},
            debug_logging=True,
        )
    assert "[ERROR] plant: invalid parameters: m must be finite and > 0, got -1.0" in exc.value.log
    assert "status 2 (discard)" in str(exc.value) and "m must be finite" in str(exc.value)


def test_setting_an_output_is_logged_and_ignored(plant):
    """Not a status (PythonFMU's setters cannot return one without raising, i.e. fatal)."""
    d = plant()
    d.initialize()
    d.set(y=5.0)
    assert d.records[-1] == (
        ERROR,
        "logStatusError",
        f"y (valueReference {d.vr['y']}) cannot be set as Real; ignored",
    )
    assert d.get(["y"]) == [0.0]
    d.set(u=1e-3)
    d.step(0.0)
    assert d.get(["y"])[0] > 0.0
