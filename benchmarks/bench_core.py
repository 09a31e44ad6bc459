"""Benchmark of the core library (a script, not a test): prints the figures for the README.

1. Median wall time of one controller sample at the defaults (n = 3, t = 1: 8 weights, the
   least-squares law, one Cholesky solve of P + rho I per sample).
2. The same for t = 3 (40 weights), and for the comparison's MTN setup.
3. Wall time of the 10 s hydraulic unit-step scenario in pure Python (100 001 samples).

Run: ``python benchmarks/bench_core.py``
"""

from __future__ import annotations

import statistics
import time

from mtn_fmu import (
    ControllerStructure,
    MTNController,
    MTNParameters,
    StepReference,
    simulate_closed_loop,
)
from mtn_fmu.paper import PAPER_TUNING
from plant_models import HydraulicServo


def controller_sample_time(
    rounds: int = 30, samples: int = 2000, ctrl: MTNController | None = None
) -> float:
    """Median over ``rounds`` of the mean time of one ``step`` (seconds)."""
    ctrl, plant = ctrl or MTNController(), HydraulicServo()
    for _ in range(2000):  # past the initial transient, as in a long run
        u = ctrl.step(plant.output, 1.0)
        plant.step(u, ctrl.h)
    snapshot, x = ctrl.get_state(), plant.state
    ys = []
    for _ in range(samples):
        u = ctrl.step(plant.output, 1.0)
        plant.step(u, ctrl.h)
        ys.append(plant.output)
    times = []
    for _ in range(rounds):
        ctrl.set_state(snapshot)
        step = ctrl.step
        t0 = time.perf_counter()
        for y in ys:
            step(y, 1.0)
        times.append((time.perf_counter() - t0) / samples)
    plant.state = x
    return statistics.median(times)


def step_scenario_time(repeats: int = 3) -> float:
    """Best-of-``repeats`` wall time of the 10 s unit-step closed loop (seconds)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(), 10.0)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    per_sample = controller_sample_time()
    print(
        f"controller sample, defaults (n = 3, t = 1, least-squares law, 8 weights): median "
        f"{per_sample * 1e6:.1f} us"
    )
    ctrl = MTNController(ControllerStructure(t=3), MTNParameters())
    per_sample = controller_sample_time(ctrl=ctrl)
    print(f"controller sample, t = 3 (40 weights): median {per_sample * 1e6:.1f} us")
    mtn = PAPER_TUNING["mtn"]
    per_sample = controller_sample_time(ctrl=MTNController(mtn.structure, mtn.parameters()))
    print(f"controller sample, the comparison's MTN setup: median {per_sample * 1e6:.1f} us")
    wall = step_scenario_time()
    print(f"10 s hydraulic step scenario, pure Python (100001 samples): {wall:.2f} s")


if __name__ == "__main__":
    main()
