"""The paper's unit step (Table 1) in OSP libcosim, a third-party co-simulation master.

Runs the 10 s unit step at h = 1e-4 in libcosim's fixed-step (Jacobi) algorithm
(:mod:`mtn_fmu.cosim.libcosim`) for the six pairs of {Python controller FMU, native FMI 2.0
controller FMU} x {Python plant FMU, native plant FMU, the C servo plant of the tests}, and
prints each run's metrics, whether it meets the paper's MTN RMSE (0.0336) and its wall time.
Then it compares the coupling with the project's own loops: ``mtn_fmu.cosim.cosimulate``
(Gauss-Seidel, FMPy) and ``simulate_closed_loop(..., measurement_delay=1)``, whose trajectory
libcosim computes one sample later (the plant at rest over the first step).

``--trace-fmi-calls`` runs 5 steps of the native loop under gdb with a ``dprintf`` on every
FMI 2.0 function and prints how often libcosim called each (it calls neither ``fmi2Reset``
nor the FMU-state functions). ``--ssp`` writes the loop as SSP (:func:`mtn_fmu.cosim.ssp.write_ssp`,
as ``mtn-fmu cosim --ssp`` does) and tries to load it with libcosim's SSP importer.

Run from the repository root: ``python -m examples.libcosim_step [--stop-time 10]
[--trace-fmi-calls] [--ssp]`` (needs ``libcosimpy``, in the ``test`` extra; about 70 s).
"""

from __future__ import annotations

import argparse
import collections
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from controller_fmu.native.toolchain import LINUX64
from mtn_fmu import MTNController, StepReference, simulate_closed_loop, tracking_metrics
from mtn_fmu.build import build_all, build_native_fmus
from mtn_fmu.cosim import cosimulate
from mtn_fmu.cosim.libcosim import cosimulate_libcosim, libcosim_version
from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.paper import PAPER_TABLES, SCENARIOS
from plant_models import HydraulicServo

SCENARIO = SCENARIOS["step"]
PAPER_RMSE = PAPER_TABLES["step"]["mtn"][0]
SERVO = {"plant_to_controller": {"piston_pos": "y"}, "controller_to_plant": {"u": "valve_cmd"}}

#: The FMI 2.0 functions traced by ``--trace-fmi-calls``.
FMI2_FUNCTIONS = (
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2SetDebugLogging",
    "fmi2GetReal",
    "fmi2SetReal",
    "fmi2GetInteger",
    "fmi2SetInteger",
    "fmi2GetBoolean",
    "fmi2SetBoolean",
    "fmi2GetString",
    "fmi2SetString",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
)


def build(folder: Path) -> tuple[dict[str, Path], dict[str, tuple[Path, dict]]]:
    """``({controller label: FMU}, {plant label: (FMU, connections)})`` built in ``folder``."""
    from tests.fmus.build_c_plant import build_c_plant_fmu

    python_controller, python_plant = build_all(folder)
    native = build_native_fmus(folder, fmi_versions=(2,), platforms=[LINUX64])
    controllers = {"Python": python_controller, "native": native[0]}
    plants = {
        "Python": (python_plant, {}),
        "native": (native[1], {}),
        "C servo": (build_c_plant_fmu(folder), SERVO),
    }
    return controllers, plants


def _row(label: str, m: TrackingMetrics, extra: str = "") -> str:
    verdict = "meets" if m.rmse <= PAPER_RMSE else "MISSES"
    return (
        f"| {label} | {m.rmse:.6f} | {m.mae:.6f} | {m.mape:.4f} | {verdict} "
        f"Table 1 (<= {PAPER_RMSE}) |{extra}"
    )


def run_pairs(
    controllers: dict[str, Path], plants: dict[str, tuple[Path, dict]], stop_time: float
) -> dict[tuple[str, str], TrackingMetrics]:
    """Every controller against every plant in libcosim; prints a Markdown table."""
    print(f"libcosim {libcosim_version()}, fixed step h = {SCENARIO.step_size}, {stop_time} s")
    print("| controller / plant | RMSE | MAE | MAPE % | Table 1 | wall s |")
    print("|---|---|---|---|---|---|")
    out = {}
    for c_label, controller in controllers.items():
        for p_label, (plant, connections) in plants.items():
            start = time.perf_counter()
            result = cosimulate_libcosim(
                controller, plant, stop_time, SCENARIO.step_size, **connections
            )
            wall = time.perf_counter() - start
            out[(c_label, p_label)] = result.metrics()
            print(_row(f"{c_label} / {p_label}", out[(c_label, p_label)], f" {wall:.1f} |"))
    return out


def compare_couplings(
    controllers: dict[str, Path], plants: dict[str, tuple[Path, dict]], stop_time: float
) -> None:
    """The same step in the project's loops: Gauss-Seidel (FMPy), and the two delays."""
    print("\nThe coupling: the same step in the project's own loops")
    print("| loop | RMSE | MAE | MAPE % | Table 1 |")
    print("|---|---|---|---|---|")
    for label in ("Python", "native"):
        plant = plants[label][0]
        result = cosimulate(controllers[label], plant, StepReference(1.0), stop_time)
        print(_row(f"cosimulate (Gauss-Seidel), {label} FMUs", result.metrics()))
    loop = simulate_closed_loop(
        MTNController(), HydraulicServo(), StepReference(1.0), stop_time, measurement_delay=1
    )
    print(_row("simulate_closed_loop(measurement_delay=1)", loop.metrics()))
    y = loop["y"]
    later = tracking_metrics(np.concatenate(([y[0]], y[:-1])), loop["y_ref"])
    print(_row("the same, one sample later (libcosim's timing)", later))


def trace_fmi_calls(controller: Path, plant: Path) -> collections.Counter[str]:
    """How often libcosim calls each FMI 2.0 function in 5 steps of the loop (gdb)."""
    gdb = shutil.which("gdb")
    if gdb is None:
        raise RuntimeError("--trace-fmi-calls needs gdb (Debian: apt-get install gdb)")
    script = (
        "from mtn_fmu.cosim.libcosim import cosimulate_libcosim\n"
        f"cosimulate_libcosim({str(controller)!r}, {str(plant)!r}, 5e-4, 1e-4)\n"
    )
    command = [gdb, "-batch", "-ex", "set breakpoint pending on", "-ex", "set pagination off"]
    for name in FMI2_FUNCTIONS:
        command += ["-ex", f'dprintf {name},"FMI-CALL {name}\\n"']
    command += ["-ex", "run", "--args", sys.executable, "-c", script]
    text = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False).stdout
    return collections.Counter(re.findall(r"^FMI-CALL (\w+)$", text, flags=re.M))


def load_ssp(folder: Path, controller: Path, plant: Path) -> str:
    """Write the loop as SSP, unpack it, and load it in libcosim: what libcosim says."""
    import zipfile

    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution

    from mtn_fmu.cosim.ssp import write_ssp

    archive = write_ssp(
        folder / "loop.ssp",
        controller,
        plant,
        stop_time=SCENARIO.stop_time,
        step_size=SCENARIO.step_size,
        reference_value=1.0,  # the unit step at t = 0: a closed system
    )
    unpacked = folder / "loop"
    with zipfile.ZipFile(archive) as z:
        z.extractall(unpacked)
    try:  # libcosimpy signals a failed load with an assertion
        execution = CosimExecution.from_ssp_file(str(unpacked), round(SCENARIO.step_size * 1e9))
    except AssertionError:
        return f"libcosim refuses {archive.name}: {get_last_error_message()}"
    return f"libcosim loads {archive.name}: {execution.num_slaves()} slaves"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stop-time", type=float, default=SCENARIO.stop_time)
    parser.add_argument("--trace-fmi-calls", action="store_true")
    parser.add_argument("--ssp", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="libcosim_step_") as tmp:
        controllers, plants = build(Path(tmp))
        if args.trace_fmi_calls:
            calls = trace_fmi_calls(controllers["native"], plants["native"][0])
            print("FMI calls by libcosim, native controller and plant, 5 steps (both FMUs):")
            for name in FMI2_FUNCTIONS:
                print(f"  {name}: {calls.get(name, 0)}")
            return
        if args.ssp:
            print(load_ssp(Path(tmp), controllers["native"], plants["native"][0]))
            return
        run_pairs(controllers, plants, args.stop_time)
        compare_couplings(controllers, plants, args.stop_time)


if __name__ == "__main__":
    main()
