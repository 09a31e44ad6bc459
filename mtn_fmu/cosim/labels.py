"""What a figure of a co-simulation says about its run, read from the FMUs: the units their
model descriptions declare (FMPy's :func:`~fmpy.read_model_description`), the controller's
``u`` limits, and a title naming the FMUs, the loop and the scenario.

The figures themselves (:mod:`mtn_fmu.plotting`) belong to the FMI-free core: they take
these as arguments, and this module, of the tools layer, reads them.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import ParseError

from fmpy import read_model_description

from mtn_fmu.parameters import ParameterValue

__all__ = ["control_limits", "declared_units", "run_title", "signal_units"]


def _description(path: str | Path) -> Any | None:
    try:
        return read_model_description(str(path), validate=False)
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, ParseError):
        return None  # a figure is drawn without units rather than not at all


def declared_units(path: str | Path) -> dict[str, str]:
    """``{variable: unit}`` of an FMU: the variable's own unit, else its declared type's;
    variables without one are left out (as is everything of an unreadable FMU)."""
    md = _description(path)
    if md is None:
        return {}
    out = {}
    for v in md.modelVariables:
        unit = getattr(v, "unit", None)
        declared = getattr(v, "declaredType", None)
        if not unit and declared is not None:
            unit = getattr(declared, "unit", None)
        if unit:
            out[v.name] = str(unit)
    return out


def signal_units(
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    plant_to_controller: Mapping[str, str],
    controller_to_plant: Mapping[str, str],
    reference_input: str = "y_ref",
) -> dict[str, str]:
    """The unit of each column of a :class:`~mtn_fmu.cosim.CosimulationResult`.

    A plant output has the plant's unit; a controller output the controller's, or, where
    the controller declares none (this project's controller is unit-free), the unit of the
    plant input it drives; the reference the unit of the plant output fed to ``y``.
    """
    plant, ctrl = declared_units(plant_fmu), declared_units(controller_fmu)
    out = dict(ctrl)
    for source, target in controller_to_plant.items():
        if source not in ctrl and target in plant:
            out[source] = plant[target]
    for source, target in plant_to_controller.items():
        if source in plant:
            out[source] = plant[source]
            if target == "y" and reference_input not in ctrl:
                out[reference_input] = plant[source]
    return out


def control_limits(
    controller_fmu: str | Path, parameters: Mapping[str, ParameterValue] | None = None
) -> tuple[float | None, float | None]:
    """The controller's ``(control.u_min, control.u_max)``: the values set, else the start
    values; None for a bound that is infinite or not a variable of this controller."""
    md = _description(controller_fmu)
    starts = {v.name: v.start for v in md.modelVariables} if md is not None else {}
    bounds = []
    for name in ("control.u_min", "control.u_max"):
        value = (parameters or {}).get(name, starts.get(name))
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            number = math.nan
        bounds.append(number if math.isfinite(number) else None)
    return bounds[0], bounds[1]


def run_title(
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    loop: str,
    scenario: str,
    step_size: float,
    stop_time: float,
) -> str:
    """``controller on plant (loop loop), scenario, stop_time at step_size``: what ran."""
    return (
        f"{Path(controller_fmu).name} on {Path(plant_fmu).name} ({loop} loop): {scenario}, "
        f"{stop_time:g} s at {step_size:g} s"
    )
