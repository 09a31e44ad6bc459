"""Build the native FMUs: the MTN controller and the hydraulic plant in C99, FMI 2.0 and 3.0.

The FMUs need no Python: the binaries are compiled from ``controller_fmu/native/src`` (C99,
libm only) with the FMI headers FMPy ships, one per :class:`Platform`: ``linux64`` with the
system C compiler (``cc``), ``win64`` with the MinGW-w64 cross compiler
(``x86_64-w64-mingw32-gcc``, Debian's ``gcc-mingw-w64-x86-64``). By default every platform
whose compiler is present is built (:func:`select_platforms`). What is typed once in Python
is generated, not repeated:

* the variable table (names, types, causalities, start values, value references) comes
  from :func:`controller_fmu.variables.controller_spec` and
  :func:`plant_models.hydraulic_fmu.plant_spec`, the tables of the Python FMUs;
* from it come ``variables.h`` (the value references as C enumerators, the table as a
  constant array, ``MTN_N``/``MTN_T`` as compile-time constants), the FMI 2.0
  ``modelDescription.xml`` (written by :func:`controller_fmu.export.model_description_xml`,
  the Python FMU's writer, then marked as native) and the FMI 3.0 one.

Each FMU carries its sources in ``sources/`` (with ``buildDescription.xml`` for FMI 3.0),
so a tool can rebuild it for another platform.

Names. The model identifiers are the contract's, ``MTNController`` and ``HydraulicServo``:
a native FMU is a drop-in replacement for the Python one (same identifier, same variable
names and value references). The files differ, ``MTNController-native-fmi2.fmu``,
``MTNController-native-fmi3.fmu``, ``HydraulicServo-native-fmi2.fmu`` and
``HydraulicServo-native-fmi3.fmu``, so that they sit next to ``MTNController.fmu`` and
``HydraulicServo.fmu`` in one output folder. FMI 3.0 requires an independent variable:
``time`` is added with the value reference after the table's last.

Run ``python -m controller_fmu.native.build --output-dir dist`` (see :func:`main`).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Mapping, Sequence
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
)
from controller_fmu.variables import SAMPLE_TOLERANCE, controller_spec
from mtn_fmu.parameters import ControllerStructure, MTNParameters

__all__ = [
    "CFLAGS",
    "HOST_SOURCE",
    "LINUX64",
    "LOOP_SOURCE",
    "PLATFORMS",
    "SANITIZER_FLAGS",
    "SOURCE_DIR",
    "WIN64",
    "NativeModel",
    "Platform",
    "ToolchainMissingError",
    "add_platforms_option",
    "asan_runtime",
    "build_description_xml",
    "build_native_fmu",
    "build_native_fmus",
    "compile_host",
    "compile_library",
    "compile_loop_library",
    "controller_model",
    "fmi_headers",
    "main",
    "model_description_fmi2",
    "model_description_fmi3",
    "native_fmu_name",
    "parse_platforms",
    "plant_model",
    "platform_report",
    "prepare_sources",
    "sanitizer_compiler",
    "select_platforms",
    "variables_header",
]

#: The C sources: shared plumbing here, one model per subfolder.
SOURCE_DIR = Path(__file__).resolve().parent / "src"

#: The C co-simulation master of the tests (no Python in its process).
HOST_SOURCE = Path(__file__).resolve().parent / "host" / "fmu_host.c"

#: The communication loop of :func:`mtn_fmu.cosim.cosimulate` in C, a shared library
#: loaded by :mod:`mtn_fmu.native_loop`.
LOOP_SOURCE = Path(__file__).resolve().parent / "host" / "cosim_loop.c"

#: Compiler flags. ``-ffp-contract=off``: no fused multiply-add unless written (the
#: evaluation order is part of the back-to-back agreement with the Python core);
#: ``-fvisibility=hidden``: only the FMI functions are exported, so several native FMUs
#: can share a process without their internal symbols meeting.
CFLAGS: tuple[str, ...] = (
    "-std=c99",
    "-pedantic",
    "-O2",
    "-shared",
    "-fPIC",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-ffp-contract=off",
    "-fvisibility=hidden",
)

#: Flags of the C host: an executable, same warnings and evaluation order.
_HOST_CFLAGS = ("-std=c99", "-pedantic", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off")

#: Added to :data:`CFLAGS` for the sanitised test builds (``sanitize=True``, clang): every
#: AddressSanitizer and UndefinedBehaviorSanitizer report aborts the process; the ASan
#: runtime is a shared library the host process preloads (see :func:`asan_runtime`). The
#: release build is not affected.
SANITIZER_FLAGS: tuple[str, ...] = (
    "-g",
    "-fno-omit-frame-pointer",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
    "-shared-libasan",
)

_COMMON_SOURCES = ("fmu.c", "linalg.c")
_COMMON_HEADERS = ("fmu.h", "fmu_types.h", "model_api.h", "linalg.h")
_FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}

# -- platforms ----------------------------------------------------------------------------------


class ToolchainMissingError(RuntimeError):
    """The compiler of a platform is not available here (the message says why and what
    to install)."""


@dataclass(frozen=True)
class Platform:
    """A target of the native binaries: where they go in the FMU and how they are compiled.

    Attributes
    ----------
    name : str
        The FMI 2.0 platform folder, also the name on the command line (``linux64``).
    fmi3_folder : str
        The FMI 3.0 platform tuple (``x86_64-linux``).
    compiler : str
        The C compiler, a program on ``PATH``.
    suffix : str
        Of the shared library (``.so``, ``.dll``).
    exe_suffix : str
        Of an executable (``""``, ``.exe``).
    cflags : tuple of str
        Flags of the FMU binaries (the shared library).
    libraries : tuple of str
        Linked after the sources.
    host_libraries : tuple of str
        Linked into the C host (:data:`HOST_SOURCE`).
    package : str
        The Debian package with the compiler, for the message when it is missing.
    build_os : str or None
        ``sys.platform`` on which ``compiler`` targets this platform (a native compiler);
        ``None`` for a cross compiler, usable from any build machine.
    """

    name: str
    fmi3_folder: str
    compiler: str
    suffix: str
    exe_suffix: str
    cflags: tuple[str, ...]
    libraries: tuple[str, ...]
    host_libraries: tuple[str, ...]
    package: str
    build_os: str | None

    def folder(self, fmi_version: int) -> str:
        """``binaries/<folder>`` of this platform for FMI ``fmi_version``."""
        return self.name if fmi_version == 2 else self.fmi3_folder

    def binary(self, identifier: str, fmi_version: int) -> str:
        """The binary's path inside the FMU, e.g. ``binaries/win64/MTNController.dll``."""
        return f"binaries/{self.folder(fmi_version)}/{identifier}{self.suffix}"

    def find_compiler(self, compiler: str | None = None) -> str:
        """The compiler's path.

        Raises
        ------
        ToolchainMissingError
            This build machine cannot target the platform, or the compiler is not on PATH.
        """
        if self.build_os is not None and not (
            sys.platform.startswith(self.build_os) and _machine() == "x86_64"
        ):
            raise ToolchainMissingError(
                f"{self.name}: '{self.compiler}' builds {self.name} binaries only on "
                f"{self.build_os} x86_64 (this is {sys.platform} {_machine()})"
            )
        path = shutil.which(compiler or self.compiler)
        if path is None:
            raise ToolchainMissingError(
                f"{self.name}: no C compiler: '{compiler or self.compiler}' is not on PATH "
                f"(Debian: apt-get install {self.package})"
            )
        return path


def _machine() -> str:
    machine = platform.machine().lower()
    return "x86_64" if machine in ("x86_64", "amd64") else machine


#: Other compiler settings of the linux64 binaries: ``{name: (compiler, flags removed,
#: flags added)}``. Not for release: they measure how far the results move between builds
#: (``benchmarks/spread.py``), which the tests' cross-implementation tolerances must exceed.
#: ``MTN_FMU_NATIVE_VARIANT=<name>`` in the environment builds :data:`LINUX64` so (read once,
#: when this module is imported), e.g. for a test run of the agreement tests.
BUILD_VARIANTS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    "release": ("cc", (), ()),
    # (at -O0 gcc 12 warns of a deliberate snprintf truncation that -O2 proves bounded)
    "O0": ("cc", ("-O2",), ("-O0", "-Wno-format-truncation")),
    "O3": ("cc", ("-O2",), ("-O3",)),
    "march-native": ("cc", (), ("-march=native",)),
    # fused multiply-adds wherever the compiler likes (x86-64-v3 has FMA)
    "fma-contract": ("cc", ("-ffp-contract=off",), ("-march=x86-64-v3", "-ffp-contract=fast")),
    "clang": ("clang", (), ()),
    "clang-O3-native-fma": (
        "clang",
        ("-O2", "-ffp-contract=off"),
        ("-O3", "-march=native", "-ffp-contract=fast"),
    ),
}

#: The environment variable that selects a :data:`BUILD_VARIANTS` entry.
BUILD_VARIANT_ENV = "MTN_FMU_NATIVE_VARIANT"


def _build_variant(base: Platform) -> Platform:
    """``base`` with the compiler settings of ``$MTN_FMU_NATIVE_VARIANT`` (default as is)."""
    name = os.environ.get(BUILD_VARIANT_ENV, "")
    if not name:
        return base
    if name not in BUILD_VARIANTS:
        raise ValueError(
            f"{BUILD_VARIANT_ENV}={name!r} is not a build variant "
            f"(one of {', '.join(BUILD_VARIANTS)})"
        )
    compiler, removed, added = BUILD_VARIANTS[name]
    flags = tuple(f for f in base.cflags if f not in removed) + added
    return dataclasses.replace(base, compiler=compiler, cflags=flags)


#: Linux x86-64 with the system compiler and the flags above (or a build variant, see
#: :data:`BUILD_VARIANTS`).
LINUX64 = _build_variant(
    Platform(
        name="linux64",
        fmi3_folder="x86_64-linux",
        compiler="cc",
        suffix=".so",
        exe_suffix="",
        cflags=CFLAGS,
        libraries=("-lm",),
        host_libraries=("-ldl", "-lm"),
        package="gcc",
        build_os="linux",
    )
)

#: Windows x64, cross-compiled with MinGW-w64 against msvcrt.dll. The same flags but
#: ``-fPIC`` and ``-fvisibility`` (a DLL exports what is declared ``__declspec(dllexport)``,
#: which the FMI headers' ``FMI2_Export``/``FMI3_Export`` do on ``_WIN32``); libgcc linked
#: statically, so the DLL imports nothing but KERNEL32 and the C runtime; no time stamp in
#: the PE header and the default image base (ld derives its automatic one from the output
#: path, a temporary folder), so the same sources give the same DLL.
WIN64 = Platform(
    name="win64",
    fmi3_folder="x86_64-windows",
    compiler="x86_64-w64-mingw32-gcc",
    suffix=".dll",
    exe_suffix=".exe",
    cflags=(
        *(f for f in CFLAGS if f not in ("-fPIC", "-fvisibility=hidden")),
        "-static-libgcc",
        "-Wl,--no-insert-timestamp",
        "-Wl,--disable-auto-image-base",
    ),
    libraries=("-lm",),
    host_libraries=("-lm",),
    package="gcc-mingw-w64-x86-64",
    build_os=None,
)

#: Every platform, by name.
PLATFORMS: dict[str, Platform] = {p.name: p for p in (LINUX64, WIN64)}


def select_platforms(
    names: Sequence[str] | None = None,
) -> tuple[list[Platform], dict[str, str]]:
    """The platforms to build, and why the others are not built.

    Parameters
    ----------
    names : sequence of str, optional
        Platform names (``linux64``, ``win64``). Default: every platform of
        :data:`PLATFORMS` whose compiler is present.

    Returns
    -------
    platforms : list of Platform
        In the order of ``names`` (default: of :data:`PLATFORMS`).
    skipped : dict
        ``{name: reason}`` of the platforms left out by default (empty when named).

    Raises
    ------
    ValueError
        An unknown name.
    ToolchainMissingError
        A named platform's compiler is missing, or (by default) every platform's.
    """
    if names is not None:
        _check_platform_names(names)
        chosen = [PLATFORMS[n] for n in dict.fromkeys(names)]
        for target in chosen:
            target.find_compiler()
        return chosen, {}
    chosen, skipped = [], {}
    for target in PLATFORMS.values():
        try:
            target.find_compiler()
        except ToolchainMissingError as exc:
            skipped[target.name] = str(exc)
        else:
            chosen.append(target)
    if not chosen:
        raise ToolchainMissingError("no platform can be built: " + "; ".join(skipped.values()))
    return chosen, skipped


def _check_platform_names(names: Sequence[str]) -> None:
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown or not names:
        raise ValueError(
            f"unknown platform {', '.join(map(repr, unknown))}" if unknown else "no platform"
        )


def parse_platforms(text: str) -> list[str]:
    """``"linux64,win64"`` -> ``["linux64", "win64"]`` (the ``--platforms`` option)."""
    names = [part.strip() for part in text.split(",") if part.strip()]
    try:
        _check_platform_names(names)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (choose from {', '.join(PLATFORMS)})") from None
    return names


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


def controller_model(
    structure: ControllerStructure | None = None, params: MTNParameters | None = None
) -> NativeModel:
    """The native controller for ``structure`` (default: ``ControllerStructure()``, n = 3,
    t = 1, ``mtn``) with the start values ``params`` (default: the package defaults)."""
    structure = structure or ControllerStructure()
    if structure.approximator != "mtn":
        raise ValueError(
            f"the native controller implements the MTN approximator only, got "
            f"{structure.approximator!r} (the RBF and BPNN comparisons need the Python FMU)"
        )
    spec = controller_spec(structure, params)
    spec = dataclasses.replace(
        spec,
        description=spec.description + "; native C99 implementation (no Python needed)",
        build_options={**spec.build_options, "implementation": "native-c99"},
    )
    return NativeModel(
        spec=spec,
        directory="controller",
        constants={
            "MTN_N": structure.n,
            "MTN_T": structure.t,
            "MTN_TERMS": structure.terms,
            "MTN_APPROXIMATOR": structure.approximator,
            "MTN_CENTRES": structure.centres,
            "MTN_HIDDEN": structure.hidden,
            "MTN_SAMPLE_TOLERANCE": SAMPLE_TOLERANCE,
        },
        families=(
            "y_ref_der",
            "z_hat",
            "x_d",
            "control.Lambda",
            "scaling.z_scale",
            "estimator.a_over_b_init",
        ),
    )


def plant_model() -> NativeModel:
    """The native hydraulic plant (53)."""
    from plant_models.hydraulic_fmu import plant_spec

    spec = plant_spec()
    spec = dataclasses.replace(
        spec,
        description=spec.description + "; native C99 implementation (no Python needed)",
        build_options={**spec.build_options, "implementation": "native-c99"},
    )
    return NativeModel(spec=spec, directory="plant", constants={}, families=("x", "x0"))


def native_fmu_name(identifier: str, fmi_version: int) -> str:
    """File name of a native FMU, e.g. ``MTNController-native-fmi2.fmu``."""
    return f"{identifier}-native-fmi{fmi_version}.fmu"


def fmi_headers() -> Path:
    """FMPy's folder with the FMI 2.0 and 3.0 headers."""
    import fmpy

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file() or not (headers / "fmi3Functions.h").is_file():
        raise RuntimeError(f"FMI headers not found in {headers}")
    return headers


# -- the generated header ---------------------------------------------------------------------


def _c_name(name: str) -> str:
    return "VR_" + re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_").upper()


def _c_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def _c_real(value: float) -> str:
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    if math.isnan(value):
        raise ValueError("a start value is NaN")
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
                raise ValueError(f"{family}[1..{count}] are not consecutive in the table")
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
        raise ValueError(f"{model.identifier}: variable names collide as C identifiers")
    lines = [
        "/* Generated by controller_fmu/native/build.py from the variable table of the",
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
    from mtn_fmu import __version__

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
        raise RuntimeError("model description without CoSimulation")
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
    ex = spec.experiment
    SubElement(
        root,
        "DefaultExperiment",
        {
            "startTime": repr(ex.start_time),
            "stopTime": repr(ex.stop_time),
            "stepSize": repr(ex.step_size),
        },
    )
    variables = SubElement(root, "ModelVariables")
    order = [len(table) - 1, *range(len(table) - 1)]  # time first, as is customary
    for vr in order:
        var = table[vr]
        attrs = {
            "name": var.name,
            "valueReference": str(vr),
            "description": var.description,
            "causality": var.causality,
            "variability": var.variability,
        }
        if var.initial is not None:
            attrs["initial"] = var.initial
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
    if spec.build_options:
        annotations = SubElement(root, "Annotations")
        annotation = SubElement(annotations, "Annotation", {"type": "mtn-fmu"})
        build = SubElement(annotation, "BuildOptions")
        for key, value in spec.build_options.items():
            SubElement(build, "Option", {"name": key, "value": str(value)})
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


# -- compiling and packaging --------------------------------------------------------------------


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


def compile_library(
    sources: Sequence[Path],
    include_dirs: Sequence[Path],
    output: Path,
    compiler: str | None = None,
    extra_flags: Sequence[str] = (),
    target: Platform = LINUX64,
    shared: bool = True,
) -> Path:
    """Compile C99 sources into a shared library with the platform's flags and libraries.

    Parameters
    ----------
    sources : sequence of Path
        The ``.c`` files.
    include_dirs : sequence of Path
        ``-I`` folders.
    output : Path
        The library to write.
    compiler : str, optional
        The C compiler; default the platform's (``cc`` on ``PATH`` for :data:`LINUX64`).
    extra_flags : sequence of str
        Appended to the platform's flags (:data:`CFLAGS` for :data:`LINUX64`).
    target : Platform
        What to build for.
    shared : bool
        A shared library; ``False``: an executable (the flags less ``-shared`` and
        ``-fPIC``, e.g. a fuzzer).

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    ToolchainMissingError
        No compiler for the platform.
    RuntimeError
        The compilation failed (the message has the command and stderr).
    """
    flags = target.cflags if shared else [f for f in target.cflags if f not in ("-shared", "-fPIC")]
    command = [target.find_compiler(compiler), *flags, *extra_flags]
    for folder in include_dirs:
        command += ["-I", str(folder)]
    command += ["-o", str(output), *(str(s) for s in sources), *target.libraries]
    _run_compiler(command, output)
    return output


def compile_host(
    output_dir: Path,
    target: Platform = LINUX64,
    extra_flags: Sequence[str] = (),
    compiler: str | None = None,
) -> Path:
    """Compile the C co-simulation master :data:`HOST_SOURCE` for a platform.

    Parameters
    ----------
    output_dir : Path
        Where to write ``fmu_host`` (``fmu_host.exe`` for Windows).
    target : Platform
        The platform it runs on (``WIN64``: under Wine here, loading the ``win64`` DLLs).
    extra_flags : sequence of str
        Added to the flags (``-g`` for valgrind's messages, the sanitizers').
    compiler : str, optional
        Instead of the platform's compiler (clang for a sanitised host).

    Returns
    -------
    Path
        The executable.
    """
    exe = Path(output_dir) / f"fmu_host{target.exe_suffix}"
    command = [target.find_compiler(compiler), *_HOST_CFLAGS, *extra_flags]
    command += ["-I", str(fmi_headers())]
    command += ["-o", str(exe), str(HOST_SOURCE), *target.host_libraries]
    _run_compiler(command, exe)
    return exe


def compile_loop_library(
    output: Path, target: Platform = LINUX64, compiler: str | None = None
) -> Path:
    """Compile the loop library :data:`LOOP_SOURCE` with the flags of the FMU binaries.

    Parameters
    ----------
    output : Path
        The shared library to write (``.so``, ``.dll``).
    target : Platform
        The platform the library is loaded on.
    compiler : str, optional
        Instead of the platform's compiler.

    Returns
    -------
    Path
        ``output``.

    Raises
    ------
    ToolchainMissingError, RuntimeError
        As :func:`compile_library`.
    """
    return compile_library([LOOP_SOURCE], [fmi_headers()], Path(output), compiler, (), target)


def _run_compiler(command: Sequence[str], output: Path) -> None:
    result = subprocess.run(list(command), capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(
            f"compiling {output.name} failed (exit code {result.returncode}):\n"
            f"$ {' '.join(command)}\n{result.stderr}"
        )


def sanitizer_compiler() -> str:
    """The clang the sanitised and fuzzing builds need (Debian: ``clang``,
    ``libclang-rt-14-dev``).

    Raises
    ------
    RuntimeError
        clang is not on ``PATH``.
    """
    clang = shutil.which("clang")
    if clang is None:
        raise RuntimeError(
            "the sanitised and fuzzing builds need clang: apt-get install clang libclang-rt-14-dev"
        )
    return clang


def asan_runtime(compiler: str | None = None) -> Path:
    """The shared AddressSanitizer runtime of ``compiler`` (default clang), which a host
    process must preload (``LD_PRELOAD``) to load a sanitised FMU.

    Raises
    ------
    RuntimeError
        No clang, or its ASan runtime is not installed.
    """
    cc = compiler or sanitizer_compiler()
    result = subprocess.run(
        [cc, "-print-file-name=libclang_rt.asan-x86_64.so"],
        capture_output=True,
        text=True,
        check=False,
    )
    path = Path(result.stdout.strip())
    if result.returncode != 0 or not path.is_absolute() or not path.is_file():
        raise RuntimeError(
            f"{cc} has no shared ASan runtime (libclang_rt.asan-x86_64.so): "
            "apt-get install libclang-rt-14-dev"
        )
    return path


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
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    files = _source_files(model, fmi_version)
    token = _token(model, fmi_version, files)
    for path in files:
        shutil.copy(path, work / path.name)
    (work / "variables.h").write_text(variables_header(model, token), "utf-8")
    return token, [work / name for name in _sources(model, fmi_version)]


def build_native_fmu(
    model: NativeModel,
    output_dir: str | Path,
    fmi_version: int = 2,
    compiler: str | None = None,
    platforms: Sequence[Platform] | None = None,
    sanitize: bool = False,
) -> Path:
    """Compile and package one native FMU.

    Parameters
    ----------
    model : NativeModel
        :func:`controller_model` or :func:`plant_model`.
    output_dir : path
        Folder of the FMU (created if missing); an FMU of the same name is replaced.
    fmi_version : {2, 3}
        FMI 2.0 or FMI 3.0 Co-Simulation.
    compiler : str, optional
        The C compiler of :data:`LINUX64` (default ``cc``; clang when ``sanitize``).
    platforms : sequence of Platform, optional
        The binaries to build; default every platform whose compiler is present
        (:func:`select_platforms`).
    sanitize : bool
        Build the binary with AddressSanitizer and UndefinedBehaviorSanitizer
        (:data:`SANITIZER_FLAGS`, for tests; :data:`LINUX64` only): the host must preload
        :func:`asan_runtime`. The same sources, token and model description as the release
        build.

    Returns
    -------
    Path
        ``output_dir / native_fmu_name(model.identifier, fmi_version)``: a zip with
        ``modelDescription.xml``, one binary per platform (``binaries/linux64/*.so`` and
        ``binaries/win64/*.dll`` for FMI 2.0, ``binaries/x86_64-linux/*.so`` and
        ``binaries/x86_64-windows/*.dll`` for FMI 3.0), and ``sources/`` (C files, the
        generated ``variables.h``, the FMI headers; ``buildDescription.xml`` for FMI 3.0).

    Raises
    ------
    ToolchainMissingError
        A platform's compiler is missing (by default: every platform's).
    RuntimeError
        A compilation failed.
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    if sanitize:
        targets = [LINUX64]
        compiler = compiler or sanitizer_compiler()
    else:
        targets = list(platforms) if platforms is not None else select_platforms()[0]
    if not targets:
        raise ValueError("no platform to build")
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    target = output_dir / native_fmu_name(model.identifier, fmi_version)
    headers = fmi_headers()
    with tempfile.TemporaryDirectory(prefix="mtn_native_") as tmp:
        work = Path(tmp)
        token, sources = prepare_sources(model, fmi_version, work)
        if fmi_version == 2:
            description = model_description_fmi2(model, token)
        else:
            description = model_description_fmi3(model, token)
        flags = SANITIZER_FLAGS if sanitize else ()
        libraries = {}
        for platform_ in targets:
            out = work / platform_.name
            out.mkdir()
            library = out / f"{model.identifier}{platform_.suffix}"
            compile_library(
                sources,
                [work, headers],
                library,
                compiler if platform_ is LINUX64 else None,
                flags,
                target=platform_,
            )
            libraries[platform_.binary(model.identifier, fmi_version)] = library
        part = target.with_suffix(".fmu.part")
        try:
            with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", description)
                for name, library in libraries.items():
                    z.write(library, name)
                for path in sorted(work.iterdir()):
                    if path.suffix in (".c", ".h"):
                        z.write(path, f"sources/{path.name}")
                for name in _FMI_HEADERS[fmi_version]:
                    z.write(headers / name, f"sources/{name}")
                if fmi_version == 3:
                    z.writestr("sources/buildDescription.xml", build_description_xml(model))
            shutil.move(part, target)
        finally:
            part.unlink(missing_ok=True)
    return target


def build_native_fmus(
    output_dir: str | Path,
    structure: ControllerStructure | None = None,
    fmi_versions: Sequence[int] = (2, 3),
    platforms: Sequence[Platform] | None = None,
    sanitize: bool = False,
    params: MTNParameters | None = None,
) -> list[Path]:
    """Build the native controller (for ``structure``) and plant FMUs, per FMI version.

    Parameters
    ----------
    output_dir : path
        Where to write them.
    structure : ControllerStructure, optional
        Order ``n``, degree ``t`` and approximator of the controller (default n = 3, t = 1);
        ``n`` and ``t`` become compile-time constants of its binary.
    fmi_versions : sequence of {2, 3}
        Which FMI versions to build.
    platforms : sequence of Platform, optional
        The binaries in each FMU; default every platform whose compiler is present.
    sanitize : bool
        Sanitised binaries (see :func:`build_native_fmu`), for tests.
    params : MTNParameters, optional
        The controller parameters' start values (default: the package defaults).

    Returns
    -------
    list of Path
        Controller then plant for each version, e.g.
        ``[MTNController-native-fmi2.fmu, HydraulicServo-native-fmi2.fmu,
        MTNController-native-fmi3.fmu, HydraulicServo-native-fmi3.fmu]``.
    """
    models = (controller_model(structure, params), plant_model())
    targets = list(platforms) if platforms is not None else select_platforms()[0]
    return [
        build_native_fmu(model, output_dir, version, platforms=targets, sanitize=sanitize)
        for version in fmi_versions
        for model in models
    ]


def platform_report(platforms: Sequence[Platform], skipped: Mapping[str, str]) -> list[str]:
    """The lines that say which platforms are built and why the others are not."""
    lines = ["native binaries for " + ", ".join(p.name for p in platforms)]
    lines += [f"no {name} binaries: {reason}" for name, reason in skipped.items()]
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m controller_fmu.native.build``: build the native FMUs, print their paths.

    Options: ``--output-dir`` (default ``dist``), ``--order``, ``--degree``,
    ``--approximator``, ``--fmi-version`` (2, 3 or both; repeatable), ``--platforms``
    (``linux64,win64``; default: those whose compiler is present). Which platforms are
    built, and why one is not, goes to stderr. Exit code 0, or 1 with the message on stderr.
    """
    parser = argparse.ArgumentParser(
        prog="python -m controller_fmu.native.build",
        description="Build the native (C99) controller and plant FMUs, FMI 2.0 and 3.0.",
    )
    parser.add_argument("--output-dir", type=Path, default=Path("dist"))
    defaults = ControllerStructure()
    parser.add_argument("--order", "-n", type=int, default=defaults.n, help="system order n")
    parser.add_argument("--degree", "-t", type=int, default=defaults.t, help="MTN degree t")
    parser.add_argument("--approximator", default="mtn")
    parser.add_argument(
        "--fmi-version", type=int, choices=(2, 3), action="append", help="default: 2 and 3"
    )
    add_platforms_option(parser)
    args = parser.parse_args(argv)
    try:
        structure = ControllerStructure(n=args.order, t=args.degree, approximator=args.approximator)
        targets, skipped = select_platforms(args.platforms)
        for line in platform_report(targets, skipped):
            print(line, file=sys.stderr)
        paths = build_native_fmus(args.output_dir, structure, args.fmi_version or (2, 3), targets)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        print(path)
    return 0


def add_platforms_option(parser: argparse.ArgumentParser) -> None:
    """``--platforms linux64,win64`` (shared by ``mtn-fmu build``)."""
    parser.add_argument(
        "--platforms",
        type=parse_platforms,
        default=None,
        help=f"binaries to build, comma-separated ({', '.join(PLATFORMS)}; default: every "
        "platform whose compiler is present)",
    )


if __name__ == "__main__":
    raise SystemExit(main())
