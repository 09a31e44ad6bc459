"""The communication loop of :func:`mtn_fmu.cosim.cosimulate` in C (the native loop).

``controller_fmu/native/host/cosim_loop.c`` steps the Gauss-Seidel loop over the FMI
entry points of two FMU instances that FMPy loaded and instantiated (FMI 2.0 or 3.0
each), with the arrays of the Python loop: the plant's and the controller's recorded
outputs go straight into the NumPy arrays of the result. It makes the same calls with the
same arguments in the same order and the same arithmetic on the fed-back values (noise,
delay, quantisation, drive scale) as the Python loop, so the two give the same numbers
bit for bit on one machine (``tests/test_native_loop.py``).

The library is compiled on first use with the flags of the native FMUs
(:func:`controller_fmu.native.toolchain.compile_loop_library`) and cached, keyed by its source
and flags, in ``$MTN_FMU_CACHE`` (default ``$XDG_CACHE_HOME/mtn-fmu``, i.e.
``~/.cache/mtn-fmu``); ``mtn-fmu build`` compiles it too. Each process (a sweep's worker,
a Dask worker on another machine) loads it itself, compiling it when its cache has none.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import shutil
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller_fmu.native.toolchain import (
    LINUX64,
    LOOP_SOURCE,
    WIN64,
    ToolchainMissingError,
    compile_loop_library,
)
from mtn_fmu.errors import InputError, RunError

__all__ = [
    "CALLS",
    "LoopUnavailableError",
    "NativeLoop",
    "StopReason",
    "cache_dir",
    "library_path",
    "load_library",
    "unavailable_reason",
]

#: Environment variable: the folder of the compiled loop library.
CACHE_ENV = "MTN_FMU_CACHE"

#: Points per call of the library: Python sees a Ctrl-C between two calls.
CHUNK = 16384

#: ``mtn_loop_stop.call``: the calls of one point, ``(role, FMI 2.0 name, FMI 3.0 name)``.
CALLS: tuple[tuple[str, str, str], ...] = (
    ("plant", "fmi2GetReal", "fmi3GetFloat64"),
    ("controller", "fmi2SetReal", "fmi3SetFloat64"),
    ("controller", "fmi2DoStep", "fmi3DoStep"),
    ("controller", "fmi2GetReal", "fmi3GetFloat64"),
    ("plant", "fmi2SetReal", "fmi3SetFloat64"),
    ("plant", "fmi2DoStep", "fmi3DoStep"),
)

#: ``mtn_loop_run``'s return codes.
DONE, STOP_STATUS, STOP_TERMINATE, STOP_QUANTIZE = 0, 1, 2, 3


class LoopUnavailableError(RunError):
    """The native loop cannot run here (no C compiler for this platform, or a Python FMU)."""


class _Fmu(ctypes.Structure):
    _fields_ = [
        ("fmi_version", ctypes.c_int),
        ("instance", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
    ]


_P = ctypes.c_void_p
_N = ctypes.c_size_t


class _Loop(ctypes.Structure):
    _fields_ = [
        ("controller", _Fmu),
        ("plant", _Fmu),
        ("steps", _N),
        ("step_size", ctypes.c_double),
        ("times", _P),
        ("references", _P),
        ("plant_out_vr", _P),
        ("plant_out_n", _N),
        ("plant_rows", _P),
        ("ctrl_in_vr", _P),
        ("ctrl_in_n", _N),
        ("ctrl_in", _P),
        ("ctrl_out_vr", _P),
        ("ctrl_out_n", _N),
        ("ctrl_rows", _P),
        ("plant_in_vr", _P),
        ("plant_in_n", _N),
        ("plant_in", _P),
        ("feed", _P),
        ("drive", _P),
        ("drive_scale", ctypes.c_double),
        ("direct", ctypes.c_long),
        ("measured", ctypes.c_int),
        ("noise", _P),
        ("delay", _N),
        ("quantization", ctypes.c_double),
    ]


class _Stop(ctypes.Structure):
    _fields_ = [
        ("point", _N),
        ("call", ctypes.c_int),
        ("status", ctypes.c_int),
        ("value", ctypes.c_double),
    ]


@dataclass(frozen=True)
class StopReason:
    """Why the loop stopped early: at point ``point``, call ``call`` (an index of
    :data:`CALLS`) returned ``status`` (``kind`` :data:`STOP_STATUS`), asked to terminate
    (:data:`STOP_TERMINATE`), or the fed-back ``value`` divided by the quantisation step
    cannot be rounded (:data:`STOP_QUANTIZE`)."""

    kind: int
    point: int
    call: int
    status: int
    value: float


def cache_dir() -> Path:
    """The folder of the compiled library: ``$MTN_FMU_CACHE``, else
    ``$XDG_CACHE_HOME/mtn-fmu`` (``~/.cache/mtn-fmu``)."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mtn-fmu"


def _host_platform() -> Any:
    """The :class:`~controller_fmu.native.toolchain.Platform` of this process."""
    if sys.platform.startswith("linux"):
        return LINUX64
    if sys.platform == "win32":
        return WIN64
    raise ToolchainMissingError(f"the native loop is not built on {sys.platform}")


def library_path(build: bool = True) -> Path:
    """The compiled loop library in the cache, compiled first if it is missing.

    Parameters
    ----------
    build : bool
        Compile it when it is not in the cache (else raise).

    Returns
    -------
    Path

    Raises
    ------
    LoopUnavailableError
        No compiler for this platform, the compilation failed, or (``build=False``) the
        library is not cached.
    """
    try:
        target = _host_platform()
        key = hashlib.sha256(
            LOOP_SOURCE.read_bytes() + repr((target.cflags, target.libraries)).encode()
        ).hexdigest()[:16]
        path = cache_dir() / f"cosim_loop-{target.name}-{key}{target.suffix}"
        if path.is_file():
            return path
        if not build:
            raise LoopUnavailableError(f"the native loop is not compiled yet ({path})")
        compiler = target.find_compiler()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            folder = Path(tempfile.mkdtemp(prefix=".build-", dir=path.parent))
        except OSError:  # a read-only cache: this process's own copy
            folder = Path(tempfile.mkdtemp(prefix="mtn-fmu-loop-"))
            atexit.register(shutil.rmtree, folder, True)
            path = folder / path.name
        try:
            built = compile_loop_library(folder / path.name, target, compiler)
            if built != path:
                try:
                    os.replace(built, path)  # atomic: parallel workers may compile at once
                except OSError:
                    if not path.is_file():  # else another process's copy is in place
                        raise
        finally:
            if folder != path.parent:
                shutil.rmtree(folder, ignore_errors=True)
        return path
    except (ToolchainMissingError, RuntimeError, OSError) as exc:
        if isinstance(exc, LoopUnavailableError):
            raise
        raise LoopUnavailableError(f"the native loop is not available: {exc}") from exc


_LOCK = threading.Lock()
_LIBRARY: list[ctypes.CDLL] = []
_FAILURE: list[str] = []


def load_library() -> ctypes.CDLL:
    """The loop library of this process (compiled and loaded once).

    Raises
    ------
    LoopUnavailableError
        As :func:`library_path`, or the library does not load.
    """
    with _LOCK:
        if _LIBRARY:
            return _LIBRARY[0]
        if _FAILURE:
            raise LoopUnavailableError(_FAILURE[0])
        try:
            lib = ctypes.CDLL(str(library_path()))
        except LoopUnavailableError as exc:
            _FAILURE.append(str(exc))
            raise
        except OSError as exc:
            _FAILURE.append(f"the native loop does not load: {exc}")
            raise LoopUnavailableError(_FAILURE[0]) from exc
        lib.mtn_loop_run.restype = ctypes.c_int
        lib.mtn_loop_run.argtypes = [
            ctypes.POINTER(_Loop),
            ctypes.c_size_t,
            ctypes.c_size_t,
            ctypes.POINTER(_Stop),
        ]
        _LIBRARY.append(lib)
        return lib


def unavailable_reason() -> str | None:
    """``None`` when the native loop can run in this process, else why not."""
    try:
        load_library()
    except LoopUnavailableError as exc:
        return str(exc)
    return None


def _function(instance: Any, name: str) -> int:
    """The address of an FMI function of an FMPy instance's library."""
    return ctypes.cast(getattr(instance.dll, name), ctypes.c_void_p).value or 0


def _fmu(instance: Any, version: int) -> _Fmu:
    real = "Real" if version == 2 else "Float64"
    prefix = f"fmi{version}"
    return _Fmu(
        version,
        instance.component,
        _function(instance, f"{prefix}Get{real}"),
        _function(instance, f"{prefix}Set{real}"),
        _function(instance, f"{prefix}DoStep"),
    )


def _address(array: NDArray[Any] | ctypes.Array | None) -> int | None:
    if array is None:
        return None
    if isinstance(array, np.ndarray):
        return array.ctypes.data
    return ctypes.addressof(array)


class NativeLoop:
    """One loop's arguments for the library, made once; :meth:`run` steps it.

    Parameters
    ----------
    controller, plant : FMPy instances
        Instantiated and initialised (``FMU2Slave`` or ``FMU3Slave``).
    versions : (int, int)
        Their FMI versions.
    steps, step_size : int, float
        The points ``0 .. steps`` and ``h``.
    times, references : arrays
        One value per point.
    ports : four ``(value references, values)`` pairs
        Plant outputs, controller inputs (fed-back first, the reference last), controller
        outputs, plant inputs; the values of the two inputs are the buffers set.
    plant_rows, ctrl_rows : arrays
        ``(steps + 1, n)`` C-contiguous float64, written in place.
    feed, drive : sequences of int
        Columns of ``plant_rows`` fed to the controller, of ``ctrl_rows`` driven.
    drive_scale : float
    noise : array or None
        Added to the fed-back values, one per point.
    delay : int
    quantization : float
    measured : bool
        Whether the fed-back values go through noise, delay and quantisation.
    """

    def __init__(
        self,
        controller: Any,
        plant: Any,
        versions: tuple[int, int],
        steps: int,
        step_size: float,
        times: NDArray[np.float64],
        references: NDArray[np.float64],
        ports: tuple[tuple[ctypes.Array, ctypes.Array], ...],
        plant_rows: NDArray[np.float64],
        ctrl_rows: NDArray[np.float64],
        feed: list[int],
        drive: list[int],
        drive_scale: float,
        noise: NDArray[np.float64] | None,
        delay: int,
        quantization: float,
        measured: bool,
    ) -> None:
        self.lib = load_library()
        (p_vr, _), (ci_vr, ci_buf), (co_vr, _), (pi_vr, pi_buf) = ports
        for rows in (plant_rows, ctrl_rows):
            if not (rows.flags.c_contiguous and rows.dtype == np.float64):
                raise InputError("the result arrays must be C-contiguous float64")
        # everything the library reads stays referenced here for the loop's lifetime
        self._keep = [
            np.ascontiguousarray(times, dtype=np.float64),
            np.ascontiguousarray(references, dtype=np.float64),
            np.asarray(feed, dtype=np.uintp),
            np.asarray(drive, dtype=np.uintp),
            None if noise is None else np.ascontiguousarray(noise, dtype=np.float64),
            ports,
            plant_rows,
            ctrl_rows,
        ]
        t, r, feed_a, drive_a, noise_a = self._keep[:5]
        self.model_exchange = _model_exchange_plant(plant)
        plant_args = (
            _fmu(plant, versions[1])
            if self.model_exchange is None  # an ME plant: CVODE in C, an FMI 2.0 CS plant here
            else _Fmu(2, self.model_exchange.handle, *self.model_exchange.functions())
        )
        direct = drive[0] if len(drive) == 1 and len(pi_buf) == 1 and drive_scale == 1.0 else -1
        self.args = _Loop(
            _fmu(controller, versions[0]),
            plant_args,
            steps,
            step_size,
            _address(t),
            _address(r),
            _address(p_vr),
            len(p_vr),
            _address(plant_rows),
            _address(ci_vr),
            len(ci_vr),
            _address(ci_buf),
            _address(co_vr),
            len(co_vr),
            _address(ctrl_rows),
            _address(pi_vr),
            len(pi_vr),
            _address(pi_buf),
            _address(feed_a),
            _address(drive_a),
            drive_scale,
            direct,
            1 if measured else 0,
            _address(noise_a),
            delay,
            quantization,
        )
        self.steps = steps

    def run(self) -> StopReason | None:
        """Step every point (in chunks of :data:`CHUNK`); ``None`` when all ran, else why
        it stopped."""
        stop = _Stop()
        run = self.lib.mtn_loop_run
        args = ctypes.byref(self.args)
        for first in range(0, self.steps + 1, CHUNK):
            last = min(first + CHUNK, self.steps + 1)
            kind = run(args, first, last, ctypes.byref(stop))
            if kind != DONE:
                return StopReason(kind, stop.point, stop.call, stop.status, stop.value)
        return None


def _model_exchange_plant(plant: Any) -> Any:
    """The C plant (:class:`mtn_fmu.cosim.native_me.NativeModelExchangePlant`) of a Model
    Exchange plant (a ``ModelExchangeSlave``), else ``None``."""
    if not getattr(plant, "model_exchange", False):
        return None
    from mtn_fmu.cosim.native_me import NativeModelExchangePlant

    return NativeModelExchangePlant(plant)
