"""Build every FMU the project makes: the controller and the hydraulic plant, Python and
native (C99, FMI 2.0 and 3.0), and the documentation of their variables.

The Python FMUs are written by :func:`controller_fmu.export.package_fmu` from the variable
tables (:func:`controller_fmu.build.build_controller_fmu`, :func:`build_plant_fmu`,
:func:`build_all`); the native ones by :func:`controller_fmu.native.build.build_native_fmu`
from :func:`controller_fmu.native.build.controller_model` and
:func:`plant_models.hydraulic_fmu.native_plant_model` (:func:`build_native_fmus`). A tool of
layer 2: it knows both the controller's packaging and the plant models, which do not know
each other in that direction (``plant_models`` imports ``controller_fmu``, never the
reverse).

Run ``python -m mtn_fmu.build --output-dir dist`` for the native FMUs (see :func:`main`);
``mtn-fmu build`` builds the Python and the native FMUs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from controller_fmu.build import build_controller_fmu, variable_table_markdown
from controller_fmu.export import package_fmu
from controller_fmu.native.build import build_native_fmu, controller_model
from controller_fmu.native.toolchain import (
    Platform,
    add_platforms_option,
    platform_report,
    select_platforms,
)
from controller_fmu.variables import controller_spec
from mtn_fmu.parameters import ControllerStructure, MTNParameters
from plant_models.hydraulic_fmu import native_plant_model, plant_spec

__all__ = ["build_all", "build_native_fmus", "build_plant_fmu", "main", "variable_docs"]


def build_plant_fmu(output_dir: str | Path = "dist") -> Path:
    """Write ``HydraulicServo.fmu`` (FMI 2.0 CS) into ``output_dir``."""
    return package_fmu(plant_spec(), Path(output_dir))


def build_all(
    output_dir: str | Path = "dist",
    structure: ControllerStructure | None = None,
    params: MTNParameters | None = None,
    *,
    plants: bool = True,
) -> list[Path]:
    """The Python FMUs, in ``output_dir``: the controller (for ``structure``, with the start
    values ``params``) and, with ``plants``, the plant."""
    paths = [build_controller_fmu(output_dir, structure, params)]
    return [*paths, build_plant_fmu(output_dir)] if plants else paths


def variable_docs() -> str:
    """``docs/fmu-variables.md``: both FMUs' variables, generated from their tables."""
    parts = [
        "# FMU variables",
        "",
        "Generated from the variable tables (`mtn-fmu docs`); do not edit by hand.",
        "Value references are the row numbers, from 0.",
        "",
        "A parameter that chooses from a fixed set is an FMI enumeration (FMI 2.0",
        "`TypeDefinitions/SimpleType/Enumeration`, FMI 3.0 `EnumerationType`): its items are",
        "listed with their integers, which `fmi2SetInteger` / `fmi3SetInt64` take; the",
        "project's tools (`mtn-fmu cosim`, parameter files, scenarios, SSP) also take the",
        "item's name. Any other integer is refused.",
    ]
    for spec in (controller_spec(), plant_spec()):
        parts += ["", f"## {spec.model_identifier}", "", spec.description, ""]
        parts.append(variable_table_markdown(spec))
    return "\n".join(parts) + "\n"


def build_native_fmus(
    output_dir: str | Path,
    structure: ControllerStructure | None = None,
    fmi_versions: Sequence[int] = (2, 3),
    platforms: Sequence[Platform] | None = None,
    sanitize: bool = False,
    params: MTNParameters | None = None,
    *,
    plants: bool = True,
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
        Sanitised binaries (see :func:`~controller_fmu.native.build.build_native_fmu`), for tests.
    params : MTNParameters, optional
        The controller parameters' start values (default: the package defaults).
    plants : bool
        Also the plant FMUs (False: the controller's only).

    Returns
    -------
    list of Path
        Controller then plant for each version, e.g.
        ``[MTNController-native-fmi2.fmu, HydraulicServo-native-fmi2.fmu,
        MTNController-native-fmi3.fmu, HydraulicServo-native-fmi3.fmu]``.
    """
    models = (controller_model(structure, params),) + ((native_plant_model(),) if plants else ())
    targets = list(platforms) if platforms is not None else select_platforms()[0]
    return [
        build_native_fmu(model, output_dir, version, platforms=targets, sanitize=sanitize)
        for version in fmi_versions
        for model in models
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mtn_fmu.build``: build the native FMUs, print their paths.

    Options: ``--output-dir`` (default ``dist``), ``--order``, ``--degree``,
    ``--approximator``, ``--fmi-version`` (2, 3 or both; repeatable), ``--platforms``
    (``linux64,win64``; default: those whose compiler is present). Which platforms are
    built, and why one is not, goes to stderr. Exit code 0, or 1 with the message on stderr.
    """
    parser = argparse.ArgumentParser(
        prog="python -m mtn_fmu.build",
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


if __name__ == "__main__":
    raise SystemExit(main())
