"""Hostile and corrupt input never crashes or hangs the host (issue 14).

Everything that might crash runs in a subprocess (``hostile_host.py``, the fuzzers, a pytest
run), so that a crash fails a test instead of ending pytest:

* 300 corrupted serialised states per FMU (75 each truncated, byte-flipped, random,
  extended), the four native FMUs and the two Python FMUs: each refused with a logged
  message and an error status (the Python FMU: logged, then every step refused with
  discard), the host answering after each; issue 14's reproduction (a byte-flipped state
  segfaulted FMPy's host) is the byte-flipped quarter;
* states whose CRC-32 is right but one field is not (mode, flags, times, lengths, Boolean
  and String values, parameters, the ControllerState header, counter, flags and
  finiteness, sizes): each refused naming the field;
* hostile calls: NULL arrays, nvr against nValues, unknown value references, strings of
  1 MB and of bytes that are not UTF-8, hostile instance names, tokens and resource
  locations, foreign FMU states, steps of nan, inf, 0, < 0, 1.5 samples and ``1e300`` s
  (issue 14's hang: refused at once, as every step longer than ``sample_time``, by
  :func:`~controller_fmu.variables.coarse_step_message`);
* the same against ASan/UBSan builds (clang), and ``test_native_fmu.py``'s back-to-back,
  C-host and state tests run once against them;
* the libFuzzer fuzzers, one per native FMU, for :data:`FUZZ_SECONDS` each from the
  committed seed corpus, and every committed regression input.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import SANITIZED_NATIVE

from controller_fmu.native.fuzz import (
    CORPUS_DIR,
    TARGETS,
    build_fuzzer,
    regression_inputs,
    replay,
    run_fuzzer,
    seed_programs,
)
from controller_fmu.native.toolchain import asan_runtime
from controller_fmu.variables import coarse_step_message
from mtn_fmu import MTNController
from mtn_fmu.controller import ControllerState
from mtn_fmu.fuzz import fuzz_targets

HOSTILE = Path(__file__).resolve().parent / "hostile_host.py"
#: Seconds each of the four fuzzers runs in the suite (``python -m mtn_fmu.fuzz --seconds
#: 600`` runs them longer).
FUZZ_SECONDS = 7
KINDS = ("truncated", "flipped", "random", "extended")
NATIVE = [(i, v) for i in ("MTNController", "HydraulicServo") for v in (2, 3)]
_SANITIZER_REPORT = re.compile(r"ERROR: (AddressSanitizer|LeakSanitizer)|runtime error:")


def _asan_environment() -> dict[str, str]:
    """What a Python process needs to load a sanitised FMU: the ASan runtime preloaded;
    leaks not reported (the interpreter's own are not the FMU's); any report aborts."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(asan_runtime())
    env["ASAN_OPTIONS"] = "detect_leaks=0:abort_on_error=1"
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    return env


def _hostile(
    scenario: str, fmus: list[Path], env: Mapping[str, str] | None = None, timeout: float = 300
) -> dict[str, Any]:
    """Run ``hostile_host.py`` on ``fmus``: its report by FMU; fails if the host died or a
    sanitizer reported."""
    command = [sys.executable, str(HOSTILE), scenario, *(str(p) for p in fmus)]
    run = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env)
    assert run.returncode == 0, f"the host died (exit code {run.returncode}):\n{run.stderr[-4000:]}"
    assert not _SANITIZER_REPORT.search(run.stderr), run.stderr[-4000:]
    report = json.loads(run.stdout.splitlines()[-1])
    return {Path(path).name: result for path, result in report.items()}


@pytest.fixture(
    scope="module",
    params=["release", pytest.param("sanitized", marks=pytest.mark.slow)],
)
def flavour(request) -> tuple[dict[tuple[str, int], Path], dict[str, str] | None]:
    """The native FMUs of one build and the environment a host needs to load them."""
    if request.param == "release":
        return request.getfixturevalue("native_fmus"), None
    return request.getfixturevalue("sanitized_native_fmus"), _asan_environment()


def _name(identifier: str, version: int) -> str:
    return f"{identifier}-native-fmi{version}.fmu"


# --------------------------------------------------------------------------------------
# corrupted serialised states
# --------------------------------------------------------------------------------------

ENVELOPE_MESSAGES = {
    "deSerializeFMUstate: not a serialised state of this FMU",
    "deSerializeFMUstate: the serialised state is corrupt (its CRC-32 does not match)",
    "deSerializeFMUstate: the serialised state is truncated or extended (N bytes, not what "
    "its header says)",
}


def test_300_corrupted_states_are_refused_and_the_host_answers(flavour):
    fmus, env = flavour
    report = _hostile("corrupt-states", [fmus[key] for key in NATIVE], env)
    for identifier, version in NATIVE:
        result = report[_name(identifier, version)]
        assert result["outcome"] == {f"{kind} refused": 75 for kind in KINDS}
        assert result["good_state_continues"]
        assert result["undecodable"] == 0
        another_build = (
            f"deSerializeFMUstate: the state was serialised by another build of {identifier}"
        )
        assert set(result["messages"]) <= ENVELOPE_MESSAGES | {another_build}
        # the byte-flipped states of issue 14 end at the checksum (unless a flip hits the
        # header, as it often does in the plant's 262 bytes)
        crc = "deSerializeFMUstate: the serialised state is corrupt (its CRC-32 does not match)"
        assert result["messages"][crc] >= (60 if identifier == "MTNController" else 20)


#: The default controller's state values (``ControllerState``).
_STATE_SIZE = MTNController().layout.size

CRAFTED = {  # the field made wrong -> what the refusal says (after "not a valid state of X: ")
    "mode": "the mode 7 is not one of the FMU's",
    "retune flag": "a flag is neither 0 nor 1",
    "invalid flag": "the invalid-parameters flag does not match the mode StepMode",
    "start time": "the start time or the time is not finite",
    "failure length": "a failure message of 5000 bytes (at most 1023)",
    "not initial": "the model state of an instance in the mode Instantiated is not the initial one",
    "trailing byte": "1 more bytes than the values take",
}
CRAFTED_CONTROLLER = {
    "model flags": "unknown controller flags 9",
    "boolean": "the value of Boolean saturated is 5, not 0 or 1",
    "enumeration": "the value of Enumeration estimator.law is 7, not one of 1 .. 2",
    "parameter": "its parameters are invalid: filter.theta must be a finite number > 0, got -1.0",
    "structure": "the controller state is not a ControllerState of this structure (n = 3, t = 1, "
    "mtn)",
    "counter": "the controller's sample counter is -1.0, not a whole number >= 0",
    "counter fraction": "the controller's sample counter is 0.5, not a whole number >= 0",
    "initialised": "the controller's initialised and saturated flags are wrong",
    # the last value of the state, and a state one value short (the layout's size)
    "non-finite": f"the controller state holds a non-finite value (at {_STATE_SIZE - 1})",
    "short state": f"the controller state has {8 * (_STATE_SIZE - 1)} bytes of values, this "
    f"configuration has {_STATE_SIZE} float64 values",
}
CRAFTED_PLANT = {
    "model flags": "the plant state must be 3 float64 values",
    "plant x": "the plant state x[2] is not finite",
    "short state": "the plant state must be 3 float64 values",
}


def _law_vr() -> int:
    from controller_fmu.variables import controller_spec

    return controller_spec().value_references()["estimator.law"]


def test_states_with_a_valid_checksum_are_checked_field_by_field(flavour):
    fmus, env = flavour
    report = _hostile("crafted-states", [fmus[key] for key in NATIVE], env)
    for identifier, version in NATIVE:
        result = report[_name(identifier, version)]
        expected = CRAFTED | (
            CRAFTED_CONTROLLER if identifier == "MTNController" else CRAFTED_PLANT
        )
        for case, text in expected.items():
            status, message, answers = result[case]
            assert (status, message) == (
                3,
                f"deSerializeFMUstate: not a valid state of {identifier}: {text}",
            ), case
            assert answers, case
        other = f"deSerializeFMUstate: the state was serialised by another build of {identifier}"
        assert result["format"][:2] == [3, other] and result["token"][:2] == [3, other]
        assert result["sizes"][0] == 3 and "truncated or extended" in result["sizes"][1]
        # the unmodified state with its CRC recomputed by zlib.crc32: the same checksum
        assert result["intact"] == [0, "FMU state deserialised", True]


def test_states_of_another_fmu_are_refused(flavour):
    """All four FMUs in one process: each one's in-memory state handed to the others (the
    plant's state, smaller, was once copied whole into the controller)."""
    fmus, env = flavour
    report = _hostile("foreign-states", [fmus[key] for key in NATIVE], env)["all"]
    assert len(report) == 12
    for pair, (set_status, size_status, message, answers, free_status) in report.items():
        assert (set_status, size_status, free_status) == (3, 3, 3), pair
        assert message.endswith("SerializedFMUstateSize: not a state of this FMU") or (
            message.endswith("SerializedFMUStateSize: not a state of this FMU")
        ), pair
        assert answers, pair


# --------------------------------------------------------------------------------------
# hostile calls, and the step of 1e300 s
# --------------------------------------------------------------------------------------


def test_hostile_calls_are_refused_and_the_host_answers(flavour):
    fmus, env = flavour
    # the step of the most samples the controller takes (bench_native.py, part 3) is left
    # to the release build: under ASan it takes ten times as long
    scenario = "bad-calls" if env is None else "bad-calls-quick"
    report = _hostile(scenario, [fmus[key] for key in NATIVE], env)
    for identifier, version in NATIVE:
        result = report[_name(identifier, version)]
        f = f"fmi{version}"
        assert result["undecodable messages"] == 0
        for case, value in result.items():
            if isinstance(value, list) and len(value) == 3 and value[2] is not None:
                assert value[2], f"{identifier} FMI {version}: not answering after {case}"
        get = "GetReal" if version == 2 else "GetFloat64"
        nulls = "vr and value" if version == 2 else "valueReferences and values"
        assert result["get NULL arrays"][:2] == [3, f"{f}{get}: {nulls} must not be NULL"]
        assert result["get NULL values"][:2] == [3, f"{f}{get}: {nulls} must not be NULL"]
        assert result["get unknown reference"][:2] == [
            3,
            f"{f}{get}: valueReference 9999 is not of type Real",
        ]
        for case in ("step nan", "step inf", "step past the end of time"):
            assert result[case][:2] == [
                3,
                f"{f}DoStep: the communication point and step must be finite",
            ]
        for case in ("set a NULL state", "set a foreign pointer"):
            assert result[case][:2] == [3, "setFMUstate: not a state of this FMU"]
        assert result["free a foreign state"][:2] == [
            3,
            "freeFMUstate: not a state of this FMU; not freed",
        ]
        assert result["serialize into NULL"][0] == 3
        assert result["deserialize into NULL"][:2] == [
            3,
            "deSerializeFMUstate: state must not be NULL",
        ]
        assert result["instantiate: long odd name"][0] is True
        if version == 2:  # the name, cut to 255 bytes, is cut before the character
            assert result["instantiate: name cut inside a character"][0] is True
        assert not any(result[k][0] for k in result if "token" in k or "GUID" in k)
        if version == 3:
            for case in ("GetInt32", "SetBoolean"):  # the fuzzer's first find
                for what in ("values", "references"):
                    assert result[f"{case} NULL {what}"][:2] == [
                        3,
                        f"fmi3{case}: valueReferences and values must not be NULL",
                    ]
        if identifier == "MTNController":
            assert result["step 1e300"][:2] == [2, _limit_message(1e300)]
            assert result["step 1.5 samples"][:2] == [2, _limit_message(1.5 * 1e-4)]
            assert result["step of one sample"][0] == 0
            assert result["step of two samples"][:2] == [2, _limit_message(2e-4, t=2.0)]
            # the tunable enumeration estimator.law: refused by the set call, naming its items
            function = "fmi2SetInteger" if version == 2 else "fmi3SetInt64"
            law = f"estimator.law (valueReference {_law_vr()})"
            items = "1 ('gradient'), 2 ('least_squares')"
            cases = {"enumeration 0": 0, "enumeration 3": 3, "enumeration INT_MIN": -(2**31)}
            if version == 3:
                cases["enumeration 2**40"] = 0  # beyond int: taken as 0, no item
            for case, value in cases.items():
                assert result[case] == [
                    3,
                    f"{function}: {law} is an enumeration: {value} is not one of its items "
                    f"{items}; ignored",
                    True,
                ], case
            setter = "fmi2SetString" if version == 2 else "fmi3SetString"
            assert result["enumeration as a string"] == [
                3,
                f"{setter}: {law} cannot be set as String; ignored",
                True,
            ]
        else:  # the plant takes steps of any size, but not one it cannot discretise
            assert result["step 1e300"][:2] == [
                2,
                "step at t=0.0 refused: the plant cannot be discretised over a step of 1e+300 s",
            ]
            assert result["step 1.5 samples"][0] == 0


def _limit_message(h: float, t: float = 0.0) -> str:
    return f"step at t={t!r} refused: {coarse_step_message(h, 1e-4)}"


# --------------------------------------------------------------------------------------
# the existing native tests against the sanitised builds
# --------------------------------------------------------------------------------------

#: test_native_fmu.py's tests run against the sanitised FMUs: back to back with the Python
#: core, the C host, FMU states, the plant, refused steps
SANITIZED_SELECTION = "back_to_back or host or state or plant_steps or finer_communication_step"


@pytest.mark.slow
def test_native_tests_pass_against_sanitized_builds(sanitized_native_fmus):
    folder = next(iter(sanitized_native_fmus.values())).parent
    env = _asan_environment() | {SANITIZED_NATIVE: str(folder)}
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs"]
    command += ["-k", SANITIZED_SELECTION, str(Path(__file__).with_name("test_native_fmu.py"))]
    run = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)
    output = run.stdout + run.stderr
    assert run.returncode == 0, output[-6000:]
    assert not _SANITIZER_REPORT.search(output), output[-6000:]
    passed = int(re.search(r"(\d+) passed", output).group(1))
    assert passed >= 35, output[-2000:]  # measured: 35 (the native README)


# --------------------------------------------------------------------------------------
# fuzzing
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fuzzers(tmp_path_factory) -> dict[str, Path]:
    """The four fuzzers, compiled two at a time."""
    folder = tmp_path_factory.mktemp("fuzzers")
    try:
        with ThreadPoolExecutor(max_workers=2) as pool:
            targets = fuzz_targets()
            built = list(pool.map(lambda t: build_fuzzer(*targets[t], folder), TARGETS))
    except RuntimeError as exc:
        if "need clang" in str(exc):
            pytest.skip(str(exc))
        raise
    return dict(zip(TARGETS, built, strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("target", list(TARGETS))
def test_fuzzer_runs_clean(fuzzers, target, tmp_path):
    """libFuzzer from the committed seeds for FUZZ_SECONDS: no crash, no ASan or UBSan
    report, no leak, no input over the timeout."""
    run = run_fuzzer(
        fuzzers[target],
        FUZZ_SECONDS,
        tmp_path / "corpus",
        tmp_path / "artifacts",
        [CORPUS_DIR / target],
    )
    assert run.clean, f"{[p.name for p in run.crashes]}\n{run.output[-6000:]}"
    assert run.runs > 1000  # measured: 77000 (controller) to 171000 (plant) inputs in 7 s


@pytest.mark.slow
@pytest.mark.parametrize("target", list(TARGETS))
def test_fuzz_findings_and_seeds_replay_clean(fuzzers, target):
    """Every input that once crashed a build (``fuzzing/regressions/``), and the seeds."""
    inputs = regression_inputs(target) + sorted((CORPUS_DIR / target).iterdir())
    run = replay(fuzzers[target], inputs)
    assert run.returncode == 0 and run.clean, run.output[-6000:]
    assert run.runs == len(inputs)


def test_fuzz_regressions_are_committed():
    # what the fuzzer found while the checks were written (docs/native.md, "Reliability")
    names = {t: [p.name for p in regression_inputs(t)] for t in TARGETS}
    assert names["controller-fmi2"] == [
        "corrupt-state-index-out-of-bounds",
        "corrupt-state-segv",
        "diverged-state-roundtrip",
        "huge-step-hang",
    ]
    assert names["controller-fmi3"] == ["diverged-state-roundtrip", "int32-null-values"]
    assert names["plant-fmi3"] == ["int32-null-values"]


@pytest.mark.parametrize("target", list(TARGETS))
def test_committed_seeds_are_the_seed_programs(target):
    model, _ = TARGETS[target]
    committed = {p.name: p.read_bytes() for p in (CORPUS_DIR / target).iterdir()}
    assert committed == seed_programs(model)


# --------------------------------------------------------------------------------------
# the Python FMUs (PythonFMU)
# --------------------------------------------------------------------------------------


def test_python_fmus_survive_corrupted_states_and_bad_calls(built_fmus):
    report = _hostile("python-fmu", [Path(p) for p in built_fmus])
    for name, result in report.items():
        outcome = result["outcome"]
        # a state is refused, or (a harmless change, e.g. JSON whitespace) the same state
        assert all(
            k.endswith("refused") or k.endswith("accepted, the same state") for k in outcome
        ), (name, outcome)
        assert sum(outcome.values()) == 300
        assert sum(v for k, v in outcome.items() if k.endswith("refused")) >= 290, outcome
        assert result["good_state_continues"]
        assert result["step before initialisation"] == [
            2,
            "step refused: the FMU is not initialised (call exitInitializationMode first)",
        ]
        for case in ("step 1e300", "step nan", "step -h"):
            assert result[case][0] == 2 and result[case][2], (name, case)
        # an unknown value reference: an error logged (not fmi2Fatal, after which PythonFMU
        # crashes the host at the next call), the type's zero read
        assert result["get unknown reference"] == [
            [0.0],
            "valueReference 9999 is not of type Real; read as 0.0",
            True,
        ]
        assert result["restore a failed initialisation"] == [0, "FMU state restored"]
        assert result["step after a failed initialisation"][0] == 2
        assert result["after reset"][2]
    controller = report["MTNController.fmu"]
    assert controller["step 1e300"][1] == _limit_message(1e300)
    # an integer that is no item of estimator.law: refused at the step, naming the items
    assert controller["set enumeration 9"][:2] == [0, 2]
    assert (
        "estimator.law is an enumeration: 9 is not one of its items"
        in (controller["set enumeration 9"][2])
    )
    assert controller["set enumeration 9"][3]


def test_controller_state_bytes_reject_corruption_with_value_error():
    """``ControllerState.from_bytes`` (the tail of every serialised state, native or
    Python): 300 corrupted copies raise ``ValueError`` or are states ``set_state`` takes
    or refuses with ``ValueError``; nothing else escapes."""
    ctrl = MTNController()
    for k in range(30):
        ctrl.step(1e-3 * k, 1.0)
    blob = ctrl.get_state().to_bytes()
    rng = np.random.default_rng(14)
    outcomes = {"refused": 0, "loaded": 0}
    for i in range(300):
        data = bytearray(blob)
        kind = KINDS[i % 4]
        if kind == "truncated":
            data = data[: rng.integers(len(data))]
        elif kind == "flipped":
            for j in rng.integers(len(data), size=4):
                data[j] ^= 0xFF
        elif kind == "random":
            data = bytearray(rng.bytes(int(rng.integers(2 * len(blob)))))
        else:
            data += rng.bytes(int(rng.integers(1, 64)))
        try:
            MTNController().set_state(ControllerState.from_bytes(bytes(data)))
        except ValueError:
            outcomes["refused"] += 1
        else:
            outcomes["loaded"] += 1  # flipped floats: a state the core can run (no checksum)
    assert outcomes["refused"] >= 225
    with pytest.raises(ValueError, match="corrupt sample counter or flags"):
        bad = bytearray(blob)
        bad[18 + 8 : 18 + 16] = np.float64(2.0).tobytes()  # the initialised flag
        ControllerState.from_bytes(bytes(bad))
