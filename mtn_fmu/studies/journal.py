"""The resume journal of a study (``mtn-fmu sweep``, ``mtn-fmu margins``): what the study is
(a JSON file with its fingerprint) and one JSON line per finished run (``runs.jsonl``).

A line is written whole: one ``write`` of the complete line on a file opened for appending,
then ``fsync``. A process killed in the middle of it (or a full disk) can leave at most the
last line torn; such a line is ignored on reading, with a :class:`JournalWarning`, and its
run is done again. Runs recorded ``crashed`` or ``timeout`` (a worker killed by a signal,
no result in time) are done again by the next invocation, and ``failed`` ones too when asked
(``retry_failed``): the journal is rewritten (atomically) without them.

The caller holds the directory's :class:`mtn_fmu.outputs.OutputLock` while it uses a journal.
"""

from __future__ import annotations

import errno
import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mtn_fmu.outputs import OutputError, atomic_write_text
from mtn_fmu.studies.runs import CRASHED, FAILED, TIMEOUT, RunOutcome, SweepError

__all__ = ["Journal", "JournalWarning"]


class JournalWarning(UserWarning):
    """A line of a journal could not be read (cut short by a crash): its run is redone."""


class Journal:
    """The journal of the study in ``directory``: ``meta`` (its fingerprint) and
    ``runs.jsonl``.

    Parameters
    ----------
    directory : Path
        The output directory (locked by the caller).
    meta : str
        The file name of the study's description (``sweep.json``, ``margins.json``).
    what : str
        The study's name in messages (``sweep``, ``margins study``).
    """

    NAME = "runs.jsonl"

    def __init__(self, directory: Path, meta: str, what: str) -> None:
        self.directory = Path(directory)
        self.meta = self.directory / meta
        self.path = self.directory / self.NAME
        self.what = what
        self._fd: int | None = None
        #: the runs of the journal that :meth:`open` dropped to be redone, by status
        self.redo: dict[str, int] = {}
        #: whether :meth:`open` discarded another study's journal (``restart_other``)
        self.restarted = False

    def open(
        self,
        fingerprint: str,
        manifest: Mapping[str, Any],
        *,
        overwrite: bool = False,
        retry_failed: bool = False,
        restart_other: bool = False,
    ) -> dict[int, RunOutcome]:
        """The finished runs of an earlier invocation of the same study (empty if none),
        without those to redo; then open the journal for :meth:`append`.

        ``overwrite`` discards any earlier journal; ``restart_other`` discards another
        study's (sets :attr:`restarted`) instead of refusing it.

        Raises
        ------
        SweepError
            The directory holds another study's journal (different fingerprint) and
            neither ``overwrite`` nor ``restart_other`` is set.
        """
        if overwrite or (restart_other and self._fingerprint() not in (None, fingerprint)):
            self.restarted = not overwrite
            self.path.unlink(missing_ok=True)
            self.meta.unlink(missing_ok=True)
        if self.meta.is_file():
            if self._fingerprint() != fingerprint:
                raise SweepError(
                    f"{self.directory} holds the results of another {self.what} (different "
                    "inputs or runs); pass --overwrite to start afresh or choose another "
                    "--output-dir"
                )
        else:
            self.path.unlink(missing_ok=True)
            text = json.dumps({**manifest, "fingerprint": fingerprint}, indent=1)
            atomic_write_text(self.meta, text)
        done = self._read()
        redo = {CRASHED, TIMEOUT} | ({FAILED} if retry_failed else set())
        for index, outcome in list(done.items()):
            if outcome.status in redo:
                self.redo[outcome.status] = self.redo.get(outcome.status, 0) + 1
                del done[index]
        if self.path.is_file():  # whole lines only, the runs to redo dropped
            atomic_write_text(self.path, "".join(o.to_json() + "\n" for o in done.values()))
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        return done

    def _fingerprint(self) -> str | None:
        """The fingerprint in the description file; ``""`` if unreadable, ``None`` if none."""
        if not self.meta.is_file():
            return None
        try:
            return str(json.loads(self.meta.read_text("utf-8")).get("fingerprint", ""))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError, AttributeError):
            return ""

    def _read(self) -> dict[int, RunOutcome]:
        done: dict[int, RunOutcome] = {}
        if not self.path.is_file():
            return done
        torn = 0
        data = self.path.read_bytes()
        for line in data.split(b"\n"):
            if not line.strip():
                continue
            try:
                outcome = RunOutcome.from_json(line.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError):
                torn += 1
                continue
            done[outcome.index] = outcome  # a run redone later: its last record
        if torn:
            warnings.warn(
                f"{self.path}: {torn} line(s) cut short (an earlier run was killed while "
                "writing); their runs are done again",
                JournalWarning,
                stacklevel=3,
            )
        return done

    def append(self, outcome: RunOutcome) -> None:
        """Record one finished run: one write of its whole line, then ``fsync``.

        Raises
        ------
        OutputError
            The line could not be written (a full disk); at most a torn last line is left,
            which the next reading ignores.
        """
        if self._fd is None:
            raise SweepError("the journal is not open")
        data = (outcome.to_json() + "\n").encode("utf-8")
        try:
            written = os.write(self._fd, data)
            if written != len(data):  # a short write: the disk is full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            os.fsync(self._fd)
        except OSError as exc:
            reason = "the disk is full" if exc.errno == errno.ENOSPC else exc.strerror or exc
            raise OutputError(f"could not write {self.path}: {reason}") from exc

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def redo_note(self) -> str:
        """What :meth:`open` dropped to redo, as a sentence (empty if nothing)."""
        if not self.redo:
            return ""
        parts = ", ".join(f"{n} {status}" for status, n in sorted(self.redo.items()))
        return f"redoing the run(s) recorded {parts} in {self.path}"
