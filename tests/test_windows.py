"""The Windows x64 binaries of the native FMUs: built by MinGW-w64, run under Wine.

What is checked, and the figures measured (Debian 12: MinGW-w64 10 with gcc 12.2, Wine 8.0):

* every native FMU carries ``binaries/win64/*.dll`` (FMI 2.0) or
  ``binaries/x86_64-windows/*.dll`` (FMI 3.0) beside the Linux binary, and FMPy's
  validation finds no problem with both platforms present; the same sources give the same
  DLL byte for byte;
* each DLL exports the FMI functions the Linux binary exports, nothing else, and imports
  only from ``KERNEL32.dll`` and ``msvcrt.dll`` (the C runtime of every Windows). Its maths
  (``pow``, ``exp``, ``log2``, ...) is MinGW-w64's static libm, linked in: the results do not
  depend on Wine's (or Windows') C runtime;
* the C host (``controller_fmu/native/host/fmu_host.c``), cross-compiled, runs under Wine in
  one process the paper's unit step (10 s, h = 1e-4) for FMI 2.0 and then 3.0, loading the
  DLLs with ``LoadLibrary``: its checks pass (state save/restore and serialisation bit for
  bit, a NaN measurement discarded) and its metrics agree with the same host on Linux:
  RMSE to 2.6e-16 relative, MAE and MAPE to 5.1e-13 relative, the final ``y`` to 1.5e-14
  (asserted: the tolerances ``windows_metrics`` and ``windows_final_y`` of
  ``tests/agreement.py``, which say what they stand on). MinGW-w64's ``pow`` and ``exp``
  round some arguments differently from glibc's (``benchmarks/bench_windows.py`` counts
  them: at most 1 ulp); the default design is smooth, so those last bits stay last bits. (The preset
  ``levant-v0.1``, ``bench_windows.py --preset levant-v0.1``: its chattering observer turns
  the first of them into a different trajectory, RMSE 9.2e-9, MAE 1.5e-4 relative, final
  y 5.5e-5.) The Linux figures are the native README's (``bench_windows.py`` prints its
  table): RMSE 0.027113073951464027, MAE 0.0010135009958688326, final y
  1.0000000711762276, pinned at 1e-6 relative (RMSE, MAE) and 1e-10 absolute (final y,
  far above the spread of builds and kernels, ``tests/agreement.py``).
"""

from __future__ import annotations

import re
import subprocess
import zipfile
from pathlib import Path

import pytest
from agreement import assert_agrees
from fmpy.validation import validate_fmu
from tools import missing, require_program

from controller_fmu.native.host_loop import HostReport, host_arguments, parse_host_output
from controller_fmu.native.toolchain import (
    LINUX64,
    WIN64,
    ToolchainMissingError,
    compile_host,
    fmi_headers,
)
from controller_fmu.native.wine import WineUnavailableError, wine_session
from mtn_fmu import StepReference
from mtn_fmu.build import main
from mtn_fmu.cosim import cosimulate
from mtn_fmu.paper import PAPER_TABLES, SCENARIOS

#: Wine and the win64 builds take minutes: the long tests (`python -m pytest -m slow`).
pytestmark = pytest.mark.slow

H = SCENARIOS["step"].step_size
STEPS = round(SCENARIOS["step"].stop_time / H)  # the full 10 s
IDENTIFIERS = ("MTNController", "HydraulicServo")
VERSIONS = (2, 3)
ALLOWED_IMPORTS = {"KERNEL32.dll", "msvcrt.dll"}


def _mingw() -> None:
    try:
        WIN64.find_compiler()
    except ToolchainMissingError as exc:
        missing(str(exc))


# --------------------------------------------------------------------------------------
# the binaries
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("identifier", IDENTIFIERS)
@pytest.mark.parametrize("version", VERSIONS)
def test_native_fmus_carry_linux_and_windows_binaries(native_fmus, identifier, version):
    _mingw()
    path = native_fmus[(identifier, version)]
    with zipfile.ZipFile(path) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
    assert binaries == sorted(p.binary(identifier, version) for p in (LINUX64, WIN64))
    assert validate_fmu(str(path)) == []


def test_windows_only_build_is_valid_and_reproducible(tmp_path, capsys):
    """``--platforms win64``: FMUs with the Windows binary only, still valid; built twice
    (in other temporary folders), the same DLL byte for byte."""
    _mingw()
    dlls = []
    for folder in (tmp_path / "a", tmp_path / "b"):
        args = ["--output-dir", str(folder), "--fmi-version", "3", "--platforms", "win64"]
        assert main(args) == 0
        assert "native binaries for win64\n" in capsys.readouterr().err
        for identifier in IDENTIFIERS:
            path = folder / f"{identifier}-native-fmi3.fmu"
            with zipfile.ZipFile(path) as z:
                binaries = [n for n in z.namelist() if n.startswith("binaries/")]
                assert binaries == [WIN64.binary(identifier, 3)]
                dlls.append(z.read(binaries[0]))
            assert validate_fmu(str(path)) == []
    assert dlls[:2] == dlls[2:]


def _objdump_sections(dll: Path) -> tuple[set[str], set[str]]:
    """``(imported DLLs, exported names)`` of a PE file, read with MinGW's objdump."""
    objdump = require_program("x86_64-w64-mingw32-objdump", "binutils-mingw-w64-x86-64")
    text = subprocess.run(
        [objdump, "-p", str(dll)], capture_output=True, text=True, check=True
    ).stdout
    imports = set(re.findall(r"^\s*DLL Name: (\S+)$", text, flags=re.M))
    table = text.split("[Ordinal/Name Pointer] Table", 1)
    exports = set(re.findall(r"^\s*\[\s*\d+\] (\w+)$", table[1].split("\n\n")[0], flags=re.M))
    return imports, exports


def _linux_exports(library: Path) -> set[str]:
    nm = require_program("nm", "binutils")
    text = subprocess.run(
        [nm, "-D", "--defined-only", str(library)], capture_output=True, text=True, check=True
    ).stdout
    return {line.split()[-1] for line in text.splitlines() if line.strip()}


def _declared_fmi_functions(version: int) -> set[str]:
    header = (fmi_headers() / f"fmi{version}Functions.h").read_text()
    declaration = rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+);"
    return set(re.findall(declaration, header))


@pytest.mark.parametrize("identifier", IDENTIFIERS)
@pytest.mark.parametrize("version", VERSIONS)
def test_dlls_export_only_fmi_functions_and_import_only_the_c_runtime(
    native_unzipped, identifier, version
):
    _mingw()
    folder = native_unzipped[(identifier, version)]
    imports, exports = _objdump_sections(folder / WIN64.binary(identifier, version))
    assert imports == ALLOWED_IMPORTS
    linux = _linux_exports(folder / LINUX64.binary(identifier, version))
    assert exports == linux
    assert exports <= _declared_fmi_functions(version)
    assert f"fmi{version}DoStep" in exports
    assert len(exports) == {2: 34, 3: 75}[version]  # the native README


# --------------------------------------------------------------------------------------
# under Wine: the C host loads the DLLs and co-simulates the paper's step
# --------------------------------------------------------------------------------------


def _loops(native_unzipped, target) -> list[str]:
    args: list[str] = []
    for version in VERSIONS:
        controller = native_unzipped[("MTNController", version)]
        plant = native_unzipped[("HydraulicServo", version)]
        args += host_arguments(controller, plant, target, STEPS, H)
    return args


@pytest.fixture(scope="module")
def linux_run(native_unzipped, tmp_path_factory) -> HostReport:
    """The host on Linux, the full step, FMI 2.0 then 3.0."""
    try:
        host = compile_host(tmp_path_factory.mktemp("host_linux"), LINUX64)
    except ToolchainMissingError as exc:
        pytest.skip(str(exc))
    result = subprocess.run(
        [str(host), *_loops(native_unzipped, LINUX64)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return parse_host_output(result.stdout)


@pytest.fixture(scope="module")
def windows_run(native_unzipped, tmp_path_factory) -> tuple[HostReport, str]:
    """The cross-compiled host under Wine, one process: ``(report, stderr)``."""
    _mingw()
    host = compile_host(tmp_path_factory.mktemp("host_windows"), WIN64)
    try:
        with wine_session() as wine:
            result = wine.run([host, *_loops(native_unzipped, WIN64)], timeout=300)
    except WineUnavailableError as exc:
        missing(str(exc))
    assert result.returncode == 0, result.stdout + result.stderr
    return parse_host_output(result.stdout), result.stderr


def test_windows_host_passes_its_checks_under_wine(windows_run):
    report, stderr = windows_run
    assert report.passed
    assert [(loop.fmi_version, loop.steps) for loop in report.loops] == [(2, STEPS), (3, STEPS)]
    for loop in report.loops:
        assert loop.passed, loop.checks
        assert loop.checks["restored state continues bit for bit"]
        assert loop.checks["deserialised state continues bit for bit"]
        assert loop.checks["non-finite y gives discard"]
        assert loop.checks["no Python library in the process"]
    assert stderr.count("non-finite input: nan, 1.0") == len(VERSIONS)


def test_fmi2_and_fmi3_give_the_same_loop_on_each_platform(linux_run, windows_run):
    for report in (linux_run, windows_run[0]):
        fmi2, fmi3 = ((loop.final_y, loop.final_u, loop.metrics) for loop in report.loops)
        assert fmi2 == fmi3


def test_windows_metrics_agree_with_linux(linux_run, windows_run):
    for linux, windows in zip(linux_run.loops, windows_run[0].loops, strict=True):
        lm, wm = linux.metrics, windows.metrics
        # another libm (msvcrt's under Wine), so a cross-implementation tolerance
        for field in ("rmse", "mae", "mape"):
            assert_agrees("windows_metrics", getattr(wm, field), getattr(lm, field), label=field)
        assert_agrees("windows_final_y", windows.final_y, linux.final_y, 1.0, label="final y")


def test_linux_host_metrics_are_the_projects(linux_run, native_fmus):
    """The host's metrics are those of ``mtn_fmu.metrics`` on the same loop through FMPy
    (the same binaries, the same Gauss-Seidel order; only the summation order differs)."""
    result = cosimulate(
        native_fmus[("MTNController", 2)],
        native_fmus[("HydraulicServo", 2)],
        StepReference(1.0),
        STEPS * H,
        H,
    )
    expected, got = result.metrics(), linux_run.loops[0].metrics
    assert result["y"][-1] == linux_run.loops[0].final_y
    for field in ("rmse", "mae", "mape"):
        assert getattr(got, field) == pytest.approx(getattr(expected, field), rel=1e-12)
    # the native README's table (benchmarks/bench_windows.py)
    assert got.rmse == pytest.approx(0.027113073951464027, rel=1e-6)
    assert got.mae == pytest.approx(0.0010135009958688326, rel=1e-6)
    assert linux_run.loops[0].final_y == pytest.approx(1.0000000711762276, abs=1e-10)


def test_an_incomplete_host_report_is_refused():
    with pytest.raises(ValueError, match="not a complete host report"):
        parse_host_output("loop 1: FMI 2, 10 steps\nok: controller\n")
    with pytest.raises(ValueError, match="not a complete host report"):
        parse_host_output("")


def test_windows_run_meets_table_1(windows_run):
    """The paper's MTN RMSE of the unit step (Table 1), on Windows semantics."""
    paper_rmse = PAPER_TABLES["step"]["mtn"][0]
    for loop in windows_run[0].loops:
        assert loop.metrics.rmse <= paper_rmse
