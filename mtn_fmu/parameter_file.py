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

from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ControllerStructure, ParameterValue

__all__ = ["TABLES", "ParameterFile", "read_parameter_file", "toml_value", "write_parameter_file"]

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
        The file is missing, not TOML, or its tables are not of that form.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text("utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the parameters file {path}: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path} is not a TOML file: {exc}") from exc
    unknown = set(data) - set(TABLES)
    if unknown:
        raise InputError(f"{path}: unknown tables {sorted(unknown)} ({', '.join(TABLES)})")
    values = data.get("parameters")
    if not isinstance(values, dict) or not values:
        raise InputError(f"{path} has no [parameters] table of FMU parameter values")
    for name, value in values.items():
        if not isinstance(value, (bool, int, float, str)):
            raise InputError(f"{path}: parameter {name!r} must be a number, bool or string")
    structure = None
    if "structure" in data:
        s = data["structure"]
        known = {f.name for f in dataclasses.fields(ControllerStructure)}
        if not isinstance(s, dict) or set(s) - known:
            raise InputError(f"{path}: [structure] takes {sorted(known)}")
        try:
            structure = ControllerStructure(**s)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: [structure]: {exc}") from exc
    record = data.get("tune", {})
    return ParameterFile(structure, dict(values), path, record if isinstance(record, dict) else {})
