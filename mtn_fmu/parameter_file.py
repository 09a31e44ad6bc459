"""The parameters file: controller parameters by FMU variable name, in TOML.

``mtn-fmu tune`` writes it, ``mtn-fmu cosim --parameters``, ``build --parameters``,
``margins --parameters`` and a scenario's ``parameters_file`` read it. Its tables:

- ``[parameters]``: FMU variable name -> value (number, bool or string);
- ``[structure]`` (optional): the :class:`~mtn_fmu.parameters.ControllerStructure` fields
  (``n``, ``t``, ``approximator``, ...) the values were made for;
- ``[tune]`` (optional): the record of how the file was made, read by nobody but people
  and ``margins --parameters`` (the check's lengths).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from mtn_fmu.errors import InputError, did_you_mean
from mtn_fmu.outputs import read_input_file
from mtn_fmu.parameters import ControllerStructure, ParameterValue

__all__ = [
    "TABLES",
    "ParameterFile",
    "check_parameter_types",
    "read_parameter_file",
    "toml_value",
    "write_parameter_file",
]

#: The tables a parameters file may hold.
TABLES = ("parameters", "structure", "tune")


@dataclass(frozen=True)
class ParameterFile:
    """A parameters file: the controller structure it was made for (``None``: any), the FMU
    parameter values by name, and its ``[tune]`` record (empty if none)."""

    structure: ControllerStructure | None
    values: dict[str, ParameterValue]
    path: Path | None = None
    record: Mapping[str, Any] = dataclasses.field(default_factory=dict)


def toml_value(value: Any) -> str:
    """``value`` (bool, int, float incl. inf/nan, str, or a list of them) as TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if math.isnan(value):
            return "nan"
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    text = str(value).replace("\\", "\\\\").replace('"', '\\"')
    return f'"{text}"'


def write_parameter_file(
    path: str | Path,
    structure: ControllerStructure,
    values: Mapping[str, ParameterValue],
    *,
    comments: Sequence[str] = (),
    record: Sequence[str] = (),
) -> Path:
    """Write a parameters file: ``comments`` (lines, ``#`` added), ``[structure]``,
    ``[parameters]`` and, after them, ``record``: TOML lines of the ``[tune]`` table and
    its sub-tables, as the caller formats them (with :func:`toml_value`)."""
    lines = [f"# {c}" if c else "#" for c in comments]
    lines += [
        "",
        "[structure]",
        f"n = {structure.n}",
        f"t = {structure.t}",
        f"approximator = {toml_value(structure.approximator)}",
        "",
        "[parameters]",
    ]
    lines += [f"{toml_value(name)} = {toml_value(value)}" for name, value in values.items()]
    if record:
        lines += ["", *record]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines).lstrip("\n") + "\n", "utf-8")
    return path


def read_parameter_file(path: str | Path) -> ParameterFile:
    """Read a parameters file (see the module's docstring).

    Raises
    ------
    InputError
        The file is missing, not a regular file (a FIFO, a device), over
        :data:`~mtn_fmu.outputs.INPUT_FILE_LIMIT`, not UTF-8, not TOML (or nested too deeply
        to read), or its tables are not of that form.
    """
    path = Path(path)
    text = read_input_file(path, "parameters file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path} is not a TOML file: {exc}") from exc
    except RecursionError as exc:
        raise InputError(f"{path} is not a parameters file: its TOML is nested too deeply") from exc
    unknown = sorted(set(data) - set(TABLES))
    if unknown:
        raise InputError(
            f"{path}: unknown tables {unknown}{did_you_mean(unknown[0], TABLES)}; "
            f"a parameters file has {', '.join(TABLES)}"
        )
    values = data.get("parameters")
    if not isinstance(values, dict) or not values:
        raise InputError(f"{path} has no [parameters] table of FMU parameter values")
    for name, value in values.items():
        if not isinstance(value, (bool, int, float, str)):
            raise InputError(f"{path}: parameter {name!r} must be a number, bool or string")
    structure = None
    if "structure" in data:
        s = data["structure"]
        known = [f.name for f in dataclasses.fields(ControllerStructure)]
        extra = sorted(set(s) - set(known)) if isinstance(s, dict) else []
        if not isinstance(s, dict) or extra:
            hint = f"unknown key {extra[0]!r}{did_you_mean(extra[0], known)}; " if extra else ""
            raise InputError(f"{path}: [structure]: {hint}it takes {', '.join(known)}")
        try:
            structure = ControllerStructure(**s)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: [structure]: {exc}") from exc
    record = data.get("tune", {})
    return ParameterFile(structure, dict(values), path, record if isinstance(record, dict) else {})


#: FMI 2.0 and 3.0 types whose values are numbers (an enumeration also takes an item's name).
_NUMBER_TYPES = (
    "Real",
    "Float64",
    "Float32",
    "Integer",
    *(f"{u}Int{bits}" for u in ("", "U") for bits in (8, 16, 32, 64)),
)


def check_parameter_types(
    file: ParameterFile, types: Mapping[str, str], what: str = "the controller FMU"
) -> None:
    """Check a parameters file's values against the FMU's parameters, ``types``
    (name -> FMI type, ``"Real"``, ``"Boolean"``, ...): every name is one of them, and a
    number is where a number belongs (not ``"0.05"``, not ``true``), a bool where a Boolean
    does.

    Raises
    ------
    InputError
        Naming the file and the key; an unknown name with the closest known one.
    """
    where = file.path if file.path is not None else "parameters file"
    for name, value in file.values.items():
        kind = types.get(name)
        if kind is None:
            raise InputError(
                f"{where}: [parameters] {name!r} is not a parameter of {what}"
                f"{did_you_mean(name, types)} ({len(types)} parameters)"
            )
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind in _NUMBER_TYPES and not number:
            raise InputError(
                f"{where}: [parameters] {name!r} is of type {kind}: it needs a number, not "
                f"{toml_value(value)}"
            )
        if kind == "Boolean" and not isinstance(value, bool):
            raise InputError(
                f"{where}: [parameters] {name!r} is of type Boolean: it needs true or false, not "
                f"{toml_value(value)}"
            )
        if kind == "Enumeration" and not (number or isinstance(value, str)):
            raise InputError(
                f"{where}: [parameters] {name!r} is of type Enumeration: it needs an item's "
                f"name or number, not {toml_value(value)}"
            )
