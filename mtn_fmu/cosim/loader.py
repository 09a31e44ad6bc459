"""One FMU loader for every tool: read and check the model description, extract what this
platform needs, instantiate (FMI 2.0 or 3.0 co-simulation) with the FMU's messages in a log,
and set start values by the variables' declared types. Every FMU (and SSP) archive is
checked before it is read or extracted: a hostile entry or a zip bomb is an
:class:`FmuLoadError` (exit 2), never a file outside the temporary directory or a full disk.

The runner (:func:`mtn_fmu.cosim.cosimulate`), the tuner, the margins study and the paper
study load FMUs through this module; FMPy's ``fmi2``/``fmi3`` bindings do the FMI calls.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import platform, platform_tuple
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave

from controller_fmu.export import fmi_parameter_values
from mtn_fmu.cosim.archive import (
    DEFAULT_MAX_UNPACKED,
    MAX_UNPACKED_VARIABLE,
    FmuLoadError,
    check_archive,
    extract_archive,
    max_unpacked,
    read_description,
)
from mtn_fmu.cosim.model_exchange import ModelExchangeSettings, ModelExchangeSlave
from mtn_fmu.errors import InputError, closest_name
from mtn_fmu.parameters import ParameterValue

__all__ = [
    "ALWAYS_LOGGED",
    "DEFAULT_MAX_UNPACKED",
    "INTERFACES",
    "INTERFACE_NAMES",
    "MAX_UNPACKED_VARIABLE",
    "ExtractedFmu",
    "FmuLoadError",
    "LoadedFmu",
    "check_archive",
    "choose_interface",
    "describe_interface",
    "extract_archive",
    "extract_fmu",
    "initialize",
    "interface_of",
    "load_fmu",
    "max_unpacked",
    "model_identifier",
    "read_description",
    "require_variables",
    "set_start_values",
]


#: The FMI interfaces a plant is taken through: ``"cs"`` (co-simulation: the FMU integrates
#: itself) and ``"me"`` (model exchange: CVODE integrates it here,
#: :mod:`mtn_fmu.cosim.model_exchange`). ``None`` chooses co-simulation where the FMU has it.
INTERFACES = ("cs", "me")


@dataclass(frozen=True)
class ExtractedFmu:
    """A checked FMU file, extracted: instantiate it once or many times, then :meth:`remove`
    the extracted files."""

    path: Path
    description: Any
    unzipped: Path
    python: bool  # PythonFMU's runtime
    interface: str = "cs"  # one of INTERFACES
    me_settings: ModelExchangeSettings | None = None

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
        return _instantiate(
            self.description, self.unzipped, name, log, self.interface, self.me_settings
        )

    def loaded(self, instance: Any) -> LoadedFmu:
        """The record of ``instance`` (one of :meth:`instantiate`'s) with this FMU's data."""
        return LoadedFmu(
            self.path,
            self.description,
            instance,
            self.refs,
            self.unzipped,
            self.python,
            self.interface,
        )

    def remove(self) -> None:
        """Delete the extracted files."""
        shutil.rmtree(self.unzipped, ignore_errors=True)


def choose_interface(md: Any, path: Path, interface: str | None) -> str:
    """The interface an FMU runs through: ``interface`` if the FMU has it, else co-simulation
    where it has it, else model exchange.

    Raises
    ------
    FmuLoadError
        ``interface`` is not one of :data:`INTERFACES`, or the FMU lacks it.
    """
    offered = [
        i for i, kind in zip(INTERFACES, (md.coSimulation, md.modelExchange), strict=True) if kind
    ]
    if interface is not None and interface not in INTERFACES:
        raise FmuLoadError(f"interface must be one of {', '.join(INTERFACES)}, got {interface!r}")
    if not offered:
        raise FmuLoadError(f"{path} has neither a co-simulation nor a model-exchange interface")
    if interface is None:
        return offered[0]
    if interface not in offered:
        names = {"cs": "co-simulation", "me": "model exchange"}
        raise FmuLoadError(
            f"{path} has no {names[interface]} interface (it offers "
            f"{' and '.join(names[i] for i in offered)})"
        )
    return interface


def interface_of(path: str | Path, interface: str | None = None) -> str:
    """The interface (one of :data:`INTERFACES`) the FMU at ``path`` runs through when
    ``interface`` is asked for (``None``: co-simulation where it has it), without extracting it.

    Raises
    ------
    FmuLoadError
        As :func:`choose_interface`, or the file is not a readable FMU.
    """
    return choose_interface(read_description(Path(path)), Path(path), interface)


#: How reports name the interfaces of :data:`INTERFACES`.
INTERFACE_NAMES = {"cs": "co-simulation", "me": "model exchange"}


def describe_interface(interface: str, me_settings: ModelExchangeSettings | None = None) -> str:
    """How reports say a plant ran: ``"co-simulation"``, or ``"model exchange (CVODE BDF,
    relative tolerance 1e-10)"`` with ``me_settings``' tolerance (default: the default)."""
    if interface != "me":
        return INTERFACE_NAMES.get(interface, interface)
    tol = (me_settings or ModelExchangeSettings()).relative_tolerance
    return f"model exchange (CVODE BDF, relative tolerance {tol:g})"


def model_identifier(md: Any, interface: str) -> str:
    """The model identifier of ``md``'s ``interface`` (one of :data:`INTERFACES`)."""
    return (md.coSimulation if interface == "cs" else md.modelExchange).modelIdentifier


def extract_fmu(
    path: str | Path,
    interface: str | None = None,
    me_settings: ModelExchangeSettings | None = None,
) -> ExtractedFmu:
    """Check that ``path`` is an FMI 2.0 or 3.0 FMU with a co-simulation or a model-exchange
    interface and extract it.

    ``interface`` (one of :data:`INTERFACES`) chooses how it runs; by default through
    co-simulation where the FMU has it, else model exchange, integrated with ``me_settings``
    (:class:`~mtn_fmu.cosim.model_exchange.ModelExchangeSettings`' defaults if ``None``).

    The archive is checked entry by entry and by its total size before anything is
    extracted (:func:`check_archive`), and extracted by :func:`extract_archive` into a
    new temporary directory, removed again on any error.

    Raises
    ------
    FmuLoadError
        The file is missing, a refused archive (an absolute, backslash, drive, ``..`` or
        symbolic-link entry, more than :func:`max_unpacked` bytes), not an FMU, of another
        FMI version, without the interface asked for, ``me_settings`` for an FMU that runs
        through co-simulation, or a Python FMU without the resource file its runtime needs.
    OutputError
        The temporary directory has no room for the files.
    """
    path = Path(path)
    md = read_description(path)
    if md.fmiVersion not in ("2.0", "3.0"):
        raise FmuLoadError(
            f"{path} is an FMI {md.fmiVersion} FMU; co-simulation needs FMI 2.0 or 3.0"
        )
    chosen = choose_interface(md, path, interface)
    if me_settings is not None and chosen != "me":
        raise FmuLoadError(
            f"{path.name} runs through co-simulation (it integrates itself): a model-exchange "
            "tolerance does not apply to it; ask for the model-exchange interface (me) to use one"
        )
    unzipped = extract_archive(path, include=_needed)
    try:
        # PythonFMU's runtime dereferences resources/slavemodule.txt without checking it:
        # a PythonFMU FMU without it would crash the host process, so check first
        python = _is_pythonfmu(unzipped, md, chosen)
        if python and not (unzipped / "resources" / "slavemodule.txt").is_file():
            raise FmuLoadError(f"{path} is a Python FMU without resources/slavemodule.txt")
    except BaseException:
        shutil.rmtree(unzipped, ignore_errors=True)
        raise
    return ExtractedFmu(path, md, unzipped, python, chosen, me_settings)


@dataclass(frozen=True)
class LoadedFmu:
    """One loaded FMU: its description, its instance and fast access to its variables."""

    path: Path
    description: Any
    instance: Any
    refs: dict[str, tuple[int, str]]  # name -> (valueReference, type)
    unzipped: Path
    python: bool = False  # PythonFMU's runtime
    interface: str = "cs"  # one of INTERFACES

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


def _is_pythonfmu(unzipped: Path, md: Any, interface: str) -> bool:
    """Whether the FMU's binary is PythonFMU's runtime (it names its resource file)."""
    binaries = unzipped / "binaries"
    ident = model_identifier(md, interface)
    for lib in binaries.glob(f"*/{ident}.*") if binaries.is_dir() else ():
        if b"slavemodule.txt" in lib.read_bytes():
            return True
    return False


def load_fmu(
    path: str | Path,
    name: str,
    log: list[str],
    debug: bool = False,
    interface: str | None = None,
    me_settings: ModelExchangeSettings | None = None,
) -> LoadedFmu:
    """Extract and instantiate the FMU at ``path`` as instance ``name``, through
    ``interface``, integrated with ``me_settings`` through model exchange (see
    :func:`extract_fmu`).

    Errors and warnings always reach ``log`` (the categories of :data:`ALWAYS_LOGGED` that the
    FMU declares); with ``debug`` every category does.
    """
    extracted = extract_fmu(path, interface, me_settings)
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


def _instantiate(
    md: Any,
    unzipped: Path,
    name: str,
    log: list[str],
    interface: str = "cs",
    me_settings: ModelExchangeSettings | None = None,
) -> Any:
    """An FMI 2.0 or 3.0 co-simulation instance with logging on, its messages appended to
    ``log`` in one format (FMI 3.0's logger has no instance name: ``name`` stands in);
    FMI 3.0 without event mode or early return. Through model exchange, the instance is
    wrapped in a :class:`~mtn_fmu.cosim.model_exchange.ModelExchangeSlave`, which answers
    the same calls."""
    three = md.fmiVersion == "3.0"
    if interface == "me":
        slave = FMU3Model if three else FMU2Model
    else:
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
            modelIdentifier=model_identifier(md, interface),
            instanceName=name,
        )
        if three:
            fmu.instantiate(loggingOn=True, logMessage=on_message3)
        else:
            fmu.instantiate(callbacks=callbacks, loggingOn=True)
    except Exception as exc:  # no binary for this platform, or fmiXInstantiate failed
        raise FmuLoadError(f"{md.modelName}: cannot instantiate the FMU: {exc}") from exc
    if interface == "me":
        fmu = ModelExchangeSlave(fmu, md, me_settings)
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
