"""FMU and SSP archives, checked before anything is read or extracted.

Every entry is checked (no absolute, backslash, drive-letter or escaping ``..`` path, no
symbolic link, no encryption, a known compression) and the total unpacked size is bounded
(:func:`max_unpacked`, ``$MTN_FMU_MAX_UNPACKED``) before a byte is written; extraction
counts what it writes and goes to a new temporary directory, removed again on any error.
A refused archive is an :class:`FmuLoadError` (exit 2), never a file outside the temporary
directory or a full disk.
"""

from __future__ import annotations

import errno
import lzma
import os
import posixpath
import re
import shutil
import stat
import tempfile
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from mtn_fmu.errors import InputError
from mtn_fmu.outputs import INPUT_FILE_LIMIT, OutputError

__all__ = [
    "DEFAULT_MAX_UNPACKED",
    "MAX_UNPACKED_VARIABLE",
    "FmuLoadError",
    "check_archive",
    "extract_archive",
    "max_unpacked",
    "read_description",
]


class FmuLoadError(InputError):
    """A file is missing, is not an FMU, or lacks what the co-simulation needs."""


# FMU archives: every entry checked before anything is extracted

#: The environment variable that bounds the total size of an archive's files when
#: extracted (bytes; ``K``, ``M``, ``G`` suffixes allowed).
MAX_UNPACKED_VARIABLE = "MTN_FMU_MAX_UNPACKED"
#: The default bound: 2 GiB, far above any real FMU, below what fills a usual temp dir.
DEFAULT_MAX_UNPACKED = 2 * 1024**3

_SUFFIXES = {"": 1, "K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4}
_COMPRESSIONS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA)
_CHUNK = 1024 * 1024
#: What reading a damaged entry raises (zlib, bz2 and lzma, zipfile's CRC and size checks).
_DAMAGED = (zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, OSError, ValueError)


def max_unpacked() -> int:
    """The bound on the total extracted size of an archive (bytes): ``MTN_FMU_MAX_UNPACKED``
    if set (``2147483648``, ``512M``, ``4G``), else :data:`DEFAULT_MAX_UNPACKED`.

    Raises
    ------
    InputError
        The variable is not a positive whole number of bytes.
    """
    text = os.environ.get(MAX_UNPACKED_VARIABLE, "").strip()
    if not text:
        return DEFAULT_MAX_UNPACKED
    match = re.fullmatch(r"(\d+)\s*([KMGT]?)i?B?", text, re.IGNORECASE)
    if match is None or int(match.group(1)) <= 0:
        raise InputError(
            f"{MAX_UNPACKED_VARIABLE}={text!r}: need a positive number of bytes (e.g. 512M, 4G)"
        )
    return int(match.group(1)) * _SUFFIXES[match.group(2).upper()]


def _entry_problem(info: zipfile.ZipInfo) -> str | None:
    """Why an archive entry must not be extracted, or ``None``."""
    name = info.filename
    if "\\" in name:
        return "has a backslash in its path"
    if name.startswith("/"):
        return "is an absolute path"
    if ":" in name:
        return "names a drive or device (':')"
    depth = 0
    for part in name.split("/"):
        depth += -1 if part == ".." else 0 if part in ("", ".") else 1
        if depth < 0:
            return "points outside the archive ('..')"
    if stat.S_ISLNK(info.external_attr >> 16):
        return "is a symbolic link"
    if info.flag_bits & 0x1:
        return "is encrypted"
    if info.compress_type not in _COMPRESSIONS:
        return f"uses compression method {info.compress_type}, which is not supported"
    return None


def _size(n: int) -> str:
    return f"{n} bytes ({n / 1024**2:.1f} MiB)"


def _open_archive(path: Path, what: str) -> zipfile.ZipFile:
    if not path.is_file():
        raise FmuLoadError(f"{what} not found: {path}")
    try:
        return zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise FmuLoadError(f"{path} is not a valid {what}: {exc}") from exc
    except (OSError, ValueError, EOFError, RuntimeError, NotImplementedError) as exc:
        raise FmuLoadError(f"{path} is not a valid {what}: {exc}") from exc


def _checked_entries(
    z: zipfile.ZipFile, path: Path, what: str, limit: int | None
) -> list[zipfile.ZipInfo]:
    limit = max_unpacked() if limit is None else limit
    entries = z.infolist()
    for info in entries:
        problem = _entry_problem(info)
        if problem is not None:
            raise FmuLoadError(f"{path}: refused, its entry {info.filename!r} {problem}")
    total = sum(info.file_size for info in entries)
    if total > limit:
        raise FmuLoadError(
            f"{path}: refused, its files would take {_size(total)} extracted, over the limit "
            f"of {_size(limit)} (set {MAX_UNPACKED_VARIABLE} to allow more)"
        )
    return entries


def check_archive(
    path: str | Path,
    what: str = "FMU",
    *,
    required: str = "modelDescription.xml",
    limit: int | None = None,
) -> int:
    """Check an archive (FMU, SSP) before anything reads or extracts it.

    Every entry is refused that is an absolute path, has a backslash or a drive letter,
    leads outside the archive with ``..``, is a symbolic link, is encrypted or uses an
    unknown compression; the sum of the entries' sizes must be at most ``limit`` (default
    :func:`max_unpacked`); ``required`` must be an entry (``""``: none is).

    Returns
    -------
    int
        The total extracted size the archive declares (bytes).

    Raises
    ------
    FmuLoadError
        Naming the file and the entry or the sizes.
    """
    path = Path(path)
    with _open_archive(path, what) as z:
        entries = _checked_entries(z, path, what, limit)
        if required and required not in z.NameToInfo:
            raise FmuLoadError(f"{path} is not a valid {what}: it has no {required}")
        return sum(info.file_size for info in entries)


def read_description(path: str | Path, *, validate: bool = True) -> Any:
    """The model description of the FMU at ``path`` (FMPy's record), after
    :func:`check_archive`; ``modelDescription.xml`` at most
    :data:`~mtn_fmu.outputs.INPUT_FILE_LIMIT` bytes.

    Raises
    ------
    FmuLoadError
        The file is missing, a refused archive, not an FMU, or its description is not valid.
    """
    path = Path(path)
    check_archive(path)
    with _open_archive(path, "FMU") as z:
        size = z.getinfo("modelDescription.xml").file_size
    if size > INPUT_FILE_LIMIT:
        raise FmuLoadError(
            f"{path}: refused, its modelDescription.xml is {_size(size)}, over the limit of "
            f"{_size(INPUT_FILE_LIMIT)}"
        )
    try:
        return read_model_description(str(path), validate=validate)
    except Exception as exc:  # FMPy raises bare Exception: its reason
        raise FmuLoadError(f"{path} is not a valid FMU: {exc}") from exc


def extract_archive(
    path: str | Path,
    directory: str | Path | None = None,
    *,
    include: Callable[[str], bool] | None = None,
    what: str = "FMU",
    limit: int | None = None,
) -> Path:
    """Extract the archive at ``path`` (checked as by :func:`check_archive`) into
    ``directory`` (default: a new temporary directory, ``mtn-fmu-*`` in
    :func:`tempfile.gettempdir`), only the entries ``include`` accepts.

    The bytes written are counted: an entry that holds more than it declares (or than
    ``limit`` leaves) stops the extraction. On any error the files extracted so far are
    removed with the directory when this function created it (a given ``directory`` is
    the caller's to remove).

    Raises
    ------
    FmuLoadError
        A refused or damaged archive.
    OutputError
        The temporary directory's disk is full, or too small for the files (checked
        before writing).
    """
    path = Path(path)
    limit = max_unpacked() if limit is None else limit
    with _open_archive(path, what) as z:
        entries = [
            e
            for e in _checked_entries(z, path, what, limit)
            if include is None or include(e.filename)
        ]
        needed = sum(e.file_size for e in entries)
        created = directory is None
        try:
            root = Path(tempfile.mkdtemp(prefix="mtn-fmu-") if created else directory)
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot make a directory to extract {path}: {exc}") from exc
        try:
            free = shutil.disk_usage(root).free
            if needed > free:
                raise OutputError(
                    f"cannot extract {path}: its files take {_size(needed)}, {root} has "
                    f"{_size(free)} free (set TMPDIR to a larger disk)"
                )
            budget = limit
            for info in entries:
                budget -= _extract_entry(z, info, root, path, budget)
        except BaseException:
            if created:
                shutil.rmtree(root, ignore_errors=True)
            raise
    return root


def _extract_entry(
    z: zipfile.ZipFile, info: zipfile.ZipInfo, root: Path, path: Path, budget: int
) -> int:
    """Write one checked entry below ``root``; the bytes written."""
    parts = [p for p in posixpath.normpath(info.filename).split("/") if p not in ("", ".")]
    if not parts:
        return 0
    target = root.joinpath(*parts)
    written = 0
    try:
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            return 0
        target.parent.mkdir(parents=True, exist_ok=True)
        with z.open(info) as src, open(target, "wb") as dst:
            while True:
                try:
                    chunk = src.read(_CHUNK)
                except _DAMAGED as exc:
                    raise FmuLoadError(
                        f"{path}: its entry {info.filename!r} is damaged: {exc}"
                    ) from exc
                if not chunk:
                    break
                written += len(chunk)
                if written > info.file_size or written > budget:
                    raise FmuLoadError(
                        f"{path}: refused, its entry {info.filename!r} holds more than the "
                        f"{_size(info.file_size)} it declares"
                    )
                dst.write(chunk)
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)):
            raise OutputError(
                f"cannot extract {path}: the disk of {root} is full (set TMPDIR to a larger disk)"
            ) from exc
        raise FmuLoadError(f"{path}: cannot extract its entry {info.filename!r}: {exc}") from exc
    return written
