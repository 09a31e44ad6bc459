"""Runs that end cleanly on SIGINT and SIGTERM and never hang for ever: the guard of one
command (:class:`RunGuard`) and the record of one co-simulation's arrays (:class:`RunRecord`).

While a :class:`RunGuard` is active (the ``with`` block of ``mtn-fmu cosim`` or a tune's
child process):

* SIGINT and SIGTERM raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the main
  thread, once: a second signal during the clean-up is ignored. A signal that arrives while
  a PythonFMU slave's Python code (or an FMU's log callback) runs is held back and raised
  as soon as the main thread is back in the master's own code, so that no FMU call is ever
  broken half-way (a broken PythonFMU slave crashes the process when it is terminated).
* A watchdog thread bounds the run: past the guard's deadline (its ``timeout``, or the
  rule of :func:`default_timeout` once the run's length is known), or when the main thread
  has not come back from a native call :data:`GRACE` seconds after a signal (an FMU that
  hangs in ``doStep`` never returns), it hands the partial result to ``on_abandon`` (which
  writes it), removes the guard's scratch folder and ends the process with ``os._exit``:
  a hung FMU cannot be stopped any other way in-process.
* Temporary files (FMPy's extracted FMUs, the compiler's files) go to the guard's own
  scratch folder, removed however the run ends.

The co-simulation allocates its result arrays through :func:`active` (:meth:`Monitor.array`)
and attaches a :class:`RunRecord` of them, from which the watchdog, or the parent of an
isolated run (:mod:`mtn_fmu.cosim.isolation`), reads the points completed so far.
"""

from __future__ import annotations

import _thread
import contextlib
import os
import select
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "GRACE",
    "Interrupted",
    "Monitor",
    "RunGuard",
    "RunRecord",
    "active",
    "default_timeout",
    "interrupted",
    "signal_name",
]

#: Seconds the main thread has, after a signal, to come back from a native call before the
#: watchdog ends the process itself.
GRACE = 3.0

#: The default wall-time bound of one co-simulation: this many seconds ...
BASE_TIMEOUT = 60.0
#: ... plus this many per communication point (a thousand times what a native loop takes,
#: ten times the Python FMUs).
TIMEOUT_PER_POINT = 1e-3


def default_timeout(points: int) -> float:
    """The default wall-time bound of a co-simulation of ``points`` communication points:
    :data:`BASE_TIMEOUT` + :data:`TIMEOUT_PER_POINT` per point (10 s at 1e-4 s: 160 s)."""
    return BASE_TIMEOUT + TIMEOUT_PER_POINT * points


def signal_name(signum: int) -> str:
    """``"SIGINT"`` for 2 etc."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM ended the run. ``partial`` is the result up to the last completed
    communication point (when a co-simulation ran), ``reached`` the time of the point it was
    working on; the process should exit with :attr:`exit_code` (130, 143)."""

    def __init__(
        self, signum: int, partial: NDArray[np.void] | None = None, reached: float | None = None
    ) -> None:
        super().__init__(signal_name(signum))
        self.signum, self.partial, self.reached = signum, partial, reached
        #: where the run was (an isolated run's :meth:`~mtn_fmu.cosim.isolation.Outcome.where`)
        self.where = ""

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def interrupted(exc: KeyboardInterrupt, record: RunRecord | None) -> Interrupted:
    """:class:`Interrupted` for ``exc`` with the points of ``record`` completed before it
    (SIGINT for a plain ``KeyboardInterrupt``)."""
    signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
    if record is None:
        return Interrupted(signum)
    return Interrupted(signum, record.partial(), record.position()[1])


class RunRecord:
    """The arrays one co-simulation writes in place: what its loop has completed so far,
    readable at any time (from another thread while the loop runs, or from another process
    through files, :mod:`mtn_fmu.cosim.isolation`).

    Point ``j`` is complete when the controller's outputs at ``t_j`` are recorded: when the
    plant's outputs at ``t_j+1`` are in (the loop is past it), or, for the last point reached,
    when none of the controller's outputs there is NaN (an FMU writes them in one call; a
    row that has a NaN may be half written, and is left out).
    """

    def __init__(
        self,
        columns: Sequence[str],
        plant_out: Sequence[str],
        ctrl_out: Sequence[str],
        times: NDArray[np.float64],
        refs: NDArray[np.float64],
        plant_rows: NDArray[np.float64],
        ctrl_rows: NDArray[np.float64],
    ) -> None:
        self.columns, self.plant_out, self.ctrl_out = list(columns), list(plant_out), list(ctrl_out)
        self.times, self.refs = times, refs
        self.plant_rows, self.ctrl_rows = plant_rows, ctrl_rows
        self._done = 0

    def completed(self) -> int:
        """The number of leading points complete (0 .. ``len(times)``)."""
        last = len(self.times) - 1
        ctrl = ~np.all(np.isnan(self.ctrl_rows[self._done :]), axis=1)
        plant = ~np.all(np.isnan(self.plant_rows[self._done :]), axis=1)
        written = np.flatnonzero(ctrl)
        for j in written[::-1] + self._done:
            j = int(j)
            if j == last or plant[j + 1 - self._done] or not np.isnan(self.ctrl_rows[j]).any():
                self._done = j + 1
                break
        return self._done

    def partial(self) -> NDArray[np.void]:
        """The complete points as a structured array (the columns of the result)."""
        from mtn_fmu.cosim.runner import _rows, _structured  # the runner imports this module

        n = self.completed()
        rows = _rows(
            self.columns,
            self.times[:n],
            self.refs[:n],
            np.asarray(self.plant_rows[:n]),
            np.asarray(self.ctrl_rows[:n]),
            self.plant_out,
            self.ctrl_out,
        )
        return _structured(self.columns, rows)

    def position(self) -> tuple[str, float]:
        """Where the loop is: ``("plant", t)`` when it is in the plant's calls from ``t``
        (its step from the last point completed, or from the first incomplete one),
        ``("controller", t)`` in the controller's at ``t``."""
        n = self.completed()
        if n >= len(self.times):
            return "plant", float(self.times[-1])
        if not np.all(np.isnan(self.ctrl_rows[n])):  # the controller stepped at t_n
            return "plant", float(self.times[n])
        if n == 0 or not np.all(np.isnan(self.plant_rows[n])):  # the plant is at t_n
            return "controller", float(self.times[n])
        return "plant", float(self.times[n - 1])  # in its step from t_n-1


class Monitor:
    """How a co-simulation allocates its arrays and reports them (:func:`active`): plain
    NaN-filled arrays and nobody watching, unless a :class:`RunGuard` or an isolated run's
    child is active."""

    record: RunRecord | None = None
    #: the plant time of an open-loop run (``clock[0]``, NaN when none runs)
    clock: NDArray[np.float64] = np.full(1, np.nan)

    def array(self, name: str, shape: tuple[int, int]) -> NDArray[np.float64]:
        """A C-contiguous float64 array of NaN."""
        return np.full(shape, np.nan)

    def attach(self, record: RunRecord) -> None:
        """The run's record, once its arrays exist."""
        self.record = record

    def detach(self, record: RunRecord) -> None:
        if self.record is record:
            self.record = None

    def note(self, phase: str, t: float | None = None) -> None:
        """What the run does now (``"plant experiment 3"``) and its plant time, for a
        message after a crash or a hang."""

    def tracks(self, path: str) -> bool:
        """Whether ``path`` (a code file) is one of the run's extracted FMUs."""
        return False


_NULL = Monitor()
_ACTIVE: list[Monitor] = []


def active() -> Monitor:
    """The monitor of the run in progress (a do-nothing one outside a guard)."""
    return _ACTIVE[-1] if _ACTIVE else _NULL


@contextlib.contextmanager
def activated(monitor: Monitor) -> Iterator[Monitor]:
    """Make ``monitor`` :func:`active` within the block."""
    _ACTIVE.append(monitor)
    try:
        yield monitor
    finally:
        _ACTIVE.remove(monitor)


#: Code that runs inside an FMU call: a signal raised there would break the call.
_INSIDE_FMU = ("on_message2", "on_message3")
#: The master's functions that call FMI functions (FMPy's, the loops): Python code run
#: above them was called by the FMU (a PythonFMU importing its slave in ``fmi2Instantiate``).
_FMI_CALLERS = ("_call", "_loop", "run", "get", "set")
#: The core of ``mtn_fmu`` (what the PythonFMU slaves run; its subpackages are the master's)
#: and the packages of the slaves.
_CORE = Path(__file__).resolve().parents[1]
_PACKAGES = (_CORE.parent / "controller_fmu", _CORE.parent / "plant_models")


class RunGuard(Monitor):
    """Signals, a wall-time bound and a scratch folder for one run (see the module).

    Parameters
    ----------
    timeout : float or None
        Wall-time bound in seconds from entry; ``None``: :func:`default_timeout` of the
        run's points, counted from entry, once a co-simulation attaches its record (60 s
        until then); ``math.inf``: none.
    on_abandon : callable ``(reason, signum, record) -> None``, optional
        Called from the watchdog thread before it ends the process: ``reason`` is
        ``"timeout"`` or ``"signal"``; ``record`` the run's (or ``None``); it writes what
        can be kept and prints one line. It must not raise.
    grace : float
        :data:`GRACE`.
    """

    def __init__(
        self,
        timeout: float | None = None,
        on_abandon: Callable[[str, int, RunRecord | None], None] | None = None,
        grace: float = GRACE,
    ) -> None:
        self.timeout, self.on_abandon, self.grace = timeout, on_abandon, grace
        self.record = None
        self.signum: int | None = None  # the first signal
        self.raised = False  # Interrupted was raised in the main thread
        self.phase, self.clock = "", np.full(1, np.nan)
        self._pending = False
        self._stop = threading.Event()
        self._start = time.monotonic()
        self._deadline = self._start + (BASE_TIMEOUT if timeout is None else timeout)
        self._signal_at: float | None = None
        self._saved: dict[int, Any] = {}
        self._pipe: tuple[int, int] | None = None
        self._wakeup = -1
        self._thread: threading.Thread | None = None
        self._tempdir: str | None = None
        self._environ: str | None = None
        self.scratch: Path | None = None

    # ---------------------------------------------------------------- monitor
    def attach(self, record: RunRecord) -> None:
        self.record = record
        if self.timeout is None:
            self._deadline = self._start + default_timeout(len(record.times))

    def note(self, phase: str, t: float | None = None) -> None:
        self.phase = phase
        self.clock[0] = np.nan if t is None else t

    def tracks(self, path: str) -> bool:
        return self.scratch is not None and path.startswith(str(self.scratch))

    def disarm(self) -> None:
        """The run has its result: no wall-time bound on what follows (writing it)."""
        self._deadline = float("inf")

    @property
    def deadline_seconds(self) -> float:
        """The bound in force, in seconds from entry."""
        return self._deadline - self._start

    # ---------------------------------------------------------------- context
    def __enter__(self) -> RunGuard:
        self._start = time.monotonic()
        self._deadline = self._start + (BASE_TIMEOUT if self.timeout is None else self.timeout)
        self.scratch = Path(tempfile.mkdtemp(prefix="mtn-fmu-run-"))
        self._tempdir, tempfile.tempdir = tempfile.tempdir, str(self.scratch)
        self._environ = os.environ.get("TMPDIR")
        os.environ["TMPDIR"] = str(self.scratch)  # the compiler's temporary files too
        if threading.current_thread() is threading.main_thread() and os.name == "posix":
            r, w = os.pipe()
            os.set_blocking(r, False)
            os.set_blocking(w, False)
            self._pipe = (r, w)
            self._wakeup = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._saved[signum] = signal.signal(signum, self._handler)
        _ACTIVE.append(self)
        self._thread = threading.Thread(target=self._watch, name="mtn-fmu-watchdog", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        # after an interrupt, further signals stay ignored until the process exits
        for signum, handler in self._saved.items():
            signal.signal(signum, signal.SIG_IGN if self.signum is not None else handler)
        if self._pipe is not None:
            signal.set_wakeup_fd(self._wakeup)
            for fd in self._pipe:
                os.close(fd)
            self._pipe = None
        self._restore_temp()

    def _restore_temp(self) -> None:
        tempfile.tempdir = self._tempdir
        if self._environ is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = self._environ
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)

    # ---------------------------------------------------------------- signals
    def _inside_fmu(self, frame: FrameType | None) -> bool:
        """Whether the innermost code of the project or of FMPy on the stack runs inside an
        FMU call: a PythonFMU slave (its runtime, the slave classes of ``controller_fmu``
        and ``plant_models``, the core of ``mtn_fmu`` they run) or an FMU's log callback,
        rather than the master (``mtn_fmu``'s subpackages, FMPy)."""
        inner = False  # frames of other code (the standard library, NumPy) above this one
        while frame is not None:
            code = frame.f_code
            name = code.co_filename
            if code.co_name in _INSIDE_FMU or "pythonfmu" in name or self.tracks(name):
                return True
            path = Path(name)
            if path.parent == _CORE or _PACKAGES[0] in path.parents or _PACKAGES[1] in path.parents:
                return True
            if _CORE in path.parents or "fmpy" in path.parts:
                # the master's code; what runs above its FMI calls runs inside the FMU
                return inner and code.co_name in _FMI_CALLERS
            inner = True
            frame = frame.f_back
        return False

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
        elif self.raised or signum != self.signum:
            return  # the clean-up of the first is under way
        if self._inside_fmu(frame):
            self._pending = True  # the watchdog delivers it again in a moment
            return
        self._pending = False
        self.raised = True
        raise Interrupted(self.signum)

    def _watch(self) -> None:
        while not self._stop.is_set():
            if self._pipe is not None:
                ready, _, _ = select.select([self._pipe[0]], [], [], 0.01 if self._pending else 0.1)
                if ready:
                    with contextlib.suppress(OSError):
                        data = os.read(self._pipe[0], 64)
                        if data and self._signal_at is None:
                            self._signal_at = time.monotonic()
                            if self.signum is None:
                                self.signum = data[0]
            else:
                self._stop.wait(0.1)
            if self._stop.is_set():
                return
            now = time.monotonic()
            if self._pending and self.signum is not None:
                _thread.interrupt_main(self.signum)
            if self._signal_at is not None and not self.raised:
                if now - self._signal_at > self.grace:
                    self._abandon("signal", 128 + (self.signum or signal.SIGINT))
            elif now > self._deadline and not self.raised:
                self._abandon("timeout", 1)

    def _abandon(self, reason: str, code: int) -> None:
        """Keep what can be kept, remove the scratch folder, end the process."""
        try:
            if self.on_abandon is not None:
                self.on_abandon(reason, self.signum or 0, self.record)
        except BaseException as exc:  # the process ends next whatever happened
            with contextlib.suppress(Exception):
                print(f"mtn-fmu: {exc}", file=sys.stderr)
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)
        os._exit(code)
