"""One run of a study and the executors that run many: in supervised local worker
processes (one BLAS thread each) or on a Dask cluster (each run in a child process of its
Dask worker). ``mtn-fmu sweep`` and ``mtn-fmu margins`` run their tasks through
:func:`run_tasks`.

Every run is crash-isolated and timed: a worker killed by a signal (a segfault or
``abort()`` in an FMU's binary) makes its run ``crashed`` (with the signal's name), a run
with no result within its timeout (:func:`default_run_timeout`, or ``run_timeout``) is
killed and recorded ``timeout``; the worker is replaced and the other runs go on. A worker
ends with its parent, however the parent ends: it is killed by the parent's cleanup on an
interruption and, on Linux, by ``PR_SET_PDEATHSIG`` even when the parent is killed with
``SIGKILL``. Each worker's temporary files (the extracted FMUs) are in a directory of its
own, removed when it ends.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import dataclasses
import hashlib
import json
import multiprocessing
import multiprocessing.connection
import os
import pickle
import platform
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from threadpoolctl import threadpool_limits

from mtn_fmu.cosim import CosimulationError
from mtn_fmu.errors import InputError
from mtn_fmu.studies.scenario import (
    Scenario,
    run_scenario,
    scenario_metrics,
)

__all__ = [
    "CRASHED",
    "FAILED",
    "OK",
    "START_METHOD",
    "STATUSES",
    "TIMEOUT",
    "RunOutcome",
    "RunTask",
    "StudyInterrupted",
    "SweepError",
    "SweepRun",
    "check_run_timeout",
    "default_run_timeout",
    "execute_run",
    "execute_run_with_blobs",
    "run_tasks",
    "stop_on_signals",
]


#: A run's status: it ran (``ok``), it stopped with an error of its own (``failed``: the
#: co-simulation stopped, an FMU refused a value), its worker died (``crashed``: a signal
#: such as SIGSEGV or SIGABRT), or it had no result within its timeout (``timeout``).
OK, FAILED, CRASHED, TIMEOUT = "ok", "failed", "crashed", "timeout"
STATUSES = (OK, FAILED, CRASHED, TIMEOUT)

#: How local worker processes start (``multiprocessing``); ``None``: the platform default.
START_METHOD: str | None = None


class SweepError(InputError):
    """The sweep cannot start: no ``[sweep]`` table, or the output holds another sweep."""


@dataclass(frozen=True)
class SweepRun:
    """One point of the study: its index and the value of each swept parameter."""

    index: int
    values: tuple[tuple[str, float | int], ...]

    def __post_init__(self) -> None:
        if not (isinstance(self.index, int) and self.index >= 0):
            raise InputError(f"index must be an integer >= 0, got {self.index!r}")
        object.__setattr__(self, "values", tuple((str(k), v) for k, v in self.values))

    def describe(self) -> str:
        return ", ".join(f"{k}={v:.6g}" for k, v in self.values)


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for one run: the scenario with the run applied, the FMU files."""

    scenario: Scenario
    run: SweepRun
    controller_fmu: str
    plant_fmu: str

    def execute(self) -> RunOutcome:
        """Run it (in a worker): :func:`execute_run` (a subclass may return more)."""
        return execute_run(self)  # looked up at each call (tests replace it)


@dataclass(frozen=True)
class RunOutcome:
    """What a worker returns: status, metrics, message, where and how long it ran."""

    index: int
    status: str
    metrics: tuple[tuple[str, float], ...] = ()
    message: str = ""
    stopped_at: float | None = None
    wall_time: float = 0.0
    worker: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InputError(f"status must be one of {', '.join(STATUSES)}, got {self.status!r}")

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), allow_nan=True)

    @classmethod
    def from_json(cls, line: str) -> RunOutcome:
        d = json.loads(line)
        d["metrics"] = tuple((str(k), float(v)) for k, v in d["metrics"])
        return cls(**d)


# --------------------------------------------------------------------------------------
# running one


def execute_run(task: RunTask) -> RunOutcome:
    """Run one task (in whatever process): the co-simulation and its metrics.

    An error of the run itself (the co-simulation stopped, an FMU refused a value) is a
    ``failed`` outcome, not an exception.
    """

    t0 = time.perf_counter()
    worker = f"{platform.node()}:{os.getpid()}"
    try:
        result = run_scenario(task.scenario, task.controller_fmu, task.plant_fmu)
    except CosimulationError as exc:
        partial = exc.partial
        stopped = float(partial["time"][-1]) if partial is not None and len(partial) else None
        return RunOutcome(
            task.run.index, FAILED, (), str(exc), stopped, time.perf_counter() - t0, worker
        )
    except (ValueError, RuntimeError, OSError, ArithmeticError) as exc:  # incl. FmuLoadError
        return RunOutcome(
            task.run.index,
            FAILED,
            (),
            f"{type(exc).__name__}: {exc}",
            None,
            time.perf_counter() - t0,
            worker,
        )
    metrics = scenario_metrics(
        result.data, result.output_column, result.reference_column, task.scenario.control_output
    )
    return RunOutcome(
        task.run.index, OK, tuple(metrics.items()), "", None, time.perf_counter() - t0, worker
    )


_BLOB_LOCK = threading.Lock()
_BLOB_DIR: list[Path] = []  # this worker process's copies of the FMUs sent by a Dask client


def _materialize(blob: bytes, name: str) -> str:
    """Write an FMU received as bytes to this process's cache (once per content)."""
    digest = hashlib.sha256(blob).hexdigest()[:16]
    with _BLOB_LOCK:
        if not _BLOB_DIR:
            _BLOB_DIR.append(Path(tempfile.mkdtemp(prefix="mtn-fmu-sweep-")))
            atexit.register(shutil.rmtree, _BLOB_DIR[0], True)
        path = _BLOB_DIR[0] / digest / name
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".part")
            tmp.write_bytes(blob)
            os.replace(tmp, path)
    return str(path)


def execute_run_with_blobs(task: RunTask, controller: bytes, plant: bytes) -> RunOutcome:
    """:func:`execute_run` on a worker that gets the FMUs as bytes (a Dask worker)."""
    local = dataclasses.replace(
        task,
        controller_fmu=_materialize(controller, Path(task.controller_fmu).name),
        plant_fmu=_materialize(plant, Path(task.plant_fmu).name),
    )
    return execute_run(local)


def _failure(task: RunTask, message: str) -> RunOutcome:
    return RunOutcome(task.run.index, FAILED, (), message)


# --------------------------------------------------------------------------------------
# timeouts and signals

#: The wall time one communication step of a study's run should need at the most: that of
#: the slowest master, FMPy's Python loop over the Python controller FMU and a plant
#: (measured here: 6-9e-5 s per step, ``scenarios/paper_step.toml``; the native loop with
#: the native controller and the C servo plant: 3e-6 s).
STEP_COST = 1e-4
#: The default run timeout: ``max(TIMEOUT_FLOOR, TIMEOUT_FACTOR x steps x STEP_COST)``.
TIMEOUT_FLOOR, TIMEOUT_FACTOR = 60.0, 50.0


def default_run_timeout(task: RunTask) -> float:
    """The timeout of a run without ``run_timeout``: ``max(60 s, 50 x the wall time a run
    of its length should need)``, that time being its communication steps times
    :data:`STEP_COST` (1e-4 s). A 1 s run of steps of 1e-4 s: 60 s; 20 s of 1e-4 s: 100 s."""
    return max(TIMEOUT_FLOOR, TIMEOUT_FACTOR * task.scenario.run.steps * STEP_COST)


def check_run_timeout(run_timeout: float | None) -> float | None:
    """``run_timeout`` if it is ``None`` or a finite number of seconds > 0.

    Raises
    ------
    SweepError
        Otherwise (unusable input).
    """
    if run_timeout is None:
        return None
    if not (isinstance(run_timeout, int | float) and 0 < run_timeout < float("inf")):
        raise SweepError(f"the run timeout must be a number of seconds > 0, got {run_timeout!r}")
    return float(run_timeout)


class StudyInterrupted(KeyboardInterrupt):
    """A study stopped by SIGINT or SIGTERM (a ``KeyboardInterrupt``, so that whatever
    catches that still does): the signal, and once the study has written what it had,
    ``kept``: a sentence saying what was kept and how to resume."""

    def __init__(self, signum: int, kept: str = "") -> None:
        super().__init__(_signal_name(signum))
        self.signum = int(signum)
        self.kept = kept

    @property
    def exit_code(self) -> int:
        """``128 + signal``: 130 for SIGINT, 143 for SIGTERM (the shell's convention)."""
        return 128 + self.signum


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`StudyInterrupted` in the main
    thread; after the first, both are ignored until the block ends (the study cleans up
    and writes what it has undisturbed). The previous handlers are restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = (signal.SIGINT, signal.SIGTERM)

    def handler(signum: int, frame: object) -> None:
        for s in caught:
            signal.signal(s, signal.SIG_IGN)
        raise StudyInterrupted(signum)

    old = {s: signal.signal(s, handler) for s in caught}
    try:
        yield
    finally:
        for s, previous in old.items():
            signal.signal(s, previous)


# --------------------------------------------------------------------------------------
# worker processes

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_WORKER_PREFIX = "mtn-fmu-worker-"


def _die_with_parent(parent: int) -> None:
    """On Linux, have this process killed (SIGKILL) when its parent ends, however it ends
    (``prctl(PR_SET_PDEATHSIG)``); end now if the parent is already gone."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)


def _enter_worker(parent: int, tmp: str) -> None:
    """What a worker process does first: die with its parent; leave SIGINT to the parent
    (a terminal's Ctrl-C reaches the whole process group), SIGTERM ends it at once; keep
    its temporary files in ``tmp``; one BLAS thread (the processes are the parallelism:
    measured 5-10 % more runs per minute with 2 workers)."""
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ["TMPDIR"] = tmp
    tempfile.tempdir = tmp
    threadpool_limits(limits=1)


def _execute_guarded(task: RunTask) -> RunOutcome:
    try:
        return task.execute()
    except Exception as exc:  # any error of a run is its outcome, the study goes on
        return _failure(task, f"{type(exc).__name__}: {exc}")


def _worker_main(conn: Any, parent: int, tmp: str) -> None:
    """A local worker: runs the tasks it receives until it receives ``None``."""
    _enter_worker(parent, tmp)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(_execute_guarded(task))


def _death(exitcode: int | None) -> str:
    if exitcode is None:
        return "it stopped answering"
    if exitcode < 0:
        return f"killed by {_signal_name(-exitcode)}"
    return f"it exited with status {exitcode}"


def _crashed(task: RunTask, exitcode: int | None, elapsed: float, worker: str) -> RunOutcome:
    return RunOutcome(
        task.run.index,
        CRASHED,
        (),
        f"the worker process died during this run ({_death(exitcode)}) after {elapsed:.3g} s "
        "of wall time; the time it reached is unknown",
        None,
        elapsed,
        worker,
    )


def _timed_out(task: RunTask, timeout: float, worker: str) -> RunOutcome:
    return RunOutcome(
        task.run.index,
        TIMEOUT,
        (),
        f"no result within the run timeout of {timeout:g} s: the worker was killed "
        "(the time it reached is unknown)",
        None,
        timeout,
        worker,
    )


def _remove_stale_worker_dirs() -> None:
    """Remove the temporary directories of workers whose study was killed (SIGKILL)."""
    root = Path(tempfile.gettempdir())
    for path in root.glob(f"{_WORKER_PREFIX}*-*"):
        pid = path.name[len(_WORKER_PREFIX) :].partition("-")[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
        except OSError:  # another user's, alive
            continue


class _Worker:
    """One supervised local worker process, its pipe, and the run it is doing."""

    def __init__(self, ctx: Any) -> None:
        self.tmp = tempfile.mkdtemp(prefix=f"{_WORKER_PREFIX}{os.getpid()}-")
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main,
            args=(child, os.getpid(), self.tmp),
            daemon=True,
            name="mtn-fmu-worker",
        )
        try:
            self.process.start()
        except BaseException:
            self.conn.close()
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        finally:
            child.close()
        self.task: RunTask | None = None
        self.started = 0.0
        self.timeout = float("inf")
        self.closed = False

    @property
    def name(self) -> str:
        return f"{platform.node()}:{self.process.pid}"

    def give(self, task: RunTask, timeout: float) -> None:
        self.conn.send(task)
        self.task, self.started, self.timeout = task, time.monotonic(), timeout

    def result(self) -> RunOutcome | None:
        """The outcome it sent, or ``None`` if it died."""
        try:
            if self.conn.poll():
                return self.conn.recv()
        except (EOFError, OSError, pickle.UnpicklingError):
            pass
        return None

    def exitcode(self) -> int | None:
        """Its exit code once it has ended (``None`` if it does not end within 5 s)."""
        self.process.join(5.0)
        return self.process.exitcode

    def close(self, kill: bool) -> None:
        """End it (asked to, or killed) and remove its temporary directory."""
        if self.closed:
            return
        self.closed = True
        if not kill and self.process.is_alive():
            with contextlib.suppress(OSError):
                self.conn.send(None)
            self.process.join(5.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()
        shutil.rmtree(self.tmp, ignore_errors=True)


Sink = Callable[[RunOutcome], None]
Timeouts = Callable[[RunTask], float]


def _run_local(tasks: Sequence[RunTask], workers: int, sink: Sink, timeout_of: Timeouts) -> None:
    """At most ``workers`` supervised worker processes, one run each at a time.

    The processes start the platform's default way (``fork`` on Linux up to Python 3.13:
    no imports to redo, 0.07 s against 1.3 s for ``spawn`` with two workers here). A worker
    that dies or overruns its run's timeout is killed and replaced; its run is ``crashed``
    or ``timeout``. On any exception (an interruption, a failing ``sink``) every worker is
    killed before it propagates.
    """

    ctx = multiprocessing.get_context(START_METHOD)
    _remove_stale_worker_dirs()
    queue = deque(tasks)
    pool: list[_Worker] = []
    clean = False

    def start_next(worker: _Worker | None) -> None:
        if not queue:
            return
        if worker is None or not worker.process.is_alive():
            if worker is not None:
                pool.remove(worker)
                worker.close(kill=True)
            worker = _Worker(ctx)
            pool.append(worker)
        task = queue.popleft()
        try:
            worker.give(task, timeout_of(task))
        except OSError:  # it died between the check and the send: a fresh one
            pool.remove(worker)
            worker.close(kill=True)
            worker = _Worker(ctx)
            pool.append(worker)
            worker.give(task, timeout_of(task))

    try:
        for _ in range(min(workers, len(queue))):
            start_next(None)
        while True:
            busy = [w for w in pool if w.task is not None]
            if not busy:
                break
            wait_for = max(0.0, min(w.started + w.timeout for w in busy) - time.monotonic())
            handles = [w.conn for w in busy] + [w.process.sentinel for w in busy]
            ready = set(multiprocessing.connection.wait(handles, timeout=wait_for))
            for w in busy:
                task = w.task
                assert task is not None
                if w.conn in ready or w.process.sentinel in ready:
                    outcome = w.result()
                    if outcome is None:
                        elapsed = time.monotonic() - w.started
                        outcome = _crashed(task, w.exitcode(), elapsed, w.name)
                        pool.remove(w)
                        w.close(kill=True)
                elif time.monotonic() >= w.started + w.timeout:
                    outcome = _timed_out(task, w.timeout, w.name)
                    pool.remove(w)
                    w.close(kill=True)
                else:
                    continue
                w.task = None
                sink(outcome)
                start_next(None if w.closed else w)
        clean = True
    finally:
        for w in pool:
            w.close(kill=not clean)


def run_tasks(
    tasks: Sequence[RunTask],
    sink: Sink,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    run_timeout: float | None = None,
) -> None:
    """Execute ``tasks`` and hand each :class:`RunOutcome` to ``sink`` as it finishes: on
    the Dask cluster at ``scheduler``, else in ``workers`` local worker processes (default:
    the CPU count; one for ``workers=1``). Every run has a timeout: ``run_timeout``
    seconds, default :func:`default_run_timeout`. A run's failure, a crash of its worker,
    its timeout are outcomes; only an interruption (or a failing ``sink``) raises, after
    every worker has been ended."""
    workers = workers if workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise SweepError(f"workers must be >= 1, got {workers}")
    fixed = check_run_timeout(run_timeout)

    def timeout_of(task: RunTask) -> float:
        return fixed if fixed is not None else default_run_timeout(task)

    if not tasks:
        return
    if scheduler:
        from mtn_fmu.studies.runs_dask import run_dask

        run_dask(tasks, scheduler, sink, timeout_of)
    else:
        _run_local(tasks, min(workers, len(tasks)), sink, timeout_of)
