"""What a tool that imports the FMUs relies on (issue 22): the declared output dependencies
(no false direct feedthrough), the communication step against the controller's sample time,
and the commands of the guides."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from agreement import assert_agrees
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from mtn_fmu.build import build_all
from mtn_fmu.parameters import iter_parameters

H = 1e-4  # the default sample_time


def _all_fmus(built_fmus, native_fmus) -> dict[str, Path]:
    out = {Path(p).name: Path(p) for p in built_fmus}
    out.update({path.name: path for path in native_fmus.values()})
    return out


# -- 1. dependencies ---------------------------------------------------------------------------


def test_every_output_declares_no_direct_feedthrough(built_fmus, native_fmus):
    fmus = _all_fmus(built_fmus, native_fmus)
    assert len(fmus) == 6  # the Python controller and plant, native FMI 2.0 and 3.0 of each
    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert outputs, name
        assert len(md.outputs) == len(outputs), name
        for unknown in md.outputs:
            # declared and empty (None would mean "depends on every input")
            assert unknown.dependencies == [], f"{name}: {unknown.variable.name}"


def test_the_xml_writes_an_empty_dependencies_attribute(built_fmus, native_fmus):
    import zipfile
    from xml.etree.ElementTree import fromstring

    for name, path in _all_fmus(built_fmus, native_fmus).items():
        root = fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
        structure = root.find("ModelStructure")
        fmi2 = root.get("fmiVersion") == "2.0"
        outputs = structure.findall("Outputs/Unknown" if fmi2 else "Output")
        assert outputs, name
        assert all(node.get("dependencies") == "" for node in outputs), name


def test_a_declared_dependency_is_written_by_index():
    from controller_fmu.export import FmuSpec, FmuVariable, model_description_xml

    spec = FmuSpec(
        "Gain",
        "a feedthrough",
        (
            FmuVariable("a", "Real", "input", "continuous", 0.0, "in"),
            FmuVariable("b", "Real", "output", "continuous", None, "out", dependencies=("a",)),
            FmuVariable("c", "Real", "output", "continuous", None, "undeclared"),
        ),
        "none",
    )
    xml = model_description_xml(spec, "{0}", "test")
    assert '<Unknown index="2" dependencies="1"/>' in xml
    assert '<Unknown index="3"/>' in xml
    with pytest.raises(ValueError, match="only an output"):
        FmuVariable("p", "Real", "parameter", "fixed", 1.0, "p", dependencies=())


def _controller_paths(built_fmus, native_fmus) -> list[Path]:
    return [
        Path(built_fmus[0]),
        native_fmus[("MTNController", 2)],
        native_fmus[("MTNController", 3)],
    ]


def _open(path: Path, tmp_path: Path, start: float = 0.0):
    from fmpy import extract

    md = read_model_description(str(path))
    unzipped = extract(str(path), unzipdir=tmp_path / path.stem)
    cls = FMU3Slave if md.fmiVersion.startswith("3") else FMU2Slave
    fmu = cls(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="c",
    )
    fmu.instantiate()
    if cls is FMU3Slave:
        fmu.enterInitializationMode(startTime=start)
    else:
        fmu.setupExperiment(startTime=start)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    refs = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [
        v.valueReference
        for v in md.modelVariables
        if v.causality == "output" and v.type != "Boolean"
    ]
    return fmu, refs, outputs, cls is FMU3Slave


def _set(fmu, fmi3: bool, vrs, values) -> None:
    (fmu.setFloat64 if fmi3 else fmu.setReal)(vrs, values)


def _get(fmu, fmi3: bool, vrs) -> list[float]:
    return list((fmu.getFloat64 if fmi3 else fmu.getReal)(vrs))


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
def test_setting_y_without_a_step_changes_no_output(built_fmus, native_fmus, tmp_path, which):
    """Measured: the outputs after a step stay as they are when y and y_ref change (what
    ``dependencies=""`` declares); the next step takes the new y."""
    path = _controller_paths(built_fmus, native_fmus)[which]
    fmu, refs, outputs, fmi3 = _open(path, tmp_path)
    try:
        _set(fmu, fmi3, [refs["y_ref"]], [1.0])
        for k in range(3):
            fmu.doStep(k * H, H)
        before = _get(fmu, fmi3, outputs)
        assert before[0] != 0.0  # u after three samples of a unit reference
        _set(fmu, fmi3, [refs["y"], refs["y_ref"]], [0.5, -2.0])
        assert _get(fmu, fmi3, outputs) == before
        fmu.doStep(3 * H, H)
        assert _get(fmu, fmi3, [refs["u"]])[0] != before[0]
    finally:
        fmu.terminate()
        fmu.freeInstance()
    assert math.isfinite(before[0])


# -- 2. the communication step against the sample time --------------------------------------


@pytest.fixture(scope="module")
def loop_at_h(native_fmus):
    """The native loop at the controller's own step, 0.2 s of the unit step."""
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    return cosimulate(
        native_fmus[("MTNController", 2)],
        native_fmus[("HydraulicServo", 2)],
        StepReference(1.0),
        0.2,
        H,
    ).data


@pytest.mark.parametrize("divisor", [10, 3])
def test_a_plant_master_at_a_fraction_of_h_runs_the_controller_at_h(
    native_fmus, loop_at_h, divisor
):
    """A communication step h / 10 or h / 3: one sample per sample time, u held between;
    the exact-hold plant then passes the sample instants where the loop at h does (to
    rounding: its steps are composed of finer exact holds)."""
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    fine = cosimulate(
        native_fmus[("MTNController", 2)],
        native_fmus[("HydraulicServo", 2)],
        StepReference(1.0),
        0.2,
        H / divisor,
    ).data
    at_samples = fine[::divisor]
    assert len(at_samples) == len(loop_at_h)
    np.testing.assert_allclose(at_samples["u"], loop_at_h["u"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(at_samples["y"], loop_at_h["y"], rtol=1e-9, atol=1e-12)
    # u is held between the samples: each block of ``divisor`` steps from a sample instant
    # repeats the u of its first
    blocks = fine["u"][: divisor * (len(loop_at_h) - 1)].reshape(-1, divisor)
    assert np.all(blocks == blocks[:, :1])


def _agrees_with_core(which: int, got: Any, expected: Any, quantity: str, label: str) -> None:
    """The Python FMU (``which`` 0) runs the core's own code: bit for bit. A native FMU is
    another implementation: within the measured tolerance of ``tests/agreement.py``."""
    if which == 0:
        np.testing.assert_array_equal(got, expected, err_msg=label)
    else:
        assert_agrees(quantity, got, expected, label=label)


def _irregular_steps(stop: float) -> list[float]:
    """Communication steps of 0.3, 0.55, 0.15, 0.8 and 0.2 h in turn (none aligned)."""
    pattern = (0.3, 0.55, 0.15, 0.8, 0.2)
    points, k = [0.0], 0
    while points[-1] < stop - 1e-12:
        points.append(min(points[-1] + pattern[k % len(pattern)] * H, stop))
        k += 1
    return points


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
def test_an_irregular_step_samples_at_the_point_at_or_before_each_instant(
    built_fmus, native_fmus, tmp_path, which
):
    """Irregular steps, none aligned with h: the controller samples at the communication
    point t with t <= j h < t + H (one per instant, none skipped), with the inputs at t,
    and holds its outputs at the others: replayed by the core from those inputs."""
    from mtn_fmu import MTNController

    path = _controller_paths(built_fmus, native_fmus)[which]
    fmu, refs, _, fmi3 = _open(path, tmp_path)
    core = MTNController()
    points = _irregular_steps(40 * H)
    sampled, got, expected = [], [], []
    try:
        for k, (t, end) in enumerate(itertools.pairwise(points)):
            y, y_ref = 0.01 * math.sin(7.0 * k), 1.0
            _set(fmu, fmi3, [refs["y"], refs["y_ref"]], [y, y_ref])
            fmu.doStep(t, end - t)
            instant = math.ceil(t / H - 1e-9) * H
            if instant < end - 1e-12:
                sampled.append(t)
                core.step(y, y_ref)
            got.append(_get(fmu, fmi3, [refs["u"]])[0])
            expected.append(core.outputs.u)  # held between samples by both
    finally:
        fmu.terminate()
        fmu.freeInstance()
    _agrees_with_core(which, got, expected, "estimator", "u at every communication point")
    assert core.samples == len(sampled) == 40
    # each sample at the point at or just before its instant, less than a step before
    for j, t in enumerate(sampled):
        assert j * H - 0.8 * H < t <= j * H + 1e-12


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
def test_the_sample_instants_count_from_the_start_time(built_fmus, native_fmus, tmp_path, which):
    """Start time 0.123 s, steps of h / 4: a sample at 0.123 + j h, i.e. at every fourth
    communication point from the start, whatever the absolute time."""
    from mtn_fmu import MTNController

    path = _controller_paths(built_fmus, native_fmus)[which]
    start = 0.123
    fmu, refs, _, fmi3 = _open(path, tmp_path, start)
    core = MTNController()
    got, expected = [], []
    try:
        for k in range(24):
            y = 0.001 * k
            _set(fmu, fmi3, [refs["y"], refs["y_ref"]], [y, 1.0])
            fmu.doStep(start + k * H / 4, H / 4)
            if k % 4 == 0:
                core.step(y, 1.0)
            got.append(_get(fmu, fmi3, [refs["u"]])[0])
            expected.append(core.outputs.u)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    _agrees_with_core(which, got, expected, "estimator", "u at every communication point")
    assert core.samples == 6


def test_the_fmus_refuse_a_coarse_first_step_alike(built_fmus, native_fmus):
    """2 h at the first doStep, through FMPy's ``simulate_fmu``: refused (discard) by the
    Python and native FMUs with the same message, naming sample_time, the step and the
    fix; FMPy ends the run at t = 0 (the native FMI 2.0 FMU reports ``fmi2Terminated``
    after a discarded step, so FMPy does not retry it forever)."""
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    from controller_fmu.variables import coarse_step_message

    expected = "step at t=0.0 refused: " + coarse_step_message(2 * H, H)
    assert "sample_time = 0.0001 s" in expected and "step 0.0002 s" in expected
    assert "mtn-fmu tune --sample-time 0.0002" in expected
    assert "mtn-fmu build --parameters" in expected
    for path in _controller_paths(built_fmus, native_fmus):
        logged: list[bytes] = []
        try:
            result = simulate_fmu(
                str(path),
                stop_time=0.01,
                output_interval=2 * H,
                debug_logging=True,
                logger=lambda *args, logged=logged: logged.append(args[-1]),
            )
        except FMICallException as exc:  # FMI 3.0: FMPy raises at the discard
            assert exc.status == 2
        else:
            assert result["time"][-1] == 0.0
        finally:
            _restore_fmpy_logger_proxy()
        assert expected.encode() in logged, path.name


#: FMPy's logger proxy (``fmpy.logging``, a C library that formats the FMI 2.0 variadic
#: messages) keeps the last Python logger it was given in one global: ``simulate_fmu(...,
#: logger=f)`` leaves it pointing to ``f``'s ctypes wrapper, which is freed when the call
#: returns, so the next FMU logging through FMPy's default callbacks in this process jumps
#: to freed memory (a segfault in a later test, found here). Giving the proxy a logger
#: that lives as long as the process puts FMPy's default back.
_KEPT_CALLBACKS: list[Any] = []


def _restore_fmpy_logger_proxy() -> None:
    from ctypes import byref

    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(printLogMessage)
    _KEPT_CALLBACKS.append(callbacks)
    addLoggerProxy(byref(callbacks))


@pytest.mark.parametrize(
    ("step", "outcome"),
    [
        (H / 10, "RMSE 0.0854"),
        (H / 3, "RMSE 0.0855"),
        (H, "RMSE 0.0857"),
        (2 * H, "refused"),
        (5 * H, "refused"),
    ],
    ids=["h/10", "h/3", "h", "2h", "5h"],
)
def test_cosim_tracks_or_refuses_before_t0(native_fmus, tmp_path, step, outcome):
    """``mtn-fmu cosim --step-size``: h / 10, h / 3 and h track (the guide's figures, 1 s
    of the unit step), 2 h and 5 h are refused at set-up, before t = 0: no result file."""
    import subprocess
    import sys

    csv = tmp_path / "r.csv"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "mtn_fmu.cli",
            "cosim",
            "--controller",
            str(native_fmus[("MTNController", 2)]),
            "--plant",
            str(native_fmus[("HydraulicServo", 2)]),
            "--stop-time",
            "1",
            "--step-size",
            repr(step),
            "--csv",
            str(csv),
            "--plot",
            "",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if outcome == "refused":
        assert run.returncode == 2, run.stdout + run.stderr
        assert "is longer than sample_time = 0.0001 s" in run.stderr
        assert f"mtn-fmu tune --sample-time {step!r}" in run.stderr
        assert "co-simulation stopped" not in run.stderr  # refused before any step
        assert not csv.exists()
    else:
        assert run.returncode == 0, run.stderr
        assert outcome in run.stdout


# -- 4. the guide's figures ---------------------------------------------------------------------


def test_the_guides_count_the_parameters_of_the_model_description(built_fmus):
    """Every count of tunable and fixed parameters in the guides is the model
    description's (issue 22: the guide said 32 tunable where there are 38)."""
    import re

    md = read_model_description(str(built_fmus[0]))
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    tunable = sum(v.variability == "tunable" for v in params)
    root = Path(__file__).resolve().parent.parent
    for name in ("docs/toolchains.md", "docs/fmus.md"):
        text = " ".join((root / name).read_text().split())
        counts = re.findall(r"(\d+) (?:are `tunable`|tunable parameters)", text)
        assert counts and {int(c) for c in counts} == {tunable}, (name, counts)
        fixed = re.findall(r"(\d+) (?:are `fixed`|fixed ones)", text)
        assert {int(c) for c in fixed} <= {len(params) - tunable}, (name, fixed)
        assert f"{len(params)} for `n = 3`" in text
    enumerations = [v for v in params if v.type == "Enumeration"]
    words = {5: "five", 7: "Seven"}
    tunable_enumerations = sum(v.variability == "tunable" for v in enumerations)
    text = _guide("docs/toolchains.md")
    assert (
        f"{words[len(enumerations)]} parameters are FMI enumerations "
        f"({words[tunable_enumerations]} tunable" in text
    )
    for v in enumerations:  # each with its items as the model description numbers them
        items = ", ".join(f"{item.value} `{item.name}`" for item in v.declaredType.items)
        assert f"`{v.name}` {items}" in text.replace(";", ",")


# -- 3. SSP --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ssp_run(native_fmus, tmp_path_factory):
    """``mtn-fmu cosim --ssp`` run with no ``--controller``/``--plant`` in a folder whose
    ``dist/`` holds the Python and the native FMUs: ``(ssp file, stdout)``."""
    import contextlib
    import io
    import os
    import shutil

    from mtn_fmu.cli import main

    folder = tmp_path_factory.mktemp("ssp")
    dist = folder / "dist"
    build_all(dist)
    for key in (("MTNController", 2), ("HydraulicServo", 2)):
        shutil.copy(native_fmus[key], dist)
    out = io.StringIO()
    here = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(out):
            code = main(
                ["cosim", "--stop-time", "0.05", "--csv", "", "--plot", "", "--ssp", "loop.ssp"]
            )
    finally:
        os.chdir(here)
    assert code == 0
    return folder / "loop.ssp", out.getvalue()


@pytest.fixture(scope="module")
def delayed_cosim(native_fmus):
    """``cosimulate`` of the native FMUs with the one sample of delay a Jacobi master adds."""
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    return cosimulate(
        native_fmus[("MTNController", 2)],
        native_fmus[("HydraulicServo", 2)],
        StepReference(1.0),
        0.05,
        H,
        measurement_delay=1,
        record_controller=("u",),
    ).data


def test_cosim_ssp_packs_the_native_fmus_that_ran_with_the_step_size(ssp_run):
    import zipfile

    ssp, stdout = ssp_run
    names = sorted(zipfile.ZipFile(ssp).namelist())
    assert names == [
        "SystemStructure.ssd",
        "resources/HydraulicServo-native-fmi2.fmu",
        "resources/MTNController-native-fmi2.fmu",
    ]
    xml = zipfile.ZipFile(ssp).read("SystemStructure.ssd").decode()
    assert '<osp:FixedStepAlgorithm baseStepSize="0.0001"/>' in xml
    assert "startElement" in xml and 'stopTime="0.05"' in xml
    assert stdout.startswith("RMSE ")


def test_the_ssp_runs_in_fmpy_with_cosimulates_figures_one_sample_late(ssp_run, delayed_cosim):
    from fmpy.ssp.simulation import simulate_ssp

    from mtn_fmu.cosim.ssp import fmpy_parameter_set

    ssp, _ = ssp_run
    result = simulate_ssp(
        str(ssp), stop_time=0.05, step_size=H, parameter_set=fmpy_parameter_set(ssp)
    )
    # FMPy records after each step at the step's start time: row k is cosimulate's row k
    # with the delay (measured: the same to the last bit); its time, accumulated by
    # ``t += h``, may end one step short of the stop time
    n = len(result)
    assert n >= len(delayed_cosim) - 1
    np.testing.assert_allclose(result["plant.y"], delayed_cosim["y"][:n], rtol=0, atol=1e-12)


def test_the_ssp_runs_in_libcosims_ssp_loader_one_sample_late(ssp_run, delayed_cosim):
    """libcosim's own SSP loader (the step from the file): row k + 1 is cosimulate's row
    k with the delay (libcosim observes at the end of a step)."""
    from mtn_fmu.cosim.libcosim import simulate_ssp_libcosim

    ssp, _ = ssp_run
    result = simulate_ssp_libcosim(ssp, 0.05)
    assert len(result) == len(delayed_cosim)
    np.testing.assert_allclose(result["plant.y"][1:], delayed_cosim["y"][:-1], atol=1e-12)
    # and the delay is real: without it the loop differs by far more
    assert np.abs(result["plant.y"] - delayed_cosim["y"]).max() > 1e-3


def test_an_ssp_binds_an_enumeration_by_its_integer(native_fmus, tmp_path):
    """``write_ssp(..., controller_parameters={"differentiator.kind": "levant"})``: an
    ``ssv:Integer`` 2 binding, which FMPy's SSP master applies (its run is the delayed
    ``cosimulate`` with Levant's differentiator, to the last bits), and which libcosim's
    loader would ignore (measured: its run was the default's): it refuses the file."""
    from fmpy.ssp.simulation import simulate_ssp

    from controller_fmu.export import ssp_parameter_values
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate
    from mtn_fmu.cosim.libcosim import simulate_ssp_libcosim
    from mtn_fmu.cosim.ssp import fmpy_parameter_set, write_ssp

    controller, plant = native_fmus[("MTNController", 2)], native_fmus[("HydraulicServo", 2)]
    levant = {"differentiator.kind": "levant"}
    ssp = write_ssp(
        tmp_path / "levant.ssp",
        controller,
        plant,
        controller_parameters=levant,
        stop_time=0.01,
        step_size=H,
        reference_value=1.0,
    )
    assert ssp_parameter_values(ssp)["controller"]["differentiator.kind"] == 2
    result = simulate_ssp(
        str(ssp), stop_time=0.01, step_size=H, parameter_set=fmpy_parameter_set(ssp)
    )
    delayed = cosimulate(
        controller,
        plant,
        StepReference(1.0),
        0.01,
        H,
        controller_parameters=levant,
        measurement_delay=1,
    ).data
    default = cosimulate(controller, plant, StepReference(1.0), 0.01, H, measurement_delay=1).data
    n = len(result)
    np.testing.assert_allclose(result["plant.y"], delayed["y"][:n], rtol=0, atol=1e-12)
    assert np.abs(result["plant.y"] - default["y"][:n]).max() > 1e-6  # the binding counts
    with pytest.raises(ValueError, match=r"differentiator\.kind is an FMI enumeration, which"):
        simulate_ssp_libcosim(ssp, 0.01)


def test_libcosims_loader_refuses_an_open_system_with_a_clear_error(native_fmus, tmp_path):
    """A time-varying reference keeps the system input ``y_ref`` (for FMPy's ``input``),
    which libcosim's loader cannot take: a load error, not a crash."""
    from mtn_fmu.cosim import FmuLoadError
    from mtn_fmu.cosim.libcosim import simulate_ssp_libcosim
    from mtn_fmu.cosim.ssp import write_ssp

    ssp = write_ssp(
        tmp_path / "open.ssp",
        native_fmus[("MTNController", 2)],
        native_fmus[("HydraulicServo", 2)],
        stop_time=0.01,
        step_size=H,
    )
    with pytest.raises(FmuLoadError, match=r"libcosim cannot load open\.ssp"):
        simulate_ssp_libcosim(ssp, 0.01)


# -- 5. the guides' quick commands, run ---------------------------------------------------------

ROOT = Path(__file__).resolve().parent.parent


def _guide(name: str) -> str:
    return " ".join((ROOT / name).read_text().split())


def _run(command: list[str], cwd: Path):
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    exe = {"mtn-fmu": [sys.executable, "-m", "mtn_fmu.cli"], "python": [sys.executable]}
    return subprocess.run(
        [*exe[command[0]], *command[1:]],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.parametrize(
    ("guide", "command", "made"),
    [
        (
            "controller_fmu/native/README.md",
            "python -m mtn_fmu.build --output-dir dist",
            [
                "MTNController-native-fmi2.fmu",
                "MTNController-native-fmi3.fmu",
                "HydraulicServo-native-fmi2.fmu",
                "HydraulicServo-native-fmi3.fmu",
            ],
        ),
        (
            "controller_fmu/native/README.md",
            "python -m mtn_fmu.build -n 2 -t 4 --fmi-version 3",
            ["MTNController-native-fmi3.fmu", "HydraulicServo-native-fmi3.fmu"],
        ),
    ],
    ids=["native-build", "native-build-other-structure"],
)
@pytest.mark.slow  # two full native builds (linux64 and win64), about 35 s
def test_the_native_guides_build_commands_run(tmp_path, guide, command, made):
    """As the guide shows them (the text is checked to be there), in an empty folder; the
    FMUs they make pass ``fmpy validate`` with their dependencies declared."""
    assert command in _guide(guide)
    run = _run(command.split(), tmp_path)
    assert run.returncode == 0, run.stderr
    # which platforms it built, on stderr (win64 too where MinGW-w64 is installed)
    assert run.stderr.startswith("native binaries for linux64"), run.stderr
    for name in made:  # into dist/, the default folder too
        path = tmp_path / "dist" / name
        assert f"dist/{name}" in run.stdout
        assert validate_fmu(str(path)) == [], name


def test_mtn_fmu_docs_writes_the_committed_variable_tables(tmp_path):
    """``mtn-fmu docs`` (native README): the committed ``docs/fmu-variables.md`` is its
    output, byte for byte."""
    assert "`mtn-fmu docs`" in (ROOT / "controller_fmu/native/README.md").read_text()
    out = tmp_path / "vars.md"
    run = _run(["mtn-fmu", "docs", "--output", str(out)], tmp_path)
    assert run.returncode == 0, run.stderr
    assert out.read_bytes() == (ROOT / "docs/fmu-variables.md").read_bytes()


def test_fmpy_validate_of_the_guide_passes_on_every_fmu(built_fmus, native_fmus):
    """``fmpy validate`` (docs/toolchains.md), the command line FMPy installs."""
    import shutil
    import subprocess

    assert "`fmpy validate`" in _guide("docs/toolchains.md")
    fmpy = shutil.which("fmpy")
    if fmpy is None:
        pytest.skip("FMPy's command line is not on PATH")
    for path in _all_fmus(built_fmus, native_fmus).values():
        run = subprocess.run([fmpy, "validate", str(path)], capture_output=True, text=True)
        assert run.returncode == 0 and "No problems found." in run.stdout, path.name


def test_the_python_fmus_binaries_need_what_the_guide_says(built_fmus, tmp_path):
    """docs/toolchains.md: the Linux library leaves its ``Py*`` symbols to the host (the
    count the guide gives), the win64 DLL imports the Visual C++ runtime and the UCRT DLLs
    the guide names."""
    import re
    import shutil
    import subprocess
    import zipfile

    text = _guide("docs/toolchains.md")
    with zipfile.ZipFile(built_fmus[0]) as z:
        z.extractall(tmp_path)
    nm = shutil.which("nm")
    if nm is not None:
        out = subprocess.run(
            [nm, "-D", "--undefined-only", str(tmp_path / "binaries/linux64/MTNController.so")],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        count = sum(1 for line in out.splitlines() if line.split()[-1].startswith("Py"))
        (stated,) = re.findall(r"leaves its (\d+) `Py\*` symbols unresolved", text)
        assert count == int(stated) > 0
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        pytest.skip("x86_64-w64-mingw32-objdump is not installed")
    out = subprocess.run(
        [objdump, "-p", str(tmp_path / "binaries/win64/MTNController.dll")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    dlls = re.findall(r"DLL Name: (\S+)", out)
    for name in ("python3.dll", "MSVCP140.dll", "VCRUNTIME140.dll", "VCRUNTIME140_1.dll"):
        assert name in dlls and f"`{name}`" in text
    ucrt = [d for d in dlls if d.startswith("api-ms-win-crt-")]
    words = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight")
    assert f"{words[len(ucrt)]} `api-ms-win-crt-*.dll`" in text


def test_the_scenarios_guides_regress_command_runs(tmp_path):
    """``mtn-fmu regress scenarios/ci`` (scenarios/README.md), as written, from the
    repository root: every CI scenario passes, the reports are written."""
    assert "mtn-fmu regress scenarios/ci" in (ROOT / "scenarios/README.md").read_text()
    report = tmp_path / "regress"
    command = ["mtn-fmu", "regress", "scenarios/ci", "--report-dir", str(report)]
    run = _run([*command, "--build-dir", str(tmp_path / "build")], ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "4 passed, 0 failed, 0 errors" in run.stdout
    assert (report / "summary.md").is_file() and (report / "junit.xml").is_file()


def test_the_finite_stand_in_for_the_unbounded_limits_changes_nothing():
    """docs/toolchains.md: a wrapper that cannot take ``INF`` may set ``1e300`` /
    ``-1e300`` for ``control.u_min``, ``control.u_max`` and ``estimator.inv_b_max``:
    measured, the unit step is bit for bit the same."""
    from mtn_fmu import MTNController, MTNParameters, StepReference, simulate_closed_loop
    from plant_models import HydraulicServo

    assert "`1e300` / `-1e300`" in _guide("docs/toolchains.md")
    finite = MTNParameters().replace(
        {"control.u_min": -1e300, "control.u_max": 1e300, "estimator.inv_b_max": 1e300}
    )
    runs = [
        simulate_closed_loop(MTNController(params=p), HydraulicServo(), StepReference(1.0), 1.0)
        for p in (MTNParameters(), finite)
    ]
    for name in runs[0].data.dtype.names:
        assert np.array_equal(runs[0].data[name], runs[1].data[name]), name


# -- 6. the choice parameters as FMI enumerations ------------------------------------------------


def _core_choices() -> dict[str, tuple[str, ...]]:
    """Every choice parameter of the core and the tuple its validation uses."""
    from mtn_fmu import parameters as core

    return {
        "differentiator.kind": core.DIFFERENTIATORS,
        "differentiator.input": core.DIFFERENTIATOR_INPUTS,
        "reference.mode": core.REFERENCE_MODES,
        "reference.start": core.REFERENCE_STARTS,
        "filter.start": core.FILTER_STARTS,
        "filter.zdot_source": core.ZDOT_SOURCES,
        "estimator.law": core.ESTIMATOR_LAWS,
    }


def test_the_core_validates_each_choice_against_its_tuple():
    """The tuples the enumerations are generated from are the ones the core enforces: each
    item is accepted, another word refused naming the tuple."""
    from mtn_fmu import MTNParameters

    for name, items in _core_choices().items():
        for item in items:
            changes = {name: item}
            if (name, item) == ("estimator.law", "gradient"):
                changes["estimator.gain"] = 0.01
            assert MTNParameters().replace(changes)
        with pytest.raises(ValueError, match=re.escape(f"{name} must be one of {items}")):
            MTNParameters().replace({name: "none-of-them"})


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
def test_the_choice_parameters_are_enumerations_with_the_cores_items(
    built_fmus, native_fmus, which
):
    import zipfile

    from mtn_fmu import MTNParameters

    path = _controller_paths(built_fmus, native_fmus)[which]
    md = read_model_description(str(path))
    variables = {v.name: v for v in md.modelVariables}
    defaults = dict((name, value) for name, value, _ in iter_parameters(MTNParameters()))
    assert not [v.name for v in md.modelVariables if v.type == "String"]  # none left
    xml = zipfile.ZipFile(path).read("modelDescription.xml").decode()
    for name, items in _core_choices().items():
        v = variables[name]
        assert v.type == "Enumeration" and v.causality == "parameter", name
        declared = [(item.name, int(item.value)) for item in v.declaredType.items]
        assert declared == [(item, i) for i, item in enumerate(items, start=1)], name
        assert int(v.start) == items.index(defaults[name]) + 1, name
        type_name = v.declaredType.name
        tag = "EnumerationType" if md.fmiVersion == "3.0" else "SimpleType"
        assert f'<{tag} name="{type_name}">' in xml
        assert f'<Enumeration declaredType="{type_name}"' in xml or (
            md.fmiVersion == "3.0" and f'declaredType="{type_name}"' in xml
        )


def _open_with(path: Path, tmp_path: Path, integers: dict[str, int], log: list[str]):
    """An initialised instance with ``integers`` set (as FMI integers) before
    initialisation; its messages go to ``log``."""
    from fmi_callbacks import recording_callbacks
    from fmpy import extract

    md = read_model_description(str(path))
    unzipped = tmp_path / path.stem  # once per test and FMU
    if not unzipped.is_dir():
        extract(str(path), unzipdir=unzipped)
    fmi3 = md.fmiVersion.startswith("3")
    fmu = (FMU3Slave if fmi3 else FMU2Slave)(
        guid=md.guid,
        unzipDirectory=str(unzipped),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="c",
    )
    if fmi3:

        def on_message(env, status, category, message):
            log.append(f"{status} {message.decode()}")

        fmu.instantiate(loggingOn=True, logMessage=on_message)
        fmu.enterInitializationMode(startTime=0.0)
    else:
        records: list = []
        fmu._records = records  # the log, read below
        fmu._callbacks = recording_callbacks(records)
        fmu.instantiate(callbacks=fmu._callbacks, loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    refs = {v.name: v.valueReference for v in md.modelVariables}
    for name, value in integers.items():
        (fmu.setInt64 if fmi3 else fmu.setInteger)([refs[name]], [value])
    fmu.exitInitializationMode()
    return fmu, refs, fmi3


def _fmu_log(fmu, log: list[str]) -> list[str]:
    return [*log, *(f"{s} {m}" for s, _, m in getattr(fmu, "_records", []))]


#: the measurement the open-loop runs below feed (a plant creeping up towards the step)
_Y = tuple(0.02 * k * k * H / 1e-4 for k in range(12))


def _core_run(changes: dict[str, str]) -> list[list[float]]:
    from mtn_fmu import MTNController, MTNParameters

    ctrl = MTNController(params=MTNParameters().replace(changes))
    external = ctrl.params.reference.mode == "external"
    out = []
    for y in _Y:
        ctrl.step(y, 1.0, (0.0, 0.0, 0.0) if external else None)
        o = ctrl.outputs
        out.append([o.u, *o.z_hat, *o.x_d, o.nu])
    return out


def _fmu_run(fmu, refs, fmi3) -> list[list[float]]:
    names = ["u", *(f"z_hat[{i}]" for i in range(1, 5)), *(f"x_d[{i}]" for i in range(1, 5))]
    names.append("nu")
    out = []
    for k, y in enumerate(_Y):
        _set(fmu, fmi3, [refs["y"], refs["y_ref"]], [y, 1.0])
        fmu.doStep(k * H, H)
        out.append(_get(fmu, fmi3, [refs[n] for n in names]))
    return out


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
def test_each_item_set_by_integer_runs_as_the_core_with_that_choice(
    built_fmus, native_fmus, tmp_path, which
):
    """Every item of every enumeration, set as its integer, gives the outputs of the core
    controller configured with the item's name (12 samples of an open-loop ramp), and the
    two items of each enumeration give different outputs (the integer is not ignored)."""
    path = _controller_paths(built_fmus, native_fmus)[which]
    for name, items in _core_choices().items():
        runs = []
        for number, item in enumerate(items, start=1):
            changes = {name: item}
            integers = {name: number}
            if (name, item) == ("estimator.law", "gradient"):
                changes["estimator.gain"] = 0.01  # the gradient law's bound at this gain
            log: list[str] = []
            fmu, refs, fmi3 = _open_with(path, tmp_path, integers, log)
            try:
                if "estimator.gain" in changes:
                    _set(fmu, fmi3, [refs["estimator.gain"]], [0.01])
                got = _fmu_run(fmu, refs, fmi3)
            finally:
                fmu.terminate()
                fmu.freeInstance()
            expected = _core_run(changes)
            got_a, expected_a = np.asarray(got), np.asarray(expected)
            # u (column 0) is the estimator's; the others, z_hat, x_d and nu, the observer's
            for j in range(got_a.shape[1]):
                quantity = "estimator" if j == 0 else "observer"
                _agrees_with_core(which, got_a[:, j], expected_a[:, j], quantity, f"{name}[{j}]")
            runs.append(expected)
        assert runs[0] != runs[1], f"{name}: its items give the same outputs"


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
@pytest.mark.parametrize("value", [0, 3, -1])
def test_an_out_of_range_integer_is_refused_naming_the_items(
    built_fmus, native_fmus, tmp_path, which, value
):
    """Native: the set call returns error with the items in the log, the value is not
    taken, the instance runs on; Python (a setter cannot return a status): the value is
    refused at initialisation, logged with the items, every step discarded."""
    from fmpy.fmi1 import FMICallException

    path = _controller_paths(built_fmus, native_fmus)[which]
    log: list[str] = []
    items = "1 ('linear'), 2 ('levant')"
    if which == 0:
        fmu, refs, fmi3 = _open_with(path, tmp_path, {"differentiator.kind": value}, log)
        try:
            with pytest.raises(FMICallException) as exc:
                fmu.doStep(0.0, H)
            assert exc.value.status == 2  # discard
        finally:
            fmu.freeInstance()
        text = "\n".join(_fmu_log(fmu, log))
        assert f"differentiator.kind is an enumeration: {value} is not one of its items" in text
        assert "'linear' (1), 'levant' (2)" in text
        return
    with pytest.raises(FMICallException) as exc:
        _open_with(path, tmp_path, {"differentiator.kind": value}, log)
    assert exc.value.status == 3  # error, from the set call
    # the same instance is gone with the exception; a fresh one reports and runs on
    fmu, refs, fmi3 = _open_with(path, tmp_path, {}, log)
    try:
        setter = fmu.setInt64 if fmi3 else fmu.setInteger
        with pytest.raises(FMICallException) as exc:
            setter([refs["differentiator.kind"]], [value])
        assert exc.value.status == 3
        getter = fmu.getInt64 if fmi3 else fmu.getInteger
        assert list(getter([refs["differentiator.kind"]])) == [1]  # not taken
        setter([refs["differentiator.kind"]], [2])  # a valid item is (a retune)
        fmu.doStep(0.0, H)
        assert list(getter([refs["differentiator.kind"]])) == [2]
    finally:
        fmu.terminate()
        fmu.freeInstance()
    text = "\n".join(_fmu_log(fmu, log))
    function = "fmi3SetInt64" if fmi3 else "fmi2SetInteger"
    assert (
        f"{function}: differentiator.kind (valueReference {refs['differentiator.kind']}) is an "
        f"enumeration: {value} is not one of its items {items}; ignored"
    ) in text


def test_names_map_to_the_integers_and_an_unknown_name_is_refused(built_fmus, native_fmus):
    """The hosts' one mapping (controller_fmu.export.fmi_parameter_values) and what
    ``cosimulate`` makes of names: a run with ``"levant"`` is the run with ``2``."""
    from controller_fmu.export import fmi_parameter_values
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    for path in _controller_paths(built_fmus, native_fmus):
        md = read_model_description(str(path))
        mapped = fmi_parameter_values(
            md, {"differentiator.kind": "levant", "estimator.law": 1, "control.k": 2.0}
        )
        assert mapped == {"differentiator.kind": 2, "estimator.law": 1, "control.k": 2.0}
        with pytest.raises(
            ValueError,
            match=re.escape(
                "differentiator.kind is an enumeration: 'Levant' is not one of its items "
                "'linear' (1), 'levant' (2)"
            ),
        ):
            fmi_parameter_values(md, {"differentiator.kind": "Levant"})
    plant = native_fmus[("HydraulicServo", 2)]
    controller = native_fmus[("MTNController", 2)]
    runs = [
        cosimulate(
            controller,
            plant,
            StepReference(1.0),
            0.005,
            H,
            controller_parameters={"differentiator.kind": kind},
        ).data["u"]
        for kind in ("levant", 2, "linear")
    ]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    with pytest.raises(ValueError, match="'linear' \\(1\\), 'levant' \\(2\\)"):
        cosimulate(
            controller,
            plant,
            StepReference(1.0),
            0.005,
            H,
            controller_parameters={"differentiator.kind": "newton"},
        )


def test_fmpy_simulate_fmu_takes_an_enumerations_integer(built_fmus, native_fmus):
    """``fmpy.simulate_fmu(..., start_values={"differentiator.kind": 2})`` on every
    controller FMU: the Levant differentiator's run, the same on all three."""
    from fmpy import simulate_fmu

    firsts = []
    for path in _controller_paths(built_fmus, native_fmus):
        runs = [
            simulate_fmu(
                str(path),
                stop_time=1e-3,
                output_interval=H,
                start_values={"differentiator.kind": kind, "y_ref": 1.0},
                output=["u", "z_hat[2]"],
            )
            for kind in (1, 2)
        ]
        assert not np.array_equal(runs[0]["z_hat[2]"], runs[1]["z_hat[2]"])
        firsts.append(runs[1]["z_hat[2]"])
    # the native FMUs against the Python FMU (the core's code): another implementation
    assert_agrees("observer", firsts[1], firsts[0], label="z_hat[2], native FMI 2.0")
    assert_agrees("observer", firsts[2], firsts[0], label="z_hat[2], native FMI 3.0")
