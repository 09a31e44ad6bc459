"""Benchmark of Model Exchange plants in the native loop (a script, not a test).

A 10 s closed loop of the native MTN controller (FMI 2.0) with the StopMass test plant
(``tests/fmus/stop_mass``: impacts on a hard stop, ``--feedback x->y --drive u->u``, step and
sample time 1 ms, 10 001 points) through :func:`mtn_fmu.cosim.cosimulate`:

* the plant as Model Exchange in the native loop (CVODE in C, :mod:`mtn_fmu.cosim.native_me`),
* the same model as Co-Simulation (its own RK4 sub-steps) in the native loop,
* the plant as Model Exchange in the Python loop (FMPy's CVODE), for comparison.

Each figure is the median CPU time (the machine is shared) of ``--repeat`` runs less the
median run of one point (loading, instantiation, initialisation); the ratio ME/CS is the
target of issue 28 (at most 3). Then CVODE's steps and right-hand sides per communication
interval of the ME plant alone (10 000 intervals of 1 ms, u = 2 + sin 5t held over each) at
three tolerances: the solver restarts at every communication point (the held input jumps
there), at order 1 with a step it must grow again, which is what the ME plant costs.

Run: ``python benchmarks/bench_me.py``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fmus.build_stop_mass import build_stop_mass_fmu

from mtn_fmu import StepReference
from mtn_fmu.build import build_native_fmus
from mtn_fmu.cosim import cosimulate

H = 1e-3


def _run(controller: Path, plant: Path, interface: str, loop: str, stop_time: float) -> str:
    result = cosimulate(
        controller, plant, StepReference(0.05), stop_time, H,
        plant_to_controller={"x": "y"}, controller_to_plant={"u": "u"},
        controller_parameters={"sample_time": H}, loop=loop, plant_interface=interface,
    )  # fmt: skip
    if (result.loop, result.plant_interface) != (loop, interface):
        raise SystemExit(f"ran {result.loop}/{result.plant_interface}, not {loop}/{interface}")
    return result.loop


def _median(controller: Path, plant: Path, interface: str, loop: str, repeat: int) -> float:
    """The median wall time of the 10 s run less that of a run of one point (s)."""

    def timed(stop_time: float) -> float:
        runs = []
        for _ in range(repeat):
            started = time.process_time()
            _run(controller, plant, interface, loop, stop_time)
            runs.append(time.process_time() - started)
        return statistics.median(runs)

    return timed(10.0) - timed(H)


def _solver_work(plant: Path, tolerance: float, steps: int = 10_000) -> tuple[float, ...]:
    """CVODE's (steps, right-hand sides, CPU microseconds) per interval of the C plant."""
    import math

    from mtn_fmu.cosim.loader import initialize, load_fmu
    from mtn_fmu.cosim.model_exchange import ModelExchangeSettings
    from mtn_fmu.cosim.native_me import NativeModelExchangePlant

    fmu = load_fmu(plant, "plant", [], interface="me")
    try:
        slave = fmu.instance
        slave.stepper.settings = ModelExchangeSettings(tolerance)
        vr = fmu.value_references["u"]
        initialize(fmu)
        c = NativeModelExchangePlant(slave)
        started = time.process_time()
        for k in range(steps):
            slave.setReal([vr], [2.0 + math.sin(5.0 * k * H)])
            if c.lib.mtn_me_do_step(c.handle, k * H, H, 1) != 0:
                raise SystemExit(c.message())
        cpu = time.process_time() - started
        n_steps, n_rhs = c.counts()
        c.close()
        return n_steps / steps, n_rhs / steps, cpu / steps * 1e6
    finally:
        fmu.instance.terminate()
        fmu.instance.freeInstance()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--no-python", action="store_true", help="skip the Python-loop run")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        plant = build_stop_mass_fmu(work)
        fmus = build_native_fmus(work / "native", fmi_versions=(2,), plants=False)
        controller = next(f for f in fmus if f.name.startswith("MTNController"))
        _run(controller, plant, "me", "native", H)  # compiles the libraries once
        me = _median(controller, plant, "me", "native", args.repeat)
        cs = _median(controller, plant, "cs", "native", args.repeat)
        print("10 s, 10 001 points of 1 ms, native MTN controller + StopMass, native loop:")
        print(f"  ME plant (CVODE in C):        {me:8.3f} s")
        print(f"  CS plant (its own RK4):       {cs:8.3f} s")
        print(f"  ratio ME / CS:                {me / cs:8.2f}  (target <= 3)")
        if not args.no_python:
            py = _median(controller, plant, "me", "python", 1)
            print(f"  ME plant in the Python loop:  {py:8.3f} s  ({py / me:.1f}x the native loop)")
        print("CVODE per 1 ms interval of the ME plant (restarted at each point):")
        for tolerance in (1e-10, 1e-8, 1e-6):
            n_steps, n_rhs, cpu = _solver_work(plant, tolerance)
            print(
                f"  rtol {tolerance:.0e}: {n_steps:5.1f} steps, {n_rhs:5.1f} right-hand sides, "
                f"{cpu:5.1f} us (with FMPy's setReal)"
            )


if __name__ == "__main__":
    main()
