"""Studies survive crashing and hanging FMUs, signals and a second run (issue 27).

With the fault-injection plant ``FaultPlantC`` (``tests/fmus/build_fault_plant.py``) and the
native controller, ``mtn-fmu sweep`` and ``mtn-fmu margins`` run as subprocesses of the
test. Every one gets an environment variable of its own (:func:`_marked` finds the
processes that carry it, the workers included: they inherit it) and a private ``TMPDIR``,
so that a process outliving its command or a temporary directory left behind is seen.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import pytest
from fmus.build_fault_plant import FAULT_MODES, build_fault_plant_fmu

from controller_fmu.native.build import build_native_fmu, controller_model
from controller_fmu.native.toolchain import LINUX64
from mtn_fmu.errors import InputError
from mtn_fmu.outputs import OutputError
from mtn_fmu.studies.journal import Journal, JournalWarning
from mtn_fmu.studies.runs import (
    OK,
    TIMEOUT,
    RunOutcome,
    RunTask,
    SweepRun,
    default_run_timeout,
    run_tasks,
)
from mtn_fmu.studies.scenario import load_scenario
from mtn_fmu.studies.sweep import run_sweep

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG: Linux"
)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> tuple[Path, Path]:
    """The native controller (FMI 2.0) and ``FaultPlantC``, built once."""
    folder = tmp_path_factory.mktemp("fault_fmus")
    controller = build_native_fmu(controller_model(), folder, 2, platforms=(LINUX64,))
    return controller, build_fault_plant_fmu(folder)


def _study(path: Path, fmus: tuple[Path, Path], modes: list[int], fault_time: float) -> Path:
    """A grid over ``plant.fault_mode``: 0.03 s runs (300 steps) of a small step."""
    controller, plant = fmus
    path.write_text(
        f'[controller]\nfmu = "{controller.as_posix()}"\n'
        f'[plant]\nfmu = "{plant.as_posix()}"\n'
        f"[plant.parameters]\nfault_time = {fault_time!r}\n"
        '[connections]\nplant_to_controller = { piston_pos = "y" }\n'
        'controller_to_plant = { u = "valve_cmd" }\n'
        '[reference]\nkind = "step"\nfinal = 0.01\n'
        "[run]\nstop_time = 0.03\n"
        '[sweep]\nkind = "grid"\n[sweep.parameters]\n'
        f'"plant.fault_mode" = [{", ".join(f"{float(m)!r}" for m in modes)}]\n',
        "utf-8",
    )
    return path


class Command:
    """``python -m mtn_fmu.cli ARGS`` in a subprocess, marked, with a private TMPDIR."""

    def __init__(self, tmp_path: Path, *args: str, tmp: Path | None = None) -> None:
        self.marker = f"MTN_FAULTS_{uuid.uuid4().hex}"
        self.tmp = tmp or tmp_path / f"tmp-{self.marker[-8:]}"
        self.tmp.mkdir(exist_ok=True)
        env = {**os.environ, "TMPDIR": str(self.tmp), self.marker: "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mtn_fmu.cli", *args],
            env=env,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    def finish(self, timeout: float = 120.0) -> tuple[int, str, str]:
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


def _journal(out: Path) -> list[dict]:
    """Every line of ``runs.jsonl``, each a whole JSON record (fails on a torn line)."""
    text = (out / "runs.jsonl").read_text("utf-8")
    assert text == "" or text.endswith("\n")
    return [json.loads(line) for line in text.splitlines()]


def _table(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _wait_for_lines(out: Path, count: int, proc: subprocess.Popen, within: float = 60.0) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        path = out / "runs.jsonl"
        if path.is_file() and path.read_bytes().count(b"\n") >= count:
            return
        time.sleep(0.1)
    raise AssertionError(f"{count} runs not journaled within {within} s")


def _no_partial_files(out: Path) -> None:
    assert not [p.name for p in out.rglob("*.tmp")]  # atomic_write's temporary files
    assert not [p.name for p in out.glob(".plots-*")]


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


# --------------------------------------------------------------------------------------
# every fault in one sweep


def test_crashes_and_hangs_in_process(fmus, tmp_path, monkeypatch):
    """The API (the tests' quick check): 2 workers, a segfault, an abort and a hang."""
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    before = _children()
    study = _study(tmp_path / "s.toml", fmus, [0, 4, 3, 5, 0], 0.01)
    result = run_sweep(
        load_scenario(study), tmp_path / "out", workers=2, run_timeout=2, progress=False
    )
    assert [r["status"] for r in result.rows] == ["ok", "crashed", "crashed", "timeout", "ok"]
    assert "SIGSEGV" in result.rows[1]["message"] and "SIGABRT" in result.rows[2]["message"]
    assert (result.failed, result.crashed, result.timed_out) == (3, 2, 1)
    assert _children() == before  # every worker ended
    assert list(private.iterdir()) == []  # and its temporary directory removed
    _no_partial_files(tmp_path / "out")


@pytest.mark.slow
def test_each_fault_is_recorded_and_the_other_runs_complete(fmus, tmp_path):
    modes = ["none", "error", "nan", "abort", "segfault", "hang", "none"]
    study = _study(tmp_path / "faults.toml", fmus, [FAULT_MODES[m] for m in modes], 0.01)
    out = tmp_path / "out"
    args = ("sweep", str(study), "--output-dir", str(out), "--workers", "2", "--no-progress")
    t0 = time.monotonic()
    cmd = Command(tmp_path, *args, "--run-timeout", "3")
    code, stdout, stderr = cmd.finish()
    took = time.monotonic() - t0
    assert code == 1, stderr
    assert "Traceback" not in stderr
    assert "7 of 7 runs done, complete: 5 failed (2 crashed, 1 timeout)" in stdout
    rows = _table(out)
    assert [r["status"] for r in rows] == [
        "ok", "failed", "failed", "crashed", "crashed", "timeout", "ok"
    ]  # fmt: skip
    assert "fault mode 1 at t = 0.01" in rows[1]["message"]  # the FMU's own message
    assert rows[1]["stopped_at"] == "0.01"
    assert "fault mode 2" in rows[2]["message"]  # NaN outputs: the controller refused them
    assert "killed by SIGABRT" in rows[3]["message"]
    assert "killed by SIGSEGV" in rows[4]["message"]
    assert "run timeout of 3 s" in rows[5]["message"]
    assert 3.0 <= took < 60.0
    for r in (rows[0], rows[6]):  # the runs after the crashes ran in fresh workers
        assert float(r["RMSE"]) < 0.01 and r["message"] == ""
    workers = {rec["worker"] for rec in _journal(out)}
    assert len(workers) >= 4  # two crashed and one killed at its timeout were replaced
    assert cmd.survivors() == []
    assert cmd.left_in_tmp() == []
    _no_partial_files(out)
    summary = (out / "summary.md").read_text("utf-8")
    assert "5 failed (2 crashed, 1 timeout)" in summary and "SIGSEGV" in summary

    # the same command again redoes the crashed and timed-out runs, only them
    again = Command(tmp_path, *args, "--run-timeout", "2")
    code, stdout, stderr = again.finish()
    assert code == 1
    assert "redoing the run(s) recorded 2 crashed, 1 timeout" in stderr
    assert "7 of 7 runs done" in stdout and "3 run(s) now" in stdout
    assert [r["status"] for r in _table(out)][3:6] == ["crashed", "crashed", "timeout"]
    assert len(_journal(out)) == 7  # the journal holds each run once
    assert again.survivors() == [] and again.left_in_tmp() == []


# --------------------------------------------------------------------------------------
# signals


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_keeps_the_runs_done_and_resumes(fmus, tmp_path, signum):
    study = _study(tmp_path / "hang.toml", fmus, [0, 0, 5, 5], 0.0)
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.md").write_text("4 of 4 runs done, complete: 0 failed\n")  # an old verdict
    args = ("sweep", str(study), "--output-dir", str(out), "--workers", "2", "--no-progress")
    cmd = Command(tmp_path, *args, "--run-timeout", "60")
    _wait_for_lines(out, 2, cmd.proc)  # the two good runs are done, two workers hang
    assert not (out / "summary.md").exists()  # removed when the run started

    if signum == signal.SIGTERM:  # meanwhile, a second sweep into the directory refuses
        second = Command(tmp_path, *args)
        code, _, stderr = second.finish()
        assert code == 2, stderr
        assert f"in use by another mtn-fmu run (pid {cmd.proc.pid})" in stderr
        assert len(_journal(out)) == 2  # and changed nothing

    cmd.proc.send_signal(signum)
    code, stdout, stderr = cmd.finish(timeout=30)
    assert code == 128 + signum
    assert stderr.strip().splitlines() == [
        f"mtn-fmu sweep: interrupted ({signum.name}): 2 of 4 runs kept in "
        f"{out / 'runs.jsonl'}, results.csv and summary.md written for them; run the same "
        "command again to resume"
    ]
    assert cmd.survivors() == [] and cmd.left_in_tmp() == []
    assert [r["status"] for r in _table(out)] == ["ok", "ok"]
    assert "2 of 4 runs done, incomplete (2 to go)" in (out / "summary.md").read_text()
    _no_partial_files(out)

    resumed = Command(tmp_path, *args, "--run-timeout", "1")
    code, stdout, stderr = resumed.finish()
    assert code == 1, stderr
    assert "4 of 4 runs done, complete: 2 failed (2 timeout)" in stdout
    assert "2 run(s) now" in stdout  # the two kept runs were not redone
    assert [r["status"] for r in _table(out)] == ["ok", "ok", "timeout", "timeout"]
    assert resumed.survivors() == [] and resumed.left_in_tmp() == []


@pytest.mark.slow
def test_sigkill_of_the_sweep_ends_its_workers(fmus, tmp_path):
    study = _study(tmp_path / "hang.toml", fmus, [0, 5, 5], 0.0)
    out = tmp_path / "out"
    args = ("sweep", str(study), "--output-dir", str(out), "--workers", "2", "--no-progress")
    cmd = Command(tmp_path, *args)
    _wait_for_lines(out, 1, cmd.proc)
    time.sleep(0.5)  # both workers in a hanging run
    assert len(_marked(cmd.marker)) == 3  # the sweep and its two workers
    cmd.proc.kill()
    cmd.finish()
    assert cmd.survivors() == []  # PR_SET_PDEATHSIG: the workers died with it
    assert [p.name.startswith("mtn-fmu-worker-") for p in cmd.tmp.iterdir()] == [True, True]
    # the next sweep removes what the killed one left (its workers' directories), resumes it
    again = Command(tmp_path, *args, "--run-timeout", "1", tmp=cmd.tmp)
    code, stdout, _ = again.finish()
    assert code == 1 and "3 of 3 runs done" in stdout and "2 run(s) now" in stdout
    assert again.survivors() == [] and again.left_in_tmp() == []


# --------------------------------------------------------------------------------------
# margins


def _margins(fmus: tuple[Path, Path], out: Path, runs: int, *more: str) -> tuple[str, ...]:
    """``mtn-fmu margins --quick`` of the native controller on ``FaultPlantC``."""
    controller, plant = fmus
    return (
        "margins", "--controller", str(controller), "--plant", str(plant),
        "--feedback", "piston_pos->y", "--drive", "u->valve_cmd", "--quick",
        "--runs", str(runs), "--workers", "2", "--no-progress", "--output-dir", str(out), *more,
    )  # fmt: skip


@pytest.mark.slow
def test_margins_records_crashes_and_goes_on(fmus, tmp_path):
    out = tmp_path / "m"
    args = _margins(fmus, out, 1, "--set-plant", "fault_mode=4", "--set-plant", "fault_time=0.5")
    cmd = Command(tmp_path, *args)
    code, stdout, stderr = cmd.finish()
    assert code == 1, stderr
    assert "Traceback" not in stderr
    with (out / "margins.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(r["passed"] == "0" for r in rows)
    assert all("crashed: " in r["failures"] and "SIGSEGV" in r["failures"] for r in rows)
    assert len(_journal(out)) == len(rows)
    assert "run(s) miss a target" in stdout
    assert cmd.survivors() == [] and cmd.left_in_tmp() == []
    _no_partial_files(out)


@pytest.mark.slow
def test_margins_interrupted_keeps_its_runs_and_resumes(fmus, tmp_path):
    out = tmp_path / "m"
    args = _margins(fmus, out, 20)
    cmd = Command(tmp_path, *args)
    _wait_for_lines(out, 6, cmd.proc)
    cmd.proc.send_signal(signal.SIGINT)
    code, _, stderr = cmd.finish(timeout=30)
    assert code == 130
    [line] = stderr.strip().splitlines()
    assert line.startswith("mtn-fmu margins: interrupted (SIGINT): ")
    assert "run the same command again to resume" in line
    assert cmd.survivors() == [] and cmd.left_in_tmp() == []
    kept = _journal(out)
    assert f"{len(kept)} of " in line
    with (out / "margins.csv").open(encoding="utf-8", newline="") as f:
        assert len(list(csv.DictReader(f))) == len(kept)
    assert "**Incomplete**" in (out / "margins.md").read_text("utf-8")

    again = Command(tmp_path, *args)
    code, _, stderr = again.finish()
    assert code in (0, 1), stderr
    done = _journal(out)
    assert done[: len(kept)] == kept  # the runs kept were not redone
    assert len({r["index"] for r in done}) == len(done)
    with (out / "margins.csv").open(encoding="utf-8", newline="") as f:
        assert len(list(csv.DictReader(f))) == len(done)
    assert "Incomplete" not in (out / "margins.md").read_text("utf-8")
    assert again.survivors() == [] and again.left_in_tmp() == []


# --------------------------------------------------------------------------------------
# outputs and the journal


def test_unwritable_output_dir_is_unusable_input(fmus, tmp_path):
    study = _study(tmp_path / "ok.toml", fmus, [0], 0.0)
    blocker = tmp_path / "file"
    blocker.write_text("")
    cmd = Command(tmp_path, "sweep", str(study), "--output-dir", str(blocker / "out"))
    code, _, stderr = cmd.finish()
    assert code == 2 and "is not writable" in stderr


def test_journal_lines_are_whole(tmp_path, monkeypatch):
    journal = Journal(tmp_path, "study.json", "study")
    journal.open("f1", {})
    journal.append(RunOutcome(0, OK, (("RMSE", 0.5),), "", None, 0.1, "here:1"))

    real_write = os.write

    def full(fd: int, data: bytes) -> int:  # the disk fills up half-way through the line
        return real_write(fd, data[: len(data) // 2])

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(OutputError, match="the disk is full"):
        journal.append(RunOutcome(1, TIMEOUT, (), "x", None, 3.0, "here:2"))
    monkeypatch.undo()
    journal.close()
    with pytest.warns(JournalWarning, match="1 line"):
        done = Journal(tmp_path, "study.json", "study").open("f1", {})
    assert list(done) == [0] and done[0].metrics == (("RMSE", 0.5),)
    assert (tmp_path / "runs.jsonl").read_text().count("\n") == 1  # the torn line dropped
    with pytest.raises(InputError, match="another study"):
        Journal(tmp_path, "study.json", "study").open("f2", {})


@pytest.mark.slow
def test_dask_crash_takes_no_worker_down(fmus, tmp_path):
    """On a LocalCluster of two workers, a segfaulting run is ``crashed`` (in its child
    process), not retried, the other runs complete and both workers live on."""
    distributed = pytest.importorskip("distributed")
    study = _study(tmp_path / "s.toml", fmus, [0, 4, 0, 0, 4, 0], 0.01)
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        with distributed.Client(cluster) as client:
            client.wait_for_workers(2)
            workers = set(client.scheduler_info()["workers"])
            result = run_sweep(
                load_scenario(study),
                tmp_path / "out",
                scheduler=cluster.scheduler_address,
                run_timeout=120,
                progress=False,
            )
            assert set(client.scheduler_info()["workers"]) == workers  # none died
    finally:
        cluster.close()
    statuses = [r["status"] for r in result.rows]
    assert statuses == ["ok", "crashed", "ok", "ok", "crashed", "ok"]
    assert all("killed by SIGSEGV" in result.rows[i]["message"] for i in (1, 4))


def test_default_run_timeout(fmus, tmp_path):
    scenario = load_scenario(_study(tmp_path / "s.toml", fmus, [0], 0.0))
    task = RunTask(scenario, SweepRun(0, ()), str(fmus[0]), str(fmus[1]))
    assert default_run_timeout(task) == 60.0  # 300 steps: the floor
    long = RunTask(scenario.with_changes(stop_time=20.0), task.run, *map(str, fmus))
    assert default_run_timeout(long) == pytest.approx(50 * 2e5 * 1e-4)  # 100 s
    for bad in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="run timeout must be a number of seconds > 0"):
            run_tasks([task], lambda outcome: None, run_timeout=bad)
