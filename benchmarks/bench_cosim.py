"""Benchmark: the 10 s hydraulic step scenario through FMPy with both FMUs, against the
pure-Python loop (a script, not a test). Prints both wall times and their ratio.

Run: ``python benchmarks/bench_cosim.py``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from mtn_fmu.build import build_all
from mtn_fmu.cosim import cosimulate
from plant_models import HydraulicServo


def best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(repeats: int = 3) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        controller, plant = build_all(Path(tmp))
        fmu = best_of(lambda: cosimulate(controller, plant, StepReference(), 10.0), repeats)
    pure = best_of(
        lambda: simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(), 10.0),
        repeats,
    )
    print(f"10 s step scenario, 100001 communication points of 0.1 ms (best of {repeats}):")
    print(f"  pure Python loop           {pure:6.2f} s")
    print(f"  FMPy + both PythonFMU FMUs {fmu:6.2f} s  (including loading and instantiation)")
    print(f"  ratio                      {fmu / pure:6.2f}  (target <= 1.5)")


if __name__ == "__main__":
    main()
