"""Files in and out, safely: atomic outputs, writable and locked output directories, input
files read within limits, Markdown cells escaped.

Every tool of the project writes its results through these functions, so that

* a file under its final name is always complete: it is written to a temporary name in the
  same directory and renamed into place (:func:`os.replace` is atomic on POSIX and Windows);
  a failure while writing (a full disk, an interrupt) removes the temporary file and leaves
  the previous file, if any, as it was;
* an output directory is checked for writability before a run starts
  (:func:`check_writable`, an :class:`~mtn_fmu.errors.InputError`: exit 2), and a full disk
  during the run is an :class:`OutputError` (a :class:`~mtn_fmu.errors.RunError`: exit 1)
  naming the file;
* two runs never write into one directory at once (:class:`OutputLock`: the second refuses,
  naming the first's pid);
* an input file (parameters, scenario, golden) is a regular file of bounded size
  (:func:`read_input_file`): a FIFO, a device or ``/dev/zero`` is refused, not read forever.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from mtn_fmu.errors import InputError, RunError

__all__ = [
    "INPUT_FILE_LIMIT",
    "OutputError",
    "OutputLock",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_writable",
    "check_writable_file",
    "markdown_cell",
    "read_input_file",
    "remove_outputs",
    "save_figure",
]

#: The largest parameters, scenario or golden file read (bytes): far above any real one (the
#: committed goldens are below 1 MB), far below what would exhaust memory.
INPUT_FILE_LIMIT = 256 * 1024 * 1024


class OutputError(RunError):
    """An output file could not be written (a full disk, a directory made read-only during
    the run); nothing truncated is left under its name."""


def _temporary_name(path: Path) -> Path:
    # beside the target, so the rename stays on one file system; hidden, and unique per
    # process so that two writers never share one
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def _output_error(path: Path, exc: OSError) -> OutputError:
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        reason = "the disk is full"
    return OutputError(f"could not write {path}: {reason}; nothing was left under that name")


@contextlib.contextmanager
def atomic_write(
    path: str | Path, mode: str = "w", *, encoding: str | None = "utf-8", newline: str | None = None
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; on a clean exit it is flushed,
    synced and renamed to ``path``; on any exception it is removed and ``path`` is left as
    it was.

    Raises
    ------
    OutputError
        When writing, syncing or renaming fails (a full disk, a read-only directory).
    """
    path = Path(path)
    tmp = _temporary_name(path)
    binary = "b" in mode
    try:
        f = open(  # closed below, before the rename
            tmp,
            mode,
            encoding=None if binary else encoding,
            newline=None if binary else newline,
        )
    except OSError as exc:
        raise _output_error(path, exc) from exc
    try:
        try:
            yield f
            f.flush()
            os.fsync(f.fileno())
        finally:
            f.close()
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _output_error(path, exc) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`); returns ``path``."""
    with atomic_write(path, "w", encoding=encoding, newline="") as f:
        f.write(text)
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`); returns ``path``."""
    with atomic_write(path, "wb") as f:
        f.write(data)
    return Path(path)


def save_figure(fig: Any, path: str | Path, dpi: float = 100) -> Path:
    """Save a Matplotlib figure to ``path`` atomically (the format from its suffix)."""
    path = Path(path)
    with atomic_write(path, "wb") as f:
        fig.savefig(f, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path


def remove_outputs(*paths: str | Path) -> None:
    """Remove earlier outputs before a run that will write them again, so that a run that
    fails half-way never leaves the previous run's report to be read as its own."""
    for p in paths:
        try:
            Path(p).unlink(missing_ok=True)
        except OSError as exc:
            raise InputError(f"cannot remove the previous {p}: {exc.strerror or exc}") from exc


def check_writable(directory: str | Path) -> Path:
    """Create ``directory`` if needed and check that a file can be written in it.

    Raises
    ------
    InputError
        If it cannot be created or written (exit 2, before any simulation runs).
    """
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = _temporary_name(directory / ".write-probe")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(
            f"the output directory {directory} is not writable: {exc.strerror or exc}"
        ) from exc
    return directory


def check_writable_file(path: str | Path) -> Path:
    """:func:`check_writable` for the directory of an output file."""
    path = Path(path)
    check_writable(path.parent if str(path.parent) else Path("."))
    return path


class OutputLock:
    """An exclusive lock on an output directory for the life of a run.

    A second run into the same directory refuses at once with an
    :class:`~mtn_fmu.errors.InputError` naming the pid of the first. The lock is an OS file
    lock (``fcntl.flock``; ``msvcrt.locking`` on Windows) on ``.mtn-fmu.lock``: the system
    releases it when its process ends, however it ends, so a killed run leaves no stale lock.

    Use as a context manager::

        with OutputLock(out):
            ...
    """

    NAME = ".mtn-fmu.lock"

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.path = self.directory / self.NAME
        self._fd: int | None = None

    def acquire(self) -> OutputLock:
        check_writable(self.directory)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            _lock(fd)
        except OSError as exc:
            try:
                holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "?"
            finally:
                os.close(fd)
            raise InputError(
                f"{self.directory} is in use by another mtn-fmu run (pid {holder}); wait for "
                f"it to end or choose another output directory"
            ) from exc
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
            os.close(fd)  # closing releases the lock; the file stays (removing it would race)

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _lock(fd: int) -> None:
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        return
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


def read_input_file(
    path: str | Path, what: str, *, limit: int = INPUT_FILE_LIMIT, binary: bool = False
) -> Any:
    """The contents of an input file, after checking that it is a regular file of at most
    ``limit`` bytes (text as UTF-8 unless ``binary``).

    ``what`` names the file in the message (``"parameters file"``).

    Raises
    ------
    InputError
        If it is missing, not a regular file (a FIFO, a device, a directory), too large, not
        readable or not UTF-8.
    """
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO with no writer must not block before the check below
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError as exc:
        raise InputError(f"{what} {path} does not exist") from exc
    except OSError as exc:
        raise InputError(f"cannot read the {what} {path}: {exc.strerror or exc}") from exc
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise InputError(f"{what} {path} is not a regular file")
    if info.st_size > limit:
        os.close(fd)
        raise InputError(f"{what} {path} is {info.st_size} bytes, over the limit of {limit} bytes")
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise InputError(f"cannot read the {what} {path}: {exc.strerror or exc}") from exc
    if len(data) > limit:  # grew while read
        raise InputError(f"{what} {path} is over the limit of {limit} bytes")
    if binary:
        return data
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {path} is not UTF-8 text: {exc}") from exc


def markdown_cell(value: object) -> str:
    """``value`` as the text of one Markdown table cell: ``|`` escaped, line breaks as
    spaces, so that a cell never splits its row."""
    return str(value).replace("|", "\\|").replace("\n", " ")
