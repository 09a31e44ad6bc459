"""``mtn-fmu cosim`` and ``mtn-fmu tune`` against plant FMUs that fail on purpose
(``FaultPlantC``: an error status, NaN outputs, ``abort()``, a segmentation fault, a hang in
``fmi2DoStep``) and against SIGINT and SIGTERM: the real process each time, its exit code,
its one line on stderr, the partial CSV (parsed: every point up to the fault, complete), the
temporary folder left empty and no process left behind."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmus.build_fault_plant import FAULT_MODES, build_fault_plant_fmu

from mtn_fmu.cli import main

FAULT_TIME = 0.02  # s: the fault is taken in the plant's step from t = 0.02
H = 1e-4  # the controller's communication step


@pytest.fixture(scope="module")
def fault_plant(tmp_path_factory) -> Path:
    return build_fault_plant_fmu(tmp_path_factory.mktemp("fault"))


def _cosim(controller: Path, plant: Path, csv: Path, *extra: str, stop: str = "0.05") -> list[str]:
    return [
        sys.executable,
        "-m",
        "mtn_fmu.cli",
        "cosim",
        "--controller",
        str(controller),
        "--plant",
        str(plant),
        "--feedback",
        "piston_pos->y",
        "--drive",
        "u->valve_cmd",
        "--stop-time",
        stop,
        "--csv",
        str(csv),
        "--plot",
        "",
        *extra,
    ]


def _fault(mode: str) -> list[str]:
    return [
        "--set-plant",
        f"fault_mode={FAULT_MODES[mode]}",
        "--set-plant",
        f"fault_time={FAULT_TIME}",
    ]


def _env(tmp: Path) -> dict[str, str]:
    tmp.mkdir(exist_ok=True)
    return {**os.environ, "TMPDIR": str(tmp)}


def _processes_naming(marker: str) -> list[int]:
    """The live processes whose command line contains ``marker`` (a test's own path)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if marker in (entry / "cmdline").read_bytes().decode(errors="replace"):
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


def _assert_clean(tmp: Path, marker: str) -> None:
    assert sorted(p.name for p in tmp.iterdir()) == []  # no extracted FMU, no scratch
    assert _processes_naming(marker) == []  # the isolated child is gone too


def _assert_partial(csv: Path, last: float) -> np.ndarray:
    """The partial CSV: every point from 0 to ``last``, in order, no value missing."""
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert data.dtype.names[:4] == ("time", "y_ref", "piston_pos", "u")
    expected = H * np.arange(round(last / H) + 1)
    np.testing.assert_allclose(data["time"], expected, rtol=0, atol=1e-12)
    values = np.array(data.tolist())
    assert not np.isnan(values[:-1]).any()
    # the last point too, but where the FMU refused it (NaN outputs: the controller's step)
    assert not np.isnan(values[-1]).any() or csv.stem == "refused"
    assert not list(csv.parent.glob(f".{csv.name}.*"))  # no temporary file beside it
    return data


# --------------------------------------------------------------------------------------
# faults of the plant FMU
# --------------------------------------------------------------------------------------

FAULTS = [
    # (mode, options, exit code, what stderr says, the last point in the CSV)
    pytest.param(
        "error",
        [],
        1,
        "co-simulation stopped at t = 0.02 s: plant fmi2DoStep failed",
        0.02,
        id="error",
    ),
    pytest.param(
        "nan",
        [],
        1,
        "co-simulation stopped at t = 0.0201 s: controller fmi2DoStep",
        0.0201,
        id="nan",
    ),
    pytest.param(
        "error",
        ["--isolate"],
        1,
        "co-simulation stopped at t = 0.02 s: plant fmi2DoStep failed",
        0.02,
        id="error-isolated",
    ),
    pytest.param(
        "abort",
        ["--isolate"],
        1,
        "the plant FMU crashed (SIGABRT) at t = 0.02 s",
        0.02,
        id="abort-isolated",
    ),
    pytest.param(
        "segfault",
        ["--isolate"],
        1,
        "the plant FMU crashed (SIGSEGV) at t = 0.02 s",
        0.02,
        id="segfault-isolated",
    ),
    pytest.param(
        "hang",
        ["--isolate", "--timeout", "2"],
        1,
        "no result within 2 s (the wall-time bound, --timeout): the plant FMU still running "
        "at t = 0.02 s, killed",
        0.02,
        id="hang-isolated",
    ),
    pytest.param(
        "hang",
        ["--timeout", "2"],
        1,
        "no result within 2 s (the wall-time bound, --timeout): the plant FMU still running "
        "at t = 0.02 s",
        0.02,
        id="hang-in-process",
    ),
]


@pytest.mark.parametrize(("mode", "options", "code", "message", "last"), FAULTS)
def test_a_failing_plant_ends_the_run_with_its_partial_result(
    built_fmus, fault_plant, tmp_path, mode, options, code, message, last
):
    csv = tmp_path / "out" / ("refused.csv" if mode == "nan" else "cosim.csv")
    tmp = tmp_path / "tmp"
    args = _cosim(built_fmus[0], fault_plant, csv, *_fault(mode), *options)
    run = subprocess.run(args, capture_output=True, text=True, env=_env(tmp), timeout=120)
    assert run.returncode == code, run.stderr
    assert run.stdout == ""
    lines = run.stderr.splitlines()
    assert lines[0].startswith(f"mtn-fmu cosim: {message}"), run.stderr
    assert "Traceback" not in run.stderr
    if mode in ("error", "nan"):  # the FMU's own message, then where the partial went
        assert lines[1:] == [f"partial result written to {csv}"]
    else:
        assert len(lines) == 1
        assert lines[0].endswith(f"; the partial result up to t = {last:g} s is in {csv}")
    data = _assert_partial(csv, last)
    assert data["piston_pos"][-2] > 0.9  # the servo had moved to the step by then
    _assert_clean(tmp, str(csv))


def test_the_default_run_without_a_fault_is_unchanged(built_fmus, fault_plant, tmp_path):
    csv = tmp_path / "cosim.csv"
    tmp = tmp_path / "tmp"
    args = _cosim(built_fmus[0], fault_plant, csv, "--isolate")
    run = subprocess.run(args, capture_output=True, text=True, env=_env(tmp), timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("RMSE ") and run.stderr == ""
    _assert_partial(csv, 0.05)
    _assert_clean(tmp, str(csv))


# --------------------------------------------------------------------------------------
# SIGINT and SIGTERM
# --------------------------------------------------------------------------------------


def _started(tmp: Path, process: subprocess.Popen, fmus: int = 2, wait: float = 60.0) -> None:
    """Wait until the run has extracted its FMUs (it is past the imports and the guard)."""
    end = time.monotonic() + wait
    while len(list(tmp.rglob("modelDescription.xml"))) < fmus:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < end, "the run did not start"
        time.sleep(0.05)


@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_hang_keeps_the_partial_result(
    built_fmus, fault_plant, tmp_path, signum, isolate
):
    csv = tmp_path / "cosim.csv"
    tmp = tmp_path / "tmp"
    args = _cosim(built_fmus[0], fault_plant, csv, *_fault("hang"), *(["--isolate"] * isolate))
    process = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp)
    )
    _started(tmp, process)
    time.sleep(1.5)  # 200 points to the hang
    process.send_signal(signum)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 128 + signum, err
    assert out == "" and "Traceback" not in err
    name = signal.Signals(signum).name
    assert err.startswith(f"mtn-fmu cosim: interrupted ({name}) at t = 0.02 s"), err
    assert err.endswith(f"the partial result up to t = 0.02 s is in {csv}\n")
    assert len(err.splitlines()) == 1
    _assert_partial(csv, 0.02)
    _assert_clean(tmp, str(csv))


@pytest.mark.parametrize("delay", [0.3, 1.5])
def test_sigint_with_the_python_fmus_does_not_crash(built_fmus, tmp_path, delay):
    """Ctrl-C in a long run of the two PythonFMU FMUs: exit 130 (not a segmentation fault
    in terminating a slave the interrupt broke), the points so far in the CSV."""
    csv = tmp_path / "cosim.csv"
    tmp = tmp_path / "tmp"
    args = _cosim(*built_fmus, csv, stop="20")
    args.remove("--feedback")
    args.remove("piston_pos->y")
    args.remove("--drive")
    args.remove("u->valve_cmd")
    process = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp)
    )
    _started(tmp, process)
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert out == "" and "Traceback" not in err and len(err.splitlines()) == 1
    assert err.startswith("mtn-fmu cosim: interrupted (SIGINT)")
    if "is in" in err:
        data = np.genfromtxt(csv, delimiter=",", names=True)
        assert data.dtype.names[:3] == ("time", "y_ref", "y")
        assert not np.isnan(np.array(data.tolist())).any()
        t = float(err.split("up to t = ")[1].split(" s")[0])
        assert data["time"][-1] == pytest.approx(t, abs=1e-9)
        np.testing.assert_allclose(np.diff(data["time"]), H, rtol=1e-6)
    _assert_clean(tmp, str(csv))


# --------------------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------------------


def _in_process(built_fmus, fault_plant, csv: Path, *extra: str) -> list[str]:
    return _cosim(built_fmus[0], fault_plant, csv, *extra)[3:]


def test_an_unwritable_output_is_refused_before_the_run(built_fmus, fault_plant, tmp_path, capsys):
    """An output folder that cannot be made (a file is in the way; root may write in any
    read-only folder): exit 2 at once, nothing simulated."""
    blocker = tmp_path / "results"
    blocker.write_text("a file, not a folder\n")
    for option in ("--csv", "--plot"):
        args = _in_process(built_fmus, fault_plant, tmp_path / "cosim.csv")
        args[args.index(option) + 1] = str(blocker / f"cosim.{option[2:]}")
        assert main(args) == 2
        captured = capsys.readouterr()
        assert captured.out == ""  # no metrics: nothing ran
        assert captured.err.startswith(
            f"mtn-fmu cosim: the output directory {blocker} is not writable: "
        )
        assert "\n" not in captured.err.rstrip("\n")
    assert blocker.read_text() == "a file, not a folder\n"
    assert not (tmp_path / "cosim.csv").exists()


def test_a_full_disk_leaves_no_cut_csv(built_fmus, fault_plant, tmp_path, capsys, monkeypatch):
    csv = tmp_path / "cosim.csv"
    csv.write_text("the previous result\n")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    assert main(_in_process(built_fmus, fault_plant, csv)) == 1
    err = capsys.readouterr().err
    assert err == (
        f"mtn-fmu cosim: could not write {csv}: the disk is full; nothing was left under "
        "that name\n"
    )
    assert csv.read_text() == "the previous result\n"  # as it was
    assert [p.name for p in tmp_path.iterdir()] == ["cosim.csv"]


def test_a_full_disk_leaves_no_cut_plot(built_fmus, fault_plant, tmp_path, capsys, monkeypatch):
    csv, png = tmp_path / "cosim.csv", tmp_path / "cosim.png"
    real = os.fsync
    calls: list[int] = []

    def full_on_the_second(fd: int) -> None:  # the CSV is written, the PNG is not
        calls.append(fd)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(os, "fsync", full_on_the_second)
    args = _in_process(built_fmus, fault_plant, csv)
    args[args.index("--plot") + 1] = str(png)
    assert main(args) == 1
    captured = capsys.readouterr()
    assert f"result: {csv}" in captured.out.splitlines()
    assert captured.err == (
        f"mtn-fmu cosim: could not write {png}: the disk is full; nothing was left under "
        "that name\n"
    )
    assert len(np.genfromtxt(csv, delimiter=",", names=True)) == 501
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cosim.csv"]


# --------------------------------------------------------------------------------------
# tune
# --------------------------------------------------------------------------------------


def _tune(plant: Path, output: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "mtn_fmu.cli",
        "tune",
        "--plant",
        str(plant),
        "--feedback",
        "piston_pos->y",
        "--drive",
        "u->valve_cmd",
        "--u-min",
        "-5",
        "--u-max",
        "5",
        "--y-step",
        "1",
        "--output",
        str(output),
        *extra,
    ]


@pytest.mark.parametrize(
    ("mode", "options", "message"),
    [
        ("segfault", [], "the plant FMU crashed (SIGSEGV) in plant experiment 1 at t = 0.01 s"),
        (
            "hang",
            ["--timeout", "3"],
            "no result within 3 s (the wall-time bound, --timeout): the plant FMU still "
            "running in plant experiment 1 at t = 0.01 s",
        ),
    ],
    ids=["segfault", "hang"],
)
def test_tune_survives_a_crashing_or_hanging_plant(fault_plant, tmp_path, mode, options, message):
    output = tmp_path / "tuned.toml"
    tmp = tmp_path / "tmp"
    fault = ["--set-plant", f"fault_mode={FAULT_MODES[mode]}", "--set-plant", "fault_time=0.01"]
    args = _tune(fault_plant, output, *fault, *options)
    run = subprocess.run(args, capture_output=True, text=True, env=_env(tmp), timeout=120)
    assert run.returncode == 1, run.stderr
    assert run.stdout == "" and "Traceback" not in run.stderr
    lines = run.stderr.splitlines()
    assert lines[0].startswith("experiments: ")  # the progress lines, then the one line
    assert lines[-1] == (
        f"mtn-fmu tune: {message} (experiments){', killed' if mode == 'hang' else ''}; "
        "nothing written"
    )
    assert not output.exists()
    _assert_clean(tmp, str(output))


def test_sigint_ends_tune_cleanly(fault_plant, tmp_path):
    output = tmp_path / "tuned.toml"
    tmp = tmp_path / "tmp"
    args = _tune(
        fault_plant, output, "--set-plant", "fault_mode=5", "--set-plant", "fault_time=0.01"
    )
    process = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(tmp)
    )
    assert process.stderr.readline().startswith("experiments: ")
    time.sleep(1.0)  # in the first experiment's hang at 0.01 s
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert out == "" and "Traceback" not in err
    assert err.splitlines()[-1] == (
        "mtn-fmu tune: interrupted (SIGINT) in plant experiment 1 at t = 0.01 s (experiments); "
        "nothing written"
    )
    assert not output.exists()
    _assert_clean(tmp, str(output))


# --------------------------------------------------------------------------------------
# what counts as complete
# --------------------------------------------------------------------------------------


def test_the_record_counts_only_complete_points():
    """The points a watchdog or a parent reads back: a point is complete once the loop is
    past it, or its controller row is whole; a half-written row is left out."""
    from mtn_fmu.cosim.guard import RunRecord

    times = H * np.arange(6)
    plant, ctrl = np.full((6, 1), np.nan), np.full((6, 2), np.nan)
    record = RunRecord(
        ["time", "y_ref", "y", "u", "nu"], ["y"], ["u", "nu"], times, times, plant, ctrl
    )
    assert record.completed() == 0 and record.position() == ("controller", 0.0)
    plant[0] = 0.5  # the plant's outputs at t_0 read, the controller not stepped yet
    assert record.completed() == 0 and record.position() == ("controller", 0.0)
    ctrl[0, 0] = 1.0  # half of the controller's outputs written
    assert record.completed() == 0 and record.position() == ("plant", 0.0)
    ctrl[0, 1] = 2.0  # all of them: t_0 is complete, the plant steps from it
    assert record.completed() == 1 and record.position() == ("plant", 0.0)
    plant[1], ctrl[1] = 0.6, (3.0, np.nan)  # a controller output may be NaN: known once past
    assert record.completed() == 1
    plant[2] = 0.7
    assert record.completed() == 2 and record.position() == ("controller", 2 * H)
    partial = record.partial()
    assert partial.dtype.names == ("time", "y_ref", "y", "u", "nu")
    np.testing.assert_array_equal(partial["y"], [0.5, 0.6])
    np.testing.assert_array_equal(partial["nu"], [2.0, np.nan])
