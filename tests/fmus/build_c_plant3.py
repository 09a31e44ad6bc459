"""Build the hand-written FMI 3.0 C plant FMU ``ServoPlantC3`` (a test fixture).

The FMU lives in ``tests/fmus/servo_plant_fmi3``: ``model.c`` (an FMI 3.0 Co-Simulation
implementation in the style of the Modelica Reference-FMUs, ServoPlantC's physics) and
``modelDescription.xml``. It is compiled with the flags of the native FMUs against the FMI
3.0 headers FMPy ships, for Linux x86-64 (``binaries/x86_64-linux``).
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path

from controller_fmu.native.toolchain import LINUX64, compile_library, fmi_headers

__all__ = ["SOURCE_DIR", "build_c_plant3_fmu"]

SOURCE_DIR = Path(__file__).resolve().parent / "servo_plant_fmi3"
MODEL_IDENTIFIER = "ServoPlantC3"


def build_c_plant3_fmu(dest_dir: Path) -> Path:
    """Compile ``model.c`` and package it as ``dest_dir / "ServoPlantC3.fmu"``.

    Raises
    ------
    controller_fmu.native.toolchain.ToolchainMissingError, RuntimeError
        No C compiler for Linux x86-64, or the compilation failed.
    """

    dest_dir = Path(dest_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{MODEL_IDENTIFIER}.fmu"
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        compile_library([SOURCE_DIR / "model.c"], [fmi_headers()], library, target=LINUX64)
        with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.write(SOURCE_DIR / "modelDescription.xml", "modelDescription.xml")
            zf.write(library, f"binaries/x86_64-linux/{MODEL_IDENTIFIER}.so")
            zf.write(SOURCE_DIR / "model.c", "sources/model.c")
    return target
