"""One FMU loader for every tool: read and check the model description, extract what this
platform needs, instantiate (FMI 2.0 or 3.0 co-simulation) with the FMU's messages in a log,
and set start values by the variables' declared types. Every FMU (and SSP) archive is
checked before it is read or extracted: a hostile entry or a zip bomb is an
:class:`FmuLoadError` (exit 2), never a file outside the temporary directory or a full disk.

The runner (:func:`mtn_fmu.cosim.cosimulate`), the tuner, the margins study and the paper
study load FMUs through this module; FMPy's ``fmi2``/``fmi3`` bindings do the FMI calls.
"""

from __future__ import annotations

import dataclasses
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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import platform, platform_tuple, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from controller_fmu.export import fmi_parameter_values
from mtn_fmu.errors import InputError, RunError, closest_name
from mtn_fmu.outputs import INPUT_FILE_LIMIT, OutputError
from mtn_fmu.parameters import ParameterValue

__all__ = [
    "ALWAYS_LOGGED",
    "DEFAULT_MAX_UNPACKED",
    "MAX_UNPACKED_VARIABLE",
    "READABLE",
    "WRITABLE",
    "ExtractedFmu",
    "FmuLoadError",
    "LoadedFmu",
    "ParameterRefusedError",
    "check_archive",
    "check_connections",
    "check_supported",
    "extract_archive",
    "extract_fmu",
    "hydraulic_design_warning",
    "initialize",
    "initialize_reporting",
    "load_fmu",
    "max_unpacked",
    "read_description",
    "require_causality",
    "require_variables",
    "set_start_values",
]


class FmuLoadError(InputError):
    """A file is missing, is not an FMU, or lacks what the co-simulation needs."""


@dataclass(frozen=True)
class ExtractedFmu:
    """A checked FMU file, extracted: instantiate it once or many times, then :meth:`remove`
    the extracted files."""

    path: Path
    description: Any
    unzipped: Path
    python: bool  # PythonFMU's runtime

    @property
    def version(self) -> int:
        """The FMI version, 2 or 3."""
        return 2 if self.description.fmiVersion == "2.0" else 3

    @property
    def refs(self) -> dict[str, tuple[int, str]]:
        """name -> (valueReference, type) of every variable."""
        return {v.name: (v.valueReference, v.type) for v in self.description.modelVariables}

    def instantiate(self, name: str, log: list[str]) -> Any:
        """A new FMPy slave (``FMU2Slave`` or ``FMU3Slave``), instantiated with logging on,
        its messages appended to ``log``."""
        return _instantiate(self.description, self.unzipped, name, log)

    def loaded(self, instance: Any) -> LoadedFmu:
        """The record of ``instance`` (one of :meth:`instantiate`'s) with this FMU's data."""
        return LoadedFmu(
            self.path, self.description, instance, self.refs, self.unzipped, self.python
        )

    def remove(self) -> None:
        """Delete the extracted files."""
        shutil.rmtree(self.unzipped, ignore_errors=True)


def extract_fmu(path: str | Path) -> ExtractedFmu:
    """Check that ``path`` is an FMI 2.0 or 3.0 co-simulation FMU and extract it.

    The archive is checked entry by entry and by its total size before anything is
    extracted (:func:`check_archive`), and extracted by :func:`extract_archive` into a
    new temporary directory, removed again on any error.

    Raises
    ------
    FmuLoadError
        The file is missing, a refused archive (an absolute, backslash, drive, ``..`` or
        symbolic-link entry, more than :func:`max_unpacked` bytes), not an FMU, of another
        FMI version or kind, or a Python FMU without the resource file its runtime needs.
    OutputError
        The temporary directory has no room for the files.
    """
    path = Path(path)
    md = read_description(path)
    if md.fmiVersion not in ("2.0", "3.0"):
        raise FmuLoadError(
            f"{path} is an FMI {md.fmiVersion} FMU; co-simulation needs FMI 2.0 or 3.0"
        )
    if md.coSimulation is None:
        raise FmuLoadError(
            f"{path} is not an FMI {md.fmiVersion} co-simulation FMU (model exchange only)"
        )
    unzipped = extract_archive(path, include=_needed)
    try:
        # PythonFMU's runtime dereferences resources/slavemodule.txt without checking it:
        # a PythonFMU FMU without it would crash the host process, so check first
        python = _is_pythonfmu(unzipped, md)
        if python and not (unzipped / "resources" / "slavemodule.txt").is_file():
            raise FmuLoadError(f"{path} is a Python FMU without resources/slavemodule.txt")
    except BaseException:
        shutil.rmtree(unzipped, ignore_errors=True)
        raise
    return ExtractedFmu(path, md, unzipped, python)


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


@dataclass(frozen=True)
class LoadedFmu:
    """One loaded FMU: its description, its instance and fast access to its variables."""

    path: Path
    description: Any
    instance: Any
    refs: dict[str, tuple[int, str]]  # name -> (valueReference, type)
    unzipped: Path
    python: bool = False  # PythonFMU's runtime

    @property
    def version(self) -> int:
        """The FMI version, 2 or 3."""
        return 2 if self.description.fmiVersion == "2.0" else 3

    @property
    def value_references(self) -> dict[str, int]:
        """name -> valueReference of every variable."""
        return {name: vr for name, (vr, _) in self.refs.items()}


def _needed(name: str) -> bool:
    """Whether an FMU's file is extracted: not its sources or documentation, nor the
    binaries of other platforms (the largest part of the native FMUs)."""
    top, _, rest = name.partition("/")
    if top in ("sources", "documentation"):
        return False
    if top == "binaries":
        return rest.partition("/")[0] in (platform, platform_tuple)
    return True


def _is_pythonfmu(unzipped: Path, md: Any) -> bool:
    """Whether the FMU's binary is PythonFMU's runtime (it names its resource file)."""
    binaries = unzipped / "binaries"
    ident = md.coSimulation.modelIdentifier
    for lib in binaries.glob(f"*/{ident}.*") if binaries.is_dir() else ():
        if b"slavemodule.txt" in lib.read_bytes():
            return True
    return False


def load_fmu(path: str | Path, name: str, log: list[str], debug: bool = False) -> LoadedFmu:
    """Extract and instantiate the FMU at ``path`` as instance ``name``.

    Errors and warnings always reach ``log`` (the categories of :data:`ALWAYS_LOGGED` that the
    FMU declares); with ``debug`` every category does.
    """
    extracted = extract_fmu(path)
    try:
        fmu = extracted.instantiate(name, log)
    except Exception:
        extracted.remove()
        raise
    md = extracted.description
    declared = {c.name for c in md.logCategories}
    quiet = [c for c in ALWAYS_LOGGED if c in declared]
    if debug or quiet:
        try:
            fmu.setDebugLogging(True, [] if debug else quiet)
        except Exception:  # an FMU may refuse categories; its default logging stays on
            pass
    return extracted.loaded(fmu)


#: Log categories switched on even without debug logging (the project's FMUs define them).
ALWAYS_LOGGED = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")


_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


def _log_line(status: int, instance: str, message: bytes | None) -> str:
    """One FMU message as the log keeps it: ``[ERROR] controller: <text>``."""
    label = _LABELS[status] if 0 <= status < len(_LABELS) else str(status)
    return f"[{label}] {instance}: {message.decode(errors='replace') if message else ''}"


def _instantiate(md: Any, unzipped: Path, name: str, log: list[str]) -> Any:
    """An FMI 2.0 or 3.0 co-simulation instance with logging on, its messages appended to
    ``log`` in one format (FMI 3.0's logger has no instance name: ``name`` stands in);
    FMI 3.0 without event mode or early return."""
    three = md.fmiVersion == "3.0"
    slave = FMU3Slave if three else FMU2Slave

    def on_message3(environment, status, category, message):
        log.append(_log_line(status, name, message))

    def on_message2(component, instance_name, status, category, message):
        log.append(_log_line(status, instance_name.decode(errors="replace"), message))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(on_message2)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        fmu = slave(
            guid=md.guid,
            unzipDirectory=str(unzipped),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        if three:
            fmu.instantiate(loggingOn=True, logMessage=on_message3)
        else:
            fmu.instantiate(callbacks=callbacks, loggingOn=True)
    except Exception as exc:  # no binary for this platform, or fmiXInstantiate failed
        raise FmuLoadError(f"{md.modelName}: cannot instantiate the FMU: {exc}") from exc
    fmu._mtn_callbacks = callbacks  # keep the ctypes callbacks alive with the instance
    return fmu


def initialize(
    fmu: LoadedFmu,
    values: Mapping[str, ParameterValue] | None = None,
    start_time: float = 0.0,
    stop_time: float | None = None,
) -> None:
    """Initialise an instance: set up the experiment (FMI 2.0), enter initialisation
    mode, set ``values`` by type (:func:`set_start_values`), exit initialisation mode.

    Raises
    ------
    FmuLoadError
        An unknown variable or a value of the wrong type (the FMU is left in
        initialisation mode; free it).
    fmpy.fmi1.FMICallException
        The FMU refused a call (its message is in the instance's log).
    """
    inst = fmu.instance
    if fmu.version == 2:
        inst.setupExperiment(startTime=start_time, stopTime=stop_time)
        inst.enterInitializationMode()
    else:
        inst.enterInitializationMode(startTime=start_time, stopTime=stop_time)
    set_start_values(fmu, values or {})
    inst.exitInitializationMode()


def require_variables(fmu: LoadedFmu, names: Sequence[str], role: str) -> None:
    """Raise :class:`FmuLoadError` naming the ``role`` and the FMU's variables of that kind
    unless every one of ``names`` is a variable of ``fmu``."""
    missing = [n for n in names if n not in fmu.refs]
    if missing:
        causality = {v.name: v.causality for v in fmu.description.modelVariables}
        wanted = ("parameter",) if "parameter" in role else ("input", "output")
        listed = [n for n in fmu.refs if causality.get(n) in wanted]
        kind = "parameters" if "parameter" in role else "inputs and outputs"
        hints = [(n, closest_name(n, listed) or closest_name(n, fmu.refs)) for n in missing]
        hint = ", ".join(f"{close!r} for {n!r}" for n, close in hints if close)
        if len(missing) == 1 and hint:
            hint = repr(hints[0][1])
        raise FmuLoadError(
            f"{fmu.path.name} has no variable {', '.join(map(repr, missing))} ({role}"
            + (f"; did you mean {hint}?" if hint else "")
            + f"); its {kind} are: {', '.join(listed) or 'none'}"
        )


def set_start_values(fmu: LoadedFmu, values: Mapping[str, ParameterValue]) -> None:
    """Set each of ``values`` through the setter of the variable's declared type (FMI 2.0
    or 3.0), after checking the value fits the type (an integer-valued float is an integer,
    only a bool is a Boolean).

    Raises
    ------
    FmuLoadError
        An unknown variable, or a value that is not of its type.
    """
    require_variables(fmu, list(values), "parameter override")
    values = fmi_parameter_values(fmu.description, values)  # enumerations' names -> integers
    inst = fmu.instance
    for name, value in values.items():
        vr, kind = fmu.refs[name]
        try:
            numeric = kind in _FLOAT_TYPES or kind in _INTEGER_TYPES
            if numeric and (isinstance(value, (bool, str)) or not hasattr(value, "__float__")):
                raise TypeError(value)  # "0.05" or true where a number belongs
            if kind in _FLOAT_TYPES:
                number = float(value)
            elif kind in _INTEGER_TYPES:
                if isinstance(value, float) and not value.is_integer():
                    raise InputError(value)
                number = int(value)
            elif kind == "Boolean" and not isinstance(value, bool):
                raise InputError(value)
        except (TypeError, ValueError):
            raise FmuLoadError(
                f"{fmu.path.name}: {name} is of type {kind}, {value!r} is not a {kind} value"
            ) from None
        if fmu.version == 3 and kind != "Boolean" and kind != "String":
            setter = "setInt64" if kind == "Enumeration" else f"set{kind}"
            getattr(inst, setter)([vr], [number])
        elif kind == "Real":
            inst.setReal([vr], [number])
        elif kind in ("Integer", "Enumeration"):
            inst.setInteger([vr], [number])
        elif kind == "Boolean":
            inst.setBoolean([vr], [bool(value)])
        else:
            inst.setString([vr], [str(value)])


#: FMI 2.0 and 3.0 types set as a float, as an integer.
_FLOAT_TYPES = ("Real", "Float64", "Float32")
_INTEGER_TYPES = (
    "Integer",
    "Enumeration",
    *(f"{u}Int{bits}" for u in ("", "U") for bits in (8, 16, 32, 64)),
)


# --------------------------------------------------------------------------------------
# what a co-simulation checks before it runs: array variables, the connections' causality,
# the FMU's own reason for refusing its parameters, and a design meant for another plant
# --------------------------------------------------------------------------------------


def check_supported(fmu: LoadedFmu | ExtractedFmu) -> None:
    """Refuse an FMU with array variables (FMI 3.0 ``<Dimension>``): the co-simulation
    reads, writes and records scalars only.

    Raises
    ------
    FmuLoadError
        Naming the array variables.
    """
    arrays = [v.name for v in fmu.description.modelVariables if getattr(v, "dimensions", None)]
    if arrays:
        raise FmuLoadError(
            f"{fmu.path.name} has array variables (FMI 3.0 dimensions), which mtn-fmu does "
            f"not support: {', '.join(arrays)}"
        )


#: What each end of a connection must be: read from an output (or a local), written to
#: an input.
READABLE = ("output", "local")
WRITABLE = ("input",)


def require_causality(
    fmu: LoadedFmu, names: Sequence[str], wanted: Sequence[str], role: str
) -> None:
    """Raise :class:`FmuLoadError` unless each of ``names`` (variables of ``fmu``) has one
    of the causalities ``wanted`` (:data:`READABLE` for a connection's source,
    :data:`WRITABLE` for its target): a plant input fed back to the controller would be
    read as a constant, a plant output driven would be refused at the first step.

    The message names the variable, its causality, the ``role`` and the variables that
    would do, the closest first."""
    causality = {v.name: v.causality for v in fmu.description.modelVariables}
    wrong = [n for n in names if causality.get(n) not in wanted]
    if not wrong:
        return
    name = wrong[0]
    fits = [v for v, c in causality.items() if c == wanted[0]]
    close = closest_name(name, fits)
    if close is not None:
        fits = [close, *(v for v in fits if v != close)]
    kinds = "outputs" if wanted[0] == "output" else "inputs"
    raise FmuLoadError(
        f"{fmu.path.name}: {name!r} is {_article(causality.get(name))} "
        f"{causality.get(name)}, not {_article(wanted[0])} {wanted[0]} ({role}); its "
        f"{kinds} are: {', '.join(fits) or 'none'}"
    )


def _article(word: str | None) -> str:
    return "an" if word and word[0] in "aeiou" else "a"


def check_connections(
    ctrl: LoadedFmu,
    plant: LoadedFmu,
    p2c: Mapping[str, str],
    c2p: Mapping[str, str],
    reference_input: str,
) -> None:
    """Refuse a connection whose source is not an output (or a local) or whose target is
    not an input (:func:`require_causality`), before anything runs."""
    require_causality(plant, list(p2c), READABLE, "plant output fed back to the controller")
    require_causality(ctrl, list(p2c.values()), WRITABLE, "controller input fed by the plant")
    require_causality(ctrl, [reference_input], WRITABLE, "controller input of the reference")
    require_causality(ctrl, list(c2p), READABLE, "controller output driving the plant")
    require_causality(plant, list(c2p.values()), WRITABLE, "plant input driven by the controller")
    _connected_once(ctrl, [(f"plant output {s!r}", t) for s, t in p2c.items()], reference_input)
    _connected_once(plant, [(f"controller output {s!r}", t) for s, t in c2p.items()], None)


def _connected_once(
    fmu: LoadedFmu, sources: Sequence[tuple[str, str]], reference_input: str | None
) -> None:
    """Refuse an input of ``fmu`` written twice in a step (the second value would win
    without a word): two sources for one input, or a fed-back output into the reference's."""
    seen: dict[str, str] = {} if reference_input is None else {reference_input: "the reference"}
    for source, target in sources:
        if target in seen:
            raise FmuLoadError(
                f"{fmu.path.name}: input {target!r} is connected twice, to {seen[target]} "
                f"and to {source}; connect each input once"
            )
        seen[target] = source


class ParameterRefusedError(FmuLoadError, FMICallException):
    """An FMU refused the start values it was given (an error status of a setter or of
    ``exitInitializationMode``); the message carries the FMU's own logged reason.

    Also FMPy's :class:`~fmpy.fmi1.FMICallException` of the refused call (its ``function``
    and ``status``), so that a caller catching that still does."""

    def __init__(self, message: str, call: FMICallException) -> None:
        Exception.__init__(self, message)
        self.function, self.status = call.function, call.status


def initialize_reporting(
    fmu: LoadedFmu,
    values: Mapping[str, ParameterValue] | None,
    start_time: float,
    stop_time: float | None,
    log: list[str],
    role: str,
) -> None:
    """:func:`initialize`, with a refusal reported in the FMU's own words.

    ``log`` is the list the instance logs into (:func:`load_fmu`'s); the messages of status
    discard, error or fatal it appended during the call are the reason.

    Raises
    ------
    ParameterRefusedError
        The FMU returned an error status while ``values`` (the caller's) were set or at
        ``exitInitializationMode``: the message names the FMU, the call and the FMU's
        reason (which names the parameter, for this project's FMUs).
    mtn_fmu.errors.RunError
        The FMU refused to initialise with none of the caller's values set: its own
        start values, not the caller's input.
    """
    first = len(log)
    try:
        initialize(fmu, values, start_time, stop_time)
    except FMICallException as exc:
        reasons = [_reason(m) for m in log[first:] if m.startswith(_REFUSALS)]
        said = "; ".join(reasons) or "the FMU logged no reason"
        message = f"{fmu.path.name} ({role}): {str(exc).rstrip('.')}: {said}"
        if values:
            raise ParameterRefusedError(message, exc) from exc
        raise RunError(f"{message} (with its own start values)") from exc


_REFUSALS = ("[DISCARD] ", "[ERROR] ", "[FATAL] ")


def _reason(line: str) -> str:
    """A log line without its ``[LABEL] instance: `` prefix."""
    return line.partition("] ")[2].partition(": ")[2] or line


def hydraulic_design_warning(
    controller: str | Path,
    plant: str | Path,
    values: Mapping[str, ParameterValue] | None = None,
) -> str | None:
    """A warning when the controller runs its package defaults, the design for the
    hydraulic servo, on another plant; ``None`` otherwise.

    The controller carries the defaults when it is this project's (its BuildOptions name
    the structure) and every parameter's start value is the default of that structure,
    after ``values`` (the start values the run sets). The plant is the hydraulic servo
    when its model identifier is :data:`plant_models.hydraulic_fmu.MODEL_IDENTIFIER` or it
    has a parameter for every constant of
    :class:`~plant_models.hydraulic.HydraulicParameters` (``m``, ``k_s``, ... ``chi``: the
    C twins of the tests, whatever their variables' names); its GUID cannot say, it is
    new at every build. Unreadable files give ``None``: the run reports them.
    """
    from controller_fmu.export import format_start, read_build_options
    from controller_fmu.variables import controller_spec
    from mtn_fmu.parameters import ControllerStructure
    from plant_models.hydraulic import HydraulicParameters
    from plant_models.hydraulic_fmu import MODEL_IDENTIFIER

    try:
        with zipfile.ZipFile(controller) as z:
            options = read_build_options(z.read("modelDescription.xml"))
        ctrl = read_model_description(str(controller))
        plant_md = read_model_description(str(plant))
        if not options or plant_md.coSimulation is None:
            return None
        structure = ControllerStructure(
            n=int(options["n"]),
            t=int(options["t"]),
            approximator=options["approximator"],
            centres=int(options.get("centres", 3)),
            hidden=int(options.get("hidden", 20)),
        )
        spec = controller_spec(structure)
    except Exception:  # not this project's controller, or not an FMU: no warning
        return None
    identifier = plant_md.coSimulation.modelIdentifier
    constants = {f.name for f in dataclasses.fields(HydraulicParameters)}
    parameters = {v.name for v in plant_md.modelVariables if v.causality == "parameter"}
    if identifier == MODEL_IDENTIFIER or constants <= parameters:
        return None
    starts = {v.name: v.start for v in ctrl.modelVariables}
    given = dict(values or {})
    for var in spec.variables:
        if var.causality != "parameter":
            continue
        default = format_start(var)
        if starts.get(var.name) != default:
            return None  # built with other values (mtn-fmu build --parameters)
        if var.name in given:
            try:
                value = format_start(dataclasses.replace(var, start=given[var.name]))
            except (TypeError, ValueError):
                return None  # a value the run refuses, naming it
            if value != default:
                return None
    return (
        f"warning: {Path(controller).name} carries the package defaults, a design for the "
        f"hydraulic servo, and {Path(plant).name} ({identifier}) is another plant: these "
        "results say nothing about a design for it; design one with 'mtn-fmu tune --plant "
        f"{plant} --u-min U --u-max U --output FILE.toml' and run with --parameters FILE.toml"
    )
