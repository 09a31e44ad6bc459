"""The sources of a native FMU: its :class:`NativeModel`, the generated C header, the model
descriptions.

What is typed once in Python is generated, not repeated:

* the variable table (names, types, causalities, start values, value references) is the
  Python FMU's (:class:`~controller_fmu.export.FmuSpec`: the controller's from
  :func:`controller_fmu.variables.controller_spec`, the plant's from
  :func:`plant_models.hydraulic_fmu.plant_spec`);
* from it come ``variables.h`` (:func:`variables_header`: the value references as C
  enumerators, the table as a constant array, ``MTN_N``/``MTN_T`` as compile-time
  constants), the FMI 2.0 ``modelDescription.xml`` (:func:`model_description_fmi2`, written by
  :func:`controller_fmu.export.model_description_xml`, the Python FMU's writer, then marked
  as native), the FMI 3.0 one (:func:`model_description_fmi3`, with the independent variable
  ``time`` after the table's last value reference) and ``buildDescription.xml``;
* :func:`prepare_sources` lays out one FMU's sources (the C files of :data:`SOURCE_DIR`, the
  generated header) and its instantiation token, a hash of them.

They are compiled by :mod:`controller_fmu.native.toolchain` and packaged by
:mod:`controller_fmu.native.build`.
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
import uuid
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, fromstring

from controller_fmu.export import (
    LOG_CATEGORIES,
    FmuSpec,
    FmuVariable,
    format_start,
    model_description_xml,
    pretty_xml,
    write_build_options,
)
from mtn_fmu import __version__
from mtn_fmu.errors import InputError, RunError

__all__ = [
    "SOURCE_DIR",
    "TIME",
    "NativeModel",
    "build_description_xml",
    "model_description_fmi2",
    "model_description_fmi3",
    "prepare_sources",
    "variables_header",
]

#: The C sources: shared plumbing here, one model per subfolder.
SOURCE_DIR = Path(__file__).resolve().parent / "src"

_COMMON_SOURCES = ("fmu.c", "linalg.c")
_COMMON_HEADERS = ("fmu.h", "fmu_types.h", "model_api.h", "linalg.h")

_C_TYPE = {
    "Real": "FMU_REAL",
    "Integer": "FMU_INTEGER",
    "Boolean": "FMU_BOOLEAN",
    "String": "FMU_STRING",
    "Enumeration": "FMU_ENUMERATION",
}
_C_CAUSALITY = {
    "input": "FMU_INPUT",
    "output": "FMU_OUTPUT",
    "parameter": "FMU_PARAMETER",
    "local": "FMU_LOCAL",
    "calculatedParameter": "FMU_LOCAL",
    "independent": "FMU_INDEPENDENT",
}
_C_VARIABILITY = {
    "constant": "FMU_CONSTANT",
    "fixed": "FMU_FIXED",
    "tunable": "FMU_TUNABLE",
    "discrete": "FMU_DISCRETE",
    "continuous": "FMU_CONTINUOUS",
}
_FMI3_TYPE = {
    "Real": "Float64",
    "Integer": "Int32",
    "Boolean": "Boolean",
    "String": "String",
    "Enumeration": "Enumeration",
}

#: The independent variable FMI 3.0 requires; value reference: after the table.
TIME = FmuVariable("time", "Real", "independent", "continuous", None, "Simulation time", "s")


@dataclass(frozen=True)
class NativeModel:
    """One native FMU to build: its table, its C model and its compile-time constants.

    Attributes
    ----------
    spec : FmuSpec
        The variable table (the Python FMU's).
    directory : str
        Subfolder of :data:`SOURCE_DIR` with ``model.c`` and ``model.h``.
    constants : mapping
        ``#define``s of the generated header (integers, floats, or strings as C literals).
    families : tuple of str
        Vector variables (``name[1]``, ``name[2]``, ..) the C model addresses as
        ``VR_<NAME>_FIRST + i``; each gets ``_FIRST`` and ``_COUNT`` (0 when absent).
    """

    spec: FmuSpec
    directory: str
    constants: Mapping[str, int | float | str]
    families: tuple[str, ...]

    @property
    def identifier(self) -> str:
        return self.spec.model_identifier


# -- the generated header -----------------------------------------------------------------------


def _c_name(name: str) -> str:
    return "VR_" + re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_").upper()


def _c_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def _c_real(value: float) -> str:
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    if math.isnan(value):
        raise InputError("a start value is NaN")
    text = repr(float(value))
    return text if any(c in text for c in ".eE") else text + ".0"


def _table(model: NativeModel) -> tuple[FmuVariable, ...]:
    """The spec's variables, then ``time``."""
    return (*model.spec.variables, TIME)


def _families(model: NativeModel) -> list[tuple[str, int, int]]:
    """``(C base name, first value reference, count)`` of each vector family; checks that
    ``name[1] .. name[k]`` are consecutive."""
    refs = model.spec.value_references()
    out = []
    for family in model.families:
        count = 0
        while f"{family}[{count + 1}]" in refs:
            count += 1
        first = refs.get(f"{family}[1]", 0)
        for i in range(count):
            if refs[f"{family}[{i + 1}]"] != first + i:
                raise InputError(f"{family}[1..{count}] are not consecutive in the table")
        out.append((_c_name(family), first, count))
    return out


def variables_header(model: NativeModel, token: str) -> str:
    """``variables.h``: constants, value references and the variable table for the C code.

    Parameters
    ----------
    model : NativeModel
        What to describe.
    token : str
        The instantiation token (FMI 2.0 GUID), checked by ``fmi2Instantiate`` /
        ``fmi3InstantiateCoSimulation`` and stored in serialised states.

    Returns
    -------
    str
        The C header.
    """
    table = _table(model)
    names = [_c_name(v.name) for v in table]
    if len(set(names)) != len(names):
        raise InputError(f"{model.identifier}: variable names collide as C identifiers")
    lines = [
        "/* Generated by controller_fmu/native/generate.py from the variable table of the",
        f"   Python FMU ({model.identifier}); do not edit. */",
        "#ifndef MTN_VARIABLES_H",
        "#define MTN_VARIABLES_H",
        "",
        "#include <math.h>",
        "",
        f"#define MODEL_IDENTIFIER_STRING {_c_string(model.identifier)}",
        f"#define INSTANTIATION_TOKEN {_c_string(token)}",
    ]
    for key, value in model.constants.items():
        text = (
            _c_string(value)
            if isinstance(value, str)
            else _c_real(value)
            if isinstance(value, float)
            else str(int(value))
        )
        lines.append(f"#define {key} {text}")
    lines += ["", f"#define N_VARIABLES {len(table)}", "", "enum {"]
    lines += [f"    {name} = {vr}," for vr, name in enumerate(names)]
    lines += ["};", ""]
    for base, first, count in _families(model):
        lines.append(f"#define {base}_FIRST {first}")
        lines.append(f"#define {base}_COUNT {count}")
    # each enumeration's items: their names (for messages) and ITEM_<NAME>_<ITEM> values
    for var in table:
        if not var.items:
            continue
        base = _c_name(var.name)[len("VR_") :]
        lines.append("")
        for item, number in var.item_values():
            lines.append(f"#define ITEM_{base}_{_c_name(item)[len('VR_') :]} {number}")
        names_ = ", ".join(_c_string(item) for item in var.items)
        lines.append(f"static const char *const ITEMS_{base}[{len(var.items)}] = {{{names_}}};")
    lines += ["", "static const FmuVariable MODEL_VARIABLES[N_VARIABLES] = {"]
    for var in table:
        start_real, start_int, start_str = "0.0", "0", "NULL"
        if var.start is not None:
            if var.type == "Real":
                start_real = _c_real(float(var.start))  # type: ignore[arg-type]
            elif var.type in ("Integer", "Boolean"):
                start_int = str(int(var.start))  # type: ignore[arg-type]
            elif var.type == "Enumeration":
                start_int = format_start(var)
            else:
                start_str = _c_string(str(var.start))
        items = (
            f"{len(var.items)}, ITEMS_{_c_name(var.name)[len('VR_') :]}" if var.items else "0, NULL"
        )
        lines.append(
            f"    {{{_c_string(var.name)}, {_C_TYPE[var.type]}, {_C_CAUSALITY[var.causality]}, "
            f"{_C_VARIABILITY[var.variability]}, {start_real}, {start_int}, {start_str}, "
            f"{items}}},"
        )
    lines += ["};", "", "#endif", ""]
    return "\n".join(lines)


# -- model descriptions -------------------------------------------------------------------------


def _generation_tool() -> str:
    return f"mtn-fmu {__version__} (native C99)"


def _sources(model: NativeModel, fmi_version: int) -> list[str]:
    return [f"fmi{fmi_version}.c", *_COMMON_SOURCES, "model.c"]


def model_description_fmi2(model: NativeModel, token: str) -> str:
    """The FMI 2.0 ``modelDescription.xml``: the Python FMU's, marked as native.

    It is written by :func:`controller_fmu.export.model_description_xml` from the same
    table; ``needsExecutionTool`` becomes false, the memory callbacks are used, and the
    ``SourceFiles`` are listed.
    """
    root = fromstring(model_description_xml(model.spec, token, _generation_tool()).encode())
    cosim = root.find("CoSimulation")
    if cosim is None:
        raise RunError("model description without CoSimulation")
    cosim.set("needsExecutionTool", "false")
    cosim.set("canNotUseMemoryManagementFunctions", "false")
    files = Element("SourceFiles")
    for name in _sources(model, 2):
        SubElement(files, "File", {"name": name})
    cosim.insert(0, files)
    return pretty_xml(root)


def model_description_fmi3(model: NativeModel, token: str) -> str:
    """The FMI 3.0 ``modelDescription.xml`` of the same table (plus ``time``)."""
    spec = model.spec
    root = Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": spec.model_identifier,
            "instantiationToken": token,
            "description": spec.description,
            "generationTool": _generation_tool(),
            "variableNamingConvention": "structured",
        },
    )
    SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": spec.model_identifier,
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUState": "true",
            "canSerializeFMUState": "true",
            "canHandleVariableCommunicationStepSize": "true",
            "hasEventMode": "false",
            "providesIntermediateUpdate": "false",
        },
    )
    table = _table(model)
    units = sorted({v.unit for v in table if v.unit})
    if units:
        defs = SubElement(root, "UnitDefinitions")
        for unit in units:
            SubElement(defs, "Unit", {"name": unit})
    enumerations = [v for v in table if v.items]
    if enumerations:
        types = SubElement(root, "TypeDefinitions")
        for var in enumerations:
            node = SubElement(types, "EnumerationType", {"name": var.declared_type})
            for item, number in var.item_values():
                SubElement(node, "Item", {"name": item, "value": str(number)})
    cats = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(cats, "Category", {"name": name, "description": text.replace("fmi2", "fmi3")})
    spec.experiment.write(root)
    variables = SubElement(root, "ModelVariables")
    order = [len(table) - 1, *range(len(table) - 1)]  # time first, as is customary
    for vr in order:
        var = table[vr]
        attrs = var.xml_attributes(vr)
        if var.items:
            attrs["declaredType"] = var.declared_type
        if var.unit:
            attrs["unit"] = var.unit
        if var.start is not None and var.type != "String":
            attrs["start"] = format_start(var)
        node = SubElement(variables, _FMI3_TYPE[var.type], attrs)
        if var.start is not None and var.type == "String":
            SubElement(node, "Start", {"value": str(var.start)})
    structure = SubElement(root, "ModelStructure")
    outputs = [vr for vr, v in enumerate(table) if v.causality == "output"]
    refs = {v.name: vr for vr, v in enumerate(table)}
    for vr in outputs:
        attrs = {"valueReference": str(vr)}
        deps = table[vr].dependencies
        if deps is not None:
            attrs["dependencies"] = " ".join(str(refs[name]) for name in deps)
        SubElement(structure, "Output", attrs)
    for vr in outputs:
        if table[vr].initial == "calculated":
            SubElement(structure, "InitialUnknown", {"valueReference": str(vr), "dependencies": ""})
    write_build_options(root, spec.build_options, fmi_version=3)
    return pretty_xml(root)


def build_description_xml(model: NativeModel) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0): how to compile the FMU from its sources."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = SubElement(root, "BuildConfiguration", {"modelIdentifier": model.identifier})
    # the options the evaluation order needs (warnings are the builder's business)
    files = SubElement(
        config, "SourceFileSet", {"language": "C99", "compilerOptions": "-O2 -ffp-contract=off"}
    )
    for name in _sources(model, 3):
        SubElement(files, "SourceFile", {"name": name})
    SubElement(config, "Library", {"name": "m", "description": "the C math library"})
    return pretty_xml(root)


# -- the source tree ----------------------------------------------------------------------------


def _source_files(model: NativeModel, fmi_version: int) -> list[Path]:
    model_dir = SOURCE_DIR / model.directory
    files = [SOURCE_DIR / f"fmi{fmi_version}.c"]
    files += [SOURCE_DIR / name for name in (*_COMMON_SOURCES, *_COMMON_HEADERS)]
    files += [model_dir / "model.c", model_dir / "model.h"]
    return files


def _token(model: NativeModel, fmi_version: int, files: Iterable[Path]) -> str:
    """A deterministic token: the same sources and table give the same one."""
    digest = hashlib.sha256()
    digest.update(variables_header(model, "").encode())
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    name = f"mtn-fmu-native:{model.identifier}:fmi{fmi_version}:{digest.hexdigest()}"
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, name)) + "}"


def prepare_sources(model: NativeModel, fmi_version: int, work: Path) -> tuple[str, list[Path]]:
    """Copy the sources of one FMU into ``work`` and write its ``variables.h``.

    Parameters
    ----------
    model : NativeModel
        What to build.
    fmi_version : {2, 3}
        Which interface (``fmi2.c`` or ``fmi3.c``).
    work : Path
        An existing folder.

    Returns
    -------
    token : str
        The instantiation token (FMI 2.0 GUID) the sources are built with.
    sources : list of Path
        The ``.c`` files to compile, in ``work``.
    """
    if fmi_version not in (2, 3):
        raise InputError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    files = _source_files(model, fmi_version)
    token = _token(model, fmi_version, files)
    for path in files:
        shutil.copy(path, work / path.name)
    (work / "variables.h").write_text(variables_header(model, token), "utf-8")
    return token, [work / name for name in _sources(model, fmi_version)]
