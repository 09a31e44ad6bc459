"""FMI 2.0 plumbing shared by every FMU the project builds.

Each FMU defines its variables once, as a tuple of :class:`FmuVariable`. From that table
come the value references, the registration in the PythonFMU slave, the fast
``get_*``/``set_*`` paths, the ``modelDescription.xml`` (with units, ``Outputs`` and
``InitialUnknowns``), the README tables and the tests.

The FMUs are packaged here rather than by ``pythonfmu build``: PythonFMU writes an empty
``InitialUnknowns`` and cannot write units, so we keep its runtime (the binary that embeds
Python and its ``Fmi2Slave`` base class) and write the rest ourselves.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import uuid
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal
from xml.dom import minidom
from xml.etree.ElementTree import Element, SubElement, fromstring, tostring

from mtn_fmu.errors import InputError, RunError

__all__ = [
    "BUILD_CONFIG",
    "BUILD_OPTIONS_PATH",
    "DefaultExperimentSpec",
    "FmuSpec",
    "FmuVariable",
    "enumeration_value",
    "fmi_parameter_values",
    "package_fmu",
    "read_build_options",
    "ssp_parameter_values",
    "write_build_options",
    "write_model_description",
]

VariableType = Literal["Real", "Integer", "Boolean", "String", "Enumeration"]

#: Name of the JSON file in ``resources/`` with the build-time options of an FMU.
BUILD_CONFIG = "mtn_build.json"

#: Python packages of this project bundled into every FMU's ``resources/``.
BUNDLED_PACKAGES = ("mtn_fmu", "plant_models", "controller_fmu")

LOG_CATEGORIES = {
    "logEvents": "Initialisation, reset, state get/set",
    "logStatusWarning": "Messages with status fmi2Warning",
    "logStatusDiscard": "Messages with status fmi2Discard (a step refused)",
    "logStatusError": "Messages with status fmi2Error (bad input or parameter)",
    "logStatusFatal": "Messages with status fmi2Fatal",
}


@dataclass(frozen=True)
class FmuVariable:
    """One FMI scalar variable: everything the model description and the slave need."""

    name: str
    type: VariableType
    causality: Literal["input", "output", "parameter", "local", "calculatedParameter"]
    variability: Literal["constant", "fixed", "tunable", "discrete", "continuous"]
    start: float | int | bool | str | None
    description: str
    unit: str = ""
    #: dotted path of the core parameter this variable sets (parameters only)
    target: str = ""
    #: outputs only: the inputs it depends on directly (FMI ``dependencies``); ``()`` for
    #: none (computed in ``doStep``, no direct feedthrough), ``None`` not declared (which
    #: FMI reads as "depends on every input")
    dependencies: tuple[str, ...] | None = None
    #: Enumerations only: the item names, item ``i + 1`` is ``items[i]`` (FMI
    #: ``<Item name=.. value=..>``); ``start`` is a name. Set as an integer (FMI 2.0
    #: ``fmi2SetInteger``, FMI 3.0 ``fmi3SetInt64``).
    items: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.dependencies is not None and self.causality != "output":
            raise InputError(f"{self.name}: only an output declares dependencies")
        if (self.type == "Enumeration") != bool(self.items):
            raise InputError(f"{self.name}: an Enumeration, and only it, has items")
        if self.items and self.start is not None and self.start not in self.items:
            raise InputError(f"{self.name}: start {self.start!r} is not one of {self.items}")

    @property
    def declared_type(self) -> str:
        """The name of an enumeration's type (``differentiator.kind`` ->
        ``DifferentiatorKind``); empty for the other types."""
        if not self.items:
            return ""
        return "".join(part.capitalize() for part in re.split(r"[._\[\]]+", self.name) if part)

    def xml_attributes(self, value_reference: int) -> dict[str, str]:
        """The attributes every FMI version's variable element carries (name, value
        reference, description, causality, variability, initial)."""
        attrs = {
            "name": self.name,
            "valueReference": str(value_reference),
            "description": self.description,
            "causality": self.causality,
            "variability": self.variability,
        }
        if self.initial is not None:
            attrs["initial"] = self.initial
        return attrs

    def item_values(self) -> tuple[tuple[str, int], ...]:
        """An enumeration's ``(name, value)`` items: values ``1 .. len(items)``."""
        return tuple((name, i) for i, name in enumerate(self.items, start=1))

    @property
    def initial(self) -> str | None:
        """``exact`` for inputs' and parameters' starts, ``calculated`` for outputs."""
        if self.causality == "output":
            return "calculated" if self.start is None else "exact"
        return None


@dataclass(frozen=True)
class DefaultExperimentSpec:
    """The model description's ``DefaultExperiment``: what a tool runs by default."""

    start_time: float = 0.0
    stop_time: float = 10.0
    step_size: float = 1e-4

    def write(self, root: Element) -> None:
        """Append the ``DefaultExperiment`` element (the same in FMI 2.0 and 3.0)."""
        SubElement(
            root,
            "DefaultExperiment",
            {
                "startTime": repr(self.start_time),
                "stopTime": repr(self.stop_time),
                "stepSize": repr(self.step_size),
            },
        )


@dataclass(frozen=True)
class FmuSpec:
    """What makes one FMU: identifier, the variable table, the slave module and options."""

    model_identifier: str
    description: str
    variables: tuple[FmuVariable, ...]
    slave_module: str  #: module (inside the bundled packages) that defines the slave class
    experiment: DefaultExperimentSpec = field(default_factory=DefaultExperimentSpec)
    build_options: dict[str, Any] = field(default_factory=dict)
    can_handle_state: bool = True
    #: more of the build, for the FMU's runtime only (``resources/mtn_build.json``), e.g. the
    #: tuned start values the runtime's copy of the table must have
    config: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise InputError(f"{self.model_identifier}: duplicate variable names")

    def value_references(self) -> dict[str, int]:
        """``name -> valueReference``: the position in the table."""
        return {v.name: i for i, v in enumerate(self.variables)}


def enumeration_value(name: str, items: Iterable[tuple[str, int]], value: Any) -> int:
    """The integer of an enumeration item given by its ``name`` or its integer ``value``.

    Parameters
    ----------
    name : str
        The variable (for the message).
    items : iterable of (str, int)
        The enumeration's items, ``(name, value)``.
    value : str or int
        An item's name (``"levant"``) or value (``2``, or ``"2"`` as a model description's
        ``start`` reads).

    Raises
    ------
    ValueError
        ``value`` is neither; the message names the allowed items.
    """
    table = dict(items)
    if isinstance(value, str) and value in table:
        return table[value]
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        value = int(value)  # a start value as a model description writes it ("2")
    if (
        not isinstance(value, (bool, str))
        and isinstance(value, (int, float))
        and value in table.values()
    ):
        return int(value)
    allowed = ", ".join(f"{item!r} ({number})" for item, number in table.items())
    raise InputError(
        f"{name} is an enumeration: {value!r} is not one of its items {allowed} "
        "(give the name or its integer)"
    )


def fmi_parameter_values(
    model_description: Any, values: Mapping[str, Any], *, host_sets_enumerations: bool = True
) -> dict[str, Any]:
    """``values`` as an FMU takes them: each enumeration's item name (``"levant"``)
    replaced by its integer from the FMU's model description, the other values as given.

    The one place where a host (``cosimulate``, libcosim, SSP parameter sets) maps the
    names of parameter files and scenarios onto an FMU's enumerations.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription or path
        Of the FMU (FMI 2.0 or 3.0), as :func:`fmpy.read_model_description` reads it, or
        the FMU's path.
    values : mapping
        ``{variable name: value}``; names not in the FMU are passed through (the caller
        reports them).
    host_sets_enumerations : bool
        ``False`` for a host that cannot set an enumeration (OSP libcosim 0.11 ignores FMI
        2.0 enumeration variables, measured): a value for one is refused, saying what to
        do instead.

    Raises
    ------
    ValueError
        A value that is not an item of its enumeration (the message names the items), or
        any value for an enumeration when ``host_sets_enumerations`` is false.
    """
    if isinstance(model_description, (str, Path)):
        from fmpy import read_model_description

        model_description = read_model_description(str(model_description))
    model = model_description.modelName
    declared = {
        v.name: v.declaredType
        for v in model_description.modelVariables
        if v.type == "Enumeration" and v.declaredType is not None
    }
    if not host_sets_enumerations and declared.keys() & values.keys():
        names = ", ".join(name for name in values if name in declared)
        raise InputError(
            f"{model}: {names} is an FMI enumeration, which this host (OSP libcosim 0.11) "
            "ignores and cannot set: build the FMU with that start value (mtn-fmu build "
            "--parameters FILE.toml) or run the loop with mtn-fmu cosim"
        )
    out = dict(values)
    for name, value in values.items():
        if name in declared:
            items = ((item.name, int(item.value)) for item in declared[name].items)
            out[name] = enumeration_value(f"{model}: {name}", items, value)
    return out


def ssp_parameter_values(
    ssp_file: str | Path, *, host_sets_enumerations: bool = True
) -> dict[str, dict[str, Any]]:
    """The parameter bindings of an SSP archive, ``{component: {variable: value}}``, each
    checked by :func:`fmi_parameter_values` against the component's FMU in the archive.

    ``host_sets_enumerations=False`` (OSP libcosim 0.11's SSP loader, which ignores a
    binding of an FMI 2.0 enumeration and runs with the FMU's start value, measured) refuses
    a file that binds one, instead of a silently different run.

    Raises
    ------
    ValueError
        As :func:`fmi_parameter_values`.
    """
    import io

    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    out: dict[str, dict[str, Any]] = {}
    with zipfile.ZipFile(ssp_file) as archive:
        for element in read_ssd(str(ssp_file)).system.elements:
            bound = {
                p.name: p.value
                for binding in element.parameterBindings
                for values in binding.parameterValues
                for p in values.parameters
            }
            description = read_model_description(io.BytesIO(archive.read(element.source)))
            out[element.name] = fmi_parameter_values(
                description, bound, host_sets_enumerations=host_sets_enumerations
            )
    return out


#: Where a model description keeps the build options, per FMI version: FMI 2.0's vendor
#: annotation of this tool, FMI 3.0's annotation of its type.
BUILD_OPTIONS_PATH = {
    2: ("VendorAnnotations", "Tool", {"name": "mtn-fmu"}),
    3: ("Annotations", "Annotation", {"type": "mtn-fmu"}),
}


def write_build_options(root: Element, options: Mapping[str, Any], fmi_version: int) -> None:
    """Record ``options`` (``n``, ``t``, ``approximator``, ...: what the binary was built
    for) in the model description ``root`` at :data:`BUILD_OPTIONS_PATH`; nothing if empty.
    """
    if not options:
        return
    outer, inner, attrs = BUILD_OPTIONS_PATH[fmi_version]
    node = SubElement(SubElement(root, outer), inner, attrs)
    build = SubElement(node, "BuildOptions")
    for key, value in options.items():
        SubElement(build, "Option", {"name": key, "value": str(value)})


def read_build_options(model_description: str | bytes) -> dict[str, str]:
    """The build options a model description (its XML text) records, FMI 2.0 or 3.0;
    empty for an FMU this project did not build."""
    root = fromstring(model_description)
    found: dict[str, str] = {}
    for outer, inner, attrs in BUILD_OPTIONS_PATH.values():
        ((key, value),) = attrs.items()
        where = f"./{outer}/{inner}[@{key}='{value}']/BuildOptions/Option"
        found |= {o.get("name", ""): o.get("value", "") for o in root.iterfind(where)}
    return found


def format_start(var: FmuVariable) -> str:
    """A ``start`` attribute as FMI writes it (``INF``, ``true``, shortest float repr; an
    enumeration's item by its integer)."""
    value = var.start
    if var.type == "Enumeration":
        return str(enumeration_value(var.name, var.item_values(), value))
    if var.type == "Real":
        x = float(value)  # type: ignore[arg-type]
        if math.isinf(x):
            return "INF" if x > 0 else "-INF"
        return repr(x)
    if var.type == "Boolean":
        return "true" if value else "false"
    return str(value)


def model_description_xml(spec: FmuSpec, guid: str, generation_tool: str) -> str:
    """The ``modelDescription.xml`` of an FMI 2.0 Co-Simulation FMU, as text."""
    root = Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": spec.model_identifier,
            "guid": guid,
            "description": spec.description,
            "generationTool": generation_tool,
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": spec.model_identifier,
            "needsExecutionTool": "true",  # a host that is a Python process (docs/toolchains.md)
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true",
            "canGetAndSetFMUstate": str(spec.can_handle_state).lower(),
            "canSerializeFMUstate": str(spec.can_handle_state).lower(),
        },
    )
    units = sorted({v.unit for v in spec.variables if v.unit})
    if units:
        defs = SubElement(root, "UnitDefinitions")
        for unit in units:
            SubElement(defs, "Unit", {"name": unit})
    enumerations = [v for v in spec.variables if v.items]
    if enumerations:
        types = SubElement(root, "TypeDefinitions")
        for var in enumerations:
            simple = SubElement(types, "SimpleType", {"name": var.declared_type})
            node = SubElement(simple, "Enumeration")
            for item, number in var.item_values():
                SubElement(node, "Item", {"name": item, "value": str(number)})
    cats = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(cats, "Category", {"name": name, "description": text})
    spec.experiment.write(root)
    write_build_options(root, spec.build_options, fmi_version=2)
    mv = SubElement(root, "ModelVariables")
    for vr, var in enumerate(spec.variables):
        sv = SubElement(mv, "ScalarVariable", var.xml_attributes(vr))
        type_attrs: dict[str, str] = {}
        if var.items:
            type_attrs["declaredType"] = var.declared_type
        if var.start is not None:
            type_attrs["start"] = format_start(var)
        if var.unit:
            type_attrs["unit"] = var.unit
        SubElement(sv, var.type, type_attrs)
    structure = SubElement(root, "ModelStructure")
    outputs = [i for i, v in enumerate(spec.variables) if v.causality == "output"]
    if outputs:
        node = SubElement(structure, "Outputs")
        index = {v.name: i + 1 for i, v in enumerate(spec.variables)}
        for i in outputs:
            attrs = {"index": str(i + 1)}
            deps = spec.variables[i].dependencies
            if deps is not None:
                attrs["dependencies"] = " ".join(str(index[name]) for name in deps)
            SubElement(node, "Unknown", attrs)
        # Co-Simulation: outputs with initial="calculated" are the initial unknowns
        initial = [i for i in outputs if spec.variables[i].initial == "calculated"]
        if initial:
            node = SubElement(structure, "InitialUnknowns")
            for i in initial:
                SubElement(node, "Unknown", {"index": str(i + 1), "dependencies": ""})
    return pretty_xml(root)


def pretty_xml(root: Element) -> str:
    """``root`` as indented UTF-8 XML (whitespace-only text of a parsed tree dropped first,
    so that re-serialising a parsed description does not double its indentation)."""
    for node in root.iter():
        if node.text is not None and not node.text.strip():
            node.text = None
        if node.tail is not None and not node.tail.strip():
            node.tail = None
    text = minidom.parseString(tostring(root, encoding="unicode")).toprettyxml(indent="  ")
    return text.replace('<?xml version="1.0" ?>', '<?xml version="1.0" encoding="UTF-8"?>')


def write_model_description(spec: FmuSpec, path: Path, guid: str | None = None) -> str:
    """Write ``modelDescription.xml`` to ``path``; return the GUID used."""
    from mtn_fmu import __version__

    guid = guid or "{" + str(uuid.uuid4()) + "}"
    path.write_text(model_description_xml(spec, guid, f"mtn-fmu {__version__}"), "utf-8")
    return guid


def _pythonfmu_runtime() -> tuple[Path, list[tuple[Path, str]]]:
    """PythonFMU's package folder and its binaries as ``(file, platform folder)``."""
    import pythonfmu

    here = Path(pythonfmu.__file__).parent
    binaries = []
    for lib in sorted((here / "resources" / "binaries").rglob("*")):
        if lib.suffix in (".so", ".dll", ".dylib"):
            binaries.append((lib, lib.parent.name))
    if not binaries:
        raise RunError(f"no PythonFMU runtime binaries found under {here}")
    return here, binaries


def _project_root() -> Path:
    return Path(__file__).resolve().parent.parent


#: Non-Python files of the bundled packages that their code reads at run time. A Python FMU
#: loaded in a process puts its ``resources/`` first on ``sys.path``, and a worker process
#: spawned from it (Dask, multiprocessing) then imports the bundled copies: the native
#: co-simulation loop must find its C source there too (``mtn_fmu.cosim.native_loop``).
BUNDLED_DATA = ("controller_fmu/native/host/cosim_loop.c",)


def _iter_package_files(package_dir: Path) -> Iterable[Path]:
    for path in sorted(package_dir.rglob("*.py")):
        if "__pycache__" not in path.parts:
            yield path
    for name in BUNDLED_DATA:
        path = _project_root() / name
        if path.is_relative_to(package_dir):
            yield path


def package_fmu(spec: FmuSpec, output_dir: Path, extra_files: Sequence[Path] = ()) -> Path:
    """Write ``<output_dir>/<model_identifier>.fmu`` and return its path.

    Layout: ``modelDescription.xml``; ``binaries/<platform>/<id>.so|.dll`` (PythonFMU's
    runtime, renamed); ``resources/`` with the slave module named in
    ``slavemodule.txt``, the bundled packages, PythonFMU's Python files and the build
    options as JSON; ``documentation/`` with the equations.
    """
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    target = output_dir / f"{spec.model_identifier}.fmu"
    root = _project_root()
    pythonfmu_dir, binaries = _pythonfmu_runtime()
    guid = "{" + str(uuid.uuid4()) + "}"
    from mtn_fmu import __version__

    xml = model_description_xml(spec, guid, f"mtn-fmu {__version__}")
    slave_file = root / Path(*spec.slave_module.split(".")).with_suffix(".py")
    if not slave_file.is_file():
        raise FileNotFoundError(f"slave module not found: {slave_file}")
    tmp = target.with_suffix(".fmu.part")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            for lib, platform in binaries:
                z.write(lib, f"binaries/{platform}/{spec.model_identifier}{lib.suffix}")
            # PythonFMU finds the class by a regex over resources/<module>.py
            z.write(slave_file, f"resources/{slave_file.stem}.py")
            z.writestr("resources/slavemodule.txt", slave_file.stem)
            config = {
                "model_identifier": spec.model_identifier,
                "guid": guid,
                **spec.build_options,
                **spec.config,
            }
            z.writestr(f"resources/{BUILD_CONFIG}", json.dumps(config, indent=2))
            for package in BUNDLED_PACKAGES:
                for path in _iter_package_files(root / package):
                    z.write(path, f"resources/{path.relative_to(root).as_posix()}")
            for path in _iter_package_files(pythonfmu_dir):
                if "tests" not in path.relative_to(pythonfmu_dir).parts:
                    z.write(path, f"resources/pythonfmu/{path.relative_to(pythonfmu_dir)}")
            for path in extra_files:
                z.write(path, f"documentation/{Path(path).name}")
        shutil.move(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target
