"""The ``mtn-fmu`` entry point: subcommands, files written, exit codes and stderr messages.

Exit codes (``mtn_fmu/cli.py``): 0 success; 1 the run failed (an FMU refused a step,
validation found problems); 2 unusable input (bad options, missing or malformed files,
unknown variables). ``../shared/docs/fmu-interface.md``: "non-zero failure with a message on
stderr". Most tests call :func:`mtn_fmu.cli.main` in-process; one runs the real process.
"""

from __future__ import annotations

import contextlib
import io
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from controller_fmu.native.toolchain import select_platforms
from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from mtn_fmu.cli import main
from mtn_fmu.cosim import CosimulationError, cosimulate
from mtn_fmu.errors import InputError, RunError
from plant_models import HydraulicServo

STOP = "0.05"  # 500 communication steps of the default 1e-4 s


def _cosim_args(controller, plant, tmp_path: Path, *extra: str) -> list[str]:
    """``cosim`` for 0.05 s with no CSV and no plot unless ``extra`` asks for them."""
    return [
        "cosim",
        "--controller",
        str(controller),
        "--plant",
        str(plant),
        "--stop-time",
        STOP,
        "--csv",
        "",
        "--plot",
        "",
        *extra,
    ]


def _read_csv(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


def _rmse(stdout: str) -> float:
    line = next(x for x in stdout.splitlines() if x.startswith("RMSE "))
    return float(line.split()[1])


def _random_file(path: Path) -> Path:
    path.write_bytes(np.random.default_rng(7).bytes(3000))
    return path


# --------------------------------------------------------------------------------------
# build
# --------------------------------------------------------------------------------------


def test_build_writes_and_prints_both_fmus(tmp_path, capsys):
    out = tmp_path / "dist"
    assert main(["build", "--output-dir", str(out)]) == 0
    captured = capsys.readouterr()
    printed = captured.out.split()
    native = [f"{m}-native-fmi{v}.fmu" for v in (2, 3) for m in ("MTNController", "HydraulicServo")]
    expected = ["MTNController.fmu", "HydraulicServo.fmu", *native]
    assert printed == [str(out / name) for name in expected]
    built = [p.name for p in select_platforms()[0]]
    assert f"mtn-fmu build: native binaries for {', '.join(built)}" in captured.err
    for path in printed:
        assert Path(path).is_file() and zipfile.is_zipfile(path)
    md = read_model_description(printed[0], validate=True)
    names = {v.name for v in md.modelVariables}
    assert {"y", "y_ref", "u", "z_hat[4]", "control.Lambda[2]"} <= names
    assert md.coSimulation.modelIdentifier == "MTNController" and "n = 3, t = 1" in md.description
    plant = read_model_description(printed[1], validate=True)
    assert plant.coSimulation.modelIdentifier == "HydraulicServo"


def test_build_says_why_a_platform_is_missing(tmp_path, capsys, monkeypatch):
    """Without MinGW-w64: linux64 binaries only, and the reason on stderr; asking for win64
    is an error before anything is written."""
    which = shutil.which
    monkeypatch.setattr(
        shutil, "which", lambda n, *a, **k: None if "mingw" in n else which(n, *a, **k)
    )
    out = tmp_path / "dist"
    assert main(["build", "--output-dir", str(out), "--fmi-version", "2"]) == 0
    err = capsys.readouterr().err
    assert "mtn-fmu build: native binaries for linux64\n" in err
    assert (
        "mtn-fmu build: no win64 binaries: win64: no C compiler: 'x86_64-w64-mingw32-gcc' is "
        "not on PATH (Debian: apt-get install gcc-mingw-w64-x86-64)"
    ) in err
    with zipfile.ZipFile(out / "MTNController-native-fmi2.fmu") as z:
        assert [n for n in z.namelist() if n.startswith("binaries/")] == [
            "binaries/linux64/MTNController.so"
        ]
    empty = tmp_path / "empty"
    assert main(["build", "--output-dir", str(empty), "--platforms", "linux64,win64"]) == 1
    assert "'x86_64-w64-mingw32-gcc' is not on PATH" in capsys.readouterr().err
    assert not empty.exists()
    with pytest.raises(SystemExit) as exc:
        main(["build", "--platforms", "win32"])
    assert exc.value.code == 2
    assert "unknown platform 'win32' (choose from linux64, win64)" in capsys.readouterr().err


def test_build_with_order_and_degree(tmp_path, capsys):
    out = tmp_path / "n2"
    assert main(["build", "--output-dir", str(out), "-n", "2", "-t", "2", "--no-native"]) == 0
    controller = Path(capsys.readouterr().out.split()[0])
    md = read_model_description(str(controller), validate=True)
    names = [v.name for v in md.modelVariables]
    assert [n for n in names if n.startswith("z_hat[")] == ["z_hat[1]", "z_hat[2]", "z_hat[3]"]
    assert [n for n in names if n.startswith("control.Lambda[")] == ["control.Lambda[1]"]
    assert [n for n in names if n.startswith("x_d[")] == ["x_d[1]", "x_d[2]", "x_d[3]"]
    assert "n = 2, t = 2" in md.description
    reference_order = next(v for v in md.modelVariables if v.name == "reference.order")
    assert int(reference_order.start) == 3  # n + 1


# --------------------------------------------------------------------------------------
# cosim: the files it writes
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def full_run(built_fmus, tmp_path_factory):
    """One ``cosim`` with CSV, PNG and SSP: ``(exit code, stdout, stderr, folder)``."""
    out = tmp_path_factory.mktemp("cosim")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(
            [
                "cosim",
                "--controller",
                str(built_fmus[0]),
                "--plant",
                str(built_fmus[1]),
                "--stop-time",
                STOP,
                "--csv",
                str(out / "r.csv"),
                "--plot",
                str(out / "r.png"),
                "--ssp",
                str(out / "loop.ssp"),
            ]
        )
    return code, stdout.getvalue(), stderr.getvalue(), out


def test_cosim_prints_metrics_and_writes_the_files(full_run, built_fmus):
    code, stdout, stderr, out = full_run
    assert code == 0 and stderr == ""
    lines = stdout.splitlines()
    assert lines[0].startswith("RMSE ") and "MAE " in lines[0] and "MAPE " in lines[0]
    assert lines[1:] == [
        f"controller: {built_fmus[0]}",
        f"plant: {built_fmus[1]}",
        "loop: python (in Python, through FMPy)",  # Python FMUs: the loop cannot be native
        f"result: {out / 'r.csv'}",
        f"plot: {out / 'r.png'}",
        f"ssp: {out / 'loop.ssp'}",
    ]

    data = _read_csv(out / "r.csv")
    assert {"time", "y_ref", "y", "u"} <= set(data.dtype.names)
    assert len(data) == 501 and data["time"][-1] == pytest.approx(0.05)
    expected = cosimulate(*built_fmus, StepReference(1.0), 0.05)
    for col in ("time", "y_ref", "y", "u"):
        np.testing.assert_allclose(data[col], expected[col], rtol=1e-12, atol=0)
    assert _rmse(stdout) == pytest.approx(expected.metrics().rmse, abs=1e-5)

    png = (out / "r.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000

    with zipfile.ZipFile(out / "loop.ssp") as z:
        assert set(z.namelist()) == {
            "SystemStructure.ssd",
            "resources/MTNController.fmu",
            "resources/HydraulicServo.fmu",
        }
        assert z.read("resources/MTNController.fmu") == Path(built_fmus[0]).read_bytes()


def test_written_ssp_is_valid_and_simulates_with_fmpy(full_run):
    """The unit step at t = 0: a closed system (no system connector, libcosim's loader
    takes it), the reference the controller's bound start value, the step size in the
    DefaultExperiment."""
    import zipfile

    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssd

    from mtn_fmu.cosim.ssp import fmpy_parameter_set

    ssp = full_run[3] / "loop.ssp"
    ssd = read_ssd(str(ssp), validate=True)
    assert ssd.system.connectors == []
    assert sorted(e.name for e in ssd.system.elements) == ["controller", "plant"]
    xml = zipfile.ZipFile(ssp).read("SystemStructure.ssd").decode()
    assert '<osp:FixedStepAlgorithm baseStepSize="0.0001"/>' in xml
    result = simulate_ssp(
        str(ssp), stop_time=0.02, step_size=1e-4, parameter_set=fmpy_parameter_set(ssp)
    )
    assert result["time"][-1] == pytest.approx(0.02)
    y = result["plant.y"]
    assert np.all(np.isfinite(y)) and 0.0 < y[-1] < 1.0
    assert np.all(np.isfinite(result["controller.u"])) and result["controller.u"][-1] > 0.0


def test_ssp_master_adds_one_sample_of_measurement_delay(full_run):
    """FMPy's SSP master steps both FMUs from the same old values (Jacobi): the loop is the
    pure-Python loop with ``measurement_delay=1`` (FMPy records after each step, at the
    step's start time). Measured: the same to the last bit."""
    from fmpy.ssp.simulation import simulate_ssp

    from mtn_fmu.cosim.ssp import fmpy_parameter_set

    ssp = full_run[3] / "loop.ssp"
    result = simulate_ssp(
        str(ssp), stop_time=0.02, step_size=1e-4, parameter_set=fmpy_parameter_set(ssp)
    )
    step = StepReference(1.0)
    delayed = simulate_closed_loop(
        MTNController(), HydraulicServo(), step, 0.02, measurement_delay=1
    )
    sequential = simulate_closed_loop(MTNController(), HydraulicServo(), step, 0.02)
    y = result["plant.y"]
    np.testing.assert_array_equal(y, delayed["y"])
    assert np.abs(y - sequential["y"]).max() > 1e-3


def _bindings(ssp: Path) -> dict[str, dict[str, tuple[str, str]]]:
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp), validate=True)
    return {
        e.name: {
            p.name: (p.type, p.value)
            for binding in e.parameterBindings
            for pset in binding.parameterValues
            for p in pset.parameters
        }
        for e in ssd.system.elements
    }


def _ssp_run(built_fmus, tmp_path, *settings: str) -> Path:
    ssp = tmp_path / "tuned.ssp"
    args = _cosim_args(*built_fmus, tmp_path, "--ssp", str(ssp), *settings)
    args[args.index("--stop-time") + 1] = "0.01"
    assert main(args) == 0
    return ssp


def test_ssp_carries_the_parameter_overrides(built_fmus, tmp_path, capsys):
    # (FMPy's simulate_ssp does not apply component ParameterBindings: only read them here)
    ssp = _ssp_run(
        built_fmus,
        tmp_path,
        *("--set-controller", "control.k=2.5"),
        *("--set-controller", "differentiator.taylor=false"),
        *("--set-controller", "filter.order=2"),
        *("--set-controller", "reference.start=reference"),  # an enumeration, by name
        *("--set-plant", "m=40.0"),
    )
    assert f"ssp: {ssp}" in capsys.readouterr().out
    assert _bindings(ssp) == {
        "controller": {
            "y_ref": ("Real", "1.0"),  # the unit step at t = 0, as the start value
            "control.k": ("Real", "2.5"),
            "differentiator.taylor": ("Boolean", "false"),
            "filter.order": ("Integer", "2"),
            "reference.start": ("Integer", "2"),  # the item's integer
        },
        "plant": {"m": ("Real", "40.0")},
    }


def test_ssp_binding_has_the_fmu_variable_type(built_fmus, tmp_path):
    ssp = _ssp_run(built_fmus, tmp_path, "--set-controller", "control.k=3")
    assert _bindings(ssp)["controller"] == {"y_ref": ("Real", "1.0"), "control.k": ("Real", "3.0")}


# --------------------------------------------------------------------------------------
# cosim: references and connections
# --------------------------------------------------------------------------------------


def test_sine_reference(built_fmus, tmp_path, capsys):
    csv = tmp_path / "sine.csv"
    args = _cosim_args(*built_fmus, tmp_path, "--reference", "sine", "--csv", str(csv))
    args += ["--sine-amplitude", "0.2", "--sine-omega", "100"]
    assert main(args) == 0
    assert _rmse(capsys.readouterr().out) > 0.0
    data = _read_csv(csv)
    np.testing.assert_allclose(data["y_ref"], 1.0 + 0.2 * np.sin(100.0 * data["time"]), atol=1e-12)


def test_csv_reference(built_fmus, tmp_path, capsys):
    table = tmp_path / "ref.csv"
    table.write_text("time,value\n0,0.5\n0.02,1.0\n1,1.0\n")
    csv = tmp_path / "r.csv"
    args = _cosim_args(*built_fmus, tmp_path, "--reference", f"csv:{table}", "--csv", str(csv))
    assert main(args) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and _rmse(captured.out) > 0.0
    data = _read_csv(csv)
    expected = np.interp(data["time"], [0.0, 0.02, 1.0], [0.5, 1.0, 1.0])
    np.testing.assert_allclose(data["y_ref"], expected, atol=1e-12)
    assert np.all(np.isfinite(data["y"])) and data["y"][-1] > 0.0


@pytest.mark.parametrize(
    "reference",
    [["--step-time", "0.01"], ["--reference", "csv:{table}"]],
    ids=["delayed-step", "table-from-zero"],
)
def test_reference_that_is_zero_somewhere(built_fmus, tmp_path, capsys, reference):
    table = tmp_path / "ramp.csv"
    table.write_text("time,value\n0,0\n0.02,1\n1,1\n")
    csv = tmp_path / "r.csv"
    extra = [a.format(table=table) for a in reference]
    code = main(_cosim_args(*built_fmus, tmp_path, *extra, "--csv", str(csv)))
    assert (code, capsys.readouterr().err) == (0, "")
    assert csv.is_file()


def test_missing_csv_reference_is_exit_2(built_fmus, tmp_path, capsys):
    missing = tmp_path / "nope.csv"
    assert main(_cosim_args(*built_fmus, tmp_path, "--reference", f"csv:{missing}")) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"mtn-fmu cosim: reference table not found: {missing}\n"


def test_cosim_with_the_c_plant_and_named_connections(built_fmus, c_plant_fmu, tmp_path, capsys):
    csv = tmp_path / "c.csv"
    args = _cosim_args(built_fmus[0], c_plant_fmu, tmp_path, "--csv", str(csv))
    args += ["--feedback", "piston_pos->y", "--drive", "u->valve_cmd"]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and _rmse(captured.out) > 0.0
    data = _read_csv(csv)
    assert data.dtype.names[:4] == ("time", "y_ref", "piston_pos", "u")
    # measured at 50 ms: 1.00078973 (the C plant, RK4 sub-steps; 8e-4 above the step)
    assert len(data) == 501 and data["piston_pos"][-1] == pytest.approx(1.00078973, rel=1e-6)


# --------------------------------------------------------------------------------------
# exit codes
# --------------------------------------------------------------------------------------


def _no_binaries(good: Path, path: Path) -> Path:
    with zipfile.ZipFile(good) as zi, zipfile.ZipFile(path, "w") as zo:
        for info in zi.infolist():
            if not info.filename.startswith("binaries/"):
                zo.writestr(info, zi.read(info))
    return path


USAGE_ERRORS = [
    pytest.param(
        {"controller": "{random}"}, [], "is not a valid FMU: File is not a zip file", id="corrupt"
    ),
    pytest.param({"plant": "{missing}"}, [], "FMU not found: {missing}", id="missing-plant"),
    pytest.param(
        {},
        ["--set-controller", "nosuch=1"],
        "MTNController.fmu has no variable 'nosuch' (parameter override)",
        id="unknown-parameter",
    ),
    pytest.param(
        {},
        ["--set-plant", "nosuch=1"],
        "HydraulicServo.fmu has no variable 'nosuch' (parameter override)",
        id="unknown-plant-parameter",
    ),
    pytest.param(
        {},
        ["--feedback", "nonsense"],
        "expected SOURCE->TARGET, got 'nonsense'",
        id="malformed-connection",
    ),
    pytest.param(
        {}, ["--set-controller", "foo"], "expected NAME=VALUE, got 'foo'", id="no-equals-sign"
    ),
    pytest.param(
        {},
        ["--feedback", "piston_pos->y"],
        "HydraulicServo.fmu has no variable 'piston_pos' (plant output)",
        id="unknown-feedback-source",
    ),
    pytest.param(
        {},
        ["--reference", "ramp"],
        "--reference must be step, sine or csv:FILE, got 'ramp'",
        id="unknown-reference",
    ),
    pytest.param(
        {},
        ["--step-size", "3e-5"],
        "is not a multiple of 3e-05",
        id="step-not-a-divisor",
    ),
    pytest.param(
        {"plant": "{no_binaries}"},
        [],
        "shared library",
        id="fmu-without-binaries",
    ),
]


@pytest.mark.parametrize(("fmus", "extra", "message"), USAGE_ERRORS)
def test_unusable_input_is_exit_2_with_a_message(
    built_fmus, tmp_path, capsys, fmus, extra, message
):
    files = {
        "random": _random_file(tmp_path / "random.fmu"),
        "missing": tmp_path / "missing.fmu",
        "no_binaries": _no_binaries(Path(built_fmus[1]), tmp_path / "nobin.fmu"),
    }
    paths = {"controller": str(built_fmus[0]), "plant": str(built_fmus[1])}
    paths.update({k: v.format(**files) for k, v in fmus.items()})
    code = main(_cosim_args(paths["controller"], paths["plant"], tmp_path, *extra))
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""  # nothing ran: no metrics
    assert captured.err.startswith("mtn-fmu cosim: ")
    assert message.format(**files) in captured.err


def test_bad_option_is_argparse_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["cosim", "--no-such-option"])
    assert exc.value.code == 2
    assert "unrecognized arguments: --no-such-option" in capsys.readouterr().err


def test_refused_run_is_exit_1_with_the_reason_and_a_partial_csv(built_fmus, tmp_path, capsys):
    csv = tmp_path / "partial.csv"
    args = _cosim_args(*built_fmus, tmp_path, "--set-controller", "filter.theta=-1")
    assert main([*args, "--csv", str(csv), "--debug-logging"]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.splitlines()
    assert err[0].startswith("mtn-fmu cosim: co-simulation stopped at t = 0 s")
    assert "status 2 (discard)" in err[0] and "filter.theta must be a finite number > 0" in err[0]
    assert err[-1] == f"partial result written to {csv}"
    data = _read_csv(csv)
    assert data.size == 1 and float(data["time"]) == 0.0 and math.isnan(float(data["u"]))


def test_refused_run_without_debug_logging_is_exit_1(built_fmus, tmp_path, capsys):
    assert main(_cosim_args(*built_fmus, tmp_path, "--set-controller", "filter.theta=-1")) == 1
    err = capsys.readouterr().err
    assert err.startswith(
        "mtn-fmu cosim: co-simulation stopped at t = 0 s: controller fmi2DoStep failed"
    )


def test_refused_run_names_the_reason_without_debug_logging(built_fmus, tmp_path, capsys):
    assert main(_cosim_args(*built_fmus, tmp_path, "--set-controller", "filter.theta=-1")) == 1
    assert "filter.theta" in capsys.readouterr().err


def test_diverging_run_is_exit_1(built_fmus, tmp_path, capsys):
    args = _cosim_args(*built_fmus, tmp_path, "--debug-logging")
    args[args.index("--stop-time") + 1] = "2"
    # a nu-loop pole at k * rate = 1e5 rad/s, beyond what 0.1 ms samples can hold
    args += ["--set-controller", "control.k=1000"]
    args += ["--set-controller", "estimator.w_norm_max=1e3"]
    assert main(args) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and "controller diverged at t=" in captured.err


def test_refused_run_with_csv_in_a_new_folder_is_still_exit_1(built_fmus, tmp_path, capsys):
    csv = tmp_path / "new" / "partial.csv"
    args = _cosim_args(
        *built_fmus, tmp_path, "--set-controller", "filter.theta=-1", "--csv", str(csv)
    )
    assert main(args) == 1
    assert csv.is_file()


def test_refused_plant_parameter_is_exit_1(built_fmus, tmp_path, capsys):
    assert main(_cosim_args(*built_fmus, tmp_path, "--set-plant", "m=-1")) == 1
    assert "m must be finite and > 0" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# validate
# --------------------------------------------------------------------------------------


def test_validate_good_fmus(built_fmus, capsys):
    assert main(["validate", str(built_fmus[0]), str(built_fmus[1])]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"{built_fmus[0]}: no problems found",
        f"{built_fmus[1]}: no problems found",
    ]


def test_validate_zip_without_model_description_is_exit_2(tmp_path, capsys):
    bad = tmp_path / "empty.fmu"
    zipfile.ZipFile(bad, "w").close()
    assert main(["validate", str(bad)]) == 2  # not an FMU: unusable input
    err = capsys.readouterr().err
    assert err == f"mtn-fmu validate: {bad} is not a valid FMU: it has no modelDescription.xml\n"


def test_validate_failure_message_is_on_stderr(tmp_path, capsys):
    bad = tmp_path / "empty.fmu"
    zipfile.ZipFile(bad, "w").close()
    assert main(["validate", str(bad)]) != 0
    assert "modelDescription.xml" in capsys.readouterr().err


def test_validate_random_bytes_is_a_message_not_a_traceback(tmp_path, capsys):
    bad = _random_file(tmp_path / "random.fmu")
    code = main(["validate", str(bad)])  # an escaping exception fails the test
    assert code != 0 and str(bad) in capsys.readouterr().err


def test_validate_missing_file_is_exit_2(tmp_path, capsys):
    missing = tmp_path / "nope.fmu"
    assert main(["validate", str(missing)]) == 2
    assert capsys.readouterr().err == f"mtn-fmu validate: FMU not found: {missing}\n"


# --------------------------------------------------------------------------------------
# the real process
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "code", "message"),
    [
        ("corrupt", 2, "is not a valid FMU: File is not a zip file"),
        ("refused", 1, "filter.theta must be a finite number > 0"),  # needs --debug-logging
    ],
)
def test_process_exit_code_and_stderr(built_fmus, tmp_path, kind, code, message):
    controller = _random_file(tmp_path / "c.fmu") if kind == "corrupt" else built_fmus[0]
    args = _cosim_args(controller, built_fmus[1], tmp_path)
    if kind == "refused":
        args += ["--set-controller", "filter.theta=-1", "--debug-logging"]
    run = subprocess.run(
        [sys.executable, "-m", "mtn_fmu.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert run.returncode == code, run.stderr
    assert run.stdout == ""
    assert run.stderr.startswith("mtn-fmu cosim: ") and message in run.stderr
    assert "Traceback" not in run.stderr


def test_version_and_help(capsys):
    from mtn_fmu import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out == f"mtn-fmu {__version__}\n"
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "``" not in text and "Exit codes: 0 success" in text
    assert "margins" in text and "tune" in text


def test_a_malformed_value_names_its_parameter(built_fmus, tmp_path, capsys):
    args = _cosim_args(*built_fmus, tmp_path, "--set-controller", "control.k=abc")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "control.k is of type Real, 'abc' is not a Real value" in err
    args = _cosim_args(*built_fmus, tmp_path, "--set-controller", "filter.order=2.5")
    assert main(args) == 2
    assert "filter.order is of type Integer, 2.5 is not" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("raised", "code"),
    [
        (InputError("control.k must be a finite number > 0, got -1"), 2),
        (FileNotFoundError("no such file: x.toml"), 2),
        (RunError("the plant refused doStep at t = 0.5"), 1),
        (CosimulationError("the controller refused a step", None, []), 1),
    ],
)
def test_the_exit_code_says_whose_the_failure_is(monkeypatch, capsys, raised, code):
    """The user's input (InputError, a missing file): 2; a run that failed (any other
    MTNError): 1; each with its message on stderr, no traceback."""
    import mtn_fmu.cli

    def fail(args):
        raise raised

    monkeypatch.setattr(mtn_fmu.cli, "cmd_validate", fail)
    assert main(["validate", "x.fmu"]) == code
    err = capsys.readouterr().err
    assert err.startswith("mtn-fmu validate: ") and str(raised) in err
    assert "Traceback" not in err


def test_a_bug_surfaces_with_its_traceback(monkeypatch):
    """Anything that is not an MTNError is a bug: not a usage message with exit 2."""
    import mtn_fmu.cli

    def fail(args):
        raise ValueError("an internal value the design rules made")

    monkeypatch.setattr(mtn_fmu.cli, "cmd_validate", fail)
    with pytest.raises(ValueError, match="internal value"):
        main(["validate", "x.fmu"])
    # and through the installed command, the traceback reaches the user, exit 1
    code = (
        "import mtn_fmu.cli, sys\n"
        "def fail(args):\n"
        "    raise KeyError('bug')\n"
        "mtn_fmu.cli.cmd_validate = fail\n"
        "sys.exit(mtn_fmu.cli.main(['validate', 'x.fmu']))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 1 and "Traceback" in run.stderr and "KeyError: 'bug'" in run.stderr
