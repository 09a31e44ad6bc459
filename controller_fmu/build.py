"""Build the controller's Python FMU, ``MTNController.fmu``, and write a variable table as
Markdown.

Every FMU of the project, the plant's too, is built by :mod:`mtn_fmu.build`.
"""

from __future__ import annotations

from pathlib import Path

from controller_fmu.export import FmuSpec, format_start, package_fmu
from controller_fmu.variables import controller_spec
from mtn_fmu.outputs import markdown_cell
from mtn_fmu.parameters import ControllerStructure, MTNParameters

__all__ = ["build_controller_fmu", "variable_table_markdown"]


def build_controller_fmu(
    output_dir: str | Path = "dist",
    structure: ControllerStructure | None = None,
    params: MTNParameters | None = None,
) -> Path:
    """Write ``MTNController.fmu`` (FMI 2.0 CS) for ``structure`` into ``output_dir``, with
    ``params`` as the parameters' start values (default: the package defaults)."""
    return package_fmu(controller_spec(structure, params), Path(output_dir))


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
        cells = (f"`{v.name}`", v.causality, v.variability, kind, start, v.unit, v.description)
        rows.append("| " + " | ".join(markdown_cell(c) for c in cells) + " |")
    return "\n".join(rows)
