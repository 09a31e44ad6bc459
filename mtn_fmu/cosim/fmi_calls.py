"""The FMI calls of the Python loop, made without FMPy's status wrappers: the raw function
pointers with plain addresses for the arrays (the FMU reads and writes the loop's buffers in
place), FMI 2.0's arguments for either version, and what a refused call becomes.

Through model exchange, the step is :class:`~mtn_fmu.cosim.model_exchange.ModelExchangeSlave`'s
CVODE integration in Python.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

from fmpy.fmi1 import FMICallException

from mtn_fmu.cosim.loader import LoadedFmu
from mtn_fmu.errors import RunError

__all__ = [
    "DO_STEP",
    "DO_STEP3",
    "GET_SET",
    "GET_SET3",
    "TERMINATE",
    "StepRefusedError",
    "function_name",
    "get_set_calls",
    "loop_calls",
    "raw_call",
    "refused_error",
]


class StepRefusedError(RunError):
    """An FMU call of the loop returned a status worse than warning at point ``k``;
    ``call`` is FMPy's exception for it."""

    def __init__(self, call: Exception, role: str, k: int) -> None:
        super().__init__(f"{role} {call}".rstrip("."))
        self.call, self.k = call, k


#: Prototypes of the FMI 2.0 calls of the loop with plain addresses for the arrays, so that
#: the FMU reads and writes the result arrays in place (no copy per call).
GET_SET = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p
)
DO_STEP = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int
)
#: The FMI 3.0 ones (``nValues`` after the values; doStep's four results by address).
GET_SET3 = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_size_t,
    ctypes.c_void_p,
    ctypes.c_size_t,
)
DO_STEP3 = ctypes.CFUNCTYPE(
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_double,
    ctypes.c_double,
    ctypes.c_bool,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_void_p,
    ctypes.c_void_p,
)

#: A status the loop's doStep of an FMI 3.0 FMU reports when the FMU asked to terminate
#: the simulation (``terminateSimulation``); above every FMI status.
TERMINATE = 100


def raw_call(instance: Any, name: str, prototype: Any) -> Callable[..., int]:
    """The FMI function itself (no FMPy status wrapper; the loop checks the status it
    returns), called through ``prototype``."""
    return prototype(ctypes.cast(getattr(instance.dll, name), ctypes.c_void_p).value)


def loop_calls(fmu: LoadedFmu) -> tuple[Callable[..., int], Callable[..., int], Callable[..., int]]:
    """``(get, set, do_step)`` of the loop with FMI 2.0's arguments, for either version
    (through model exchange, ``do_step`` integrates with CVODE in Python)."""
    inst = fmu.instance
    if fmu.interface == "me":
        get, set_, _ = get_set_calls(fmu)

        def integrate(c: int, t: float, h: float, no_set_state: int) -> int:
            return inst.do_step_status(t, h)

        return get, set_, integrate
    return get_set_calls(fmu)


def get_set_calls(
    fmu: LoadedFmu,
) -> tuple[Callable[..., int], Callable[..., int], Callable[..., int]]:
    inst = fmu.instance
    if fmu.version == 2:
        return (
            raw_call(inst, "fmi2GetReal", GET_SET),
            raw_call(inst, "fmi2SetReal", GET_SET),
            raw_call(inst, "fmi2DoStep", DO_STEP) if fmu.interface == "cs" else None,
        )
    get3, set3 = (
        raw_call(inst, "fmi3GetFloat64", GET_SET3),
        raw_call(inst, "fmi3SetFloat64", GET_SET3),
    )
    step3 = None if fmu.interface == "me" else raw_call(inst, "fmi3DoStep", DO_STEP3)
    flags = (ctypes.c_bool * 3)()
    reached = ctypes.c_double()
    at = ctypes.addressof(flags)
    event, stop, early, last = at, at + 1, at + 2, ctypes.addressof(reached)

    def get(c: int, vr: int, n: int, values: int) -> int:
        return get3(c, vr, n, values, n)

    def set_(c: int, vr: int, n: int, values: int) -> int:
        return set3(c, vr, n, values, n)

    def do_step(c: int, t: float, h: float, no_set_state: int) -> int:
        flags[1] = False
        status = step3(c, t, h, True, event, stop, early, last)
        return TERMINATE if status <= 1 and flags[1] else status

    return get, set_, do_step


def function_name(fmu: LoadedFmu, call: str) -> str:
    """``fmi2GetReal`` or ``fmi3GetFloat64`` etc. for ``call`` in get, set, doStep."""
    if call == "doStep":
        if fmu.interface == "me":  # CVODE's integration of the ME plant: say why it failed
            failure = getattr(fmu.instance, "failure", None)
            return f"the model-exchange integration ({failure})" if failure else "the ME step"
        return f"fmi{fmu.version}DoStep"
    real = "Real" if fmu.version == 2 else "Float64"
    return f"fmi{fmu.version}{call.capitalize()}{real}"


def refused_error(status: int, role: str, function: str, k: int) -> StepRefusedError:
    if status == TERMINATE:
        call: Exception = RuntimeError(f"{function} asked to terminate the simulation")
    else:
        call = FMICallException(function, status)
    return StepRefusedError(call, role, k)
