"""Drive the C host (``controller_fmu/native/host/fmu_host.c``) and read what it prints.

The host runs the native controller against the native plant, FMI 2.0 or 3.0, with no
Python in its process: on Linux directly, on Windows semantics under Wine (the ``win64``
DLLs, loaded by ``LoadLibrary``). :func:`host_arguments` makes one loop's arguments from two
unzipped FMUs, :func:`parse_host_output` reads the host's report; several loops run in one
process (one Wine start for the whole Windows check).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from controller_fmu.native.toolchain import Platform
from mtn_fmu.errors import InputError
from mtn_fmu.metrics import TrackingMetrics

__all__ = ["HostLoop", "HostReport", "host_arguments", "parse_host_output"]

#: The connections of the loop: controller (y, y_ref, u), plant (u, y).
_CONTROLLER_PORTS = ("y", "y_ref", "u")
_PLANT_PORTS = ("u", "y")


def host_arguments(
    controller_dir: Path,
    plant_dir: Path,
    target: Platform,
    steps: int,
    step_size: float = 1e-4,
) -> list[str]:
    """The host's arguments for one loop (``VERSION STEPS H CTRL_LIB ... PLANT_VR_Y``).

    Parameters
    ----------
    controller_dir, plant_dir : Path
        Unzipped native FMUs of one FMI version (the version is read from them).
    target : Platform
        Whose binaries to load (``binaries/<folder>/<identifier><suffix>``).
    steps : int
        Communication steps (``steps * step_size`` seconds of the unit step).
    step_size : float
        The communication step ``H``.

    Returns
    -------
    list of str
        Paths are absolute; Wine maps them onto its ``Z:`` drive.
    """
    version = None
    args: list[str] = []
    refs: list[dict[str, int]] = []
    for folder in (controller_dir, plant_dir):
        md = read_model_description(str(folder / "modelDescription.xml"))
        fmi = int(md.fmiVersion[0])
        if version is not None and fmi != version:
            raise InputError(f"{controller_dir} and {plant_dir} are of different FMI versions")
        version = fmi
        library = Path(folder).resolve() / target.binary(md.coSimulation.modelIdentifier, fmi)
        if not library.is_file():
            raise FileNotFoundError(f"no {target.name} binary in {folder}: {library}")
        args += [str(library), md.guid]
        refs.append({v.name: v.valueReference for v in md.modelVariables})
    head = [str(version), str(steps), repr(step_size)]
    ports = [str(refs[0][n]) for n in _CONTROLLER_PORTS] + [str(refs[1][n]) for n in _PLANT_PORTS]
    return head + args + ports


@dataclass(frozen=True)
class HostLoop:
    """One loop of the host's report."""

    fmi_version: int
    steps: int
    checks: dict[str, bool]
    final_y: float
    final_u: float
    metrics: TrackingMetrics
    us_per_step: float

    @property
    def passed(self) -> bool:
        return all(self.checks.values())


@dataclass(frozen=True)
class HostReport:
    """The host's whole report: its loops, and its verdict (the last line)."""

    loops: tuple[HostLoop, ...]
    passed: bool


_FLOAT = r"([-+0-9.eEinfa]+)"


def parse_host_output(stdout: str) -> HostReport:
    """Read the host's report (see the comment at the top of ``fmu_host.c``).

    Raises
    ------
    ValueError
        The text is not a complete report (the message quotes it).
    """
    blocks = re.split(r"^loop (\d+): FMI (\d), (\d+) steps$", stdout, flags=re.M)
    loops = []
    try:
        for i in range(1, len(blocks) - 1, 4):
            version, steps, text = int(blocks[i + 1]), int(blocks[i + 2]), blocks[i + 3]
            checks = {
                m.group(2): m.group(1) == "ok"
                for m in re.finditer(r"^(ok|FAILED): (.+)$", text, flags=re.M)
            }
            final = re.search(rf"^final y={_FLOAT} u={_FLOAT}$", text, flags=re.M)
            metrics = re.search(
                rf"^metrics rmse={_FLOAT} mae={_FLOAT} mape={_FLOAT}$", text, flags=re.M
            )
            speed = re.search(r"^loop: ([0-9.]+) us per step", text, flags=re.M)
            if final is None or metrics is None or speed is None:
                raise InputError("a loop without its final values, metrics or speed")
            loops.append(
                HostLoop(
                    fmi_version=version,
                    steps=steps,
                    checks=checks,
                    final_y=float(final.group(1)),
                    final_u=float(final.group(2)),
                    metrics=TrackingMetrics(*(float(metrics.group(j)) for j in (1, 2, 3))),
                    us_per_step=float(speed.group(1)),
                )
            )
    except ValueError as exc:
        raise InputError(f"not a complete host report ({exc}):\n{stdout}") from None
    verdict = stdout.strip().splitlines()[-1] if stdout.strip() else ""
    if not loops or verdict not in ("PASSED", "FAILED"):
        raise InputError(f"not a complete host report:\n{stdout}")
    return HostReport(tuple(loops), verdict == "PASSED")
