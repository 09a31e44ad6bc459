"""Checks of two loaded FMUs before a co-simulation runs, each with an answer a user can
act on: FMI features this package does not support, connections by causality, a parameter
the FMU refuses at initialisation (with the FMU's own message), and the hydraulic defaults
on another plant.
"""

from __future__ import annotations

import dataclasses
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from fmpy.fmi1 import FMICallException

from mtn_fmu.cosim.archive import read_description
from mtn_fmu.cosim.loader import (
    ExtractedFmu,
    FmuLoadError,
    LoadedFmu,
    initialize,
)
from mtn_fmu.errors import RunError, closest_name
from mtn_fmu.parameters import ParameterValue

__all__ = [
    "READABLE",
    "WRITABLE",
    "ParameterRefusedError",
    "check_connections",
    "check_supported",
    "hydraulic_design_warning",
    "initialize_reporting",
    "require_causality",
]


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
        ctrl = read_description(controller, validate=False)  # the checked archive reader
        plant_md = read_description(plant, validate=False)
        interface = plant_md.coSimulation or plant_md.modelExchange
        if not options or interface is None:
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
    identifier = interface.modelIdentifier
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
