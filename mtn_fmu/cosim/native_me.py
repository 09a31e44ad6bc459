"""Model Exchange plants in the native loop: CVODE in C (``controller_fmu/native/host/me_plant.c``).

The C file steps a Model Exchange FMU as :class:`mtn_fmu.cosim.model_exchange.ModelExchangeStepper`
does in Python, call for call (BDF with a dense linear solver, the input held over each step,
the solver re-initialised at every communication point, external, state and time events,
``completedIntegratorStep``, the event iteration; FMI 2.0 and 3.0), against SUNDIALS' CVODE
of the system (Debian: ``apt-get install libsundials-dev``, SUNDIALS 6 or 7). Its
``mtn_me_get_real``, ``mtn_me_set_real`` and ``mtn_me_do_step`` have the types of
``fmi2GetReal``, ``fmi2SetReal`` and ``fmi2DoStep``, so
:class:`~mtn_fmu.cosim.native_loop.NativeLoop` steps an ME plant as an FMI 2.0 co-simulation
FMU whose component is the C plant.

The library is compiled on first use, beside the loop library in
:func:`mtn_fmu.cosim.native_loop.cache_dir`, keyed by its source, flags and the SUNDIALS it
found. Where CVODE's headers or libraries are missing, :func:`unavailable_reason` says so and
``cosimulate(loop="auto")`` runs the ME plant in the Python loop.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import sys
import sysconfig
import tempfile
import threading
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from controller_fmu.native.toolchain import (
    LINUX64,
    ToolchainMissingError,
    compile_library,
    fmi_headers,
)
from mtn_fmu.cosim.model_exchange import ModelExchangeError
from mtn_fmu.cosim.native_loop import LoopUnavailableError, cache_dir

__all__ = [
    "ME_SOURCE",
    "SUNDIALS_LIBRARIES",
    "NativeModelExchangePlant",
    "load_library",
    "unavailable_reason",
]

#: The C source and its header.
ME_SOURCE = (
    Path(__file__).resolve().parents[2] / "controller_fmu" / "native" / "host" / "me_plant.c"
)
_HEADER = ME_SOURCE.with_suffix(".h")

#: The SUNDIALS libraries it links.
SUNDIALS_LIBRARIES = (
    "sundials_cvode",
    "sundials_nvecserial",
    "sundials_sunmatrixdense",
    "sundials_sunlinsoldense",
)

#: Environment variable: a SUNDIALS installation prefix (``include/``, ``lib/``) to use first.
SUNDIALS_ENV = "MTN_FMU_SUNDIALS"


def _prefixes() -> list[Path]:
    explicit = os.environ.get(SUNDIALS_ENV)
    found = [Path(explicit)] if explicit else []
    return [*found, Path(sys.prefix), Path("/usr/local"), Path("/usr")]


def _find_sundials() -> tuple[Path, Path]:
    """``(include folder, library folder)`` of the SUNDIALS with CVODE found first.

    Raises
    ------
    LoopUnavailableError
        No ``cvode/cvode.h`` with its libraries in any prefix.
    """
    looked = []
    for prefix in _prefixes():
        include = prefix / "include"
        looked.append(str(include))
        if not (include / "cvode" / "cvode.h").is_file():
            continue
        multiarch = sysconfig.get_config_var("MULTIARCH") or "x86_64-linux-gnu"
        for lib in (prefix / "lib" / multiarch, prefix / "lib64", prefix / "lib"):
            if all((lib / f"lib{name}.so").exists() for name in SUNDIALS_LIBRARIES):
                return include, lib
    raise LoopUnavailableError(
        "Model Exchange plants in the native loop need SUNDIALS' CVODE (cvode/cvode.h and "
        f"lib{SUNDIALS_LIBRARIES[0]}.so, looked in {', '.join(looked)}; Debian: apt-get "
        f"install libsundials-dev, or set {SUNDIALS_ENV} to its prefix)"
    )


def library_path() -> Path:
    """The compiled ME library in the cache, compiled first if it is missing.

    Raises
    ------
    LoopUnavailableError
        Not Linux, no CVODE, no compiler, or the compilation failed.
    """
    if not sys.platform.startswith("linux"):
        raise LoopUnavailableError(
            f"Model Exchange plants in the native loop are built on Linux only, not {sys.platform}"
        )
    include, lib = _find_sundials()
    flags = (
        f"-L{lib}",
        f"-Wl,-rpath,{lib}",
        "-Wl,--no-as-needed",
        *(f"-l{name}" for name in SUNDIALS_LIBRARIES),
    )
    config = include / "sundials" / "sundials_config.h"  # the version of SUNDIALS found
    key = hashlib.sha256(
        ME_SOURCE.read_bytes()
        + _HEADER.read_bytes()
        + repr((LINUX64.cflags, LINUX64.libraries, flags, str(include))).encode()
        + (config.read_bytes() if config.is_file() else b"")
    ).hexdigest()[:16]
    path = cache_dir() / f"me_plant-{LINUX64.name}-{key}{LINUX64.suffix}"
    if path.is_file():
        return path
    try:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            folder = Path(tempfile.mkdtemp(prefix=".build-", dir=path.parent))
        except OSError:  # a read-only cache: this process's own copy
            folder = Path(tempfile.mkdtemp(prefix="mtn-fmu-me-"))
            path = folder / path.name
        try:
            built = compile_library(
                [ME_SOURCE],
                [fmi_headers(), ME_SOURCE.parent, include],
                folder / path.name,
                None,
                flags,
                LINUX64,
            )
            if built != path:
                try:
                    os.replace(built, path)  # atomic: parallel workers may compile at once
                except OSError:
                    if not path.is_file():
                        raise
        finally:
            if folder != path.parent:
                shutil.rmtree(folder, ignore_errors=True)
    except (ToolchainMissingError, RuntimeError, OSError) as exc:
        raise LoopUnavailableError(
            f"Model Exchange plants in the native loop are not available: {exc}"
        ) from exc
    return path


class _Spec(ctypes.Structure):
    _fields_ = [
        ("fmi_version", ctypes.c_int),
        ("instance", ctypes.c_void_p),
        *[
            (name, ctypes.c_void_p)
            for name in (
                "get_real",
                "set_real",
                "get_states",
                "set_states",
                "get_derivatives",
                "get_indicators",
                "get_nominals",
                "set_time",
                "enter_event_mode",
                "update_discrete_states",
                "enter_continuous_time_mode",
                "completed_integrator_step",
            )
        ],
        ("nx", ctypes.c_size_t),
        ("nz", ctypes.c_size_t),
        ("needs_completed", ctypes.c_int),
        ("time", ctypes.c_double),
        ("has_next_event", ctypes.c_int),
        ("next_event", ctypes.c_double),
        ("z_before", ctypes.c_void_p),
        ("relative_tolerance", ctypes.c_double),
        ("max_step", ctypes.c_double),
        ("max_steps", ctypes.c_long),
    ]


#: The FMI functions of the spec, ``(FMI 2.0 name, FMI 3.0 name)``, in its order.
_FUNCTIONS = (
    ("fmi2GetReal", "fmi3GetFloat64"),
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2GetContinuousStates", "fmi3GetContinuousStates"),
    ("fmi2SetContinuousStates", "fmi3SetContinuousStates"),
    ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"),
    ("fmi2GetEventIndicators", "fmi3GetEventIndicators"),
    ("fmi2GetNominalsOfContinuousStates", "fmi3GetNominalsOfContinuousStates"),
    ("fmi2SetTime", "fmi3SetTime"),
    ("fmi2EnterEventMode", "fmi3EnterEventMode"),
    ("fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"),
    ("fmi2EnterContinuousTimeMode", "fmi3EnterContinuousTimeMode"),
    ("fmi2CompletedIntegratorStep", "fmi3CompletedIntegratorStep"),
)

_INT = ctypes.c_int
_LONG_P = ctypes.POINTER(ctypes.c_long)
_LOCK = threading.Lock()
_LIBRARY: list[ctypes.CDLL] = []
_FAILURE: list[str] = []


def load_library() -> ctypes.CDLL:
    """The ME library of this process (compiled and loaded once).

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
            _FAILURE.append(f"the native Model Exchange library does not load: {exc}")
            raise LoopUnavailableError(_FAILURE[0]) from exc
        lib.mtn_me_create.restype = ctypes.c_void_p
        lib.mtn_me_create.argtypes = [ctypes.POINTER(_Spec), ctypes.c_char_p, ctypes.c_size_t]
        lib.mtn_me_message.restype = ctypes.c_char_p
        lib.mtn_me_message.argtypes = [ctypes.c_void_p]
        lib.mtn_me_time.restype = ctypes.c_double
        lib.mtn_me_time.argtypes = [ctypes.c_void_p]
        lib.mtn_me_events.restype = ctypes.c_size_t
        lib.mtn_me_events.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
        lib.mtn_me_next_event.restype = ctypes.c_int
        lib.mtn_me_next_event.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)]
        lib.mtn_me_do_step.restype = ctypes.c_int
        lib.mtn_me_do_step.argtypes = [
            ctypes.c_void_p,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_int,
        ]
        lib.mtn_me_counts.restype = None
        lib.mtn_me_counts.argtypes = [ctypes.c_void_p, _LONG_P, _LONG_P]
        lib.mtn_me_free.restype = None
        lib.mtn_me_free.argtypes = [ctypes.c_void_p]
        _LIBRARY.append(lib)
        return lib


def unavailable_reason() -> str | None:
    """``None`` when the native loop can step Model Exchange plants here, else why not."""
    try:
        load_library()
    except LoopUnavailableError as exc:
        return str(exc)
    return None


def _address(function: Any) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value or 0


class NativeModelExchangePlant:
    """The C plant of one :class:`~mtn_fmu.cosim.model_exchange.ModelExchangeSlave`, started
    where its Python stepper is (after ``exitInitializationMode``: time, pending time event,
    event indicators).

    Parameters
    ----------
    slave : ModelExchangeSlave
        Initialised, in continuous-time mode.

    Attributes
    ----------
    handle : int
        The ``mtn_me_plant *`` (the component of :meth:`functions`).
    """

    def __init__(self, slave: Any) -> None:
        self.lib = load_library()
        self.slave = slave
        stepper = slave.stepper
        fmu = stepper.fmu
        v3 = stepper.fmi3
        functions = []
        for fmi2, fmi3 in _FUNCTIONS:
            name = fmi3 if v3 else fmi2
            try:
                functions.append(_address(getattr(fmu.dll, name)))
            except AttributeError as exc:
                raise ModelExchangeError(f"the plant FMU does not export {name}") from exc
        s = stepper.settings
        self._z = np.ascontiguousarray(stepper._z_before, dtype=np.float64)
        nxt = stepper._next_event
        spec = _Spec(
            3 if v3 else 2,
            fmu.component,
            *functions,
            stepper.nx,
            stepper.nz,
            1 if stepper._needs_completed else 0,
            stepper.time,
            0 if nxt is None else 1,
            0.0 if nxt is None else float(nxt),
            self._z.ctypes.data if stepper.nz else None,
            s.relative_tolerance,
            s.max_step,
            int(s.max_steps_per_interval),
        )
        message = ctypes.create_string_buffer(512)
        handle = self.lib.mtn_me_create(ctypes.byref(spec), message, len(message))
        if not handle:
            raise ModelExchangeError(
                f"the native ME plant could not start: {message.value.decode(errors='replace')}"
            )
        self.handle: int = handle
        self._events_before = stepper.events
        self._times_before = list(stepper.event_times)
        self._finalizer = weakref.finalize(self, self.lib.mtn_me_free, handle)
        slave.failure = _Failure(self)  # what the runner reports when a step fails

    def functions(self) -> tuple[int, int, int]:
        """The addresses of ``mtn_me_get_real``, ``mtn_me_set_real``, ``mtn_me_do_step``."""
        return (
            _address(self.lib.mtn_me_get_real),
            _address(self.lib.mtn_me_set_real),
            _address(self.lib.mtn_me_do_step),
        )

    def message(self) -> str:
        """What the last step that failed said (empty after a step that did not)."""
        return (self.lib.mtn_me_message(self.handle) or b"").decode(errors="replace")

    def event_times(self) -> list[float]:
        """The times of the event iterations in C so far."""
        n = self.lib.mtn_me_events(self.handle, None, 0)
        times = np.empty(n)
        self.lib.mtn_me_events(self.handle, times.ctypes.data, n)
        return times.tolist()

    def counts(self) -> tuple[int, int]:
        """CVODE's steps and right-hand-side evaluations so far."""
        steps, rhs = ctypes.c_long(), ctypes.c_long()
        self.lib.mtn_me_counts(self.handle, ctypes.byref(steps), ctypes.byref(rhs))
        return steps.value, rhs.value

    def sync(self) -> None:
        """Tell the Python stepper what the C plant did so far (time, events and their
        times, the pending time event)."""
        stepper = self.slave.stepper
        stepper.time = float(self.lib.mtn_me_time(self.handle))
        times = self.event_times()
        stepper.event_times[:] = self._times_before + times
        stepper.events = self._events_before + len(times)
        nxt = ctypes.c_double()
        stepper._next_event = nxt.value if self.lib.mtn_me_next_event(self.handle, nxt) else None

    def close(self) -> None:
        """Free the C plant (not the FMU)."""
        self._finalizer()


class _Failure:
    """A slave's ``failure`` while its C plant steps it: false until a step fails, then what
    that step said (read when the runner reports the refused step)."""

    def __init__(self, plant: NativeModelExchangePlant) -> None:
        self._plant = plant

    def __bool__(self) -> bool:
        return bool(self._plant.message())

    def __str__(self) -> str:
        return self._plant.message()
