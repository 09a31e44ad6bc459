"""The Dask executor of :func:`mtn_fmu.studies.runs.run_tasks`: each run in a child process
of its Dask worker (kept for the worker thread's next runs, replaced after a crash or a
timeout), so that a crashing FMU never takes a Dask worker down, nor is its run retried on
the other workers until all are dead (the default ``distributed.scheduler.allowed-failures``
of 3 would); runs are submitted with ``retries=0``."""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import multiprocessing.connection
import os
import pickle
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from mtn_fmu.studies.runs import (
    _WORKER_PREFIX,
    CRASHED,
    RunOutcome,
    RunTask,
    Sink,
    SweepError,
    Timeouts,
    _crashed,
    _enter_worker,
    _execute_guarded,
    _materialize,
    _remove_stale_worker_dirs,
    _timed_out,
)

__all__ = ["execute_run_isolated", "run_dask", "run_in_child"]


def _child_main() -> None:
    """A Dask worker's run process: ``argv`` = its parent's pid, its temporary directory,
    the file descriptors it reads tasks from and writes outcomes to (pickled frames)."""
    parent, tmp = int(sys.argv[1]), sys.argv[2]
    _enter_worker(parent, tmp)
    tasks = multiprocessing.connection.Connection(int(sys.argv[3]), writable=False)
    outcomes = multiprocessing.connection.Connection(int(sys.argv[4]), readable=False)
    while True:
        try:
            task = tasks.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        outcomes.send(_execute_guarded(task))


class _Child:
    """A run process of a Dask worker (a new interpreter: a Dask worker is a daemonic
    process, which ``multiprocessing`` does not let have children), kept for the runs of
    one thread of the worker; replaced after a crash or a timeout."""

    def __init__(self) -> None:
        _remove_stale_worker_dirs()
        self.tmp = tempfile.mkdtemp(prefix=f"{_WORKER_PREFIX}{os.getpid()}-")
        task_r, task_w = os.pipe()
        out_r, out_w = os.pipe()
        code = "from mtn_fmu.studies.runs_dask import _child_main; _child_main()"
        args = [sys.executable, "-c", code, str(os.getpid()), self.tmp, str(task_r), str(out_w)]
        try:
            self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, pass_fds=(task_r, out_w))
        except BaseException:
            for fd in (task_r, task_w, out_r, out_w):
                os.close(fd)
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        finally:
            with contextlib.suppress(OSError):
                os.close(task_r)
                os.close(out_w)
        self.tasks = multiprocessing.connection.Connection(task_w, readable=False)
        self.outcomes = multiprocessing.connection.Connection(out_r, writable=False)
        self.worker = f"{platform.node()}:{self.proc.pid}"

    def run(self, task: RunTask, timeout: float) -> tuple[RunOutcome, bool]:
        """The run's outcome, and whether this process lives on."""
        t0 = time.monotonic()
        try:
            self.tasks.send(task)
            if self.outcomes.poll(timeout):
                return self.outcomes.recv(), True
        except (EOFError, OSError, pickle.UnpicklingError):  # it died
            try:
                code = self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                code = None
            return _crashed(task, code, time.monotonic() - t0, self.worker), False
        return _timed_out(task, timeout, self.worker), False

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.tasks.send(None)
        try:
            self.proc.wait(2.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.tasks.close()
        self.outcomes.close()
        shutil.rmtree(self.tmp, ignore_errors=True)


_CHILDREN: dict[int, _Child] = {}  # by thread: the run process of each of this worker's threads


def _close_children() -> None:
    for child in list(_CHILDREN.values()):
        child.close()
    _CHILDREN.clear()


atexit.register(_close_children)


def run_in_child(task: RunTask, timeout: float) -> RunOutcome:
    """:func:`execute_run` in a child process of this one, killed after ``timeout``
    seconds: its crash or hang is the run's outcome, this process lives on. The child (a
    new interpreter: its imports take a second or two) serves this thread's next runs."""
    key = threading.get_ident()
    child = _CHILDREN.get(key)
    if child is None or child.proc.poll() is not None:
        if child is not None:
            child.close()
        child = _CHILDREN[key] = _Child()
    try:
        outcome, alive = child.run(task, timeout)
    except BaseException:
        alive = False
        raise
    finally:
        if not alive:
            child.proc.kill()
            child.close()
            del _CHILDREN[key]
    return outcome


def execute_run_isolated(
    task: RunTask, controller: bytes, plant: bytes, timeout: float
) -> RunOutcome:
    """On a Dask worker: the FMUs from bytes, the run in a child process of its own
    (:func:`run_in_child`), so that a crashing FMU never takes the worker down (nor Dask's
    retries on other workers, nor the runs the worker holds)."""
    local = dataclasses.replace(
        task,
        controller_fmu=_materialize(controller, Path(task.controller_fmu).name),
        plant_fmu=_materialize(plant, Path(task.plant_fmu).name),
    )
    return run_in_child(local, timeout)


def run_dask(tasks: Sequence[RunTask], scheduler: str, sink: Sink, timeout_of: Timeouts) -> None:
    """On a ``dask.distributed`` cluster: the FMUs are scattered once as bytes; each run in
    a child process of its worker, not retried (``retries=0``). A run Dask itself loses
    (its worker lost for another reason) is ``crashed``: the next invocation redoes it."""
    from distributed import Client, as_completed

    try:
        client = Client(scheduler)  # waits distributed.comm.timeouts.connect (Dask config)
    except OSError as exc:  # refused, unreachable, timed out
        raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
    with client:
        first = tasks[0]
        blobs = {
            "controller": client.scatter(Path(first.controller_fmu).read_bytes(), broadcast=True),
            "plant": client.scatter(Path(first.plant_fmu).read_bytes(), broadcast=True),
        }
        futures = {
            client.submit(
                execute_run_isolated,
                task,
                blobs["controller"],
                blobs["plant"],
                timeout_of(task),
                pure=False,
                retries=0,
            ): task
            for task in tasks
        }
        try:
            for fut in as_completed(futures):
                task = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # e.g. KilledWorker: recorded, the study goes on
                    outcome = RunOutcome(
                        task.run.index, CRASHED, (), f"lost by Dask: {type(exc).__name__}: {exc}"
                    )
                sink(outcome)
        except BaseException:
            client.cancel(list(futures))
            raise
