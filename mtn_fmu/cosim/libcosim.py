"""Co-simulation of the controller FMU with a plant FMU in OSP libcosim, a third-party master.

`libcosim <https://open-simulation-platform.github.io/libcosim>`_ (through ``libcosimpy``,
in the ``test`` extra; Python >= 3.11) runs the FMUs in its fixed-step algorithm. Its
coupling is Jacobi: every slave steps over ``[t_k, t_{k+1})`` with the inputs it was given
after the previous step, then the outputs are passed on. The controller reads ``y(t_k)``,
but the plant holds over ``[t_k, t_{k+1})`` the ``u`` that the controller computed at
``t_{k-1}`` (the controller's start value, 0, over the first step, so the plant stays at
rest): one step of delay in the loop. From the second step on this is the pure-Python loop
``simulate_closed_loop(..., measurement_delay=1)`` one sample later, as FMPy's SSP master
is: ``y[k + 1]`` here is ``y[k]`` there.

The reference ``y_ref`` is constant (the unit step at ``t = 0``): libcosim sets it as the
controller's start value. The result has the layout of :func:`mtn_fmu.cosim.cosimulate`
(``time``, ``y_ref``, the plant's outputs, the controller's outputs) with libcosim's view
of the signals: row ``k`` holds the values observed at ``t_k``, i.e. after the step that
ended there (for the controller's outputs, those it computed at ``t_{k-1}``).

:func:`run_libcosim` runs several loops in one execution (several instances of the same
FMUs in one process, stepped by libcosim's worker threads).

``libcosimpy`` is imported inside the functions that use it: it is an optional dependency
(the ``test`` extra, Python >= 3.11), and the rest of the project runs without it.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
from fmpy.fmi1 import FMICallException
from numpy.typing import NDArray

from controller_fmu.export import fmi_parameter_values, ssp_parameter_values
from mtn_fmu.cosim.loader import (
    FmuLoadError,
    check_archive,
    extract_archive,
    initialize,
    load_fmu,
)
from mtn_fmu.cosim.runner import CosimulationError, CosimulationResult
from mtn_fmu.cosim.ssp import OSP
from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ParameterValue

__all__ = [
    "LibcosimLoop",
    "cosimulate_libcosim",
    "libcosim_version",
    "run_libcosim",
    "simulate_ssp_libcosim",
]


#: libcosim counts time in nanoseconds.
_NANO = 1_000_000_000


@dataclass(frozen=True)
class LibcosimLoop:
    """One controller-plant loop of an execution.

    Attributes
    ----------
    controller_fmu, plant_fmu : Path
        FMI 2.0 co-simulation FMUs (the Python or the native ones, or any plant).
    y_ref : float
        The constant reference, the controller's start value of ``reference_input``.
    plant_to_controller, controller_to_plant : mapping
        Connections by variable name, ``{source: target}``.
    reference_input : str
        The controller's reference input.
    controller_parameters, plant_parameters : mapping
        Start values by variable name (set by libcosim in initialisation mode).
    record_controller, record_plant : sequence of str
        Extra outputs to record (the connected signals always are).
    """

    controller_fmu: Path
    plant_fmu: Path
    y_ref: float = 1.0
    plant_to_controller: Mapping[str, str] = field(default_factory=lambda: {"y": "y"})
    controller_to_plant: Mapping[str, str] = field(default_factory=lambda: {"u": "u"})
    reference_input: str = "y_ref"
    controller_parameters: Mapping[str, ParameterValue] = field(default_factory=dict)
    plant_parameters: Mapping[str, ParameterValue] = field(default_factory=dict)
    record_controller: Sequence[str] = ("u",)
    record_plant: Sequence[str] = ()


def libcosim_version() -> str:
    """The version of the libcosim inside ``libcosimpy`` (e.g. ``0.11.2``)."""
    from libcosimpy._internal import libcosimc  # the library libcosimpy itself loads

    class Version(ctypes.Structure):
        _fields_ = [("major", ctypes.c_int), ("minor", ctypes.c_int), ("patch", ctypes.c_int)]

    function = libcosimc().cosim_libcosim_version
    function.restype = Version
    version = function()
    return f"{version.major}.{version.minor}.{version.patch}"


class _Slave:
    """One FMU in the execution: its index and variables as libcosim describes them."""

    def __init__(self, execution: Any, path: Path, name: str) -> None:
        from libcosimpy.CosimSlave import CosimLocalSlave

        path = Path(path)
        if not path.is_file():
            raise FmuLoadError(f"FMU not found: {path}")
        self.path, self.name = path, name
        self.local = CosimLocalSlave(str(path.resolve()), name)  # kept alive with the run
        self.index = execution.add_local_slave(self.local)
        if self.index < 0:
            raise FmuLoadError(f"libcosim cannot load {path}: {_last_error()}")
        self.variables = {
            v.name.decode(): (v.reference, v.type) for v in execution.slave_variables(self.index)
        }

    def ref(self, name: str, role: str) -> tuple[int, int]:
        if name not in self.variables:
            raise FmuLoadError(
                f"{self.path.name} has no variable {name!r} ({role}); it has: "
                f"{', '.join(self.variables)}"
            )
        return self.variables[name]


def _last_error() -> str:
    from libcosimpy._internal import get_last_error_message  # libcosimc's own message

    return get_last_error_message()


def _check_initialisation(path: Path, name: str, values: Mapping[str, ParameterValue]) -> None:
    """Initialise the FMU once with FMPy, with the start values libcosim will set.

    libcosim 0.11.2 aborts the whole process (``std::terminate`` on an uncaught
    ``cosim::error``) when an FMU's ``fmi2ExitInitializationMode`` returns an error, as
    the native controller does for an invalid parameter. The same initialisation here
    turns that into an exception with the FMU's message, before libcosim sees the FMU.
    """
    log: list[str] = []
    fmu = load_fmu(path, name, log)
    try:
        initialize(fmu, values)
    except FMICallException as exc:
        detail = "; ".join(log) or str(exc)
        raise CosimulationError(f"{path.name} refuses to initialise: {detail}", None, log) from exc
    finally:
        fmu.instance.freeInstance()
        shutil.rmtree(fmu.unzipped, ignore_errors=True)


def _set_start(execution: Any, slave: _Slave, name: str, value: ParameterValue) -> None:
    from libcosimpy.CosimEnums import CosimVariableType

    vr, kind = slave.ref(name, "start value")
    setter = {
        CosimVariableType.REAL.value: (execution.real_initial_value, float),
        CosimVariableType.INTEGER.value: (execution.integer_initial_value, int),
        CosimVariableType.BOOLEAN.value: (execution.boolean_initial_value, bool),
        CosimVariableType.STRING.value: (execution.string_initial_value, str),
    }[kind]
    if not setter[0](slave.index, vr, setter[1](value)):
        raise FmuLoadError(f"{slave.path.name}: libcosim refused {name} = {value!r}")


def run_libcosim(
    loops: Sequence[LibcosimLoop], stop_time: float = 10.0, step_size: float = 1e-4
) -> list[CosimulationResult]:
    """Run loops side by side in one libcosim execution (fixed-step algorithm).

    Parameters
    ----------
    loops : sequence of LibcosimLoop
        Each becomes a controller and a plant slave (``controller<i>``, ``plant<i>``).
    stop_time, step_size : float
        ``[0, T]`` and the communication step; both whole numbers of nanoseconds, and
        ``T`` a whole number of steps.

    Returns
    -------
    list of CosimulationResult
        One per loop, ``T / step_size + 1`` rows.

    Raises
    ------
    FmuLoadError
        A missing or unusable FMU, an unknown variable or a refused start value.
    CosimulationError
        An FMU refuses to initialise with the start values (checked with FMPy first, see
        :func:`_check_initialisation`), or libcosim stopped the run (an FMU refused a
        step); the message is attached.
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    h_ns, stop_ns = round(step_size * _NANO), round(stop_time * _NANO)
    steps = stop_ns // h_ns if h_ns > 0 else 0
    if not (
        math.isfinite(step_size)
        and math.isfinite(stop_time)
        and h_ns > 0
        and steps > 0
        and steps * h_ns == stop_ns
        and abs(h_ns - step_size * _NANO) < 1e-6 * h_ns
    ):
        raise InputError(
            f"need step_size > 0 in whole nanoseconds and stop_time a whole number of steps, "
            f"got {step_size!r}, {stop_time!r}"
        )
    if not loops:
        raise InputError("no loop to run")
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(h_ns)
    observer = CosimObserver.create_time_series(buffer_size=steps + 1)
    execution.add_observer(observer)  # before start_time_series, which is a no-op otherwise
    plans = []
    for i, loop in enumerate(loops):
        ctrl = _Slave(execution, loop.controller_fmu, f"controller{i}")
        plant = _Slave(execution, loop.plant_fmu, f"plant{i}")
        for src, dst in loop.plant_to_controller.items():
            execution.connect_real_variables(
                plant.index,
                plant.ref(src, "plant output")[0],
                ctrl.index,
                ctrl.ref(dst, "input")[0],
            )
        for src, dst in loop.controller_to_plant.items():
            execution.connect_real_variables(
                ctrl.index, ctrl.ref(src, "output")[0], plant.index, plant.ref(dst, "input")[0]
            )
        starts = (
            (ctrl, {loop.reference_input: float(loop.y_ref), **loop.controller_parameters}),
            (plant, dict(loop.plant_parameters)),
        )
        for slave, values in starts:
            values = fmi_parameter_values(slave.path, values, host_sets_enumerations=False)
            for name, value in values.items():
                _set_start(execution, slave, name, value)
            _check_initialisation(slave.path, slave.name, values)
        plant_out = list(dict.fromkeys([*loop.plant_to_controller, *loop.record_plant]))
        ctrl_out = [
            n
            for n in dict.fromkeys([*loop.controller_to_plant, *loop.record_controller])
            if n not in plant_out
        ]
        recorded = [(plant, n) for n in plant_out] + [(ctrl, n) for n in ctrl_out]
        for slave, name in recorded:
            vr, kind = slave.ref(name, "recorded output")
            if kind != CosimVariableType.REAL.value:
                raise FmuLoadError(f"{slave.path.name}: {name!r} is not a Real variable")
            observer.start_time_series(slave.index, vr, CosimVariableType.REAL)
        plans.append((loop, [*plant_out, *ctrl_out], recorded, (ctrl, plant)))
    if not execution.simulate_until(stop_ns):
        status = execution.status()
        raise CosimulationError(
            f"libcosim stopped at t = {status.current_time / _NANO:.6g} s: {_last_error()}",
            None,
            [],
        )
    times = np.arange(steps + 1) * h_ns / _NANO
    results = []
    for loop, names, recorded, _slaves in plans:
        columns = ["time", loop.reference_input, *names]
        data = np.zeros(steps + 1, dtype=[(c, "f8") for c in columns])
        data["time"] = times
        data[loop.reference_input] = loop.y_ref
        for (slave, name), column in zip(recorded, names, strict=True):
            data[column] = _samples(observer, slave.index, slave.ref(name, "")[0], steps)
        results.append(
            CosimulationResult(
                data, step_size, reference_column=loop.reference_input, output_column=names[0]
            )
        )
    return results


def _samples(observer: Any, index: int, vr: int, steps: int) -> np.ndarray:
    """The values at steps ``0 .. steps``.

    libcosimpy 0.0.6 trims the samples it returns by the count of zero step numbers, and
    step 0 is one: asked from step 0 it drops the last sample. The tail is therefore read
    again from where the first read ended (step numbers > 0 are never trimmed), and every
    step number is checked.
    """
    _, numbers, values = observer.time_series_real_samples(index, vr, 0, steps + 1)
    numbers, values = list(numbers), list(values)
    if len(numbers) < steps + 1:
        _, tail_numbers, tail_values = observer.time_series_real_samples(
            index, vr, len(numbers), steps + 1 - len(numbers)
        )
        numbers += tail_numbers
        values += tail_values
    if numbers != list(range(steps + 1)):
        raise CosimulationError(
            f"libcosim's observer returned steps {numbers[:3]}..{numbers[-3:]} "
            f"({len(numbers)}), expected 0..{steps}",
            None,
            [],
        )
    return np.asarray(values, dtype=float)


def cosimulate_libcosim(
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    stop_time: float = 10.0,
    step_size: float = 1e-4,
    **loop: Any,
) -> CosimulationResult:
    """One loop in libcosim: :func:`run_libcosim` of ``LibcosimLoop(controller_fmu,
    plant_fmu, **loop)``."""
    (result,) = run_libcosim(
        [LibcosimLoop(Path(controller_fmu), Path(plant_fmu), **loop)], stop_time, step_size
    )
    return result


def simulate_ssp_libcosim(
    ssp_file: str | Path,
    stop_time: float,
    record: Sequence[str] = ("plant.y", "controller.u"),
) -> NDArray[np.void]:
    """Load an SSP file (:func:`mtn_fmu.cosim.ssp.write_ssp`'s closed loop) with libcosim's own
    SSP loader and run it with the step of its ``DefaultExperiment`` (the OSP
    ``FixedStepAlgorithm`` annotation) to ``stop_time``.

    Parameters
    ----------
    ssp_file : path
        The ``.ssp`` archive.
    stop_time : float
        ``[0, T]``; a whole number of the file's steps.
    record : sequence of str
        ``"<component>.<variable>"`` Real variables to record.

    Returns
    -------
    numpy structured array
        ``time`` and the recorded columns, one row per communication point (row ``k``:
        the values observed at ``t_k``, as in :func:`run_libcosim`).

    Raises
    ------
    FmuLoadError
        The file is missing, libcosim refuses it, or a recorded variable does not exist.
    CosimulationError
        libcosim stopped the run (an FMU refused a step).
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    path = Path(ssp_file)
    if not path.is_file():
        raise FmuLoadError(f"SSP file not found: {path}")
    with tempfile.TemporaryDirectory(prefix="mtn_ssp_") as tmp:
        # entries and sizes checked before extracting; the FMUs in it, which libcosim
        # extracts itself, checked too
        extract_archive(path, tmp, what="SSP file")
        for inner in sorted(Path(tmp).rglob("*.fmu")):
            check_archive(inner)
        ssp_parameter_values(path, host_sets_enumerations=False)  # its loader ignores enums
        fixed = ElementTree.parse(Path(tmp) / "SystemStructure.ssd").find(
            f".//{{{OSP}}}FixedStepAlgorithm"
        )
        if fixed is None:
            raise FmuLoadError(f"{path.name} names no step size (osp:FixedStepAlgorithm)")
        h_ns = round(float(fixed.get("baseStepSize", "nan")) * _NANO)
        stop_ns = round(stop_time * _NANO)
        steps = stop_ns // h_ns if h_ns > 0 else 0
        if not (steps > 0 and steps * h_ns == stop_ns):
            raise InputError(f"stop_time {stop_time!r} is not a whole number of steps of {path}")
        log_output_level(CosimLogLevel.ERROR)
        try:  # libcosimpy signals a refused file with an assertion
            execution = CosimExecution.from_ssp_file(tmp)
        except AssertionError as exc:
            raise FmuLoadError(f"libcosim cannot load {path.name}: {_last_error()}") from exc
        observer = CosimObserver.create_time_series(buffer_size=steps + 1)
        execution.add_observer(observer)
        refs = []
        for column in record:
            component, _, name = column.partition(".")
            index = execution.slave_index_from_instance_name(component)
            variables = {v.name.decode(): v for v in execution.slave_variables(index)}
            if name not in variables or variables[name].type != CosimVariableType.REAL.value:
                raise FmuLoadError(f"{path.name}: no Real variable {column!r} to record")
            refs.append((index, variables[name].reference))
            observer.start_time_series(index, variables[name].reference, CosimVariableType.REAL)
        if not execution.simulate_until(stop_ns):
            status = execution.status()
            raise CosimulationError(
                f"libcosim stopped at t = {status.current_time / _NANO:.6g} s: {_last_error()}",
                None,
                [],
            )
        data = np.zeros(steps + 1, dtype=[(c, "f8") for c in ("time", *record)])
        data["time"] = np.arange(steps + 1) * h_ns / _NANO
        for (index, vr), column in zip(refs, record, strict=True):
            data[column] = _samples(observer, index, vr, steps)
    return data
