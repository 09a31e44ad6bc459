"""Build the fault-injection plant FMU ``FaultPlantC`` (a test fixture).

``tests/fmus/fault_plant_c`` is the servo plant of ``servo_plant_c`` with two more fixed
parameters: ``fault_mode`` (0 none, 1 ``fmi2DoStep`` returns ``fmi2Error``, 2 NaN outputs,
3 ``abort()``, 4 a segmentation fault, 5 a hang in ``fmi2DoStep``) and ``fault_time`` (the
communication time from which the fault happens). Inputs and outputs are the servo plant's:
``valve_cmd`` -> ``piston_pos``.
"""

from __future__ import annotations

from pathlib import Path

from plant_models.c_plants import build_c_fmu, model_identifier

__all__ = ["FAULT_MODES", "MODEL_IDENTIFIER", "SOURCE_DIR", "build_fault_plant_fmu"]

SOURCE_DIR = Path(__file__).resolve().parent / "fault_plant_c"
MODEL_IDENTIFIER = model_identifier(SOURCE_DIR)

#: ``fault_mode`` by name.
FAULT_MODES = {"none": 0, "error": 1, "nan": 2, "abort": 3, "segfault": 4, "hang": 5}


def build_fault_plant_fmu(dest_dir: Path) -> Path:
    """Compile ``fault_plant_c/model.c`` into ``dest_dir / "FaultPlantC.fmu"``."""
    return build_c_fmu(SOURCE_DIR, dest_dir)
