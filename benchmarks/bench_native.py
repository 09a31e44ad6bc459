"""Benchmark of the native FMUs (a script, not a test): prints the figures for the README.

1. Time per communication step of the controller FMU through FMPy (preallocated ctypes
   arrays: set ``y``, ``y_ref``; ``doStep``; get ``u``), native (FMI 2.0 and 3.0) beside
   the Python FMU of :func:`mtn_fmu.build.build_all`. Target: native >= 10x faster.
2. Wall time of the 10 s step scenario (100 001 communication points of 0.1 ms) with both
   native FMUs: through :func:`mtn_fmu.cosim.cosimulate` with its native loop (FMI 2.0 and
   3.0) and its Python loop, a minimal FMPy loop (FMI 2.0 and 3.0), FMPy's container FMU,
   which couples the two FMUs in native code (one ``doStep`` per 10 ms of recording, 100
   substeps each inside the container; its coupling is Jacobi, so the plant sees ``u`` one
   sample later), and the C host (no Python). ``cosimulate``'s loop is the median 10 s run
   less the median run of one point (loading, initialisation, result), printed on its own
   line; target: the native loop at most 2.5 times the C host. The pure-Python loop is
   timed for comparison.

The agreement of the native FMUs with the Python core (deterministic, not timing) is
printed by ``python -m examples.native_agreement``.

Run: ``python benchmarks/bench_native.py``
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description

from controller_fmu.native.toolchain import LINUX64, ToolchainMissingError, compile_host
from mtn_fmu import MTNController, StepReference, simulate_closed_loop, tracking_metrics
from mtn_fmu.build import build_all, build_native_fmus
from mtn_fmu.cosim import cosimulate
from mtn_fmu.cosim.loader import initialize, load_fmu
from plant_models import HydraulicServo

H = 1e-4
STEPS_10S = 100_000


class Stepper:
    """One FMU instance, loaded and instantiated by FMPy (FMI 2.0 or 3.0), stepped through
    raw ctypes function pointers with preallocated arguments.

    FMPy's own wrappers check every status and convert every argument; here the FMU's
    C functions are called directly (fresh pointers without ``argtypes``, arguments made
    once), which is the least a Python master can spend per call. The same for every FMU.
    """

    def __init__(self, path: Path, name: str) -> None:
        self.fmu = load_fmu(path, name, log=[])
        initialize(self.fmu)
        self.version = self.fmu.version
        self.vr = self.fmu.value_references
        self.slave: Any = self.fmu.instance
        raw = ctypes.CDLL(self.slave.dll._name)  # the same library, pointers of our own
        prefix = "fmi2" if self.version == 2 else "fmi3"
        real = "Real" if self.version == 2 else "Float64"
        self._set = getattr(raw, f"{prefix}Set{real}")
        self._get = getattr(raw, f"{prefix}Get{real}")
        self._do_step = getattr(raw, f"{prefix}DoStep")
        for fn in (self._set, self._get, self._do_step):
            fn.restype = ctypes.c_int
        self.comp = ctypes.c_void_p(self.slave.component)
        self._h = ctypes.c_double(H)
        self._flags = (ctypes.c_bool * 3)()
        self._last = ctypes.c_double()
        base = ctypes.addressof(self._flags)
        self._outs = [ctypes.c_void_p(base + i) for i in range(3)]
        self._outs.append(ctypes.c_void_p(ctypes.addressof(self._last)))

    def port(self, names: list[str]) -> tuple[Any, Any, Any]:
        """``(value references, values, count)`` for one get or set of ``names``."""
        refs = (ctypes.c_uint * len(names))(*(self.vr[n] for n in names))
        return refs, (ctypes.c_double * len(names))(), ctypes.c_size_t(len(names))

    def setter(self, port: tuple[Any, Any, Any]) -> Callable[[], int]:
        fn, comp, (refs, values, n) = self._set, self.comp, port
        if self.version == 2:
            return lambda: fn(comp, refs, n, values)
        return lambda: fn(comp, refs, n, values, n)

    def getter(self, port: tuple[Any, Any, Any]) -> Callable[[], int]:
        fn, comp, (refs, values, n) = self._get, self.comp, port
        if self.version == 2:
            return lambda: fn(comp, refs, n, values)
        return lambda: fn(comp, refs, n, values, n)

    def step_args(self) -> tuple[Any, ...]:
        """The arguments of doStep after the communication point."""
        if self.version == 2:
            return (self._h, ctypes.c_int(1))
        return (self._h, ctypes.c_bool(True), *self._outs)

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


class StepTimer:
    """Times set/doStep/get of one controller FMU, one round at a time; rounds of several
    FMUs are interleaved by :func:`per_step`, so that they share the load of the machine."""

    def __init__(self, path: Path, y: np.ndarray) -> None:
        self.s = Stepper(path, "bench")
        self.y = y
        self.k = 0
        self.times: list[float] = []

    def round(self) -> None:
        s, y = self.s, self.y
        in_port, out_port = s.port(["y", "y_ref"]), s.port(["u"])
        values = in_port[1]
        values[1] = 1.0
        setr, getr, do_step = s.setter(in_port), s.getter(out_port), s._do_step
        comp, rest, double = s.comp, s.step_args(), ctypes.c_double
        k = self.k
        t0 = time.perf_counter()
        for yk in y:
            values[0] = yk
            setr()
            do_step(comp, double(k * H), *rest)
            getr()
            k += 1
        self.times.append((time.perf_counter() - t0) / len(y))
        self.k = k


def per_step(paths: dict[str, Path], y: dict[str, np.ndarray], rounds: int) -> dict[str, float]:
    """Median over interleaved rounds of the mean time of one step, per FMU (seconds)."""
    timers = {name: StepTimer(path, y[name]) for name, path in paths.items()}
    for _ in range(rounds):
        for timer in timers.values():
            timer.round()
    for timer in timers.values():
        timer.s.free()
    return {name: statistics.median(t.times) for name, t in timers.items()}


def loop_10s(controller: Path, plant: Path) -> tuple[float, np.ndarray]:
    """Wall time of the minimal Gauss-Seidel loop over 10 s (loop only) and y(t)."""
    c, p = Stepper(controller, "c"), Stepper(plant, "p")
    c_in, c_out, p_in, p_out = c.port(["y", "y_ref"]), c.port(["u"]), p.port(["u"]), p.port(["y"])
    set_c, get_c, set_p, get_p = c.setter(c_in), c.getter(c_out), p.setter(p_in), p.getter(p_out)
    c_step, p_step, c_comp, p_comp = c._do_step, p._do_step, c.comp, p.comp
    c_rest, p_rest, double = c.step_args(), p.step_args(), ctypes.c_double
    c_vals, u_val, p_vals, y_val = c_in[1], c_out[1], p_in[1], p_out[1]
    c_vals[1] = 1.0
    ys = np.empty(STEPS_10S + 1)
    t0 = time.perf_counter()
    for k in range(STEPS_10S + 1):
        t = double(k * H)
        get_p()
        ys[k] = c_vals[0] = y_val[0]
        set_c()
        c_step(c_comp, t, *c_rest)
        get_c()
        if k < STEPS_10S:
            p_vals[0] = u_val[0]
            set_p()
            p_step(p_comp, t, *p_rest)
    wall = time.perf_counter() - t0
    c.free()
    p.free()
    return wall, ys


def container_10s(controller: Path, plant: Path, folder: Path) -> tuple[float, np.ndarray]:
    """FMPy's container FMU (FMI 3.0) of the two native FMUs: wall time of 10 s, y(t)."""
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (
        CoSimulation,
        DefaultExperiment,
        ModelDescription,
        ModelVariable,
        Unknown,
    )

    cmd, pmd = read_model_description(str(controller)), read_model_description(str(plant))
    ctrl = Component(name="controller", filename=controller, modelDescription=cmd)
    plnt = Component(name="plant", filename=plant, modelDescription=pmd)
    cv = {v.name: v for v in cmd.modelVariables}
    pv = {v.name: v for v in pmd.modelVariables}
    md = ModelDescription()
    md.fmiVersion = "3.0"
    md.modelName = "MTNLoop"
    md.instantiationToken = "{" + str(uuid.uuid4()) + "}"
    md.coSimulation = CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=H)
    md.defaultExperiment = DefaultExperiment(startTime="0", stopTime="10", stepSize=str(H))

    def var(name: str, vr: int, causality: str, variability: str, **kw: Any) -> ModelVariable:
        return ModelVariable(
            name=name,
            valueReference=vr,
            type="Float64",
            causality=causality,
            variability=variability,
            **kw,
        )

    time_var = var("time", 0, "independent", "continuous")
    y_ref = var("y_ref", 1, "parameter", "tunable", initial="exact", start="1.0")
    y = var("y", 2, "output", "continuous", initial="calculated")
    u = var("u", 3, "output", "discrete", initial="calculated")
    md.modelVariables = [time_var, y_ref, y, u]
    md.outputs = [Unknown(index=3, variable=y), Unknown(index=4, variable=u)]
    md.initialUnknowns = [Unknown(index=3, variable=y), Unknown(index=4, variable=u)]
    config = Configuration(
        parallelDoStep=False,
        modelDescription=md,
        components=[ctrl, plnt],
        connections=[
            Connection(plnt, [pv["y"]], ctrl, [cv["y"]]),
            Connection(ctrl, [cv["u"]], plnt, [pv["u"]]),
        ],
        variableMappings={y_ref: [(ctrl, cv["y_ref"])], y: [(plnt, pv["y"])], u: [(ctrl, cv["u"])]},
    )
    target = folder / "MTNLoop.fmu"
    work = folder / "container"
    work.mkdir()
    create_container_fmu(config, work, target)
    loop = load_fmu(target, "loop", log=[])
    initialize(loop)
    s = loop.instance
    chunk = 100  # record every 10 ms: 100 native substeps per doStep
    ys = np.empty(STEPS_10S // chunk + 1)
    ys[0] = s.getFloat64([2])[0]
    t0 = time.perf_counter()
    for j in range(STEPS_10S // chunk):
        s.doStep(j * chunk * H, chunk * H)
        ys[j + 1] = s.getFloat64([2])[0]
    wall = time.perf_counter() - t0
    s.terminate()
    s.freeInstance()
    return wall, ys


def host_loop(native: dict[tuple[str, str], Path], folder: Path) -> float | None:
    """Seconds per step of the loop in the C host (``controller_fmu/native/host``), FMI 2.0,
    or None without a C compiler."""
    import subprocess

    from controller_fmu.native.host_loop import host_arguments, parse_host_output

    try:
        exe = compile_host(folder, LINUX64)
    except ToolchainMissingError:
        return None
    unzipped = [
        Path(extract(str(native[(identifier, "2")])))
        for identifier in ("MTNController", "HydraulicServo")
    ]
    args = [str(exe), *host_arguments(*unzipped, LINUX64, 2 * STEPS_10S, H)]
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout
    return parse_host_output(out).loops[0].us_per_step * 1e-6


def cosimulate_times(
    controller: Path, plant: Path, loop: str, runs: int = 5
) -> tuple[float, float]:
    """``(loop, loading)`` seconds of :func:`cosimulate` on the 10 s step: the median 10 s
    run less the median run of one point, and that one-point run (loading, initialisation,
    result), over ``runs`` interleaved pairs."""
    short, full = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        cosimulate(controller, plant, StepReference(), H, loop=loop)
        short.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        result = cosimulate(controller, plant, StepReference(), STEPS_10S * H, loop=loop)
        full.append(time.perf_counter() - t0)
        assert result.loop == loop
    loading = statistics.median(short)
    return statistics.median(full) - loading, loading


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        fmus = build_native_fmus(folder / "native")
        native = {(p.name.split("-")[0], p.stem[-1]): p for p in fmus}
        py_ctrl, _ = build_all(folder / "python")
        ref_loop = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(), 0.5)
        y = ref_loop["y"][2000:4000]

        print("1. controller FMU, time per communication step (set y, y_ref; doStep; get u),")
        print("   median of 15 interleaved rounds:")
        times = per_step(
            {
                "python": py_ctrl,
                "2": native[("MTNController", "2")],
                "3": native[("MTNController", "3")],
            },
            {"python": y[:300], "2": y, "3": y},
            rounds=15,
        )
        python_step = times["python"]
        print(f"   Python FMU (PythonFMU)  {python_step * 1e6:8.2f} us")
        for v in ("2", "3"):
            t = times[v]
            print(
                f"   native FMI {v}.0          {t * 1e6:8.2f} us  "
                f"({python_step / t:5.1f}x faster; target >= 10x)"
            )

        print("\n2. 10 s step scenario, both native FMUs (100 001 points of 0.1 ms):")
        t0 = time.perf_counter()
        simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(), 10.0)
        pure = time.perf_counter() - t0
        reference = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(), 10.0)[
            "y"
        ]
        print(f"   pure-Python loop (reference)         {pure:6.2f} s")
        ctrl2, plant2 = native[("MTNController", "2")], native[("HydraulicServo", "2")]
        result = cosimulate(ctrl2, plant2, StepReference(), 10.0)  # compiles the native loop
        m = result.metrics()
        c_host = host_loop(native, folder)
        for v, loop in (("2", "native"), ("3", "native"), ("2", "python")):
            wall, loading = cosimulate_times(
                native[("MTNController", v)], native[("HydraulicServo", v)], loop
            )
            ratio = f"  ({wall / (c_host * STEPS_10S):.2f}x the C host)" if c_host else ""
            label = f"cosimulate, {loop} loop, FMI {v}.0"
            print(f"   {label:37s}{wall:6.3f} s{ratio}")
            print(f"   {'  its loading (a run of one point)':37s}{loading:6.3f} s")
        for v in ("2", "3"):
            wall, ys = loop_10s(native[("MTNController", v)], native[("HydraulicServo", v)])
            print(
                f"   minimal FMPy loop, FMI {v}.0          {wall:6.2f} s  "
                f"(max |y - y_python| = {np.max(np.abs(ys - reference)):.2e})"
            )
        wall, ys = container_10s(
            native[("MTNController", "3")], native[("HydraulicServo", "3")], folder
        )
        mc = tracking_metrics(ys, np.ones_like(ys))
        mp = tracking_metrics(reference[::100], np.ones_like(ys))
        print(
            f"   FMPy container FMU (FMI 3.0, Jacobi) {wall:6.2f} s  "
            f"(RMSE at 100 Hz {mc.rmse:.5f} vs Python {mp.rmse:.5f})"
        )
        if c_host is not None:
            print(
                f"   C host, no Python (fmu_host.c)       {c_host * STEPS_10S:6.2f} s  "
                f"({c_host * 1e6:.2f} us per step, controller and plant)"
            )
        mr = tracking_metrics(reference, np.ones_like(reference))
        for label, mm in (("native (cosimulate)", m), ("pure Python", mr)):
            figures = f"RMSE {mm.rmse:.5f}  MAE {mm.mae:.5f}  MAPE {mm.mape:.4f} %"
            print(f"   metrics, {label:19s} {figures}")


if __name__ == "__main__":
    main()
