"""Shared fixtures: the scenarios of the paper at the default tuning, run once per session;
the FMUs, built once per session. And the layer markers: every test carries one of
``core``, ``fmu``, ``cosim``, ``studies`` (:data:`LAYER_OF_MODULE`, or its own marker), so
that ``python -m pytest -m core`` runs the pure-Python layer alone."""

from __future__ import annotations

import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from mtn_fmu import MTNController, SineReference, StepReference, simulate_closed_loop
from plant_models import HydraulicServo

#: The layer each test module exercises (what it needs to run: NumPy only, built FMUs
#: in-process or through FMPy, a co-simulation master, a whole study). A test that
#: exercises another layer than its module's carries that layer's marker itself.
LAYER_OF_MODULE = {
    "test_agreement": "core",
    "test_approximators": "core",
    "test_basis": "core",
    "test_closed_loop": "core",
    "test_controller": "core",
    "test_differentiator": "core",
    "test_estimator": "core",
    "test_figures": "core",
    "test_layers": "core",
    "test_metrics": "core",
    "test_outputs": "core",
    "test_paper_tuning": "core",
    "test_plants": "core",
    "test_plotting": "core",
    "test_readme": "core",
    "test_shaping": "core",
    "test_c_plant_fmu": "fmu",
    "test_example_plants": "fmu",
    "test_fmu": "fmu",
    "test_fmu_errors": "fmu",
    "test_hostile_files": "cosim",
    "test_model_exchange": "fmu",
    "test_native_fmu": "fmu",
    "test_native_robustness": "fmu",
    "test_shaping_native": "fmu",
    "test_windows": "fmu",
    "test_cli": "cosim",
    "test_cli_answers": "cosim",
    "test_cosim_faults": "cosim",
    "test_libcosim": "cosim",
    "test_me_tools": "cosim",
    "test_native_loop": "cosim",
    "test_native_me": "cosim",
    "test_toolchains": "cosim",
    "test_examples": "studies",
    "test_faults": "studies",
    "test_margins": "studies",
    "test_paper_regression": "studies",
    "test_regress": "studies",
    "test_regress_gate": "studies",
    "test_regress_faults": "studies",
    "test_sweep": "studies",
    "test_tune": "studies",
    "test_tune_fail_fast": "studies",
}
LAYERS = ("core", "fmu", "cosim", "studies")


def pytest_collection_modifyitems(config, items):
    """Give every test its layer marker; a test module missing from the table is an error
    (so that a new module is placed in a layer, not left out of every ``-m`` selection)."""
    for item in items:
        if any(item.get_closest_marker(layer) for layer in LAYERS):
            continue
        module = item.module.__name__.rpartition(".")[2]
        if module not in LAYER_OF_MODULE:
            raise pytest.UsageError(f"{module} has no layer: add it to LAYER_OF_MODULE")
        item.add_marker(LAYER_OF_MODULE[module])


@pytest.fixture(scope="session")
def hydraulic_step():
    """The unit step, 10 s, plant at rest: the paper's Table 1 scenario."""
    return simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), 10.0)


@pytest.fixture(scope="session")
def hydraulic_sine():
    """``y_ref = 1 + 0.1 sin t``, 20 s, plant at rest: the paper's Table 2 scenario."""
    return simulate_closed_loop(MTNController(), HydraulicServo(), SineReference(), 20.0)


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """``(controller_fmu, plant_fmu)`` built once per session with the default structure."""
    from mtn_fmu.build import build_all

    controller, plant = build_all(tmp_path_factory.mktemp("dist"))
    return controller, plant


@pytest.fixture(scope="session")
def c_plant_fmu(tmp_path_factory):
    """The C plant FMU (variables ``valve_cmd`` -> ``piston_pos``), compiled once."""
    from fmus.build_c_plant import build_c_plant_fmu

    return build_c_plant_fmu(tmp_path_factory.mktemp("cplant"))


#: Set (to a folder of sanitised native FMUs) by ``test_native_robustness.py`` for the run of
#: ``test_native_fmu.py``'s tests it makes in a subprocess with the ASan runtime preloaded.
SANITIZED_NATIVE = "MTN_FMU_SANITIZED_NATIVE"


def _by_key(paths) -> dict[tuple[str, int], Path]:
    from fmpy import read_model_description

    out = {}
    for path in paths:
        md = read_model_description(str(path))
        out[(md.coSimulation.modelIdentifier, int(md.fmiVersion[0]))] = Path(path)
    return out


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory) -> dict[tuple[str, int], Path]:
    """The four native FMUs, ``{(model identifier, FMI version): path}``: the release build
    with every platform whose compiler is here (``linux64``, and ``win64`` with MinGW-w64),
    or the sanitised FMUs in the folder ``$MTN_FMU_SANITIZED_NATIVE`` when it is set."""
    from mtn_fmu.build import build_native_fmus

    folder = os.environ.get(SANITIZED_NATIVE)
    if folder:
        return _by_key(sorted(Path(folder).glob("*.fmu")))
    return _by_key(build_native_fmus(tmp_path_factory.mktemp("native")))


@pytest.fixture(scope="session")
def native_unzipped(native_fmus, tmp_path_factory) -> dict[tuple[str, int], Path]:
    """The same, unzipped."""
    from fmpy import extract

    return {
        key: Path(extract(str(path), unzipdir=tmp_path_factory.mktemp(path.stem)))
        for key, path in native_fmus.items()
    }


@pytest.fixture(scope="session")
def sanitized_native_fmus(tmp_path_factory) -> dict[tuple[str, int], Path]:
    """The four native FMUs built with ASan and UBSan (clang); skipped without clang."""
    from controller_fmu.native.build import build_native_fmu, controller_model
    from plant_models.hydraulic_fmu import native_plant_model

    if shutil.which("clang") is None:
        pytest.skip("clang is not installed (.ci/run installs clang and libclang-rt-14-dev)")
    folder = tmp_path_factory.mktemp("sanitized")
    models = (controller_model(), native_plant_model())
    jobs = [(model, version) for version in (2, 3) for model in models]
    with ThreadPoolExecutor(max_workers=2) as pool:  # two compilers at a time
        paths = pool.map(lambda job: build_native_fmu(job[0], folder, job[1], sanitize=True), jobs)
        return _by_key(list(paths))
