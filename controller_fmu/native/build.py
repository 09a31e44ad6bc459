"""Build a native FMU: the MTN controller (or another :class:`NativeModel`) in C99, FMI 2.0
and 3.0, no Python needed in the host.

:func:`build_native_fmu` lays out the sources and the model description
(:mod:`controller_fmu.native.generate`), compiles one binary per platform
(:mod:`controller_fmu.native.toolchain`) and packages the FMU. Each FMU carries its sources
in ``sources/`` (with ``buildDescription.xml`` for FMI 3.0), so a tool can rebuild it for
another platform. :func:`controller_model` is the controller's model; the hydraulic plant's
is :func:`plant_models.hydraulic_fmu.native_plant_model`, and ``mtn_fmu.build`` builds every
native FMU of the project (``python -m mtn_fmu.build``).

Names. The model identifiers are the contract's, ``MTNController`` and ``HydraulicServo``:
a native FMU is a drop-in replacement for the Python one (same identifier, same variable
names and value references). The files differ, ``MTNController-native-fmi2.fmu``,
``MTNController-native-fmi3.fmu``, ``HydraulicServo-native-fmi2.fmu`` and
``HydraulicServo-native-fmi3.fmu`` (:func:`native_fmu_name`), so that they sit next to
``MTNController.fmu`` and ``HydraulicServo.fmu`` in one output folder. FMI 3.0 requires an
independent variable: ``time`` is added with the value reference after the table's last.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path

from controller_fmu.native.generate import (
    NativeModel,
    build_description_xml,
    model_description_fmi2,
    model_description_fmi3,
    prepare_sources,
)
from controller_fmu.native.toolchain import (
    LINUX64,
    SANITIZER_FLAGS,
    Platform,
    compile_library,
    fmi_headers,
    sanitizer_compiler,
    select_platforms,
)
from controller_fmu.variables import SAMPLE_TOLERANCE, controller_spec
from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ControllerStructure, MTNParameters

__all__ = ["build_native_fmu", "controller_model", "native_fmu_name"]

#: The FMI headers each FMU's ``sources/`` carries, by FMI version.
_FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}


def controller_model(
    structure: ControllerStructure | None = None, params: MTNParameters | None = None
) -> NativeModel:
    """The native controller for ``structure`` (default: ``ControllerStructure()``, n = 3,
    t = 1, ``mtn``) with the start values ``params`` (default: the package defaults)."""
    structure = structure or ControllerStructure()
    if structure.approximator != "mtn":
        raise InputError(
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


def native_fmu_name(identifier: str, fmi_version: int) -> str:
    """File name of a native FMU, e.g. ``MTNController-native-fmi2.fmu``."""
    return f"{identifier}-native-fmi{fmi_version}.fmu"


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
        :func:`controller_model`, :func:`plant_models.hydraulic_fmu.native_plant_model`.
    output_dir : path
        Folder of the FMU (created if missing); an FMU of the same name is replaced.
    fmi_version : {2, 3}
        FMI 2.0 or FMI 3.0 Co-Simulation.
    compiler : str, optional
        The C compiler of :data:`~controller_fmu.native.toolchain.LINUX64` (default ``cc``;
        clang when ``sanitize``).
    platforms : sequence of Platform, optional
        The binaries to build; default every platform whose compiler is present
        (:func:`~controller_fmu.native.toolchain.select_platforms`).
    sanitize : bool
        Build the binary with AddressSanitizer and UndefinedBehaviorSanitizer
        (:data:`~controller_fmu.native.toolchain.SANITIZER_FLAGS`, for tests; ``LINUX64``
        only): the host must preload :func:`~controller_fmu.native.toolchain.asan_runtime`.
        The same sources, token and model description as the release build.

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
        raise InputError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    if sanitize:
        targets = [LINUX64]
        compiler = compiler or sanitizer_compiler()
    else:
        targets = list(platforms) if platforms is not None else select_platforms()[0]
    if not targets:
        raise InputError("no platform to build")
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
