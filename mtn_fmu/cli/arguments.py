"""What the ``mtn-fmu`` subcommands share: the exit codes, the usage error, and the reading of
the options every command takes alike (a structure, ``NAME=VALUE`` assignments, ``A->B``
connections, a reference, a default FMU, a parameters file, a timeout)."""

from __future__ import annotations

import argparse
import zipfile
from collections.abc import Sequence
from pathlib import Path
from xml.etree import ElementTree

from controller_fmu.export import read_build_options
from mtn_fmu.cosim.loader import interface_of, read_description
from mtn_fmu.cosim.model_exchange import ModelExchangeSettings
from mtn_fmu.errors import InputError
from mtn_fmu.parameter_file import check_parameter_types, read_parameter_file
from mtn_fmu.parameters import ControllerStructure
from mtn_fmu.reference import Reference, SineReference, StepReference, TableReference

__all__ = [
    "EXIT_FAILED",
    "EXIT_INCOMPLETE",
    "EXIT_OK",
    "EXIT_USAGE",
    "UsageError",
    "default_fmu",
    "fmu_structure",
    "me_settings_of",
    "parameters_file",
    "parse_assignments",
    "parse_connections",
    "reference_of",
    "structure_given",
    "structure_of",
    "timeout_option",
]


EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


#: ``mtn-fmu sweep`` stopped by ``--max-runs`` with runs to go (none failed so far): a
#: script must not take a partial study for a finished one
EXIT_INCOMPLETE = 3


class UsageError(InputError):
    """Unusable command-line input (exit code 2)."""


def structure_of(args: argparse.Namespace):
    return ControllerStructure(
        n=args.order,
        t=args.degree,
        approximator=args.approximator,
        centres=args.centres,
        hidden=args.hidden,
    )


def structure_given(args: argparse.Namespace) -> bool:
    """Whether the command line set a structure option (not just the defaults)."""

    return structure_of(args) != ControllerStructure()


def parse_assignments(items: Sequence[str]) -> dict[str, float | int | bool | str]:
    out: dict[str, float | int | bool | str] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise UsageError(f"expected NAME=VALUE, got {item!r}")
        value: float | int | bool | str
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = int(text)
            except ValueError:
                try:
                    value = float(text)
                except ValueError:
                    value = text
        out[name] = value
    return out


def parse_connections(items: Sequence[str], default: dict[str, str]) -> dict[str, str]:
    if not items:
        return dict(default)
    out = {}
    for item in items:
        src, sep, dst = item.partition("->")
        if not sep or not src.strip() or not dst.strip():
            raise UsageError(f"expected SOURCE->TARGET, got {item!r}")
        out[src.strip()] = dst.strip()
    return out


def reference_of(args: argparse.Namespace) -> Reference:
    kind = args.reference
    if kind == "step":
        return StepReference(final=args.step_value, time=args.step_time)
    if kind == "sine":
        return SineReference(args.sine_offset, args.sine_amplitude, args.sine_omega)
    if kind.startswith("csv:"):
        try:
            return TableReference.from_csv(kind[4:])
        except (OSError, ValueError) as exc:
            raise UsageError(str(exc)) from exc
    raise UsageError(f"--reference must be step, sine or csv:FILE, got {kind!r}")


def default_fmu(given: str | None, identifier: str) -> Path:
    """``given``, or ``dist/<identifier>-native-fmi2.fmu`` when it exists (no Python
    needed by the host, what ``--ssp`` then packs), else the Python ``dist/<identifier>.fmu``."""
    if given is not None:
        return Path(given)
    native = Path("dist") / f"{identifier}-native-fmi2.fmu"
    return native if native.is_file() else Path("dist") / f"{identifier}.fmu"


def timeout_option(value: float | None) -> float | None:
    """``--timeout``: ``None`` (the default rule) or a positive number of seconds."""
    if value is not None and not (value > 0):
        raise UsageError(f"--timeout must be a positive number of seconds, got {value}")
    return value


def parameters_file(path: Path | None, structure, fmu: Path | None = None):
    """``(structure, values)`` of a parameters file (``mtn-fmu tune``'s output): the file's
    structure must be the controller's."""

    if path is None:
        return structure, {}
    tuned = read_parameter_file(path)
    if fmu is not None:  # its names and value types against the FMU's parameters
        variables = read_description(fmu, validate=False).modelVariables
        types = {v.name: v.type for v in variables if v.causality == "parameter"}
        check_parameter_types(tuned, types, f"the controller FMU {fmu.name}")
    if tuned.structure is not None and structure is not None and tuned.structure != structure:
        raise UsageError(
            f"{path} is for a controller with {tuned.structure}; this one has {structure} "
            f"(build one for it: mtn-fmu build --parameters {path})"
        )
    return tuned.structure or structure, tuned.values


def fmu_structure(path: Path):
    """The controller structure an FMU was built with (its BuildOptions)."""

    try:
        read_description(path, validate=False)  # a refused archive or a bomb: FmuLoadError
        with zipfile.ZipFile(path) as z:
            options = read_build_options(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as exc:
        raise UsageError(f"{path} is not a valid FMU: {exc}") from exc
    if not options:
        raise UsageError(f"{path} was not built by mtn-fmu (no BuildOptions): give its parameters")
    return ControllerStructure(
        n=int(options["n"]),
        t=int(options["t"]),
        approximator=options["approximator"],
        centres=int(options.get("centres", 3)),
        hidden=int(options.get("hidden", 20)),
    )


def me_settings_of(args: argparse.Namespace, plant: Path) -> ModelExchangeSettings | None:
    """The model-exchange settings ``--me-tolerance`` gives (``None`` without it), refused
    for a plant that runs through co-simulation (it would change nothing)."""
    if args.me_tolerance is None:
        return None
    try:
        settings = ModelExchangeSettings(relative_tolerance=args.me_tolerance)
    except InputError as exc:
        raise UsageError(str(exc).replace("relative_tolerance", "--me-tolerance")) from exc
    if plant.is_file() and interface_of(plant, args.plant_interface) != "me":
        raise UsageError(
            f"--me-tolerance is for a model-exchange plant; {plant.name} runs through "
            "co-simulation (add --plant-interface me to integrate it here)"
        )
    return settings
