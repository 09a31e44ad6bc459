"""Build the StopMass3Events FMU (a test fixture): the StopMass model (``tests/fmus/stop_mass``) as
an FMI 3.0 Model Exchange FMU (``tests/fmus/stop_mass3_events``: its ``model.c`` includes StopMass's
and maps each fmi3 call to the FMI 2.0 one; the event indicator is the variable ``z``; a time
event at t = 0.2505 s kicks the velocity by -0.2 m/s; it needs ``completedIntegratorStep``)."""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path

from controller_fmu.native.toolchain import compile_library, fmi_headers

__all__ = ["SOURCE_DIR", "build_stop_mass3_fmu"]

SOURCE_DIR = Path(__file__).resolve().parent / "stop_mass3_events"


def build_stop_mass3_fmu(dest_dir: Path) -> Path:
    """Compile ``stop_mass3_events/model.c`` into ``dest_dir / "StopMass3Events.fmu"`` (linux64)."""
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / "StopMass3Events.fmu"
    with tempfile.TemporaryDirectory(prefix="StopMass3Events_") as tmp:
        library = compile_library(
            [SOURCE_DIR / "model.c"],
            [fmi_headers()],
            Path(tmp) / "StopMass3Events.so",
            extra_flags=("-fvisibility=default",),  # every fmi3 function, as FMPy loads them
        )
        with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(SOURCE_DIR / "modelDescription.xml", "modelDescription.xml")
            zf.write(library, "binaries/x86_64-linux/StopMass3Events.so")
    return target
