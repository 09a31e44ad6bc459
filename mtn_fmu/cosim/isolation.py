"""Runs in a child process (:func:`run_isolated`): an FMU that crashes (a segmentation
fault, ``abort()``) or hangs takes the child down, not the tool.

The child is forked (the FMUs are loaded in it only) and runs under its own
:class:`~mtn_fmu.cosim.guard.RunGuard`, whose :meth:`~ChildGuard.array` maps the
co-simulation's result arrays onto files of the parent's scratch folder: the loop writes
its points straight into them, so whatever the child completed survives its death and the
parent reads it back (:class:`Outcome`). What the child is doing (the tune's stage, a plant
experiment and its plant time) is kept the same way, for the parent's message.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.cosim.guard import GRACE, Interrupted, RunGuard, RunRecord, default_timeout
from mtn_fmu.errors import InputError, MTNError, RunError
from mtn_fmu.outputs import OutputError, atomic_write

__all__ = [
    "ChildGuard",
    "IsolatedRunError",
    "Outcome",
    "kept_csv",
    "run_isolated",
    "write_result_csv",
]

T = TypeVar("T")


@dataclass(frozen=True)
class Outcome:
    """Where an isolated run was when it ended without a result: ``stage`` and ``phase``
    (``"checking at 3 rad/s ..."``, ``"plant experiment 2"`` or ``"co-simulation"``, empty
    when not told), the FMU it was in (``"plant"`` or ``"controller"``, a co-simulation's
    only), the plant time ``t`` it had reached (``None`` unknown), and the co-simulation's
    complete points (``None`` when no co-simulation ran)."""

    stage: str
    phase: str
    role: str
    t: float | None
    partial: NDArray[np.void] | None

    def where(self) -> str:
        """``"in plant experiment 2 at t = 0.3 s (experiments)"``-like text (empty when
        nothing is known)."""
        text = f"in {self.phase}" if self.phase else ""
        if self.t is not None and np.isfinite(self.t):
            text = f"{text} at t = {self.t:.6g} s".lstrip()
        stage = self.stage.rstrip(" .")
        return f"{text} ({stage})".lstrip() if stage else text


class IsolatedRunError(RunError):
    """The child of :func:`run_isolated` died by a signal (``signum``; ``kind`` "crash"), or
    was killed past its wall-time bound (``kind`` "timeout", after ``seconds``)."""

    def __init__(self, kind: str, signum: int, seconds: float, outcome: Outcome) -> None:
        from mtn_fmu.cosim.guard import signal_name

        who = f"the {outcome.role} FMU" if outcome.role else "an FMU"
        where = outcome.where()
        if kind == "crash":
            text = f"{who} crashed ({signal_name(signum)}) {where}".rstrip()
        else:
            text = (
                f"no result within {seconds:.3g} s (the wall-time bound, --timeout): {who} "
                f"still running {where}".rstrip()
                + ", killed"
            )
        super().__init__(text)
        self.kind, self.signum, self.seconds, self.outcome = kind, signum, seconds, outcome


class ChildGuard(RunGuard):
    """The guard of the child: signals as in-process; the result arrays, the record's
    layout and the child's whereabouts in files of ``folder``."""

    def __init__(self, folder: Path, send: Any) -> None:
        super().__init__(timeout=float("inf"))
        self.folder, self.send = folder, send
        self.stage = ""
        self._arrays = 0
        self.clock = np.memmap(folder / "clock.f8", dtype=np.float64, mode="w+", shape=(1,))
        self.clock[0] = np.nan

    def array(self, name: str, shape: tuple[int, int]) -> NDArray[np.float64]:
        self._arrays += 1
        path = self.folder / f"{name}-{self._arrays}.f8"
        out = np.memmap(path, dtype=np.float64, mode="w+", shape=shape)
        out[:] = np.nan
        return out  # type: ignore[return-value]

    def attach(self, record: RunRecord) -> None:
        super().attach(record)
        keep = {Path(a.filename).name for a in (record.plant_rows, record.ctrl_rows)}  # type: ignore[attr-defined]
        for old in self.folder.glob("*-*.f8"):  # an earlier run's (a tune runs many)
            if old.name not in keep:
                old.unlink(missing_ok=True)
        layout = {
            "columns": record.columns,
            "plant_out": record.plant_out,
            "ctrl_out": record.ctrl_out,
            "times": record.times.tolist(),
            "refs": np.asarray(record.refs, dtype=float).tolist(),
            "plant": Path(record.plant_rows.filename).name,  # type: ignore[attr-defined]
            "controller": Path(record.ctrl_rows.filename).name,  # type: ignore[attr-defined]
        }
        tmp = self.folder / "record.json.tmp"
        tmp.write_text(json.dumps(layout))
        os.replace(tmp, self.folder / "record.json")
        self.send.send(("points", len(record.times)))

    def note(self, phase: str, t: float | None = None) -> None:
        self.phase = phase
        self.clock[0] = np.nan if t is None else t
        tmp = self.folder / "phase.json.tmp"
        tmp.write_text(json.dumps([self.stage, phase]))
        os.replace(tmp, self.folder / "phase.json")

    def say(self, text: str) -> None:
        """A progress line: printed, and kept as the child's stage."""
        self.stage = stage_name(self.stage, text)
        self.note("")
        print(text, file=sys.stderr, flush=True)


class _InProcessGuard(RunGuard):
    """Where a process cannot fork: the run in this process under a guard (signals and the
    wall-time bound as for ``cosim``; no crash containment)."""

    def __init__(self, folder: Path, timeout: float | None) -> None:
        super().__init__(timeout)
        self.folder = folder

    def say(self, text: str) -> None:
        self.phase = stage_name(self.phase, text)
        print(text, file=sys.stderr, flush=True)


def stage_name(previous: str, line: str) -> str:
    """The stage a progress line names, for a message that says where a run ended: the words
    before its ``:``, `` ...`` or ``[times]``; an indented line is a detail of the stage
    before it."""
    if line[:1].isspace():
        return previous
    return re.split(r":| \.\.\.| \[", line, maxsplit=1)[0].strip() or previous


def _outcome(folder: Path) -> Outcome:
    """What the child left in ``folder``."""
    stage, phase = "", ""
    try:
        stage, phase = json.loads((folder / "phase.json").read_text())
    except (OSError, ValueError):
        pass
    clock = None
    try:
        value = float(np.fromfile(folder / "clock.f8", dtype=np.float64, count=1)[0])
        clock = value if np.isfinite(value) else None
    except (OSError, IndexError):
        pass
    record = None
    try:
        layout = json.loads((folder / "record.json").read_text())
        n = len(layout["times"])
        arrays = [
            np.fromfile(folder / layout[k], dtype=np.float64).reshape(n, -1)
            for k in ("plant", "controller")
        ]
        record = RunRecord(
            layout["columns"],
            layout["plant_out"],
            layout["ctrl_out"],
            np.asarray(layout["times"]),
            np.asarray(layout["refs"]),
            *arrays,
        )
    except (OSError, ValueError, KeyError):
        pass
    if record is not None and phase == "co-simulation":
        role, t = record.position()
        return Outcome(stage, "a co-simulation" if stage else "", role, t, record.partial())
    return Outcome(stage, phase, "plant" if phase else "", clock, None)


def _child(target: Callable[[ChildGuard], Any], folder: Path, send: Any) -> None:
    code = 0
    # a process group of its own: killed, it takes what it started (a compiler) with it;
    # the parent passes SIGINT and SIGTERM on
    os.setpgid(0, 0)
    try:
        with ChildGuard(folder, send) as guard:
            try:
                send.send(("result", target(guard)))
            except Interrupted as exc:
                send.send(("interrupted", exc.signum))
                code = exc.exit_code
            except MTNError as exc:
                send.send(("error", _describe(exc)))
    except BaseException:  # a bug: its traceback to the parent
        try:
            send.send(("bug", traceback.format_exc()))
        except Exception:
            pass
    finally:
        try:
            send.close()
        finally:
            os._exit(code)


def _describe(exc: MTNError) -> tuple[str, str, str, dict[str, Any]]:
    """An exception as plain data (some project exceptions do not pickle)."""
    extra: dict[str, Any] = {}
    if hasattr(exc, "partial"):
        extra["partial"] = exc.partial
    if hasattr(exc, "log"):
        extra["log"] = list(exc.log)
    return type(exc).__module__, type(exc).__qualname__, str(exc), extra


def _rebuild(described: tuple[str, str, str, dict[str, Any]]) -> MTNError:
    module, name, message, extra = described
    import importlib

    try:
        cls = getattr(importlib.import_module(module), name)
        if "partial" in extra and "log" in extra:
            return cls(message, extra["partial"], extra["log"])
        return cls(message)
    except Exception:  # a class that cannot be remade: its kind
        return RunError(message) if "Input" not in name else InputError(message)


def run_isolated(
    target: Callable[[ChildGuard], T],
    timeout: float | None = None,
    grace: float = GRACE,
) -> T:
    """``target(guard)`` in a forked child process; its result (pickled back).

    Parameters
    ----------
    target : callable
        Runs in the child under a :class:`ChildGuard` (given as its argument).
    timeout : float or None
        Wall-time bound in seconds: past it the child is killed (SIGKILL). ``None``:
        :func:`~mtn_fmu.cosim.guard.default_timeout` of the points of the child's
        co-simulation, once it has told them (60 s until then).
    grace : float
        After a signal, how long the child has to end itself before it is killed.

    Raises
    ------
    Interrupted
        SIGINT or SIGTERM (passed on to the child), with the co-simulation's complete points.
    IsolatedRunError
        The child died by a signal, or was killed on the wall-time bound.
    MTNError
        What the child raised (remade here).
    """
    folder = Path(tempfile.mkdtemp(prefix="mtn-fmu-isolated-"))
    try:
        return _run(target, timeout, grace, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _run(target: Callable[[ChildGuard], T], timeout: float | None, grace: float, folder: Path) -> T:
    if "fork" not in multiprocessing.get_all_start_methods():  # Windows: in-process, guarded
        with _InProcessGuard(folder, timeout) as guard:
            return target(guard)  # type: ignore[arg-type]
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(target, folder, send), name="mtn-fmu-run")
    start = time.monotonic()
    bound = timeout if timeout is not None else default_timeout(0)
    child.start()
    send.close()
    message: tuple[Any, ...] | None = None
    try:
        while message is None:
            if receive.poll(0.05):
                try:
                    got = receive.recv()
                except EOFError:  # the child is gone without a word
                    child.join()
                    break
                if got[0] == "points":
                    if timeout is None:
                        bound = default_timeout(got[1])
                    continue
                message = got
                child.join()
            elif not child.is_alive():
                if receive.poll(0):
                    continue
                child.join()
                break
            elif time.monotonic() - start > bound:
                _kill(child)
                raise IsolatedRunError("timeout", signal.SIGKILL, bound, _outcome(folder))
    except Interrupted as exc:
        _stop_child(child, exc.signum, grace)
        raise _interrupted(exc.signum, folder) from None
    finally:
        receive.close()
    if message is None:
        code = child.exitcode or 0
        signum = -code if code < 0 else signal.SIGKILL
        if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):  # ended by a signal itself
            raise _interrupted(code - 128, folder)
        raise IsolatedRunError("crash", signum, 0.0, _outcome(folder))
    kind = message[0]
    if kind == "result":
        return message[1]
    if kind == "interrupted":
        raise _interrupted(message[1], folder)
    if kind == "error":
        raise _rebuild(message[1])
    raise RuntimeError(f"the isolated run failed:\n{message[1]}")


def _interrupted(signum: int, folder: Path) -> Interrupted:
    outcome = _outcome(folder)
    exc = Interrupted(signum, outcome.partial, outcome.t)
    exc.where = outcome.where()
    return exc


def _stop_child(child: Any, signum: int, grace: float) -> None:
    """Pass ``signum`` on to the child, give it ``grace`` seconds to end, then kill it."""
    if child.is_alive():
        try:
            os.kill(child.pid, signum)
        except ProcessLookupError:
            pass
        child.join(grace)
    _kill(child)


def _kill(child: Any) -> None:
    """SIGKILL to the child's process group (the child and what it started), then reap it."""
    try:
        os.killpg(child.pid, signal.SIGKILL)
    except OSError:  # not a group leader yet, or gone
        if child.is_alive():
            child.kill()
    child.join()


def write_result_csv(path: str | Path, data: NDArray[np.void]) -> Path:
    """A result as FMPy's ``write_csv`` writes it, atomically (:mod:`mtn_fmu.outputs`): a
    full disk or an interrupt leaves no cut CSV under ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"could not write {path}: {exc.strerror or exc}") from exc
    names = data.dtype.names
    with atomic_write(path, "w", newline="") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in data.tolist():
            f.write(",".join(map(str, row)) + "\n")
    return path


def kept_csv(csv: str, partial: NDArray[np.void] | None) -> str:
    """Write the partial result of a run that stopped to ``csv``; what was kept, as text."""
    if not csv:
        return "no partial result kept (--csv '')"
    if partial is None or len(partial) == 0:
        return "no communication point completed, no CSV written"
    path = write_result_csv(csv, partial)
    return f"the partial result up to t = {float(partial['time'][-1]):.6g} s is in {path}"
