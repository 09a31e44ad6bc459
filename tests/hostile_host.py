"""A host that feeds an FMU hostile input, run as a subprocess by ``test_native_robustness.py``.

A crash of the FMU would end this process, not pytest: the test reads the exit code and
the JSON report this script prints as its last line of standard output.

Usage::

    python hostile_host.py corrupt-states FMU...   # 300 corrupted serialised states
    python hostile_host.py crafted-states FMU...   # states with a valid CRC-32, one field bad
    python hostile_host.py bad-calls FMU...        # hostile arguments to the FMI functions
    python hostile_host.py bad-calls-quick FMU...  # the same, less the longest step
    python hostile_host.py python-fmu FMU...       # states and calls through PythonFMU
    python hostile_host.py foreign-states FMU...   # each FMU's states handed to the others

Each FMU is an FMI 2.0 or 3.0 co-simulation FMU of the project (native or, for
``python-fmu``, made by ``mtn-fmu build``); the report is ``{path: result}``. Every
scenario checks, after each bad call, that the instance still answers (a normal step and
a read succeed).
"""

from __future__ import annotations

import ctypes
import json
import random
import re
import struct
import sys
import tempfile
import zlib
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

H = 1e-4
HEADER = 80  # serialised native state: header bytes (see controller_fmu/native/src/fmu.c)
CORRUPTIONS = ("truncated", "flipped", "random", "extended")
PER_KIND = 75  # 4 x 75 = 300 corrupted states

Record = tuple[int, str, str]


class Host:
    """One instance of an FMU through FMPy, with everything it logged."""

    def __init__(self, path: str, unzipdir: str, name: str = "hostile") -> None:
        self.md = read_model_description(path)
        self.version = int(self.md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.records: list[Record] = []
        self.undecodable = 0  # messages that are not UTF-8
        self.identifier = self.md.coSimulation.modelIdentifier
        kwargs = dict(
            guid=self.md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=self.identifier,
            instanceName=name,
        )
        if self.version == 2:
            self.slave: Any = FMU2Slave(**kwargs)
            self.callbacks = fmi2CallbackFunctions()
            self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
            self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.slave.instantiate(callbacks=self.callbacks, loggingOn=True)
            self.slave.setDebugLogging(True, [])
        else:
            self.slave = FMU3Slave(**kwargs)
            self.slave.instantiate(loggingOn=True, logMessage=self._log3)
        self.dll = self.slave.dll
        self.c = self.slave.component

    def _record(self, status: int, category: bytes | None, message: bytes | None) -> None:
        try:
            text = (message or b"").decode()
        except UnicodeDecodeError:
            self.undecodable += 1
            text = (message or b"").decode(errors="replace")
        self.records.append((int(status), (category or b"").decode(errors="replace"), text))

    def _log2(self, env, instance, status, category, message) -> None:
        try:  # the instance name as the FMU kept it (cut to 255 bytes, at a whole character)
            (instance or b"").decode()
        except UnicodeDecodeError:
            self.undecodable += 1
        self._record(status, category, message)

    def _log3(self, env, status, category, message) -> None:
        self._record(status, category, message)

    def call(self, function: str, *args: Any, **kwargs: Any) -> int:
        """An FMPy slave method's FMI status (0 unless FMPy raised)."""
        try:
            getattr(self.slave, function)(*args, **kwargs)
        except FMICallException as exc:
            return int(exc.status)
        return 0

    def last(self) -> str:
        return self.records[-1][2] if self.records else ""

    def initialize(self) -> int:
        if self.version == 2:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        else:
            self.slave.enterInitializationMode(startTime=0.0)
        return self.call("exitInitializationMode")

    def set_real(self, name: str, value: float) -> int:
        setter = "setReal" if self.version == 2 else "setFloat64"
        return self.call(setter, [self.vr[name]], [value])

    def get_real(self, name: str) -> float:
        getter = self.slave.getReal if self.version == 2 else self.slave.getFloat64
        return getter([self.vr[name]])[0]

    def step(self, t: float, h: float = H) -> int:
        return self.call("doStep", currentCommunicationPoint=t, communicationStepSize=h)

    def output(self) -> str:
        return "u" if self.identifier == "MTNController" else "y"

    def feed(self, k: int) -> None:
        """The inputs of step k of a short, non-trivial run."""
        if self.identifier == "MTNController":
            self.set_real("y", 1e-4 * k)
            self.set_real("y_ref", 1.0)
        else:
            self.set_real("u", 1e-5)

    def answers(self, k: int) -> bool:
        """The instance still steps and reads (the check after every bad call)."""
        self.feed(k)
        ok = self.step(k * H) == 0
        value = self.get_real(self.output())
        return ok and value == value

    # FMU states (either version)

    def get_state(self) -> Any:
        return self.slave.getFMUstate() if self.version == 2 else self.slave.getFMUState()

    def set_state(self, state: Any) -> int:
        return self.call("setFMUstate" if self.version == 2 else "setFMUState", state)

    def free_state(self, state: Any) -> None:
        self.call("freeFMUstate" if self.version == 2 else "freeFMUState", state)

    def serialize(self, state: Any) -> bytes:
        slave = self.slave
        serialize = slave.serializeFMUstate if self.version == 2 else slave.serializeFMUState
        return bytes(serialize(state))

    def deserialize(self, blob: bytes) -> tuple[int, Any]:
        deserialize = (
            self.slave.deSerializeFMUstate if self.version == 2 else self.slave.deserializeFMUState
        )
        try:
            return 0, deserialize(blob)
        except FMICallException as exc:
            return int(exc.status), None


def corrupted(blob: bytes, kind: str, rng: random.Random) -> bytes:
    """One corrupted copy of ``blob``."""
    if kind == "truncated":
        return blob[: rng.randrange(len(blob))]
    if kind == "flipped":  # a few bytes of a valid-length state, as in issue 14
        data = bytearray(blob)
        for _ in range(rng.randint(1, 8)):
            data[rng.randrange(len(data))] ^= rng.randint(1, 255)
        return bytes(data)
    if kind == "random":
        size = len(blob) if rng.random() < 0.5 else rng.randrange(2 * len(blob))
        return rng.randbytes(size)
    return blob + rng.randbytes(rng.randint(1, 64))


def _running(host: Host, steps: int = 50) -> None:
    assert host.initialize() == 0, host.records
    for k in range(steps):
        host.feed(k)
        assert host.step(k * H) == 0, host.last()


def _saved_run(host: Host) -> tuple[Any, bytes, list[float]]:
    """Initialise and run ``host``; its state there, serialised, and the outputs of the five
    steps that follow it (the instance is back at the state afterwards)."""
    _running(host)
    good = host.get_state()
    blob = host.serialize(good)
    expected = _continuation(host, 50)
    host.set_state(good)
    return good, blob, expected


def _continuation(host: Host, k0: int, steps: int = 5) -> list[float]:
    out = []
    for k in range(k0, k0 + steps):
        host.feed(k)
        host.step(k * H)
        out.append(host.get_real(host.output()))
    return out


# -- scenarios ------------------------------------------------------------------------------------


def corrupt_states(path: str, unzipdir: str) -> dict[str, Any]:
    """300 corrupted serialised states: each refused (error status, a logged error), the
    instance answering after each; the good state still restores bit for bit."""
    host = Host(path, unzipdir)
    good, blob, expected = _saved_run(host)
    rng = random.Random(14)
    outcome: Counter[str] = Counter()
    messages: Counter[str] = Counter()
    for i in range(PER_KIND * len(CORRUPTIONS)):
        kind = CORRUPTIONS[i % len(CORRUPTIONS)]
        bad = corrupted(blob, kind, rng)
        before = len(host.records)
        status, state = host.deserialize(bad)
        logged = host.records[before:]
        if status == 3 and state is None and any(r[0] == 3 for r in logged):
            outcome[f"{kind} refused"] += 1
            messages[re.sub(r"\(\d+ bytes", "(N bytes", logged[-1][2])] += 1  # sizes vary
        else:
            outcome[f"{kind} NOT refused (status {status})"] += 1
        if not host.answers(50 + i):
            outcome["instance not answering"] += 1
        print(f"case {i} {kind}: status {status}", file=sys.stderr, flush=True)
    # the instance is where it was: the good state, set again, continues bit for bit
    host.set_state(good)
    status, copy = host.deserialize(blob)
    host.set_state(copy)
    again = _continuation(host, 50)
    host.free_state(good)
    host.free_state(copy)
    return {
        "outcome": dict(outcome),
        "messages": dict(messages),
        "good_state_continues": again == expected and status == 0,
        "size": len(blob),
        "undecodable": host.undecodable,
    }


def _fields(host: Host, blob: bytes) -> dict[str, int]:
    """Offsets of the fields of a native serialised state (format 2, see fmu.c): the flags,
    each variable's value (strings: their length byte), and the portable state."""
    at = HEADER + 4 + 16
    (failure,) = struct.unpack_from("<H", blob, at)
    at += 2 + failure
    offsets = {"mode": HEADER, "retune": HEADER + 1, "invalid": HEADER + 2, "flags": HEADER + 3}
    offsets["start_time"], offsets["failure"] = HEADER + 4, HEADER + 20
    kinds = {"Real": 8, "Float64": 8, "Integer": 4, "Int32": 4, "Enumeration": 4, "Boolean": 1}
    for v in sorted(host.md.modelVariables, key=lambda v: v.valueReference):
        offsets[v.name] = at
        at += kinds[v.type] if v.type in kinds else 2 + blob[at]
    instance, _ = struct.unpack_from("<QQ", blob, 64)
    offsets["portable"] = HEADER + instance
    return offsets


def _with_crc(data: bytearray) -> bytes:
    struct.pack_into("<I", data, 12, zlib.crc32(bytes(data[16:])))
    return bytes(data)


def crafted_states(path: str, unzipdir: str) -> dict[str, Any]:
    """States whose CRC-32 is right but one field is not: the checks of the body."""
    host = Host(path, unzipdir)
    _running(host)
    good = host.get_state()
    blob = host.serialize(good)
    f = _fields(host, blob)
    portable = f["portable"]
    controller = host.identifier == "MTNController"
    cases: dict[str, Callable[[bytearray], None]] = {
        "mode": lambda d: d.__setitem__(f["mode"], 7),
        "retune flag": lambda d: d.__setitem__(f["retune"], 2),
        "invalid flag": lambda d: d.__setitem__(f["invalid"], 1),
        "model flags": lambda d: d.__setitem__(f["flags"], 9),
        "start time": lambda d: struct.pack_into("<d", d, f["start_time"], float("nan")),
        "failure length": lambda d: struct.pack_into("<H", d, f["failure"], 5000),
        "format": lambda d: struct.pack_into("<I", d, 8, 3),
        "token": lambda d: d.__setitem__(20, d[20] ^ 1),
        "sizes": lambda d: struct.pack_into("<Q", d, 64, struct.unpack_from("<Q", d, 64)[0] + 1),
        "not initial": lambda d: d.__setitem__(f["mode"], 1),
    }
    if controller:
        cases |= {
            "boolean": lambda d: d.__setitem__(f["saturated"], 5),
            "enumeration": lambda d: struct.pack_into("<i", d, f["estimator.law"], 7),
            "parameter": lambda d: struct.pack_into("<d", d, f["filter.theta"], -1.0),
            "structure": lambda d: d.__setitem__(portable + 6, 4),
            "counter": lambda d: struct.pack_into("<d", d, portable + 18, -1.0),
            "counter fraction": lambda d: struct.pack_into("<d", d, portable + 18, 0.5),
            "initialised": lambda d: struct.pack_into("<d", d, portable + 26, 2.0),
            "non-finite": lambda d: struct.pack_into("<d", d, len(d) - 8, float("inf")),
        }
    else:
        cases |= {"plant x": lambda d: struct.pack_into("<d", d, portable + 8, float("nan"))}
    results: dict[str, Any] = {}
    for name, corrupt in cases.items():
        data = bytearray(blob)
        corrupt(data)
        status, state = host.deserialize(_with_crc(data))
        results[name] = [status, host.last(), host.answers(60)]
        if state is not None:
            host.free_state(state)
    # a value count that does not fit: the portable state one value short, sizes and CRC fixed
    data = bytearray(blob[:-8])
    struct.pack_into("<Q", data, 72, len(data) - portable)
    status, state = host.deserialize(_with_crc(data))
    results["short state"] = [status, host.last(), host.answers(61)]
    # bytes after the values: the instance part one byte longer
    data = bytearray(blob[:portable] + b"\x00" + blob[portable:])
    struct.pack_into("<Q", data, 64, portable + 1 - HEADER)
    status, state = host.deserialize(_with_crc(data))
    results["trailing byte"] = [status, host.last(), host.answers(62)]
    # and the unmodified state with its CRC recomputed is fine
    status, state = host.deserialize(_with_crc(bytearray(blob)))
    results["intact"] = [status, host.last(), host.answers(63)]
    if state is not None:
        host.free_state(state)
    host.free_state(good)
    return results


def _ptr(values: Any) -> Any:
    return values if values is None else ctypes.cast(values, ctypes.c_void_p)


def bad_calls(path: str, unzipdir: str, longest_step: bool = True) -> dict[str, Any]:
    """Hostile arguments, through the raw C functions (ctypes): each gives its status, the
    last logged message, and whether the instance still answers. ``longest_step``: also a
    step of the most samples the controller takes."""
    host = Host(path, unzipdir)
    v = host.version
    dll, c = host.dll, ctypes.c_void_p(host.c)

    def fn(name: str) -> Any:
        return getattr(dll, f"fmi{v}{name}")

    results: dict[str, Any] = {}
    k = [0]

    def record(name: str, status: int, check: bool = True) -> None:
        k[0] += 1
        results[name] = [int(status), host.last(), host.answers(k[0]) if check else None]

    vp, size_t, dbl = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_double
    uint = ctypes.c_uint
    get_real, set_real = (
        fn("GetReal" if v == 2 else "GetFloat64"),
        fn("SetReal" if v == 2 else "SetFloat64"),
    )
    extra = [size_t] if v == 3 else []
    get_real.argtypes = [vp, vp, size_t, vp, *extra]
    set_real.argtypes = [vp, vp, size_t, vp, *extra]
    one = (uint * 1)(host.vr[host.output()])
    values = (dbl * 4)()
    n3 = [1] if v == 3 else []

    # before initialisation: a step is refused
    fn("DoStep").restype = ctypes.c_int
    record("step before initialisation", host.step(0.0), check=False)
    assert host.initialize() == 0
    record("get NULL arrays", get_real(c, None, 2, None, *([2] if v == 3 else [])))
    record("get NULL values", get_real(c, _ptr(one), 1, None, *n3))
    far = (uint * 1)(9999)
    record("get unknown reference", get_real(c, _ptr(far), 1, _ptr(values), *n3))
    record("set an output", set_real(c, _ptr(one), 1, _ptr(values), *n3))
    if v == 3:
        record("nValues is not nvr", get_real(c, _ptr(one), 1, _ptr(values), 3))
        for name, ctype in (("GetInt32", ctypes.c_int32), ("SetBoolean", ctypes.c_bool)):
            f = fn(name)
            f.argtypes = [vp, vp, size_t, vp, size_t]
            record(f"{name} NULL values", f(c, _ptr(one), 1, None, 1))
            record(f"{name} NULL references", f(c, None, 1, _ptr((ctype * 1)()), 1))
        f = fn("GetFloat32")
        f.argtypes = [vp, vp, size_t, vp, size_t]
        record("a type without variables", f(c, _ptr(one), 1, _ptr(values), 1))
    # a tunable enumeration (the former String choice estimator.law): integers that are not
    # its items, and a string, refused by the set call itself; the old value stays
    if host.identifier == "MTNController":
        set_int = fn("SetInteger" if v == 2 else "SetInt64")
        set_int.argtypes = [vp, vp, size_t, vp, *extra]
        ctype = ctypes.c_int32 if v == 2 else ctypes.c_int64
        set_string = fn("SetString")
        set_string.argtypes = [vp, vp, size_t, vp, *extra]
        ref = (uint * 1)(host.vr["estimator.law"])
        wrong = [("enumeration 0", 0), ("enumeration 3", 3), ("enumeration INT_MIN", -(2**31))]
        if v == 3:  # beyond int: no item either
            wrong.append(("enumeration 2**40", 2**40))
        for name, value in wrong:
            record(name, set_int(c, _ptr(ref), 1, _ptr((ctype * 1)(value)), *n3))
        text = (ctypes.c_char_p * 1)(b"gradient")
        record("enumeration as a string", set_string(c, _ptr(ref), 1, _ptr(text), *n3))
    # steps of any size
    for name, h in (
        ("step nan", float("nan")),
        ("step inf", float("inf")),
        ("step negative", -H),
        ("step zero", 0.0),
        ("step 1e300", 1e300),
        ("step 1.5 samples", 1.5 * H),
        ("step past the end of time", 1.7e308),
    ):
        record(name, host.step(0.0 if name != "step past the end of time" else 1.7e308, h))
    # FMU states: NULL, foreign, too small a buffer
    set_state = fn("SetFMUstate" if v == 2 else "SetFMUState")
    set_state.argtypes = [vp, vp]
    record("set a NULL state", set_state(c, None))
    junk = ctypes.create_string_buffer(b"\x00" * 64)
    record("set a foreign pointer", set_state(c, ctypes.cast(junk, vp)))
    free_state = fn("FreeFMUstate" if v == 2 else "FreeFMUState")
    free_state.argtypes = [vp, vp]
    holder = ctypes.c_void_p(ctypes.addressof(junk))
    record("free a foreign state", free_state(c, ctypes.byref(holder)))
    state = host.get_state()
    serialize = fn("SerializeFMUstate" if v == 2 else "SerializeFMUState")
    serialize.argtypes = [vp, vp, vp, size_t]
    small = ctypes.create_string_buffer(16)
    record("serialize into a small buffer", serialize(c, state, ctypes.cast(small, vp), 16))
    record("serialize into NULL", serialize(c, state, None, 100000))
    deserialize = fn("DeSerializeFMUstate" if v == 2 else "DeserializeFMUState")
    deserialize.argtypes = [vp, vp, size_t, vp]
    record("deserialize into NULL", deserialize(c, ctypes.cast(small, vp), 16, None))
    host.free_state(state)
    # logging categories
    debug = fn("SetDebugLogging")
    debug.argtypes = [vp, ctypes.c_int if v == 2 else ctypes.c_bool, size_t, vp]
    record("categories NULL", debug(c, 1, 2, None))
    cats = (ctypes.c_char_p * 1)(b"logAll%s")
    record("unknown category", debug(c, 1, 1, _ptr(cats)))
    # instantiation: hostile names, tokens, resource locations, missing callbacks
    name = (b"%s%n" * 2500) + b"\xff"
    odd = b"\x01" * 5000
    if v == 2:
        raw = fn("Instantiate")
        raw.restype = vp
        raw.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, vp]
        raw.argtypes += [ctypes.c_int, ctypes.c_int]
        guid, cb = host.md.guid.encode(), ctypes.byref(host.callbacks)

        def inst(name: bytes, token: Any, resources: Any, callbacks: Any = cb, kind: int = 1):
            return raw(name, kind, token, resources, callbacks, 0, 1)

        calls = {
            "long odd name": (name, guid, odd),
            "name cut inside a character": (b"a" * 254 + "\u00e9".encode(), guid, None),
            "NULL resource location": (b"x", guid, None),
            "NULL GUID": (b"x", None, None),
            "wrong GUID": (b"x", b"{0}", None),
            "NULL callbacks": (b"x", guid, None, None),
            "model exchange": (b"x", guid, None, cb, 0),
        }
    else:
        raw = fn("InstantiateCoSimulation")
        raw.restype = vp
        raw.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_bool]
        raw.argtypes += [ctypes.c_bool, ctypes.c_bool, ctypes.c_bool, vp, size_t, vp, vp, vp]
        log = ctypes.cast(host.slave.logMessage, vp)
        token = host.md.instantiationToken.encode()

        def inst(name: bytes, token: Any, resources: Any, logger: Any = log, events: int = 0):
            return raw(name, token, resources, 0, 1, events, 0, None, 0, None, logger, None)

        calls = {
            "long odd name": (name, token, odd),
            "NULL resource path": (b"x", token, None),
            "NULL token": (b"x", None, None),
            "no logger, wrong token": (b"x", b"{0}", None, None),
            "event mode": (b"x", token, None, log, 1),
        }
    made = []
    for what, args in calls.items():
        before = len(host.records)
        instance = inst(*args)
        message = host.records[-1][2] if len(host.records) > before else ""
        made.append((what, (instance, message)))
    release = fn("FreeInstance")
    release.argtypes = [vp]
    for what, (instance, message) in made:
        results[f"instantiate: {what}"] = [instance is not None, message]
        if instance is not None:
            release(instance)
    record("after instantiations", 0)
    # the longest step the controller takes, and one sample more (at 1.0 s: no sample
    # instant is skipped, whatever the steps before)
    if host.identifier == "MTNController":
        record("step of one sample", host.step(1.0, H))
        record("step of two samples", host.step(2.0, 2 * H))
    record("terminate", host.call("terminate"), check=False)
    record("step after terminate", host.step(3.0), check=False)
    results["undecodable messages"] = host.undecodable
    return results


def python_fmu(path: str, unzipdir: str) -> dict[str, Any]:
    """The Python FMU (PythonFMU's wrapper around controller_fmu.slave_base): the 300
    corrupted states and bad calls. PythonFMU's ``fmi2SetFMUstate`` returns OK whatever the
    slave does: a refused state is logged as an error and every step is then refused
    (discard) until a valid state is set; an accepted one must be the same state."""
    host = Host(path, unzipdir)
    results: dict[str, Any] = {"step before initialisation": [host.step(0.0), host.last()]}
    good, blob, expected = _saved_run(host)
    rng = random.Random(14)
    outcome: Counter[str] = Counter()
    for i in range(PER_KIND * len(CORRUPTIONS)):
        kind = CORRUPTIONS[i % len(CORRUPTIONS)]
        bad = corrupted(blob, kind, rng)
        status, state = host.deserialize(bad)
        before = len(host.records)
        set_status = host.set_state(state) if status == 0 else status
        refused = any(r[0] == 3 and "could not be restored" in r[2] for r in host.records[before:])
        if refused:
            host.feed(50)
            stepped = host.step(50 * H)
            ok = stepped == 2 and "could not be restored" in host.last()
            outcome[f"{kind} refused" if ok else f"{kind} refused, but step status {stepped}"] += 1
        elif set_status == 0:  # accepted: only a state that means the same thing
            same = _continuation(host, 50) == expected
            outcome[f"{kind} accepted, {'the same state' if same else 'A DIFFERENT STATE'}"] += 1
        else:
            outcome[f"{kind}: status {set_status}"] += 1
        host.set_state(good)  # back to the good state: the instance answers again
        if not host.answers(50):
            outcome["instance not answering"] += 1
        host.set_state(good)
        if state is not None:
            host.free_state(state)
    results["outcome"] = dict(outcome)
    results["good_state_continues"] = _continuation(host, 50) == expected
    # bad calls
    for name, h in (("step 1e300", 1e300), ("step nan", float("nan")), ("step -h", -H)):
        results[name] = [host.step(0.0, h), host.last(), host.answers(51)]
    far = host.slave.getReal([9999])
    results["get unknown reference"] = [far, host.last(), host.answers(52)]
    if host.identifier == "MTNController":  # an integer that is no item: refused at the step
        law = [host.vr["estimator.law"]]
        status = host.call("setInteger", law, [9])
        host.feed(53)
        results["set enumeration 9"] = [status, host.step(53 * H), host.last()]
        host.call("setInteger", law, [2])
        results["set enumeration 9"].append(host.answers(53))
    host.free_state(good)
    # a failed initialisation: its state can be saved and restored, and a reset recovers
    other = Host(path, unzipdir, "other")
    if other.version == 2:
        other.slave.setupExperiment(startTime=0.0)
    other.slave.enterInitializationMode()
    name = "filter.theta" if other.identifier == "MTNController" else "m"
    other.set_real(name, -1.0)
    other.call("exitInitializationMode")
    failed = other.get_state()
    results["restore a failed initialisation"] = [other.set_state(failed), other.last()]
    results["step after a failed initialisation"] = [other.step(0.0), other.last()]
    other.call("reset")
    _running(other, 5)
    results["after reset"] = [0, other.last(), other.answers(5)]
    other.free_state(failed)
    return results


def foreign_states(paths: list[str], unzipdirs: list[str]) -> dict[str, Any]:
    """Each FMU's in-memory state handed to every other FMU in the same process (all of
    them share the state functions' names): set, serialise and free are refused."""
    hosts = [Host(p, u, f"h{i}") for i, (p, u) in enumerate(zip(paths, unzipdirs, strict=True))]
    for host in hosts:
        _running(host, 5)
    states = [host.get_state() for host in hosts]
    results: dict[str, Any] = {}
    for i, host in enumerate(hosts):
        v = host.version
        size_t, vp = ctypes.c_size_t, ctypes.c_void_p
        serialized_size = getattr(host.dll, f"fmi{v}SerializedFMU{'s' if v == 2 else 'S'}tateSize")
        serialized_size.argtypes = [vp, vp, ctypes.POINTER(size_t)]
        for j, state in enumerate(states):
            if i == j:
                continue
            size = size_t(0)
            key = f"{Path(paths[j]).name} -> {Path(paths[i]).name}"
            results[key] = [
                host.set_state(state),
                serialized_size(vp(host.c), state, ctypes.byref(size)),
                host.last(),
                host.answers(5),
            ]
            held = ctypes.c_void_p(state.value if hasattr(state, "value") else state)
            free_state = getattr(host.dll, f"fmi{v}FreeFMU{'s' if v == 2 else 'S'}tate")
            free_state.argtypes = [vp, vp]
            results[key].append(free_state(vp(host.c), ctypes.byref(held)))
    for host, state in zip(hosts, states, strict=True):
        host.free_state(state)
    return results


SCENARIOS = {
    "corrupt-states": corrupt_states,
    "crafted-states": crafted_states,
    "bad-calls": bad_calls,
    "bad-calls-quick": lambda path, unzipdir: bad_calls(path, unzipdir, longest_step=False),
    "python-fmu": python_fmu,
}


def main(argv: list[str]) -> int:
    """Run one scenario on each FMU; print ``{fmu path: report}`` as one JSON line
    (``foreign-states``: one report for all of them together)."""
    scenario, paths = argv[1], argv[2:]
    report = {}
    with tempfile.TemporaryDirectory(prefix="hostile_") as tmp:
        if scenario == "foreign-states":
            dirs = [extract(p, unzipdir=str(Path(tmp) / f"fmu{i}")) for i, p in enumerate(paths)]
            print(json.dumps({"all": foreign_states(paths, dirs)}))
            return 0
        for i, path in enumerate(paths):
            print(f"{scenario}: {path}", file=sys.stderr, flush=True)
            unzipdir = extract(path, unzipdir=str(Path(tmp) / f"fmu{i}"))
            report[path] = SCENARIOS[scenario](path, unzipdir)
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
