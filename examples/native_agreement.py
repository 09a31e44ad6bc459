"""The native FMUs against the Python core: the figures of ``controller_fmu/native/README.md``.

For each of the paper's two scenarios (the unit step, 10 s; tracking ``1 + 0.1 sin t``,
20 s) the pure-Python closed loop (:func:`mtn_fmu.simulate_closed_loop`) is the reference,
and the native FMUs, FMI 2.0 and 3.0, are compared with it sample by sample:

* **open loop**: the native controller FMU alone, fed the recorded ``(y, y_ref)`` of the
  Python loop, against the outputs the Python core gave in that loop;
* **closed loop**: the native controller and the native plant in a Gauss-Seidel loop (the
  Python loop's order: the controller reads ``y_k``, then the plant takes ``u_k`` over
  ``[t_k, t_k + h)``), against the Python loop.

Each figure is the largest difference over the run; ``y`` absolute (it is about 1), the
other outputs relative to their peak in the Python run. ``--preset levant-v0.1`` compares
the setup of version 0.1 instead (Levant's differentiator, the gradient law, t = 3), with
native FMUs built with its start values. ``--state-sizes`` prints the sizes of the native
FMUs' serialised states instead.

Run ``python -m examples.native_agreement [--preset NAME] [--state-sizes]``.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mtn_fmu import MTNController, simulate_closed_loop
from mtn_fmu.cosim.loader import initialize, load_fmu
from mtn_fmu.paper import SCENARIOS
from mtn_fmu.presets import preset
from mtn_fmu.simulation import ClosedLoopResult
from plant_models import HydraulicServo

__all__ = [
    "RawFmu",
    "Row",
    "build_preset_fmus",
    "closed_loop",
    "compared_outputs",
    "main",
    "open_loop",
    "python_loop",
    "rows",
    "state_sizes",
    "table",
]

#: The Python loop's column of each native controller output that differs from its name.
_PYTHON_COLUMN = {"x_d[1]": "y_d"}
#: Outputs compared relative to their peak (``y`` is compared absolutely).
_CONTROL_OUTPUTS = ("u", "inv_b_hat", "a_over_b_hat", "w_norm")


def compared_outputs(n: int) -> tuple[str, ...]:
    """The native controller outputs compared: the observer's ``z_hat[1..n+1]``, the
    reference ``x_d[1]``, ``nu``, then the control and the estimates."""
    return (*(f"z_hat[{i}]" for i in range(1, n + 2)), "x_d[1]", "nu", *_CONTROL_OUTPUTS)


class RawFmu:
    """One instance of a native FMU (FMI 2.0 or 3.0), initialised by FMPy and stepped
    through its C functions with preallocated arguments (FMPy's wrappers check and convert
    every argument of every call: 100 000 steps would take seconds)."""

    def __init__(self, path: Path, name: str) -> None:
        self.fmu = load_fmu(path, name, log=[])
        initialize(self.fmu)
        self.version = self.fmu.version
        self.vr = self.fmu.value_references
        self.slave: Any = self.fmu.instance
        dll, comp = self.slave.dll, ctypes.c_void_p(self.slave.component)
        prefix, real = ("fmi2", "Real") if self.version == 2 else ("fmi3", "Float64")
        self._comp = comp
        self._set, self._get = (
            getattr(dll, f"{prefix}Set{real}"),
            getattr(dll, f"{prefix}Get{real}"),
        )
        self._do_step = getattr(dll, f"{prefix}DoStep")
        if self.version == 2:
            self._do_step.argtypes = [
                ctypes.c_void_p,
                ctypes.c_double,
                ctypes.c_double,
                ctypes.c_int,
            ]
            self._step_rest: tuple[Any, ...] = (1,)
        else:
            flags, last = (ctypes.c_bool * 3)(), ctypes.c_double()
            base = ctypes.addressof(flags)
            self._do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
            self._do_step.argtypes += [ctypes.c_bool] + [ctypes.c_void_p] * 4
            self._keep = (flags, last)
            self._step_rest = (True, base, base + 1, base + 2, ctypes.addressof(last))

    def port(self, names: Sequence[str]) -> tuple[Any, Any, int]:
        """``(value references, values, count)`` of one get or set of ``names``."""
        refs = (ctypes.c_uint * len(names))(*(self.vr[n] for n in names))
        return refs, (ctypes.c_double * len(names))(), len(names)

    def set(self, port: tuple[Any, Any, int]) -> None:
        refs, values, count = port
        extra = () if self.version == 2 else (count,)
        if self._set(self._comp, refs, count, values, *extra) != 0:
            raise RuntimeError("a set was refused")

    def get(self, port: tuple[Any, Any, int]) -> None:
        refs, values, count = port
        extra = () if self.version == 2 else (count,)
        if self._get(self._comp, refs, count, values, *extra) != 0:
            raise RuntimeError("a get was refused")

    def step(self, t: float, h: float) -> None:
        status = self._do_step(self._comp, t, h, *self._step_rest)
        if status != 0:
            raise RuntimeError(f"doStep({t!r}, {h!r}) returned status {status}")

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.fmu.unzipped, ignore_errors=True)


def _relative(native: np.ndarray, python: np.ndarray) -> float:
    peak = float(np.max(np.abs(python)))
    gap = float(np.max(np.abs(native - python)))
    return gap / peak if peak else gap


def _order(loop: ClosedLoopResult) -> int:
    """The system order ``n`` of the loop's controller (it records ``z_hat[1..n+1]``)."""
    return sum(1 for name in loop.data.dtype.names if name.startswith("z_hat[")) - 1


def _differences(
    names: Sequence[str], native: np.ndarray, loop: ClosedLoopResult
) -> dict[str, float]:
    """``{name: largest |native - Python| / peak |Python|}`` of each column of ``native``."""
    return {
        name: _relative(native[:, j], loop[_PYTHON_COLUMN.get(name, name)])
        for j, name in enumerate(names)
    }


def open_loop(controller: RawFmu, loop: ClosedLoopResult) -> dict[str, float]:
    """The native controller fed the loop's recorded ``(y, y_ref)``: the largest
    ``|native - Python| / peak |Python|`` of each of :func:`compared_outputs`."""
    h, steps = loop.step_size, len(loop.time)
    names = compared_outputs(_order(loop))
    inputs, outputs = controller.port(["y", "y_ref"]), controller.port(names)
    y, r = loop["y"], loop["y_ref"]
    native = np.empty((steps, len(names)))
    for k in range(steps):
        inputs[1][0], inputs[1][1] = y[k], r[k]
        controller.set(inputs)
        controller.step(k * h, h)
        controller.get(outputs)
        native[k] = outputs[1][:]
    return _differences(names, native, loop)


def closed_loop(controller: RawFmu, plant: RawFmu, loop: ClosedLoopResult) -> dict[str, float]:
    """The native controller and plant in the Python loop's order: the largest
    ``|native - Python|`` of ``y``, and of the control outputs relative to their peak."""
    h, steps = loop.step_size, len(loop.time)
    names = compared_outputs(_order(loop))
    c_in, c_out = controller.port(["y", "y_ref"]), controller.port(names)
    p_in, p_out = plant.port(["u"]), plant.port(["y"])
    u_index = names.index("u")
    r = loop["y_ref"]
    ys, native = np.empty(steps), np.empty((steps, len(names)))
    for k in range(steps):
        plant.get(p_out)
        ys[k] = c_in[1][0] = p_out[1][0]
        c_in[1][1] = r[k]
        controller.set(c_in)
        controller.step(k * h, h)
        controller.get(c_out)
        native[k] = c_out[1][:]
        if k < steps - 1:
            p_in[1][0] = c_out[1][u_index]
            plant.set(p_in)
            plant.step(k * h, h)
    return {"y": float(np.max(np.abs(ys - loop["y"]))), **_differences(names, native, loop)}


@dataclass(frozen=True)
class Row:
    """One comparison: scenario, FMI version, open or closed loop, and its figures."""

    scenario: str
    fmi_version: int
    kind: str
    figures: dict[str, float]


def python_loop(scenario: str, preset_name: str = "default") -> ClosedLoopResult:
    """The pure-Python closed loop of ``scenario`` (``step``, ``tracking``) with a preset."""
    chosen, s = preset(preset_name), SCENARIOS[scenario]
    controller = MTNController(chosen.structure, chosen.parameters())
    return simulate_closed_loop(controller, HydraulicServo(), s.reference, s.stop_time)


def build_preset_fmus(folder: Path, preset_name: str = "default") -> dict[tuple[str, int], Path]:
    """The four native FMUs (Linux binaries) with the preset's structure and start values:
    ``{(model identifier, FMI version): path}``."""
    from controller_fmu.native.toolchain import LINUX64
    from mtn_fmu.build import build_native_fmus

    chosen = preset(preset_name)
    params = None if preset_name == "default" else chosen.parameters()
    paths = build_native_fmus(folder, chosen.structure, (2, 3), (LINUX64,), params=params)
    return {(p.name.split("-")[0], int(p.stem[-1])): p for p in paths}


def _instance(fmus: dict[tuple[str, int], Path], identifier: str, version: int) -> RawFmu:
    path = fmus[(identifier, version)]
    return RawFmu(path, identifier)


def scenario_rows(
    fmus: dict[tuple[str, int], Path],
    scenario: str,
    loop: ClosedLoopResult,
    versions: Sequence[int] = (2, 3),
) -> list[Row]:
    """Open and closed loop of one scenario against its Python loop, per FMI version."""
    out = []
    for version in versions:
        controller = _instance(fmus, "MTNController", version)
        try:
            out.append(Row(scenario, version, "open loop", open_loop(controller, loop)))
        finally:
            controller.free()
        controller = _instance(fmus, "MTNController", version)
        plant = _instance(fmus, "HydraulicServo", version)
        try:
            out.append(Row(scenario, version, "closed loop", closed_loop(controller, plant, loop)))
        finally:
            controller.free()
            plant.free()
    return out


def rows(preset_name: str = "default") -> list[Row]:
    """Every comparison of both scenarios for a preset (builds its native FMUs)."""
    with tempfile.TemporaryDirectory(prefix="native_agreement_") as tmp:
        fmus = build_preset_fmus(Path(tmp), preset_name)
        out = []
        for scenario in ("step", "tracking"):
            out += scenario_rows(fmus, scenario, python_loop(scenario, preset_name))
        return out


def _cell(value: float) -> str:
    return "0" if value == 0.0 else f"{value:.1e}"


def table(found: Sequence[Row]) -> str:
    """The README's Markdown table of :func:`rows`: one line per scenario and loop, the FMI
    versions on one line when their figures are the same."""
    names = list(found[0].figures)
    observer = [name for name in names if name.startswith("z_hat[") or name in ("x_d[1]", "nu")]
    header = f"z_hat[1..{len(observer) - 2}], x_d[1], nu"
    lines = [
        f"| scenario | loop | FMI | {header} | y | u | inv_b_hat | a_over_b_hat | w_norm |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str], list[Row]] = {}
    for row in found:
        groups.setdefault((row.scenario, row.kind), []).append(row)
    for (scenario, kind), group in groups.items():
        if all(row.figures == group[0].figures for row in group):
            group = [dataclasses.replace(group[0], fmi_version=0)]
        for row in group:
            f = row.figures
            version = "2.0, 3.0" if row.fmi_version == 0 else f"{row.fmi_version}.0"
            cells = [SCENARIOS[scenario].title, kind, version]
            cells += [_cell(max(f[name] for name in observer))]
            cells += [_cell(f["y"]) if "y" in f else "(fed)"]
            cells += [_cell(f[name]) for name in _CONTROL_OUTPUTS]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def state_sizes(fmus: dict[tuple[str, int], Path], steps: int = 100) -> dict[tuple[str, int], int]:
    """Bytes of each native FMU's serialised state after ``steps`` steps of the unit step
    loop (the size does not depend on when it is taken)."""
    out = {}
    for version in (2, 3):
        controller = _instance(fmus, "MTNController", version)
        plant = _instance(fmus, "HydraulicServo", version)
        try:
            c_in, c_out = controller.port(["y", "y_ref"]), controller.port(["u"])
            p_in, p_out = plant.port(["u"]), plant.port(["y"])
            c_in[1][1] = 1.0
            for k in range(steps):
                plant.get(p_out)
                c_in[1][0] = p_out[1][0]
                controller.set(c_in)
                controller.step(k * 1e-4, 1e-4)
                controller.get(c_out)
                p_in[1][0] = c_out[1][0]
                plant.set(p_in)
                plant.step(k * 1e-4, 1e-4)
            for identifier, fmu in (("MTNController", controller), ("HydraulicServo", plant)):
                if version == 2:
                    state = fmu.slave.getFMUstate()
                    out[(identifier, version)] = len(fmu.slave.serializeFMUstate(state))
                    fmu.slave.freeFMUstate(state)
                else:
                    state = fmu.slave.getFMUState()
                    out[(identifier, version)] = len(fmu.slave.serializeFMUState(state))
                    fmu.slave.freeFMUState(state)
        finally:
            controller.free()
            plant.free()
    return out


def main(argv: list[str] | None = None) -> None:
    from mtn_fmu.presets import PRESETS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default", choices=list(PRESETS))
    parser.add_argument("--state-sizes", action="store_true", help="the serialised states' sizes")
    args = parser.parse_args(argv)
    if args.state_sizes:
        with tempfile.TemporaryDirectory(prefix="native_states_") as tmp:
            sizes = state_sizes(build_preset_fmus(Path(tmp), args.preset))
        chosen = preset(args.preset)
        values = MTNController(chosen.structure, chosen.parameters()).layout.size
        print(f"serialised FMU states, preset {args.preset} ({chosen.structure}):")
        for (identifier, version), size in sizes.items():
            print(f"  {identifier}, FMI {version}.0: {size} bytes")
        print(f"  of which the controller's ControllerState: {values} values")
        return
    print(f"preset {args.preset}: largest |native - Python| (y absolute; the rest / peak)")
    print(table(rows(args.preset)))


if __name__ == "__main__":
    main()
