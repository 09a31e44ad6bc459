"""Build the StopMass FMU (a test fixture): one model with both FMI 2.0 interfaces, Model
Exchange and Co-Simulation (``tests/fmus/stop_mass``: a mass on a spring through an actuator
lag against a hard stop; input ``u``, outputs ``x``, ``v``, ``f``, ``contact``), or with the
model-exchange interface alone, as many Modelica tools export a plant."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

from plant_models.c_plants import build_c_fmu

__all__ = ["SOURCE_DIR", "build_stop_mass_fmu"]

SOURCE_DIR = Path(__file__).resolve().parent / "stop_mass"


def build_stop_mass_fmu(dest_dir: Path, me_only: bool = False) -> Path:
    """Compile ``stop_mass/model.c`` into ``dest_dir / "StopMass.fmu"``; with ``me_only``,
    ``StopMassME.fmu``, whose model description declares model exchange only."""
    both = build_c_fmu(SOURCE_DIR, dest_dir)
    if not me_only:
        return both
    target = Path(dest_dir) / "StopMassME.fmu"
    with zipfile.ZipFile(both) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = re.sub(r"\s*<CoSimulation.*?</CoSimulation>", "", data.decode(), flags=re.S)
                data = text.encode()
            dst.writestr(item, data)
    return target
