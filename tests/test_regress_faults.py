"""``mtn-fmu regress`` survives crashing and hanging FMUs and signals (issue 27).

Each scenario's co-simulation runs in a supervised worker process: with the
fault-injection plant ``FaultPlantC`` (``tests/fmus/build_fault_plant.py``) a segfault, an
``abort()`` and a hang fail their scenario only; SIGINT and SIGTERM to a ``mtn-fmu
regress`` subprocess end it with one line, the reports of the scenarios run, no process
left (found through ``/proc`` as in ``tests/test_faults.py``) and no temporary directory.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from fmus.build_fault_plant import FAULT_MODES, build_fault_plant_fmu

from controller_fmu.native.build import build_native_fmu, controller_model
from controller_fmu.native.toolchain import LINUX64
from mtn_fmu.cli import main
from mtn_fmu.outputs import OutputLock

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG: Linux"
)

LOOSE = "[thresholds]\nRMSE = 1.0\nMAE = 1.0\nMAPE = 100.0\nfinal_error = 1.0\n"


class Command:
    """``python -m mtn_fmu.cli ARGS`` in a subprocess, marked by an environment variable
    of its own (its workers inherit it), with a private TMPDIR (as in test_faults.py)."""

    def __init__(self, tmp_path: Path, *args: str) -> None:
        self.marker = f"MTN_REGRESS_FAULTS_{uuid.uuid4().hex}"
        self.tmp = tmp_path / f"tmp-{self.marker[-8:]}"
        self.tmp.mkdir()
        env = {**os.environ, "TMPDIR": str(self.tmp), self.marker: "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mtn_fmu.cli", *args],
            env=env,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    def finish(self, timeout: float) -> tuple[int, str, str]:
        out, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out, err

    def survivors(self, within: float = 5.0) -> list[int]:
        """The processes of this command still alive ``within`` seconds after it ended."""
        deadline = time.monotonic() + within
        while (alive := _marked(self.marker)) and time.monotonic() < deadline:
            time.sleep(0.1)
        return alive

    def left_in_tmp(self) -> list[str]:
        return sorted(p.name for p in self.tmp.iterdir())


def _marked(marker: str) -> list[int]:
    """The processes whose environment holds ``marker`` (zombies have none)."""
    found = []
    needle = f"\0{marker}=".encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            env = b"\0" + (entry / "environ").read_bytes()
        except OSError:
            continue
        if needle in env:
            found.append(int(entry.name))
    return found


def _children() -> list[int]:
    """The processes whose parent is this one."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        if int(stat.rpartition(")")[2].split()[1]) == os.getpid():
            found.append(int(entry.name))
    return found


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> tuple[Path, Path]:
    """The native controller (FMI 2.0) and ``FaultPlantC``, built once."""
    folder = tmp_path_factory.mktemp("fault_fmus")
    controller = build_native_fmu(controller_model(), folder, 2, platforms=(LINUX64,))
    return controller, build_fault_plant_fmu(folder)


def _scenario(folder: Path, name: str, fmus: tuple[Path, Path], fault: str) -> Path:
    """A 0.03 s run (300 steps) of the native controller on ``FaultPlantC``, its fault
    from t = 0.01 s (``none``: no fault), against loose thresholds."""
    controller, plant = fmus
    path = folder / f"{name}.toml"
    path.write_text(
        f'[controller]\nfmu = "{controller.as_posix()}"\n'
        f'[plant]\nfmu = "{plant.as_posix()}"\n'
        f"[plant.parameters]\nfault_mode = {float(FAULT_MODES[fault])!r}\nfault_time = 0.01\n"
        '[connections]\nplant_to_controller = { piston_pos = "y" }\n'
        'controller_to_plant = { u = "valve_cmd" }\n'
        '[reference]\nkind = "step"\nfinal = 0.01\n'
        f"[run]\nstop_time = 0.03\n{LOOSE}",
        "utf-8",
    )
    return path


def _suite(report: Path) -> ET.Element:
    suite = ET.parse(report / "junit.xml").getroot().find("testsuite")
    assert suite is not None
    return suite


def test_a_crash_and_a_hang_fail_only_their_scenarios(fmus, tmp_path, capsys, monkeypatch):
    """A segfault, an abort and a hang (``--run-timeout 2``) among good scenarios: each
    FAILED with its cause in the output, summary.md and junit.xml, the good ones PASSED,
    exit 1; no worker and no temporary directory left."""
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    before = _children()
    files = [
        _scenario(tmp_path, name, fmus, fault)
        for name, fault in [
            ("good", "none"),
            ("segv", "segfault"),
            ("hang", "hang"),
            ("abrt", "abort"),
            ("after", "none"),
        ]
    ]
    report = tmp_path / "r"
    t0 = time.monotonic()
    code = main(["regress", *map(str, files), "--report-dir", str(report), "--run-timeout", "2"])
    took = time.monotonic() - t0
    out, err = capsys.readouterr()
    assert code == 1, out + err
    assert "PASSED good" in out and "PASSED after" in out
    assert "FAILED segv" in err and "crashed (SIGSEGV): the worker process died" in err
    assert "FAILED abrt" in err and "crashed (SIGABRT)" in err
    assert "FAILED hang" in err and "timeout: no result within the run timeout of 2 s" in err
    assert "2 passed, 3 failed, 0 errors" in out and "Traceback" not in out + err
    assert 2.0 <= took < 30.0
    suite = _suite(report)
    assert (suite.get("tests"), suite.get("failures"), suite.get("skipped")) == ("5", "3", "0")
    kinds = {c.get("name"): c.find("failure") for c in suite.iter("testcase")}
    assert kinds["good"] is None and kinds["after"] is None
    assert kinds["segv"].get("type") == "crashed" and "SIGSEGV" in kinds["segv"].get("message")
    assert kinds["abrt"].get("type") == "crashed"
    assert kinds["hang"].get("type") == "timeout"
    summary = (report / "summary.md").read_text("utf-8")
    assert "crashed (SIGSEGV)" in summary and "timeout: no result within" in summary
    assert "INCOMPLETE" not in summary and suite.find("properties") is None
    assert _children() == before  # every worker ended
    assert list(private.iterdir()) == []  # with its temporary directory


def test_the_default_run_timeout_follows_the_scenario(fmus, tmp_path, capsys, monkeypatch):
    """No --run-timeout: runs.py's rule, ``max(floor, 50 x steps x 1e-4 s)`` (the floor
    lowered to 1 s here, so that a hang ends soon); a bad value is unusable input."""
    from mtn_fmu.studies import runs

    path = _scenario(tmp_path, "good", fmus, "none")
    for bad in ("0", "-1", "inf", "nan"):
        args = ["regress", str(path), "--report-dir", str(tmp_path / "r"), "--run-timeout", bad]
        code = main(args)
        err = capsys.readouterr().err
        assert code == 2 and "the run timeout must be a number of seconds > 0" in err, err
        assert not (tmp_path / "r" / "junit.xml").exists()
    monkeypatch.setattr(runs, "TIMEOUT_FLOOR", 1.0)
    hang = _scenario(tmp_path, "hang", fmus, "hang")
    t0 = time.monotonic()
    code = main(["regress", str(path), str(hang), "--report-dir", str(tmp_path / "r")])
    took = time.monotonic() - t0
    out, err = capsys.readouterr()
    assert code == 1 and "PASSED good" in out, out + err
    # 300 steps: 50 x 300 x 1e-4 s = 1.5 s, above the floor of 1 s
    assert "FAILED hang" in err and "no result within the run timeout of 1.5 s" in err
    assert 1.5 <= took < 20.0


def _wait_for_worker(cmd: Command, alive_for: float, within: float = 60.0) -> int:
    """The pid of a worker of ``cmd`` once one has lived ``alive_for`` seconds (the run
    it does is the long one: the short ones take a tenth of a second)."""
    seen: dict[int, float] = {}
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        assert cmd.proc.poll() is None, cmd.proc.communicate()
        now = time.monotonic()
        workers = [p for p in _marked(cmd.marker) if p != cmd.proc.pid]
        for pid in workers:
            seen.setdefault(pid, now)
            if now - seen[pid] >= alive_for:
                return pid
        time.sleep(0.05)
    raise AssertionError("no worker ran long enough")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_hang_writes_the_reports_of_the_scenarios_run(fmus, tmp_path, signum):
    """SIGINT/SIGTERM while the second of three scenarios hangs: exit 130/143, one line,
    the reports (the first passed, the others skipped, marked incomplete), no process
    and no temporary directory left; earlier reports replaced."""
    files = [
        _scenario(tmp_path, name, fmus, fault)
        for name, fault in [("good", "none"), ("hang", "hang"), ("later", "none")]
    ]
    report = tmp_path / "r"
    report.mkdir()
    (report / "junit.xml").write_text('<testsuites failures="0"/>')  # an old verdict
    cmd = Command(tmp_path, "regress", *map(str, files), "--report-dir", str(report))
    _wait_for_worker(cmd, 1.0)
    cmd.proc.send_signal(signum)
    code, out, err = cmd.finish(60)
    name = signal.Signals(signum).name
    assert code == 128 + signum, out + err
    assert err == (
        f"mtn-fmu regress: interrupted ({name}): 1 of 3 scenarios run; "
        "summary.md and junit.xml written for them\n"
    )
    assert out == ""
    assert cmd.survivors() == []
    assert cmd.left_in_tmp() == []
    assert sorted(p.name for p in report.iterdir()) == [OutputLock.NAME, "junit.xml", "summary.md"]
    suite = _suite(report)
    assert (suite.get("tests"), suite.get("failures"), suite.get("skipped")) == ("3", "0", "2")
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert cases["good"].find("skipped") is None and cases["good"].find("failure") is None
    hang, later = cases["hang"].find("skipped"), cases["later"].find("skipped")
    assert hang.get("message") == f"interrupted during its run: no verdict (interrupted by {name})"
    assert later.get("message") == f"not run (interrupted by {name})"
    incomplete = suite.find("properties/property[@name='incomplete']")
    assert incomplete is not None and incomplete.get("value") == f"interrupted by {name}"
    summary = (report / "summary.md").read_text("utf-8")
    assert summary.startswith(
        f"# mtn-fmu regress: 1 passed, 0 failed, 0 errors, 2 not run (INCOMPLETE: "
        f"interrupted by {name})"
    )


def test_sigint_with_the_python_fmus_does_not_segfault(tmp_path):
    """The Python FMUs (``mtn-fmu build --no-native``) in a 10 s run: SIGINT half-way ends
    ``regress`` with 130 and its one line, no segfault, no process left."""
    dist = tmp_path / "dist"
    assert main(["build", "--no-native", "--output-dir", str(dist)]) == 0
    path = tmp_path / "python_fmus.toml"
    path.write_text(
        f'[controller]\nfmu = "{(dist / "MTNController.fmu").as_posix()}"\n'
        f'[plant]\nfmu = "{(dist / "HydraulicServo.fmu").as_posix()}"\n'
        '[connections]\nplant_to_controller = { y = "y" }\ncontroller_to_plant = { u = "u" }\n'
        '[reference]\nkind = "step"\nfinal = 1.0\n'
        f"[run]\nstop_time = 10.0\nstep_size = 1e-4\n{LOOSE}",
        "utf-8",
    )
    report = tmp_path / "r"
    cmd = Command(tmp_path, "regress", str(path), "--report-dir", str(report))
    _wait_for_worker(cmd, 1.5)
    cmd.proc.send_signal(signal.SIGINT)
    code, out, err = cmd.finish(60)
    assert code == 130, out + err
    assert err == (
        "mtn-fmu regress: interrupted (SIGINT): 0 of 1 scenarios run; "
        "summary.md and junit.xml written for them\n"
    )
    assert cmd.survivors() == [] and cmd.left_in_tmp() == []
    assert _suite(report).get("skipped") == "1"
    assert os.path.getsize(report / "summary.md") > 0


def test_a_signal_while_the_reports_are_written_leaves_none(fmus, tmp_path, capsys, monkeypatch):
    """SIGINT as the last report is written (no earlier signal): neither report is left (a
    summary.md without its junit.xml is no report), exit 130, one line saying so."""
    from mtn_fmu.studies import regress

    real = regress.RegressionReport.write

    def write(self, report_dir):
        real(self, report_dir)  # both written, then the signal
        raise KeyboardInterrupt

    monkeypatch.setattr(regress.RegressionReport, "write", write)
    path = _scenario(tmp_path, "good", fmus, "none")
    report = tmp_path / "r"
    code = main(["regress", str(path), "--report-dir", str(report)])
    out, err = capsys.readouterr()
    assert code == 130 and out == "", out + err
    assert err == (
        "mtn-fmu regress: interrupted (SIGINT) while writing the reports: none written; "
        "run the same command again\n"
    )
    assert sorted(p.name for p in report.iterdir()) == [OutputLock.NAME]
