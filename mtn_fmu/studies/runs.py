"""One run of a study and the executors that run many: in this process, in local worker
processes (one BLAS thread each; a dead worker fails only its run), or on a Dask cluster.
``mtn-fmu sweep`` and ``mtn-fmu margins`` run their tasks through :func:`run_tasks`."""

from __future__ import annotations

import atexit
import dataclasses
import hashlib
import json
import multiprocessing
import os
import platform
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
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
    "FAILED",
    "OK",
    "START_METHOD",
    "RunOutcome",
    "RunTask",
    "SweepError",
    "SweepRun",
    "execute_run",
    "execute_run_with_blobs",
    "run_tasks",
]


OK, FAILED = "ok", "failed"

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
        if self.status not in (OK, FAILED):
            raise InputError(f"status must be ok or failed, got {self.status!r}")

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
# executors


Sink = Callable[[RunOutcome], None]


def _run_serial(tasks: Sequence[RunTask], sink: Sink) -> None:
    for task in tasks:
        sink(execute_run(task))


def _init_worker() -> None:
    """A local worker: one BLAS thread (as Dask's workers), the processes are the parallelism.

    NumPy's and SciPy's OpenBLAS otherwise keep a pool of threads per process that compete
    with the other worker (measured: 5-10 % more runs per minute with 2 workers).
    """

    threadpool_limits(limits=1)


def _run_local(tasks: Sequence[RunTask], workers: int, sink: Sink) -> None:
    """Worker processes, at most ``2 workers`` runs in flight.

    The processes start the platform's default way (``fork`` on Linux up to Python 3.13:
    no imports to redo, 0.07 s against 1.3 s for ``spawn`` with two workers here).

    A worker that dies (a crash in an FMU's binary) breaks the pool: the runs then in
    flight are retried one by one in a pool of their own, so only the culprit fails.
    """

    ctx = multiprocessing.get_context(START_METHOD)

    def harvest(fut: Any, task: RunTask) -> bool:
        """Sink the run's outcome; False if the pool broke under it."""
        try:
            sink(fut.result())
        except BrokenProcessPool:
            return False
        except Exception as exc:  # any error of a run is recorded, the sweep goes on
            sink(_failure(task, f"{type(exc).__name__}: {exc}"))
        return True

    queue = list(tasks)
    broken: list[RunTask] = []
    while queue:
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker) as pool:
            in_flight: dict[Any, RunTask] = {}
            try:
                intact = True
                while intact and (queue or in_flight):
                    while queue and len(in_flight) < 2 * workers:
                        try:
                            fut = pool.submit(execute_run, queue[0])
                        except BrokenProcessPool:
                            intact = False
                            break
                        in_flight[fut] = queue.pop(0)
                    if intact:
                        finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                    else:  # the pool broke: collect what finished, retry the rest
                        finished = set(in_flight)
                    for fut in sorted(finished, key=lambda f: in_flight[f].run.index):
                        task = in_flight.pop(fut)
                        if not harvest(fut, task):
                            intact = False
                            broken.append(task)
                if not intact:
                    wait(in_flight)
                    for fut, task in sorted(in_flight.items(), key=lambda i: i[1].run.index):
                        if not harvest(fut, task):
                            broken.append(task)
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    for task in sorted(broken, key=lambda t: t.run.index):  # one at a time, alone
        with ProcessPoolExecutor(1, mp_context=ctx, initializer=_init_worker) as pool:
            fut = pool.submit(execute_run, task)
            wait([fut])
            if not harvest(fut, task):
                sink(_failure(task, "the worker process died during this run"))


def run_tasks(
    tasks: Sequence[RunTask],
    sink: Sink,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
) -> None:
    """Execute ``tasks`` and hand each :class:`RunOutcome` to ``sink`` as it finishes: on
    the Dask cluster at ``scheduler``, else in ``workers`` local processes (default: the CPU
    count), or in this process for one worker or one task. A run's failure, even a crash
    of its worker, is an outcome; only an interruption (or a failing ``sink``) raises."""
    workers = workers if workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise SweepError(f"workers must be >= 1, got {workers}")
    if scheduler:
        _run_dask(tasks, scheduler, sink)
    elif workers == 1 or len(tasks) <= 1:
        _run_serial(tasks, sink)
    else:
        _run_local(tasks, min(workers, len(tasks)), sink)


def _run_dask(tasks: Sequence[RunTask], scheduler: str, sink: Sink) -> None:
    """On a ``dask.distributed`` cluster: the FMUs are scattered once as bytes."""
    from distributed import Client, as_completed

    if not tasks:
        return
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
                execute_run_with_blobs, task, blobs["controller"], blobs["plant"], pure=False
            ): task
            for task in tasks
        }
        try:
            for fut in as_completed(futures):
                task = futures[fut]
                try:
                    sink(fut.result())
                except Exception as exc:  # e.g. KilledWorker: recorded, the sweep goes on
                    sink(_failure(task, f"{type(exc).__name__}: {exc}"))
        except BaseException:
            client.cancel(list(futures))
            raise
