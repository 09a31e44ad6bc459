"""Build the project's FMUs: ``MTNController.fmu`` and ``HydraulicServo.fmu``."""

from __future__ import annotations

from pathlib import Path

from controller_fmu.export import FmuSpec, format_start, package_fmu
from controller_fmu.variables import controller_spec
from mtn_fmu.parameters import ControllerStructure, MTNParameters

__all__ = [
    "build_all",
    "build_controller_fmu",
    "build_plant_fmu",
    "variable_docs",
    "variable_table_markdown",
]


def build_controller_fmu(
    output_dir: str | Path = "dist",
    structure: ControllerStructure | None = None,
    params: MTNParameters | None = None,
) -> Path:
    """Write ``MTNController.fmu`` (FMI 2.0 CS) for ``structure`` into ``output_dir``, with
    ``params`` as the parameters' start values (default: the package defaults)."""
    return package_fmu(controller_spec(structure, params), Path(output_dir))


def build_plant_fmu(output_dir: str | Path = "dist") -> Path:
    """Write ``HydraulicServo.fmu`` (FMI 2.0 CS) into ``output_dir``."""
    from plant_models.hydraulic_fmu import plant_spec

    return package_fmu(plant_spec(), Path(output_dir))


def build_all(
    output_dir: str | Path = "dist",
    structure: ControllerStructure | None = None,
    params: MTNParameters | None = None,
) -> list[Path]:
    """Every FMU the project makes, in ``output_dir`` (the controller's start values
    ``params``)."""
    return [build_controller_fmu(output_dir, structure, params), build_plant_fmu(output_dir)]


def variable_table_markdown(spec: FmuSpec) -> str:
    """The variable table as Markdown (for the README and the FMUs' documentation)."""
    rows = [
        "| name | causality | variability | type | start | unit | description |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in spec.variables:
        start = "" if v.start is None else f"`{v.start!r}`"
        kind = v.type
        if v.items:  # the items, and the start's integer
            kind += f" `{v.declared_type}`: " + ", ".join(
                f"{number} `{item}`" for item, number in v.item_values()
            )
            start += f" ({format_start(v)})"
        rows.append(
            f"| `{v.name}` | {v.causality} | {v.variability} | {kind} | {start} | {v.unit} "
            f"| {v.description} |"
        )
    return "\n".join(rows)


def variable_docs() -> str:
    """``docs/fmu-variables.md``: both FMUs' variables, generated from their tables."""
    from plant_models.hydraulic_fmu import plant_spec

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
