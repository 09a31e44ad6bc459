"""Co-simulation of the controller FMU with any co-simulation plant FMU (FMI 2.0 or 3.0),
driven by FMPy.

The master steps at fixed communication points ``t_k = t_0 + k H`` (from the step counter)
in Gauss-Seidel order: the plant's outputs at ``t_k`` go to the controller, the controller
steps over ``[t_k, t_{k+1})`` and its output goes to the plant, which then steps over the
same interval. That is the order of :func:`mtn_fmu.simulate_closed_loop`, so the two agree
exactly when the FMUs run the same code.

The loop runs in Python (over the FMUs' FMI functions), or, when both FMUs have native
binaries (not PythonFMU's runtime), in C (:mod:`mtn_fmu.cosim.native_loop`), with the same
numbers bit for bit; ``loop="auto"`` (the default) picks the C loop where it can.

"""

from __future__ import annotations

import ctypes
import math
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy.fmi2 import fmi2Real, fmi2ValueReference
from fmpy.util import write_csv
from numpy.typing import NDArray

from controller_fmu.variables import coarse_step_message
from mtn_fmu.cosim.checks import check_connections, check_supported, initialize_reporting
from mtn_fmu.cosim.fmi_calls import (
    TERMINATE,
    StepRefusedError,
    function_name,
    loop_calls,
    refused_error,
)
from mtn_fmu.cosim.guard import RunRecord, active, interrupted
from mtn_fmu.cosim.loader import (
    FmuLoadError,
    LoadedFmu,
    load_fmu,
    require_variables,
)
from mtn_fmu.cosim.model_exchange import ModelExchangeSettings
from mtn_fmu.cosim.native_loop import (
    CALLS,
    STOP_QUANTIZE,
    STOP_TERMINATE,
    LoopUnavailableError,
    NativeLoop,
    unavailable_reason,
)
from mtn_fmu.cosim.native_me import unavailable_reason as me_unavailable_reason
from mtn_fmu.errors import InputError, RunError
from mtn_fmu.parameters import ParameterValue
from mtn_fmu.reference import Reference
from mtn_fmu.simulation import SignalResult

__all__ = [
    "CosimulationError",
    "CosimulationResult",
    "FmuLoadError",
    "cosimulate",
]


class CosimulationError(RunError):
    """An FMU refused a call during the run; ``partial`` holds what was recorded."""

    def __init__(self, message: str, partial: NDArray[np.void] | None, log: list[str]) -> None:
        super().__init__(message)
        self.partial = partial
        self.log = log


@dataclass(frozen=True)
class CosimulationResult(SignalResult):
    """Recorded signals at every communication point (a structured array) and the FMU log;
    ``output_column`` is the first plant-to-controller signal; ``loop`` is where the loop
    ran, ``"python"`` or ``"native"`` (:func:`cosimulate`'s ``loop``); ``plant_interface``
    how the plant ran, ``"cs"`` (co-simulation) or ``"me"`` (model exchange)."""

    log: tuple[str, ...] = ()
    loop: str = "python"
    plant_interface: str = "cs"

    def write_csv(self, path: str | Path) -> Path:
        """Write the result with FMPy's ``write_csv``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(str(path), self.data)
        return path


class _RealPort:
    """Preallocated ctypes buffers for one ``fmi2GetReal``/``fmi2SetReal`` (FMI 3.0:
    ``fmi3GetFloat64``/``fmi3SetFloat64``) of fixed refs."""

    def __init__(self, fmu: LoadedFmu, names: Sequence[str]) -> None:
        real = "Real" if fmu.version == 2 else "Float64"
        for n in names:
            if fmu.refs[n][1] != real:
                raise FmuLoadError(f"{fmu.path.name}: {n!r} is not a {real} variable")
        self.n = len(names)
        self.vrs = (fmi2ValueReference * self.n)(*(fmu.refs[n][0] for n in names))
        self.values = (fmi2Real * self.n)()
        self.component = fmu.instance.component
        self.get_fn = getattr(fmu.instance, f"fmi{fmu.version}Get{real}")
        self.set_fn = getattr(fmu.instance, f"fmi{fmu.version}Set{real}")
        self.sizes = (self.n,) if fmu.version == 2 else (self.n, self.n)  # FMI 3.0: nValues

    def get(self) -> ctypes.Array:
        self.get_fn(self.component, self.vrs, *self.sizes[:1], self.values, *self.sizes[1:])
        return self.values

    def set(self, values: Sequence[float]) -> None:
        self.values[:] = values
        self.set_fn(self.component, self.vrs, *self.sizes[:1], self.values, *self.sizes[1:])


def _default_step(fmu: LoadedFmu) -> float | None:
    ex = fmu.description.defaultExperiment
    return None if ex is None or ex.stepSize is None else float(ex.stepSize)


def _check_sample_time(ctrl: LoadedFmu, h: float, values: Mapping[str, ParameterValue]) -> None:
    """Refuse at set-up, before ``t = 0``, a communication step the controller FMU would
    refuse at its first ``doStep`` (longer than its ``sample_time``)."""
    start = next(
        (v.start for v in ctrl.description.modelVariables if v.name == "sample_time"), None
    )
    try:
        sample_time = float(values.get("sample_time", start))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return  # not this project's controller
    if not 0 < sample_time < math.inf:
        return  # a value the controller's initialisation refuses, naming it
    message = coarse_step_message(h, sample_time)
    if message:
        raise InputError(message)


def cosimulate(
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    reference: Reference,
    stop_time: float = 10.0,
    step_size: float | None = None,
    *,
    start_time: float = 0.0,
    plant_to_controller: Mapping[str, str] | None = None,
    controller_to_plant: Mapping[str, str] | None = None,
    reference_input: str = "y_ref",
    controller_parameters: Mapping[str, ParameterValue] | None = None,
    plant_parameters: Mapping[str, ParameterValue] | None = None,
    record_controller: Sequence[str] = ("u", "nu", "inv_b_hat", "w_norm"),
    record_plant: Sequence[str] = (),
    debug_logging: bool = False,
    measurement_noise: Callable[[int, float], float] | NDArray[np.float64] | None = None,
    measurement_delay: int = 0,
    quantization: float = 0.0,
    drive_scale: float = 1.0,
    loop: str = "auto",
    plant_interface: str | None = None,
    plant_me_settings: ModelExchangeSettings | None = None,
) -> CosimulationResult:
    """Co-simulate the controller FMU with a plant FMU, FMI 2.0 or 3.0 each (the plant
    through co-simulation or model exchange).

    Parameters
    ----------
    controller_fmu, plant_fmu : path
        The two FMUs.
    reference : Reference
        ``y_ref(t)``, sampled at the communication points and fed to ``reference_input``.
    stop_time, step_size, start_time : float
        ``[t_0, T]`` and the communication step ``H`` (default: the controller's
        ``DefaultExperiment`` step). ``(T - t_0) / H`` must be a whole number.
    plant_to_controller, controller_to_plant : mapping, optional
        Connections by variable name, ``{source: target}``; defaults ``{"y": "y"}`` and
        ``{"u": "u"}``.
    controller_parameters, plant_parameters : mapping, optional
        Start values set before initialisation, by variable name.
    record_controller, record_plant : sequences of names
        Extra outputs to record (the connected signals are always recorded).
    debug_logging : bool
        Forward every FMU log message; without it only warnings and errors are kept.
    measurement_noise : callable ``(k, t) -> float`` or array, optional
        Added to every value fed from the plant to the controller at communication point
        ``k`` (time ``t``), or the values themselves (one per point); the recorded plant
        outputs stay noise-free. ``None`` (the default) feeds the plant outputs unchanged.
    measurement_delay : int
        Points by which the controller's inputs lag the plant's outputs (0: none; a
        parallel master adds 1). Before ``t_0`` the initial outputs are repeated.
    quantization : float
        Step to which the fed-back values are rounded (after the noise), e.g. the range
        over ``2**16`` for a 16-bit sensor; 0 (the default) for none.
    drive_scale : float
        Multiplies what the controller drives into the plant (1: as it is): a plant whose
        input gain is ``drive_scale`` times the one the controller was designed for. The
        recorded controller outputs are the controller's own.
    loop : {"auto", "python", "native"}
        Where the communication loop runs: ``"native"`` in C (:mod:`mtn_fmu.cosim.native_loop`;
        both FMUs need native binaries, not PythonFMU's runtime, and a C compiler for the
        first use), ``"python"`` in Python, ``"auto"`` native where it can. Both give
        the same numbers bit for bit; the result's ``loop`` says which ran.
    plant_interface : {None, "cs", "me"}
        How the plant runs: ``"cs"`` co-simulation (it integrates itself), ``"me"`` model
        exchange (CVODE integrates it between the communication points with the input held,
        :mod:`mtn_fmu.cosim.model_exchange`; in the native loop CVODE in C where SUNDIALS is
        installed, :mod:`mtn_fmu.cosim.native_me`), ``None`` co-simulation where
        the plant FMU has it, else model exchange. The result's ``plant_interface`` says which.
    plant_me_settings : ModelExchangeSettings, optional
        How CVODE integrates a model-exchange plant (its tolerance); refused for a plant
        that runs through co-simulation. ``None``: the settings' defaults.

    Returns
    -------
    CosimulationResult
        Columns ``time``, ``y_ref``, the plant's connected outputs, the controller's outputs.

    Raises
    ------
    FmuLoadError
        A file is missing or not a usable FMU (or has array variables), a named variable
        does not exist, or a connection's source is not an output or its target not an
        input; :class:`~mtn_fmu.cosim.checks.ParameterRefusedError`, an FMU refused the
        parameter values at initialisation (the message carries its logged reason).
    CosimulationError
        An FMU returned an error or discard status; the FMU log and the partial result
        are attached.
    mtn_fmu.cosim.native_loop.LoopUnavailableError
        ``loop="native"`` where the native loop cannot run.
    mtn_fmu.cosim.guard.Interrupted
        A ``KeyboardInterrupt`` (SIGINT; SIGTERM too under a
        :class:`~mtn_fmu.cosim.guard.RunGuard`) during the run, with the points completed
        before it (``partial``). No FMU is called after it (a PythonFMU slave whose call it
        broke would crash the process in ``fmi2Terminate``): the instances are left to the
        process's end, their extracted files removed. (The result arrays come from
        :func:`mtn_fmu.cosim.guard.active`, which a watchdog reads the partial result from.)
    """
    if loop not in LOOPS:
        raise InputError(f"loop must be one of {', '.join(LOOPS)}, got {loop!r}")
    p2c = dict(plant_to_controller or {"y": "y"})
    c2p = dict(controller_to_plant or {"u": "u"})
    log: list[str] = []
    monitor, record, stopped = active(), None, False
    # the controller is a discrete block: co-simulation only
    ctrl = load_fmu(Path(controller_fmu), "controller", log, debug_logging, "cs")
    try:
        plant = load_fmu(
            Path(plant_fmu), "plant", log, debug_logging, plant_interface, plant_me_settings
        )
    except Exception:
        ctrl.instance.freeInstance()
        shutil.rmtree(ctrl.unzipped, ignore_errors=True)
        raise
    try:
        check_supported(ctrl)
        check_supported(plant)
        require_variables(ctrl, [*p2c.values(), reference_input], "controller input")
        require_variables(ctrl, [*c2p, *record_controller], "controller output")
        require_variables(plant, list(p2c), "plant output")
        require_variables(plant, [*c2p.values(), *record_plant], "plant input or recorded output")
        check_connections(ctrl, plant, p2c, c2p, reference_input)
        h = step_size if step_size is not None else _default_step(ctrl) or 1e-3
        span = stop_time - start_time
        if not (math.isfinite(h) and h > 0 and math.isfinite(span) and span > 0):
            raise InputError(f"need step_size > 0 and stop_time > start_time, got {h}, {span}")
        steps = round(span / h)
        if abs(steps * h - span) > 1e-9 * span:
            raise InputError(f"stop_time - start_time = {span} is not a multiple of {h}")
        _check_sample_time(ctrl, h, controller_parameters or {})
        if not (math.isfinite(drive_scale) and drive_scale != 0):
            raise InputError(f"drive_scale must be a finite number other than 0, got {drive_scale}")

        native = _choose_loop(loop, ctrl, plant)
        for fmu, values, role in (
            (ctrl, controller_parameters, "controller"),
            (plant, plant_parameters, "plant"),
        ):
            initialize_reporting(fmu, values, start_time, stop_time, log, role)

        plant_out = list(dict.fromkeys([*p2c, *record_plant]))
        ctrl_in = [*p2c.values(), reference_input]
        ctrl_out = list(dict.fromkeys([*c2p, *record_controller]))
        read_plant = _RealPort(plant, plant_out)
        write_ctrl = _RealPort(ctrl, ctrl_in)
        read_ctrl = _RealPort(ctrl, ctrl_out)
        write_plant = _RealPort(plant, list(c2p.values()))
        feed = [plant_out.index(src) for src in p2c]
        drive = [ctrl_out.index(src) for src in c2p]

        times = start_time + h * np.arange(steps + 1)
        refs = np.asarray(reference.sample(times), dtype=float)
        columns = [
            "time",
            reference_input,
            *plant_out,
            *[c for c in ctrl_out if c not in plant_out],
        ]
        plant_rows = monitor.array("plant", (steps + 1, len(plant_out)))
        ctrl_rows = monitor.array("controller", (steps + 1, len(ctrl_out)))
        record = RunRecord(columns, plant_out, ctrl_out, times, refs, plant_rows, ctrl_rows)
        monitor.attach(record)
        monitor.note("co-simulation")
        measured = _measurement(
            plant_rows, feed, steps, measurement_noise, times, measurement_delay, quantization
        )
        k = 0
        try:
            run = _LoopRun(
                steps,
                h,
                times,
                refs,
                plant_rows,
                ctrl_rows,
                measured,
                (read_plant, write_ctrl, read_ctrl, write_plant),
                drive,
                drive_scale,
                ctrl,
                plant,
            )
            k = (_native_loop if native else _loop)(run)
        except StepRefusedError as exc:
            k = exc.k
            rows = _rows(columns, times, refs, plant_rows, ctrl_rows, plant_out, ctrl_out)
            partial = _structured(columns, rows[: k + 1])
            detail = "; ".join(m for m in log if "[ERROR]" in m or "[DISCARD]" in m)
            raise CosimulationError(
                f"co-simulation stopped at t = {times[k]:.6g} s: {exc}"
                + (f" ({detail})" if detail else ""),
                partial,
                list(log),
            ) from exc.call
        rows = _rows(columns, times, refs, plant_rows, ctrl_rows, plant_out, ctrl_out)
        return CosimulationResult(
            _structured(columns, rows),
            h,
            reference_column=reference_input,
            output_column=columns[2],
            log=tuple(log),
            loop="native" if native else "python",
            plant_interface=plant.interface,
        )
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM under a guard: Interrupted
        stopped = True
        raise interrupted(exc, record) from None
    finally:
        if record is not None:
            monitor.detach(record)
        for fmu in (ctrl, plant):
            # after an interrupt no FMU is called again: a PythonFMU slave whose call was
            # broken crashes the process in terminate; the process ends soon, leak them
            if not stopped:
                try:
                    fmu.instance.terminate()
                except Exception:  # terminate may be refused after an error; free regardless
                    pass
                fmu.instance.freeInstance()
            shutil.rmtree(fmu.unzipped, ignore_errors=True)


#: The values of ``cosimulate``'s ``loop``.
LOOPS = ("auto", "python", "native")


def _choose_loop(loop: str, ctrl: LoadedFmu, plant: LoadedFmu) -> bool:
    """Whether the loop runs natively (``loop`` is one of :data:`LOOPS`)."""
    if loop == "python":
        return False
    exchange = None  # the C loop steps an ME plant with CVODE in C (native_me), where it can
    if ctrl.interface == "me":
        exchange = f"it steps ME plants, not an ME controller ({ctrl.path.name})"
    elif plant.interface == "me":
        exchange = me_unavailable_reason()
    if exchange is not None:
        if loop == "native":
            raise LoopUnavailableError(f"loop='native': {exchange} (use loop='python' or 'auto')")
        return False
    python = [f.path.name for f in (ctrl, plant) if f.python]
    if python:
        if loop == "native":
            raise LoopUnavailableError(
                f"loop='native' needs two FMUs with native binaries; {', '.join(python)} "
                "run(s) PythonFMU's runtime (use loop='python' or 'auto')"
            )
        return False
    reason = unavailable_reason()
    if reason is not None and loop == "native":
        raise LoopUnavailableError(reason)
    return reason is None


class _Measured:
    """What the controller reads at each point: the plant's fed-back outputs ``delay``
    points late, plus noise, rounded to the quantisation step (a sensor in the master)."""

    def __init__(
        self,
        plant_rows: NDArray[np.float64],
        feed: Sequence[int],
        noise: NDArray[np.float64] | None,
        delay: int,
        step: float,
    ) -> None:
        self.plant_rows, self.feed = plant_rows, list(feed)
        self.noise, self.delay, self.step = noise, delay, step

    def values(self, k: int) -> list[float]:
        row = self.plant_rows[max(k - self.delay, 0)]
        out = [float(row[i]) for i in self.feed]
        if self.noise is not None:
            out = [v + float(self.noise[k]) for v in out]
        if self.step:
            out = [self.step * round(v / self.step) for v in out]
        return out


def _measurement(
    plant_rows: NDArray[np.float64],
    feed: Sequence[int],
    steps: int,
    noise: Callable[[int, float], float] | NDArray[np.float64] | None,
    times: NDArray[np.float64],
    delay: int,
    quantization: float,
) -> _Measured | None:
    """``None`` for the plain loop (the fed-back outputs as they are), else a
    :class:`_Measured` with the noise sampled at every point."""
    if isinstance(delay, bool) or not (isinstance(delay, int) and delay >= 0):
        raise InputError(f"measurement_delay must be an integer >= 0, got {delay!r}")
    if not (math.isfinite(quantization) and quantization >= 0):
        raise InputError(f"quantization must be a finite step >= 0, got {quantization!r}")
    samples: NDArray[np.float64] | None = None
    if callable(noise):
        samples = np.array([float(noise(k, float(t))) for k, t in enumerate(times)])
    elif noise is not None:
        samples = np.asarray(noise, dtype=float)
        if samples.shape != (steps + 1,):
            raise InputError(
                f"measurement_noise needs one value per point ({steps + 1}), got {samples.shape}"
            )
    if samples is None and delay == 0 and quantization == 0:
        return None
    return _Measured(plant_rows, feed, samples, delay, quantization)


@dataclass(frozen=True)
class _LoopRun:
    """What one loop, Python or native, runs over: the points, the result arrays the FMUs
    write into, the ports and the two FMUs."""

    steps: int
    h: float
    times: NDArray[np.float64]
    refs: NDArray[np.float64]
    plant_rows: NDArray[np.float64]
    ctrl_rows: NDArray[np.float64]
    measured: _Measured | None
    ports: tuple[_RealPort, _RealPort, _RealPort, _RealPort]
    drive: Sequence[int]
    drive_scale: float
    ctrl: LoadedFmu
    plant: LoadedFmu


def _loop(run: _LoopRun) -> int:
    """The Gauss-Seidel loop over the points ``0 .. steps``; returns the last point.

    It calls the FMI functions directly, and the FMUs write their outputs straight into
    the rows of the result arrays: within 1.5 times a bare loop of the six FMI calls
    (``benchmarks/bench_native.py``)."""
    steps, h, times, refs = run.steps, run.h, run.times, run.refs
    plant_rows, ctrl_rows, measured, ports = run.plant_rows, run.ctrl_rows, run.measured, run.ports
    drive, drive_scale, ctrl_fmu, plant_fmu = run.drive, run.drive_scale, run.ctrl, run.plant
    read_plant, write_ctrl, read_ctrl, write_plant = ports
    ctrl, plant = ctrl_fmu.instance, plant_fmu.instance
    get_p, set_p, step_p = loop_calls(plant_fmu)
    get_c, set_c, step_c = loop_calls(ctrl_fmu)
    pc, cc = plant.component, ctrl.component
    address = ctypes.addressof
    p_vr, p_n = address(read_plant.vrs), read_plant.n
    ci_vr, ci_n, ci_buf = address(write_ctrl.vrs), write_ctrl.n, write_ctrl.values
    ci_at = address(ci_buf)
    co_vr, co_n = address(read_ctrl.vrs), read_ctrl.n
    pi_vr, pi_n, pi_buf = address(write_plant.vrs), write_plant.n, write_plant.values
    p_base, p_stride = plant_rows.ctypes.data, plant_rows.strides[0]
    c_base, c_stride = ctrl_rows.ctypes.data, ctrl_rows.strides[0]
    n_fed = ci_n - 1  # the fed-back outputs come first among the plant's, in order
    flat_p = plant_rows.reshape(-1)
    flat_c = ctrl_rows.reshape(-1)
    width_p, width_c = plant_rows.shape[1], ctrl_rows.shape[1]
    drive = list(drive)
    # one drive signal: the plant reads it where the controller wrote it
    direct = 8 * drive[0] if len(drive) == 1 and pi_n == 1 and drive_scale == 1.0 else None
    t_list = times.tolist()
    r_list = refs.tolist()

    def refused(status: int, what: str, k: int) -> StepRefusedError:
        role, call = what.split(" ")
        fmu = plant_fmu if role == "plant" else ctrl_fmu
        return refused_error(status, role, function_name(fmu, call), k)

    for k in range(steps + 1):
        t = t_list[k]
        p_row = p_base + k * p_stride
        c_row = c_base + k * c_stride
        status = get_p(pc, p_vr, p_n, p_row)
        if status > 1:
            raise refused(status, "plant get", k)
        if measured is not None:
            for j, v in enumerate(measured.values(k)):
                ci_buf[j] = v
        else:
            at = k * width_p
            for j in range(n_fed):
                ci_buf[j] = flat_p[at + j]
        ci_buf[n_fed] = r_list[k]
        status = set_c(cc, ci_vr, ci_n, ci_at)
        if status > 1:
            raise refused(status, "controller set", k)
        status = step_c(cc, t, h, 1)
        if status > 1:
            raise refused(status, "controller doStep", k)
        status = get_c(cc, co_vr, co_n, c_row)
        if status > 1:
            raise refused(status, "controller get", k)
        if k < steps:
            if direct is not None:
                status = set_p(pc, pi_vr, 1, c_row + direct)
            else:
                at = k * width_c
                for j, i in enumerate(drive):
                    pi_buf[j] = drive_scale * flat_c[at + i]
                status = set_p(pc, pi_vr, pi_n, address(pi_buf))
            if status > 1:
                raise refused(status, "plant set", k)
            status = step_p(pc, t, h, 1)
            if status > 1:
                raise refused(status, "plant doStep", k)
    return steps


def _native_loop(run: _LoopRun) -> int:
    """:func:`_loop` in C (:class:`mtn_fmu.cosim.native_loop.NativeLoop`): the same calls, the
    same numbers, the same errors."""
    steps, h, times, refs = run.steps, run.h, run.times, run.refs
    plant_rows, ctrl_rows, measured, ports = run.plant_rows, run.ctrl_rows, run.measured, run.ports
    drive, drive_scale, ctrl_fmu, plant_fmu = run.drive, run.drive_scale, run.ctrl, run.plant
    loop = NativeLoop(
        ctrl_fmu.instance,
        plant_fmu.instance,
        (ctrl_fmu.version, plant_fmu.version),
        steps,
        h,
        times,
        refs,
        tuple((port.vrs, port.values) for port in ports),
        plant_rows,
        ctrl_rows,
        list(range(ports[1].n - 1)) if measured is None else list(measured.feed),
        list(drive),
        drive_scale,
        None if measured is None else measured.noise,
        0 if measured is None else measured.delay,
        0.0 if measured is None else measured.step,
        measured is not None,
    )
    stop = loop.run()
    if stop is None:
        return steps
    if stop.kind == STOP_QUANTIZE:
        round(stop.value)  # raises what the Python loop's sensor raises (non-finite)
        raise RunError(f"the native loop could not quantise {stop.value}")
    role, fmi2, fmi3 = CALLS[stop.call]
    fmu = plant_fmu if role == "plant" else ctrl_fmu
    status = TERMINATE if stop.kind == STOP_TERMINATE else stop.status
    name = fmi2 if fmu.version == 2 else fmi3
    if fmu.interface == "me" and name.endswith("DoStep"):  # CVODE in C: why it failed
        name = function_name(fmu, "doStep")
    raise refused_error(status, role, name, stop.point)


def _rows(
    columns: Sequence[str],
    times: NDArray[np.float64],
    refs: NDArray[np.float64],
    plant_rows: NDArray[np.float64],
    ctrl_rows: NDArray[np.float64],
    plant_out: Sequence[str],
    ctrl_out: Sequence[str],
) -> NDArray[np.float64]:
    rows = np.empty((len(times), len(columns)))
    rows[:, 0] = times
    rows[:, 1] = refs
    rows[:, 2 : 2 + len(plant_out)] = plant_rows
    for j, name in enumerate(ctrl_out):
        if name not in plant_out:
            rows[:, columns.index(name)] = ctrl_rows[:, j]
    return rows


def _structured(columns: Sequence[str], rows: NDArray[np.float64]) -> NDArray[np.void]:
    data = np.zeros(len(rows), dtype=[(c, "f8") for c in columns])
    for j, c in enumerate(columns):
        data[c] = rows[:, j]
    return data
