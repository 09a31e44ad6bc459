"""The native (C99) FMUs: the controller and the plant without Python, FMI 2.0 and FMI 3.0.

What is checked, and what is guaranteed (``tests/agreement.py``):

* back to back with the Python core, the controller open loop fed the same recorded
  ``(y, y_ref)`` sequence (from a pure-Python closed loop, 0.5 s of each scenario here):
  the differentiator estimates ``z_hat``, the reference ``x_d``, ``e`` and ``nu`` to
  ``TOLERANCES["observer"]`` (the same operations in the same order: on one Intel Xeon bit
  for bit, on an AMD EPYC 2.2e-16 of the peak); ``u``, ``inv_b_hat``, ``a_over_b_hat`` and
  ``w_norm`` to ``TOLERANCES["estimator"]`` (the C Cholesky against LAPACK's dposv). These
  are two implementations: the tolerances stand on the spread measured over build variants
  and BLAS kernels (``python benchmarks/spread.py``), with a margin of 100 or more. The full
  scenarios, open and closed loop: :func:`test_native_readme_agreement_figures`;
* the same for every option of the core (filter orders, starts, zdot source, prefilter
  orders, external reference, observer input, saturation) and for n = 1, 2, 5;
* the matrix exponential of the prefilter and of the plant against SciPy's, normwise
  (``controller_fmu/native/src/linalg.c`` says why it follows SciPy's algorithm);
* the plant FMU against ``HydraulicServo``, for any step size;
* ``fmpy.validation.validate_fmu`` finds no problem in any of the four FMUs;
* a C host (``controller_fmu/native/host/fmu_host.c``), compiled here, runs the loop with no
  Python in its process, and under valgrind memcheck reports no error and no leak; the
  back-to-back, host and state tests also run against ASan/UBSan builds
  (``test_native_robustness.py``);
* bad input: the messages are the Python core's, word for word; statuses as the contract
  says; the state is untouched by a refused step;
* the same binary on both sides, so bit for bit: FMU states (get/set, serialise and
  deserialise continue exactly), the C host against FMPy driving the same binaries, FMI 2.0
  against FMI 3.0, instances side by side; the serialised state carries the Python
  ``ControllerState`` (the core can take over from it, to the tolerances above).
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import shutil
import struct
import subprocess
import zipfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import pytest
from agreement import TOLERANCES, assert_agrees
from conftest import SANITIZED_NATIVE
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
from fmpy.validation import validate_fmu
from numpy.typing import NDArray
from scipy.linalg import expm

from controller_fmu.export import fmi_parameter_values
from controller_fmu.native.build import build_native_fmu, controller_model, native_fmu_name
from controller_fmu.native.generate import SOURCE_DIR
from controller_fmu.native.host_loop import host_arguments, parse_host_output
from controller_fmu.native.toolchain import (
    LINUX64,
    SANITIZER_FLAGS,
    ToolchainMissingError,
    asan_runtime,
    compile_host,
    compile_library,
)
from controller_fmu.variables import coarse_step_message, controller_spec, parameters_from_values
from mtn_fmu import (
    ControllerStructure,
    MTNController,
    SineReference,
    StepReference,
    simulate_closed_loop,
)
from mtn_fmu.build import main
from mtn_fmu.controller import ControllerState
from mtn_fmu.cosim import cosimulate
from mtn_fmu.errors import ControllerDivergedError
from mtn_fmu.parameters import hurwitz_from_pole
from plant_models import HydraulicServo
from plant_models.hydraulic import HydraulicParameters
from plant_models.hydraulic_fmu import plant_spec

REFERENCE_RUNS = Path(__file__).resolve().parent.parent / "examples" / "reference"

H = 1e-4
DISCARD, ERROR = 2, 3
CI_SECONDS = 0.5  # the scenarios, shortened for CI

EXACT = [f"z_hat[{i}]" for i in range(1, 5)] + [f"x_d[{i}]" for i in range(1, 5)] + ["e", "nu"]
CLOSE = ["u", "inv_b_hat", "a_over_b_hat", "w_norm"]


# --------------------------------------------------------------------------------------
# fixtures: the FMUs, the recorded scenarios
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def native(native_fmus) -> dict[tuple[str, int], Path]:
    """The four FMUs, ``{(model identifier, FMI version): path}`` (see conftest.py)."""
    return native_fmus


@pytest.fixture(scope="module")
def unzipped(native_unzipped) -> dict[tuple[str, int], Path]:
    return native_unzipped


@pytest.fixture(scope="module")
def recorded() -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """``(y, y_ref)`` of the pure-Python closed loop, step and tracking, 0.5 s each."""
    out = {}
    for name, ref in (("step", StepReference(1.0)), ("tracking", SineReference())):
        res = simulate_closed_loop(MTNController(), HydraulicServo(), ref, CI_SECONDS)
        out[name] = (res["y"].copy(), res["y_ref"].copy())
    return out


# --------------------------------------------------------------------------------------
# driving one native FMU through FMPy (either FMI version)
# --------------------------------------------------------------------------------------

Record = tuple[int, str, str]  # (status, category, message)


class Native:
    """One instance of a native FMU through FMPy, with the messages it logged."""

    def __init__(self, path: Path, unzipdir: Path, name: str = "x", logging_on: bool = False):
        md = read_model_description(str(path))
        self.md = md
        self.version = int(md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.records: list[Record] = []
        kwargs = dict(
            guid=md.guid,
            unzipDirectory=str(unzipdir),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        if self.version == 2:
            self.slave: Any = FMU2Slave(**kwargs)
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            self.slave = FMU3Slave(**kwargs)
            self.slave.instantiate(loggingOn=logging_on, logMessage=self._log3)
        self._ports: dict[tuple[str, ...], tuple[Any, Any]] = {}

    def _log2(self, env, instance, status, category, message) -> None:
        self.records.append((status, category.decode(), message.decode()))

    def _log3(self, env, status, category, message) -> None:
        self.records.append((status, category.decode(), message.decode()))

    def call(self, function: str, *args: Any, **kwargs: Any) -> int:
        """Call a slave method; its FMI status (0 unless FMPy raised)."""
        try:
            getattr(self.slave, function)(*args, **kwargs)
        except FMICallException as exc:
            return int(exc.status)
        return 0

    def initialize(self, **values: Any) -> int:
        if self.version == 2:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        else:
            self.slave.enterInitializationMode(startTime=0.0)
        if values:
            self.set(**values)
        return self.call("exitInitializationMode")

    def set(self, **values: Any) -> int:
        status = 0
        # an enumeration's item by name, as the hosts map it (the integer as it is)
        values = fmi_parameter_values(self.md, values)
        for name, value in values.items():
            kind, vr = self.types[name], [self.vr[name]]
            method = {
                ("Real", 2): "setReal",
                ("Float64", 3): "setFloat64",
                ("Integer", 2): "setInteger",
                ("Int32", 3): "setInt32",
                ("Boolean", 2): "setBoolean",
                ("Boolean", 3): "setBoolean",
                ("String", 2): "setString",
                ("String", 3): "setString",
                ("Enumeration", 2): "setInteger",
                ("Enumeration", 3): "setInt64",
            }[(kind, self.version)]
            status = max(status, self.call(method, vr, [value]))
        return status

    def get(self, names: Sequence[str]) -> list[float]:
        get = self.slave.getReal if self.version == 2 else self.slave.getFloat64
        return list(get([self.vr[n] for n in names]))

    def step(self, t: float, h: float = H) -> int:
        return self.call("doStep", currentCommunicationPoint=t, communicationStepSize=h)

    def run(
        self, inputs: dict[str, NDArray[np.float64]], outputs: Sequence[str], k0: int = 0
    ) -> NDArray[np.float64]:
        """Fast loop (preallocated ctypes arrays): set the inputs of row k, step at
        ``(k0 + k) h``, read the outputs; stops at the first refused step."""
        names_in, names_out = list(inputs), list(outputs)
        n_in, n_out = len(names_in), len(names_out)
        vin = (ctypes.c_uint * n_in)(*(self.vr[n] for n in names_in))
        vout = (ctypes.c_uint * n_out)(*(self.vr[n] for n in names_out))
        bin_, bout = (ctypes.c_double * n_in)(), (ctypes.c_double * n_out)()
        comp = self.slave.component
        if self.version == 2:
            dll = self.slave.dll
            setr, getr, dostep = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
            dostep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]

            def do(t: float) -> int:
                return dostep(comp, t, H, 1)

            def put() -> None:
                setr(comp, vin, n_in, bin_)

            def take() -> None:
                getr(comp, vout, n_out, bout)

        else:
            dll = self.slave.dll
            setr, getr, dostep = dll.fmi3SetFloat64, dll.fmi3GetFloat64, dll.fmi3DoStep
            flags = (ctypes.c_bool * 3)()
            last = ctypes.c_double()
            dostep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool]
            dostep.argtypes += [ctypes.c_void_p] * 3 + [ctypes.c_void_p]

            def do(t: float) -> int:
                p = ctypes.addressof(flags)
                return dostep(comp, t, H, True, p, p + 1, p + 2, ctypes.addressof(last))

            def put() -> None:
                setr(comp, vin, n_in, bin_, n_in)

            def take() -> None:
                getr(comp, vout, n_out, bout, n_out)

        columns = [np.asarray(inputs[n], dtype=float) for n in names_in]
        steps = len(columns[0])
        out = np.full((steps, n_out), np.nan)
        for k in range(steps):
            for j in range(n_in):
                bin_[j] = columns[j][k]
            put()
            if do((k0 + k) * H) != 0:
                return out[:k]
            take()
            out[k] = bout[:]
        return out

    def portable_state(self) -> bytes:
        """The serialised FMU state's model part (see ``fmu_serialize`` in fmu.c)."""
        state = self.slave.getFMUstate() if self.version == 2 else self.slave.getFMUState()
        if self.version == 2:
            blob = bytes(self.slave.serializeFMUstate(state))
            self.slave.freeFMUstate(state)
        else:
            blob = bytes(self.slave.serializeFMUState(state))
            self.slave.freeFMUState(state)
        assert blob[:8] == b"MTNFMUS1"
        data_size, portable = struct.unpack("<QQ", blob[64:80])
        assert len(blob) == 80 + data_size + portable
        return blob[80 + data_size :]

    def free(self) -> None:
        self.slave.freeInstance()


@pytest.fixture
def make(unzipped, native) -> Iterator[Any]:
    """``make(identifier, version, **kw)`` -> a fresh :class:`Native`; freed afterwards."""
    made: list[Native] = []

    def factory(identifier: str, version: int, **kw: Any) -> Native:
        key = (identifier, version)
        made.append(Native(native[key], unzipped[key], f"{identifier}{len(made)}", **kw))
        return made[-1]

    yield factory
    for inst in made:
        inst.free()


VERSIONS = pytest.mark.parametrize("version", [2, 3])


def _python_outputs(
    y: NDArray[np.float64],
    r: NDArray[np.float64],
    ctrl: MTNController | None = None,
    state_peak: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], MTNController]:
    """The Python core open loop fed ``(y, r)``: outputs in ``EXACT + CLOSE`` order;
    ``state_peak``, if given, gets the largest ``|value|`` of each state entry over the run."""
    ctrl = ctrl or MTNController()
    out = np.empty((len(y), len(EXACT) + len(CLOSE)))
    for k in range(len(y)):
        ctrl.step(y[k], r[k])
        o = ctrl.outputs
        out[k] = (*o.z_hat, *o.x_d, o.e, o.nu, o.u, o.inv_b_hat, o.a_over_b_hat, o.w_norm)
        if state_peak is not None:
            np.maximum(state_peak, np.abs(ctrl.get_state().vector), out=state_peak)
    return out, ctrl


def _assert_back_to_back(
    native_out: NDArray,
    python_out: NDArray,
    estimator: str = "estimator",
    peaks: NDArray | None = None,
) -> dict[str, float]:
    """Native against Python, each output relative to its peak (``peaks``: of the whole
    run, where the outputs compared are a part of it): the observer's outputs (``EXACT``)
    to ``TOLERANCES["observer"]``, the estimator's (``CLOSE``) to ``TOLERANCES[estimator]``."""
    assert native_out.shape == python_out.shape
    return {
        name: assert_agrees(
            "observer" if name in EXACT else estimator,
            native_out[:, j],
            python_out[:, j],
            None if peaks is None else float(peaks[j]),
            label=name,
        )
        for j, name in enumerate(EXACT + CLOSE)
    }


# --------------------------------------------------------------------------------------
# build products
# --------------------------------------------------------------------------------------


def test_four_fmus_are_built_with_clear_names(native):
    assert sorted(p.name for p in native.values()) == sorted(
        native_fmu_name(i, v) for i in ("MTNController", "HydraulicServo") for v in (2, 3)
    )


@pytest.mark.parametrize("identifier", ["MTNController", "HydraulicServo"])
@VERSIONS
def test_fmpy_validation_finds_no_problem(native, identifier, version):
    assert validate_fmu(str(native[(identifier, version)])) == []


@pytest.mark.parametrize("identifier", ["MTNController", "HydraulicServo"])
@VERSIONS
def test_variables_come_from_the_python_table(native, identifier, version):
    spec = controller_spec() if identifier == "MTNController" else plant_spec()
    md = read_model_description(str(native[(identifier, version)]))
    by_vr = {v.valueReference: v for v in md.modelVariables}
    kinds = {"Real": ("Real", "Float64"), "Integer": ("Integer", "Int32")}
    for vr, var in enumerate(spec.variables):
        got = by_vr[vr]
        assert (got.name, got.causality, got.variability) == (
            var.name,
            var.causality,
            var.variability,
        )
        assert got.type in kinds.get(var.type, (var.type,))
        if var.start is not None and var.type == "Real":
            assert float(got.start) == float(var.start)
    extra = set(by_vr) - set(range(len(spec.variables)))
    if version == 3:  # FMI 3.0 needs the independent variable
        assert [by_vr[vr].name for vr in extra] == ["time"]
        assert by_vr[len(spec.variables)].causality == "independent"
    else:
        assert not extra
    assert md.coSimulation.modelIdentifier == identifier
    if version == 2:
        assert md.coSimulation.needsExecutionTool is False


@VERSIONS
def test_the_fmu_carries_its_sources_and_no_python(native, version):
    with zipfile.ZipFile(native[("MTNController", version)]) as z:
        names = set(z.namelist())
        header = z.read("sources/variables.h").decode()
        binary = next(n for n in names if n.startswith("binaries/"))
        assert b"libpython" not in z.read(binary)
    for name in (f"fmi{version}.c", "fmu.c", "linalg.c", "model.c", "model.h", "variables.h"):
        assert f"sources/{name}" in names
    assert not any(n.endswith(".py") for n in names)
    assert ("sources/buildDescription.xml" in names) == (version == 3)
    # n and t are compile-time constants of the generated header
    assert "#define MTN_N 3" in header and "#define MTN_T 1" in header
    vr = controller_spec().value_references()["control.Lambda[1]"]
    assert f"VR_CONTROL_LAMBDA_1 = {vr}," in header


def test_build_description_lists_the_sources(native):
    with zipfile.ZipFile(native[("MTNController", 3)]) as z:
        root = ElementTree.fromstring(z.read("sources/buildDescription.xml"))
    files = [f.get("name") for f in root.iter("SourceFile")]
    assert files == ["fmi3.c", "fmu.c", "linalg.c", "model.c"]
    assert root.find("BuildConfiguration").get("modelIdentifier") == "MTNController"


def test_only_the_mtn_approximator_is_native():
    with pytest.raises(ValueError, match="MTN approximator only"):
        controller_model(ControllerStructure(approximator="rbf"))


# --------------------------------------------------------------------------------------
# back to back with the Python core
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("scenario", ["step", "tracking"])
@VERSIONS
def test_controller_back_to_back_with_the_python_core(make, recorded, scenario, version):
    y, r = recorded[scenario]
    ctrl = make("MTNController", version)
    assert ctrl.initialize() == 0
    native_out = ctrl.run({"y": y, "y_ref": r}, EXACT + CLOSE)
    # the Python core, recording how large each value of its state gets over the run
    state_peak = np.zeros(MTNController().layout.size)
    python_out, core = _python_outputs(y, r, state_peak=state_peak)
    _assert_back_to_back(native_out, python_out)
    # the whole state at the end, each value relative to the largest its block reached over
    # the run (at the end of a step the filtered derivatives are round-off of their peak,
    # and each z_hat[i] relative to its own: F's last row has entries of w^n)
    state = ControllerState.from_bytes(ctrl.portable_state())
    assert state.structure == core.structure
    ours, theirs = state.vector, core.get_state().vector
    for block, size in core.layout.blocks():
        if not size:
            continue
        sl = getattr(core.layout, block)
        if block == "z_hat":
            values = zip(ours[sl], theirs[sl], state_peak[sl], strict=True)
            for i, (a, b, peak) in enumerate(values):
                assert_agrees("state", a, b, peak, label=f"z_hat[{i + 1}]")
        else:
            scale = float(np.max(state_peak[sl])) or 1.0
            assert_agrees("state", ours[sl], theirs[sl], scale, label=block)


VARIANTS = [
    {"filter.order": 1},
    {"filter.order": 3, "filter.zdot_source": "differentiator"},
    {"filter.start": "zero", "reference.start": "reference"},
    {"differentiator.input": "output"},
    {"differentiator.taylor": False},
    {"reference.order": 3},  # = n: x_d^(n) from the prefilter's input
    {"reference.order": 6, "reference.bandwidth": 250.0},
    {"reference.mode": "external"},
    {"control.u_min": -2e-2, "control.u_max": 2e-2},  # clipped: the saturation rule
    {"control.k": 4.0, "estimator.gain": 0.02, "scaling.u_scale": 2.0, "filter.theta": 0.003},
    # the paper's gradient law, no prior model, Levant's differentiator (version 0.1)
    {"estimator.law": "gradient", "estimator.gain": 0.01, "estimator.ell": 1.0},
    {
        "estimator.a_over_b_init[1]": 0.0,
        "estimator.a_over_b_init[2]": 0.0,
        "estimator.a_over_b_init[3]": 0.0,
        "estimator.ridge": 1e-3,
    },
    {"differentiator.kind": "levant"},
    {"differentiator.kind": "levant", "estimator.law": "gradient", "estimator.gain": 0.01},
    {"differentiator.bandwidth": 800.0},
    # the projection from above: the prior 1/B_n is above the bound
    {"estimator.inv_b_max": 2e-7},
    # the projection acts: the initial 1/B_n is below the bound
    {"estimator.inv_b_min": 3e-7},
]


@pytest.mark.parametrize(
    "overrides", VARIANTS, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items())
)
def test_controller_variants_back_to_back(make, recorded, overrides):
    """Every option of the core, the same numbers (0.2 s of the tracking scenario)."""
    y, r = (a[:2000] for a in recorded["tracking"])
    t = H * np.arange(len(y))
    ders = np.column_stack([0.1 * np.cos(t), -0.1 * np.sin(t), -0.1 * np.cos(t)])
    external = overrides.get("reference.mode") == "external"
    values = {v.name: v.start for v in controller_spec().variables}
    core = MTNController(
        params=parameters_from_values({**values, **overrides}, ControllerStructure())
    )
    python_out = np.empty((len(y), len(EXACT) + len(CLOSE) + 1))
    for k in range(len(y)):
        core.step(y[k], r[k], tuple(ders[k]) if external else None)
        o = core.outputs
        python_out[k] = (
            *o.z_hat,
            *o.x_d,
            o.e,
            o.nu,
            o.u,
            o.inv_b_hat,
            o.a_over_b_hat,
            o.w_norm,
            o.saturated,
        )
    ctrl = make("MTNController", 2)
    assert ctrl.initialize(**overrides) == 0
    inputs = {"y": y, "y_ref": r}
    if external:
        inputs.update({f"y_ref_der[{i + 1}]": ders[:, i] for i in range(3)})
    native_out = ctrl.run(inputs, EXACT + CLOSE)
    gradient = overrides.get("estimator.law") == "gradient"
    _assert_back_to_back(
        native_out, python_out[:, :-1], "estimator_gradient" if gradient else "estimator"
    )
    if "control.u_max" in overrides:
        assert python_out[:, -1].any()  # the limits were reached
        clipped = python_out[:, -1] == 1.0
        # where the core clipped, the native u is the same limit: both are the limit itself
        assert np.array_equal(native_out[clipped, len(EXACT)], python_out[clipped, len(EXACT)])


@VERSIONS
def test_plant_steps_like_the_python_plant(make, version):
    rng = np.random.default_rng(3)
    plant, reference = make("HydraulicServo", version), HydraulicServo()
    assert plant.initialize() == 0
    native, python = [], []
    for h in [1e-4] * 300 + [1e-3] * 100 + [2e-2] * 50 + [3.7e-4] * 50:
        u = 6e-5 * rng.standard_normal()
        plant.set(u=u)
        assert plant.step(0.0, h) == 0
        reference.step(u, h)
        native.append(plant.get(["x[1]", "x[2]", "x[3]", "y"]))
        python.append([*reference.state, reference.output])
    native_, python_ = np.array(native), np.array(python)
    for j, name in enumerate(("x[1]", "x[2]", "x[3]", "y")):
        assert_agrees("plant", native_[:, j], python_[:, j], label=name)


def _linalg_library(tmp_path: Path) -> ctypes.CDLL:
    lib = compile_library(
        [SOURCE_DIR / "linalg.c"],
        [SOURCE_DIR],
        tmp_path / "linalg.so",
        extra_flags=["-fvisibility=default"],
    )
    dll = ctypes.CDLL(str(lib))
    dll.linalg_expm.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    return dll


def _prefilter_exponent(order: int, bandwidth: float, h: float) -> NDArray[np.float64]:
    coeffs = hurwitz_from_pole(order + 1, bandwidth)
    em = np.zeros((order + 1, order + 1))
    em[: order - 1, 1:order] = np.eye(order - 1)
    em[order - 1, :order] = [-c for c in coeffs]
    em[order - 1, order] = bandwidth**order
    return h * em


def test_expm_agrees_with_scipy(tmp_path):
    dll = _linalg_library(tmp_path)

    def c_expm(a: NDArray[np.float64]) -> NDArray[np.float64]:
        a = np.ascontiguousarray(a)
        e = np.empty_like(a)
        assert dll.linalg_expm(a.shape[0], a.ctypes.data, e.ctypes.data) == 0
        return e

    # the matrices the FMUs use (Pade degrees 3 .. 13, with and without scaling), normwise
    a, b = HydraulicParameters().state_space()
    plant = np.zeros((4, 4))
    plant[:3, :3], plant[:3, 3] = a, b
    for h in (1e-5, 1e-4, 1e-3, 1e-2, 0.1):
        assert_agrees("expm", c_expm(h * plant), expm(h * plant), label=f"plant h={h}")
    # the prefilters: orders 1 .. 8 (the default n + 1 for n = 1 .. 5, and more), w h up to 5
    for order in range(1, 9):
        for bandwidth in (50.0, 400.0, 5000.0):
            for h in (1e-5, 1e-4, 1e-3):
                m = _prefilter_exponent(order, bandwidth, h)
                # entries up to w^m h: from order 7 or w h > 0.5 the two roundings part
                scaled = order > 6 or bandwidth * h > 0.5
                quantity = "expm_badly_scaled" if scaled else "expm"
                label = f"prefilter {order}, w h = {bandwidth * h:g}"
                assert_agrees(quantity, c_expm(m), expm(m), label=label)


# --------------------------------------------------------------------------------------
# bad input, in C
# --------------------------------------------------------------------------------------


def _python_parameter_message(overrides: dict[str, Any], structure=None) -> str:
    structure = structure or ControllerStructure()
    values = {v.name: v.start for v in controller_spec(structure).variables}
    values.update(overrides)
    with pytest.raises(ValueError) as exc:
        parameters_from_values(values, structure)
    return f"invalid parameters: {exc.value}"


BAD_PARAMETERS = [
    {"sample_time": math.inf},
    {"sample_time": -1e-4},
    {"differentiator.L": 0.0},
    {"reference.bandwidth": math.nan},
    {"reference.order": 9},
    {"reference.order": 2},
    {"filter.theta": 0.0},
    {"filter.theta": -0.005},
    {"filter.order": 4},
    {"estimator.beta_f": -1.0},
    {"estimator.gamma": math.inf},
    {"estimator.ell": 0.0},
    {"estimator.gain": 1e3},
    {"estimator.w_norm_max": math.nan},
    {"estimator.beta_s": -1.0},
    {"estimator.inv_b_init": math.inf},
    {"estimator.ridge": 0.0},
    {"estimator.inv_b_min": -1e-7},
    {"estimator.law": "least_squares", "estimator.gain": 30.0},
    {"control.k": -2.0},
    {"control.Lambda[1]": math.nan},
    {"control.Lambda[2]": -600.0},
    {"control.Lambda[1]": 0.0},
    {"control.u_min": math.nan},
    {"control.u_max": math.nan},
    {"control.u_min": 1.0, "control.u_max": 0.5},
    {"scaling.z_scale[3]": 0.0},
    {"scaling.u_scale": -1.0},
    {"approximator.rbf_width": 0.0},
    {"approximator.rbf_span": math.inf},
    {"approximator.bp_init": -0.5},
    {"approximator.bp_rate": -1.0},
    {"approximator.bp_seed": -1},
    {"filter.theta": -1.0, "control.k": -1.0},  # the first in the Python order is reported
]


@pytest.mark.parametrize("overrides", BAD_PARAMETERS, ids=lambda o: ",".join(o))
def test_invalid_parameter_is_the_python_message(make, overrides):
    expected = _python_parameter_message(overrides)
    ctrl = make("MTNController", 2)
    assert ctrl.initialize(**overrides) == ERROR
    assert (ERROR, "logStatusError", expected) in ctrl.records
    # every step is refused with the reason; the host goes on
    assert ctrl.step(0.0) == ERROR
    assert ctrl.records[-1] == (ERROR, "logStatusError", "step refused: " + expected)
    assert ctrl.get(["u"]) == [0.0]


@VERSIONS
def test_an_enumeration_takes_only_its_items(make, version):
    """Every enumeration parameter (the former String choices): an integer outside its
    items is refused by the set call itself (error, the items logged, the value not taken,
    so the initialisation that follows succeeds with the start value); each item is taken.
    (An item given by name is mapped by the hosts: ``tests/test_toolchains.py``.)"""
    function = "fmi2SetInteger" if version == 2 else "fmi3SetInt64"
    for var in controller_spec().variables:
        if not var.items:
            continue
        ctrl = make("MTNController", version)
        ctrl.initialize()
        items = ", ".join(f"{number} ('{item}')" for item, number in var.item_values())
        setter = "setInteger" if version == 2 else "setInt64"
        for value in (0, len(var.items) + 1):  # past the hosts' own check, to the FMU
            assert ctrl.call(setter, [ctrl.vr[var.name]], [value]) == ERROR, var.name
            assert ctrl.records[-1] == (
                ERROR,
                "logStatusError",
                f"{function}: {var.name} (valueReference {ctrl.vr[var.name]}) is an "
                f"enumeration: {value} is not one of its items {items}; ignored",
            )
        fixed = var.variability == "fixed"  # after initialisation: refused as fixed
        for _, number in var.item_values():
            assert ctrl.set(**{var.name: number}) == (ERROR if fixed else 0), var.name
        assert ctrl.step(0.0) == 0, var.name


@pytest.mark.parametrize("overrides", BAD_PARAMETERS[::6], ids=lambda o: ",".join(o))
def test_invalid_parameter_fmi3(make, overrides):
    ctrl = make("MTNController", 3)
    assert ctrl.initialize(**overrides) == ERROR
    assert (ERROR, "logStatusError", _python_parameter_message(overrides)) in ctrl.records


@pytest.mark.parametrize(
    "overrides", [{"m": 0.0}, {"C_t": -4e-13}, {"chi": math.inf}, {"omega": math.nan}]
)
@VERSIONS
def test_invalid_plant_parameter(make, overrides, version):
    values = {
        f.name: getattr(HydraulicParameters(), f.name)
        for f in dataclasses.fields(HydraulicParameters)
    }
    values.update(overrides)
    with pytest.raises(ValueError) as exc:
        HydraulicParameters(**values)
    plant = make("HydraulicServo", version)
    assert plant.initialize(**overrides) == ERROR
    assert (ERROR, "logStatusError", f"invalid parameters: {exc.value}") in plant.records


@VERSIONS
def test_non_finite_input_is_discarded_and_the_state_untouched(make, recorded, version):
    y, r = recorded["step"]
    ctrl, twin = make("MTNController", version), make("MTNController", version)
    assert ctrl.initialize() == 0 and twin.initialize() == 0
    first = ctrl.run({"y": y[:200], "y_ref": r[:200]}, CLOSE)
    twin.run({"y": y[:200], "y_ref": r[:200]}, CLOSE)
    for bad in (math.nan, math.inf):
        ctrl.set(y=bad, y_ref=1.0)
        assert ctrl.step(200 * H) == DISCARD
        status, category, message = ctrl.records[-1]
        assert (status, category) == (DISCARD, "logStatusDiscard")
        assert message == f"step at t={200 * H!r} refused: non-finite input: {bad!r}, 1.0"
    # outputs still those of the last good step, and the run goes on as if nothing happened
    assert ctrl.get(CLOSE) == list(first[-1])
    rest = {"y": y[200:400], "y_ref": r[200:400]}
    assert np.array_equal(ctrl.run(rest, CLOSE, 200), twin.run(rest, CLOSE, 200))


@VERSIONS
def test_plant_refuses_a_non_finite_input(make, version):
    plant = make("HydraulicServo", version)
    assert plant.initialize() == 0
    plant.set(u=math.nan)
    assert plant.step(0.0) == DISCARD
    assert plant.records[-1] == (
        DISCARD,
        "logStatusDiscard",
        "step at t=0.0 refused: non-finite input u = nan",
    )
    plant.set(u=1e-4)
    assert plant.step(0.0) == 0


@VERSIONS
def test_diverging_state_is_discarded_then_reset(make, recorded, version):
    y, r = recorded["step"]
    core = MTNController(
        params=parameters_from_values(
            {
                **{v.name: v.start for v in controller_spec().variables},
                "estimator.w_norm_max": 1e-3,
            },
            ControllerStructure(),
        )
    )
    with pytest.raises(ControllerDivergedError) as exc:
        core.step(y[0], r[0])
    ctrl = make("MTNController", version)
    assert ctrl.initialize(**{"estimator.w_norm_max": 1e-3}) == 0
    ctrl.set(y=y[0], y_ref=r[0])
    assert ctrl.step(0.0) == DISCARD
    assert ctrl.records[-1][2] == f"step at t=0.0 refused: {exc.value}"
    assert ctrl.step(H) == DISCARD
    assert ctrl.records[-1][2].endswith("controller diverged earlier: reset or restore it")
    # the host resets the instance and runs it again with sound parameters
    assert ctrl.call("reset") == 0
    assert ctrl.initialize() == 0
    assert ctrl.run({"y": y[:50], "y_ref": r[:50]}, ["u"]).shape == (50, 1)


@VERSIONS
def test_a_finer_communication_step_samples_once_per_sample_time(make, recorded, version):
    """Steps of h / 5: the step at each sample instant takes the sample, the others hold
    the outputs and do not read the inputs; a step longer than h is refused."""
    y, r = recorded["step"]
    ctrl = make("MTNController", version)
    assert ctrl.initialize() == 0
    core = MTNController()
    z_names = [f"z_hat[{i}]" for i in range(1, 5)]
    native, python = [], []
    for k in range(20):
        for j in range(5):
            ctrl.set(y=y[k] + j, y_ref=r[k])  # read only at j = 0, the sample instant
            assert ctrl.step((5 * k + j) * H / 5, H / 5) == 0
            if j == 0:
                core.step(y[k], r[k])
            native.append(ctrl.get([*z_names, "u"]))
            python.append([*core.outputs.z_hat, core.outputs.u])
    # two implementations (tests/agreement.py); the holding steps change nothing
    for j, name in enumerate([*z_names, "u"]):
        quantity = "estimator" if name == "u" else "observer"
        assert_agrees(quantity, np.array(native)[:, j], np.array(python)[:, j], label=name)
    assert ctrl.step(100 * H, 1.5 * H) == DISCARD
    assert ctrl.records[-1][2] == (
        f"step at t={100 * H!r} refused: {coarse_step_message(1.5 * H, H)}"
    )


@VERSIONS
def test_tunable_parameters_retune_between_steps(make, recorded, version):
    y, r = recorded["step"]
    ctrl = make("MTNController", version)
    assert ctrl.initialize() == 0
    core = MTNController()
    for k in range(300):
        core.step(y[k], r[k])
    ctrl.run({"y": y[:300], "y_ref": r[:300]}, ["u"])
    # a valid change: applied before the next step, the state kept
    values = {v.name: v.start for v in controller_spec().variables}
    assert ctrl.set(**{"control.k": 3.0}) == 0
    core.set_parameters(parameters_from_values({**values, "control.k": 3.0}, core.structure))
    native_out = ctrl.run({"y": y[300:600], "y_ref": r[300:600]}, EXACT + CLOSE, 300)
    python_out, _ = _python_outputs(y[300:600], r[300:600], core)
    whole, _ = _python_outputs(y[:600], r[:600])  # the peaks of the run so far
    _assert_back_to_back(native_out, python_out, peaks=np.max(np.abs(whole), axis=0))
    # an invalid one: the step is refused, the old parameters stay; fixing it goes on
    ctrl.set(**{"filter.theta": -1.0})
    ctrl.set(y=y[600], y_ref=r[600])
    assert ctrl.step(600 * H) == DISCARD
    assert ctrl.records[-1] == (
        DISCARD,
        "logStatusDiscard",
        "step refused: invalid parameters: filter.theta must be a finite number > 0, got -1.0",
    )
    ctrl.set(**{"filter.theta": 0.005})
    assert ctrl.step(600 * H) == 0
    # a fixed parameter cannot change after initialisation
    assert ctrl.set(sample_time=2e-4) == ERROR
    assert ctrl.records[-1][2].endswith(
        "sample_time (valueReference 20) is a fixed parameter: set it before initialisation "
        "(or reset the FMU); ignored"
    )


# --------------------------------------------------------------------------------------
# FMU state
# --------------------------------------------------------------------------------------


def test_state_round_trip_fmi2_continues_bit_for_bit(make, recorded):
    _, r = recorded["tracking"]
    ctrl, plant = make("MTNController", 2), make("HydraulicServo", 2)
    assert ctrl.initialize() == 0 and plant.initialize() == 0

    def loop(k0: int, count: int) -> list[tuple[float, ...]]:
        out = []
        for k in range(k0, k0 + count):
            ctrl.set(y=plant.get(["y"])[0], y_ref=r[k])
            ctrl.step(k * H)
            u = ctrl.get(["u", "nu", "w_norm"])
            plant.set(u=u[0])
            plant.step(k * H)
            out.append((*u, *plant.get(["x[1]", "x[2]", "x[3]"])))
        return out

    loop(0, 300)
    saved = (ctrl.slave.getFMUstate(), plant.slave.getFMUstate())
    first = loop(300, 200)
    ctrl.slave.setFMUstate(saved[0])
    plant.slave.setFMUstate(saved[1])
    assert loop(300, 200) == first
    blobs = [f.slave.serializeFMUstate(s) for f, s in zip((ctrl, plant), saved, strict=True)]
    restored = [f.slave.deSerializeFMUstate(b) for f, b in zip((ctrl, plant), blobs, strict=True)]
    ctrl.slave.setFMUstate(restored[0])
    plant.slave.setFMUstate(restored[1])
    assert loop(300, 200) == first
    for f, s, q in zip((ctrl, plant), saved, restored, strict=True):
        f.slave.freeFMUstate(s)
        f.slave.freeFMUstate(q)
    # a state of another FMU is refused, not crashed on
    assert ctrl.call("deSerializeFMUstate", b"not a state") == ERROR


def test_state_round_trip_fmi3(make, recorded):
    y, r = recorded["step"]
    ctrl = make("MTNController", 3)
    assert ctrl.initialize() == 0
    ctrl.run({"y": y[:300], "y_ref": r[:300]}, ["u"])
    assert ctrl.get(["time"])[0] == pytest.approx(300 * H, rel=1e-12)  # the independent variable
    state = ctrl.slave.getFMUState()
    blob = ctrl.slave.serializeFMUState(state)
    first = ctrl.run({"y": y[300:500], "y_ref": r[300:500]}, CLOSE, 300)
    ctrl.slave.setFMUState(ctrl.slave.deserializeFMUState(blob))
    assert np.array_equal(ctrl.run({"y": y[300:500], "y_ref": r[300:500]}, CLOSE, 300), first)
    ctrl.slave.freeFMUState(state)


def test_python_core_continues_from_the_native_state(make, recorded):
    """The serialised native state is a ControllerState: the Python core takes over."""
    y, r = recorded["step"]
    ctrl = make("MTNController", 2)
    assert ctrl.initialize() == 0
    ctrl.run({"y": y[:1000], "y_ref": r[:1000]}, ["u"])
    core = MTNController()
    core.set_state(ControllerState.from_bytes(ctrl.portable_state()))
    native_out = ctrl.run({"y": y[1000:1500], "y_ref": r[1000:1500]}, EXACT + CLOSE, 1000)
    python_out, _ = _python_outputs(y[1000:1500], r[1000:1500], core)
    # relative to the peaks of the whole run: after 0.1 s x_d' is round-off (1e-15 of its
    # peak), which the two roundings of the prefilter leave at different last bits
    whole, _ = _python_outputs(y[:1500], r[:1500])
    _assert_back_to_back(native_out, python_out, peaks=np.max(np.abs(whole), axis=0))


def test_instances_are_independent(make, recorded):
    y, r = recorded["step"]
    a, b, solo = (make("MTNController", 2) for _ in range(3))
    for inst in (a, b, solo):
        assert inst.initialize() == 0
    out_a, out_b = [], []
    for k in range(300):  # interleaved, with different inputs
        a.set(y=y[k], y_ref=r[k])
        b.set(y=0.5 * y[k], y_ref=0.5)
        a.step(k * H)
        b.step(k * H)
        out_a.append(a.get(["u"])[0])
        out_b.append(b.get(["u"])[0])
    alone = solo.run({"y": y[:300], "y_ref": r[:300]}, ["u"])[:, 0]
    assert np.array_equal(np.array(out_a), alone)
    assert not np.array_equal(np.array(out_b), alone)


# --------------------------------------------------------------------------------------
# other structures: n and t are build options
# --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_other_order_and_degree_through_main(tmp_path, capsys):
    assert (
        main(["--output-dir", str(tmp_path), "--order", "2", "--degree", "2", "--fmi-version", "2"])
        == 0
    )
    printed = capsys.readouterr().out.split()
    path = Path(printed[0])
    assert path.name == "MTNController-native-fmi2.fmu" and len(printed) == 2
    assert validate_fmu(str(path)) == []
    structure = ControllerStructure(n=2, t=2)
    md = read_model_description(str(path))
    assert [v.name for v in md.modelVariables] == [
        v.name for v in controller_spec(structure).variables
    ]
    ctrl = Native(path, Path(extract(str(path), unzipdir=tmp_path / "x")))
    try:
        assert ctrl.initialize() == 0
        t = H * np.arange(2000)
        y = 1.0 - np.exp(-t / 0.02) + 1e-3 * np.sin(300 * t)
        r = np.ones_like(t)
        names = ["z_hat[1]", "z_hat[2]", "z_hat[3]", "x_d[1]", "x_d[3]", "u", "w_norm"]
        native_out = ctrl.run({"y": y, "y_ref": r}, names)
        core = MTNController(structure)
        python_out = []
        for k in range(len(t)):
            core.step(y[k], r[k])
            o = core.outputs
            python_out.append((*o.z_hat, o.x_d[0], o.x_d[2], o.u, o.w_norm))
        python_out = np.array(python_out)
        for j, name in enumerate(names):
            quantity = "estimator" if name in CLOSE else "observer"
            assert_agrees(quantity, native_out[:, j], python_out[:, j], label=name)
    finally:
        ctrl.free()
    assert main(["--output-dir", str(tmp_path), "--order", "9"]) == 1
    assert "n must be an integer" in capsys.readouterr().err


@pytest.mark.parametrize("n, t", [(1, 2), (5, 1)])
def test_smallest_and_largest_order_fmi3(tmp_path, n, t):
    structure = ControllerStructure(n=n, t=t)
    path = build_native_fmu(controller_model(structure), tmp_path, 3)
    ctrl = Native(path, Path(extract(str(path), unzipdir=tmp_path / "x")))
    try:
        assert ctrl.initialize() == 0
        time_ = H * np.arange(1500)
        # open loop (no plant): a y whose derivatives up to the 5th start at zero, so that
        # the observer of order n = 5 does not ring on a kink at t = 0
        y = 1e-3 * np.sin(300 * time_) * (1 - np.exp(-time_ / 0.02)) ** 6
        names = [f"z_hat[{i}]" for i in range(1, n + 2)] + ["u"]
        native_out = ctrl.run({"y": y, "y_ref": np.ones_like(y)}, names)
        core = MTNController(structure)
        python_out = []
        for yk in y:
            core.step(yk, 1.0)
            python_out.append((*core.outputs.z_hat, core.outputs.u))
        python_out = np.array(python_out)
        for j, name in enumerate(names):
            quantity = "estimator" if name == "u" else "observer"
            assert_agrees(quantity, native_out[:, j], python_out[:, j], label=name)
    finally:
        ctrl.free()


# --------------------------------------------------------------------------------------
# without Python: a C host, and valgrind
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    """The C host; with the sanitised FMUs (see conftest.py), built with ASan and UBSan too,
    on the shared ASan runtime the FMUs use."""
    sanitized = bool(os.environ.get(SANITIZED_NATIVE))
    flags = ["-g"]
    compiler = None
    if sanitized:
        compiler = shutil.which("clang")
        runtime = asan_runtime(compiler)
        flags += [*SANITIZER_FLAGS, f"-Wl,-rpath,{runtime.parent}"]
    try:
        return compile_host(tmp_path_factory.mktemp("host"), LINUX64, flags, compiler)
    except ToolchainMissingError as exc:
        pytest.skip(str(exc))


def _host_command(host: Path, unzipped, version: int, steps: int) -> list[str]:
    controller, plant = unzipped[("MTNController", version)], unzipped[("HydraulicServo", version)]
    return [str(host), *host_arguments(controller, plant, LINUX64, steps, H)]


@VERSIONS
def test_runs_in_a_host_without_python(host, unzipped, make, version):
    steps = 2000
    result = subprocess.run(
        _host_command(host, unzipped, version, steps), capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = parse_host_output(result.stdout)
    assert report.passed and len(report.loops) == 1
    (loop,) = report.loops
    assert loop.checks["no Python library in the process"] and loop.passed
    assert "non-finite input: nan, 1.0" in result.stderr
    y_host, u_host = loop.final_y, loop.final_u
    # the same loop through FMPy in this process: the same numbers
    ctrl, plant = make("MTNController", version), make("HydraulicServo", version)
    assert ctrl.initialize() == 0 and plant.initialize() == 0
    for k in range(steps):
        ctrl.set(y=plant.get(["y"])[0], y_ref=1.0)
        ctrl.step(k * H)
        u = ctrl.get(["u"])[0]
        plant.set(u=u)
        plant.step(k * H)
    assert (plant.get(["y"])[0], u) == (y_host, u_host)
    # and close to the pure-Python loop (the chattering observer amplifies last bits)
    ref = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), steps * H)
    assert abs(y_host - ref["y"][steps]) < 1e-6


@VERSIONS
def test_no_memory_errors_under_valgrind(host, unzipped, version):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    if os.environ.get(SANITIZED_NATIVE):
        pytest.skip("valgrind does not run sanitised builds (ASan checks them instead)")
    command = [valgrind, "--error-exitcode=1", "--leak-check=full", "-q"]
    command += _host_command(host, unzipped, version, 200)
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip().endswith("PASSED")
    assert "ERROR SUMMARY" not in result.stderr or "0 errors" in result.stderr


def test_native_and_python_closed_loops_agree(native, hydraulic_step):
    """The native controller and plant FMUs through ``cosimulate`` against the pure-Python
    loop, the 10 s unit step: the default design is smooth (no sign function), so the last
    bits in which the C Cholesky and LAPACK's dposv differ stay last bits (measured: 2.5e-14
    in y at most; the robustness issue's target, a separate bound below: 1e-8)."""
    result = cosimulate(
        native[("MTNController", 2)],
        native[("HydraulicServo", 2)],
        StepReference(1.0),
        10.0,
        H,
        record_controller=("u", "inv_b_hat"),
    )
    gap = assert_agrees("closed_loop_y", result["y"], hydraulic_step["y"], scale=1.0, label="y")
    assert_agrees("closed_loop", result["u"], hydraulic_step["u"], label="u")
    assert gap <= 1e-8  # the robustness issue's target


def test_native_readme_agreement_figures(native, hydraulic_step, hydraulic_sine):
    """The native README's agreement table (``python -m examples.native_agreement``), the
    package defaults: open loop and closed loop, both scenarios in full, FMI 2.0 and 3.0.

    The README's figures were measured on one machine (an Intel Xeon: open loop, the
    observer, ``x_d`` and ``nu`` bit for bit, the rest at most 6.4e-13 of the peak; closed
    loop, ``y`` to 2.5e-14, the rest to 6.3e-12 of the peak). Those are the last bits in
    which the C code and NumPy/LAPACK round differently, so they depend on the build, the
    BLAS kernel and the CPU (on an AMD EPYC the observer differs by 2.2e-16): what is
    asserted, for the figures measured now and for those the README shows, are the
    cross-implementation tolerances of ``agreement.TOLERANCES``, which a changed
    computation does not meet (one part in a million of ``control.k`` moves ``y`` by 3e-9:
    ``tests/test_regress.py``)."""
    from examples.native_agreement import compared_outputs, scenario_rows, table

    found = []
    for scenario, loop, versions in (
        ("step", hydraulic_step, (2, 3)),
        ("tracking", hydraulic_sine, (2,)),  # FMI 3.0: the same model.c, shown by the step
    ):
        rows = scenario_rows(native, scenario, loop, versions)
        if len(versions) == 2:
            assert [r.figures for r in rows[:2]] == [r.figures for r in rows[2:]]
        open_, closed = rows[:2]
        _check_agreement_figures(open_.figures, closed.figures, compared_outputs(3)[:6])
        found += rows
    # the table as the script prints it now, and the README's (one machine's) figures
    readme = Path(__file__).resolve().parent.parent / "controller_fmu" / "native" / "README.md"
    printed = table(found).splitlines()
    shown = [line for line in readme.read_text("utf-8").splitlines() if line.startswith("| ")]
    for line in printed[2:]:
        title = line.split(" | ")[:2]
        match = [s for s in shown if s.split(" | ")[:2] == title]
        assert match, line
        for cells in (line, match[0]):
            figures = [float(c) for c in cells.strip("| ").split(" | ")[3:] if c != "(fed)"]
            kind = "open" if "open loop" in cells else "closed"
            limit = TOLERANCES["estimator" if kind == "open" else "closed_loop"].limit
            assert max(figures) <= limit, cells


def _check_agreement_figures(
    open_: dict[str, float], closed: dict[str, float], observer: Sequence[str]
) -> None:
    """The native README's figures within the cross-implementation tolerances."""
    for name in observer:  # z_hat[1..4], x_d[1], nu
        assert open_[name] <= TOLERANCES["observer"].limit, (name, open_)
    for name in ("u", "inv_b_hat", "a_over_b_hat", "w_norm"):
        assert open_[name] <= TOLERANCES["estimator"].limit, (name, open_)
    assert closed["y"] <= TOLERANCES["closed_loop_y"].limit, closed
    assert max(closed.values()) <= TOLERANCES["closed_loop"].limit, closed


def test_serialised_state_sizes(native):
    """The native README's sizes (``python -m examples.native_agreement --state-sizes``):
    the controller's serialised state with the defaults, 123 values of its ControllerState
    among them, and the plant's."""
    from examples.native_agreement import state_sizes

    sizes = state_sizes(native)
    assert sizes == {
        ("MTNController", 2): 1582,
        ("HydraulicServo", 2): 262,
        ("MTNController", 3): 1582,
        ("HydraulicServo", 3): 262,
    }
    assert MTNController().layout.size == 123
