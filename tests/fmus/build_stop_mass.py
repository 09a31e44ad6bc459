"""Build the StopMass FMUs (test fixtures): one model with both interfaces, Model Exchange and
Co-Simulation (a mass on a spring through an actuator lag against a hard stop; input ``u``,
outputs ``x``, ``v``, ``f``, ``contact``), as FMI 2.0 (``tests/fmus/stop_mass``) or FMI 3.0
(``tests/fmus/stop_mass3``, ``StopMass3``), or with the model-exchange interface alone, as
many Modelica tools export a plant."""

from __future__ import annotations

import re
import tempfile
import zipfile
from pathlib import Path

from controller_fmu.native.toolchain import LINUX64, compile_library, fmi_headers
from plant_models.c_plants import build_c_fmu

__all__ = ["SOURCE_DIR", "SOURCE_DIR3", "build_stop_mass3_fmu", "build_stop_mass_fmu"]

SOURCE_DIR = Path(__file__).resolve().parent / "stop_mass"
SOURCE_DIR3 = Path(__file__).resolve().parent / "stop_mass3"


def _me_only(both: Path, target: Path) -> Path:
    """``both`` with the CoSimulation element removed from its model description."""
    with zipfile.ZipFile(both) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                text = re.sub(r"\s*<CoSimulation.*?</CoSimulation>", "", text, flags=re.S)
                text = re.sub(r"\s*<CoSimulation[^>]*/>", "", text, flags=re.S)
                data = text.encode()
            dst.writestr(item, data)
    return target


def build_stop_mass_fmu(dest_dir: Path, me_only: bool = False) -> Path:
    """Compile ``stop_mass/model.c`` into ``dest_dir / "StopMass.fmu"``; with ``me_only``,
    ``StopMassME.fmu``, whose model description declares model exchange only."""
    both = build_c_fmu(SOURCE_DIR, dest_dir)
    return _me_only(both, Path(dest_dir) / "StopMassME.fmu") if me_only else both


def build_stop_mass3_fmu(dest_dir: Path, me_only: bool = False) -> Path:
    """Compile ``stop_mass3/model.c`` (FMI 3.0) against FMPy's FMI 3.0 headers into
    ``dest_dir / "StopMass3.fmu"`` (``binaries/x86_64-linux``); with ``me_only``,
    ``StopMass3ME.fmu``, whose model description declares model exchange only."""
    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    both = dest_dir / "StopMass3.fmu"
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / "StopMass3.so"
        compile_library([SOURCE_DIR3 / "model.c"], [fmi_headers()], library, target=LINUX64)
        with zipfile.ZipFile(both, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.write(SOURCE_DIR3 / "modelDescription.xml", "modelDescription.xml")
            zf.write(library, "binaries/x86_64-linux/StopMass3.so")
            zf.write(SOURCE_DIR3 / "model.c", "sources/model.c")
    return _me_only(both, dest_dir / "StopMass3ME.fmu") if me_only else both
