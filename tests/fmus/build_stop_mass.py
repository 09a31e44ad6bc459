"""Build the StopMass FMU (a test fixture): one model with both FMI 2.0 interfaces, Model
Exchange and Co-Simulation (``tests/fmus/stop_mass``: a mass on a spring through an actuator
lag against a hard stop; input ``u``, outputs ``x``, ``v``, ``f``, ``contact``)."""

from __future__ import annotations

from pathlib import Path

from plant_models.c_plants import build_c_fmu

__all__ = ["SOURCE_DIR", "build_stop_mass_fmu"]

SOURCE_DIR = Path(__file__).resolve().parent / "stop_mass"


def build_stop_mass_fmu(dest_dir: Path) -> Path:
    """Compile ``stop_mass/model.c`` into ``dest_dir / "StopMass.fmu"``."""
    return build_c_fmu(SOURCE_DIR, dest_dir)
