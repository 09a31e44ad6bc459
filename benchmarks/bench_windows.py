"""The Windows binaries under Wine, measured (a script, not a test): prints the README's figures.

1. Wine's start: the first program in a fresh prefix (``wineboot`` creates it) and a
   second one in the same prefix, wall time.
2. The C host (``controller_fmu/native/host/fmu_host.c``) on the paper's unit step (10 s,
   h = 1e-4), FMI 2.0 and 3.0: on Linux (``linux64`` binaries) and under Wine
   (``win64`` DLLs, one process): the metrics and their relative differences.
3. The libm: ``benchmarks/libm_probe.c`` evaluates the functions the FMUs call on the
   same exact arguments, compiled for Linux (glibc) and Windows (MinGW-w64's libm, linked
   into the program as into the DLLs); how many results differ, and by how many ulps.

Run: ``python benchmarks/bench_windows.py [--preset levant-v0.1]`` (needs
``gcc-mingw-w64-x86-64``, ``wine``, ``wine64``); ``--preset`` builds the native FMUs with a
preset's structure and start values (``mtn_fmu.presets``; default: the package defaults).
The table of part 2 is printed as ``controller_fmu/native/README.md`` shows it.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from fmpy import extract

from controller_fmu.native.host_loop import HostReport, host_arguments, parse_host_output
from controller_fmu.native.toolchain import LINUX64, WIN64, Platform, compile_host
from controller_fmu.native.wine import WineSession, wine_session
from mtn_fmu.build import build_native_fmus
from mtn_fmu.presets import PRESETS, preset

PROBE = Path(__file__).resolve().parent / "libm_probe.c"
H, STEPS = 1e-4, 100_000


def _ordered(bits: int) -> int:
    """Doubles' bit patterns on one monotone integer line (the ulp distance is a difference)."""
    return bits if bits < 1 << 63 else (1 << 63) - bits


def libm_differences(linux_text: str, windows_text: str) -> dict[str, tuple[int, int, int]]:
    """``{function: (arguments, results that differ, largest difference in ulps)}``."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])
    for a, b in zip(linux_text.splitlines(), windows_text.splitlines(), strict=True):
        name, index, bits_a = a.split()
        name_b, index_b, bits_b = b.split()
        if (name, index) != (name_b, index_b):
            raise ValueError(f"the probes disagree on the arguments: {a!r} / {b!r}")
        ulps = abs(_ordered(int(bits_a, 16)) - _ordered(int(bits_b, 16)))
        entry = out[name]
        entry[0] += 1
        entry[1] += ulps != 0
        entry[2] = max(entry[2], ulps)
    return {name: (e[0], e[1], e[2]) for name, e in out.items()}


def compile_probe(folder: Path, target: Platform) -> Path:
    exe = folder / f"libm_probe_{target.name}{target.exe_suffix}"
    flags = [f for f in target.cflags if f not in ("-shared", "-fPIC", "-fvisibility=hidden")]
    subprocess.run([target.find_compiler(), *flags, "-o", str(exe), str(PROBE), "-lm"], check=True)
    return exe


def host_runs(
    folder: Path, wine: WineSession, preset_name: str = "default"
) -> tuple[HostReport, HostReport]:
    """The host's report on Linux and under Wine, native FMUs built with a preset."""
    chosen = preset(preset_name)
    params = None if preset_name == "default" else chosen.parameters()
    fmus = build_native_fmus(
        folder / "fmus", chosen.structure, platforms=[LINUX64, WIN64], params=params
    )
    unzipped = {p.name: Path(extract(str(p), unzipdir=folder / p.stem)) for p in fmus}
    reports = []
    for target, run in ((LINUX64, None), (WIN64, wine)):
        (folder / target.name).mkdir()
        exe = compile_host(folder / target.name, target)
        args = []
        for version in (2, 3):
            args += host_arguments(
                unzipped[f"MTNController-native-fmi{version}.fmu"],
                unzipped[f"HydraulicServo-native-fmi{version}.fmu"],
                target,
                STEPS,
                H,
            )
        if run is None:
            result = subprocess.run([str(exe), *args], capture_output=True, text=True, check=True)
        else:
            result = run.run([exe, *args], timeout=600)
        reports.append(parse_host_output(result.stdout))
    return reports[0], reports[1]


def metrics_table(linux: HostReport, windows: HostReport) -> str:
    """The README's table: RMSE, MAE and final ``y`` of the FMI 2.0 loop on each platform
    (the FMI 3.0 loop gives the same numbers), and their differences."""
    lines = ["| | RMSE | MAE | final y |", "|---|---|---|---|"]
    for label, report in (("linux64", linux), ("win64 under Wine", windows)):
        loop = report.loops[0]
        lines.append(
            f"| {label} | {loop.metrics.rmse!r} | {loop.metrics.mae!r} | {loop.final_y!r} |"
        )
    lm, wm = linux.loops[0].metrics, windows.loops[0].metrics
    final = abs(windows.loops[0].final_y - linux.loops[0].final_y)
    lines.append(
        f"| relative difference | {abs(wm.rmse - lm.rmse) / lm.rmse:.1e} | "
        f"{abs(wm.mae - lm.mae) / lm.mae:.1e} | {final:.1e} (absolute) |"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default", choices=list(PRESETS))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_windows_") as tmp:
        folder = Path(tmp)
        probes = {t.name: compile_probe(folder, t) for t in (LINUX64, WIN64)}
        with wine_session() as wine:
            starts = []
            for _ in range(2):
                start = time.perf_counter()
                wine.run([probes["win64"], "start"], timeout=600).check_returncode()
                starts.append(time.perf_counter() - start)
            windows_probe = wine.run([probes["win64"]], timeout=600)
            print(
                f"Wine: an empty program in a fresh prefix {starts[0]:.2f} s (the prefix's "
                f"creation), then in the same prefix {starts[1]:.2f} s"
            )
            linux, windows = host_runs(folder, wine, args.preset)
            start = time.perf_counter()
        ended = time.perf_counter() - start
        print(f"  ending the session (wineserver -k, prefix removed): {ended:.2f} s")
        print(
            f"\nThe C host, unit step, 10 s at h = 1e-4, preset {args.preset} "
            "(RMSE, MAE, MAPE %, final y):"
        )
        for label, report in (("linux64", linux), ("win64 under Wine", windows)):
            for loop in report.loops:
                m = loop.metrics
                print(
                    f"  {label}, FMI {loop.fmi_version}: {m.rmse!r} {m.mae!r} {m.mape!r} "
                    f"{loop.final_y!r} ({'passed' if loop.passed else 'FAILED'})"
                )
        lm, wm = linux.loops[0].metrics, windows.loops[0].metrics
        print(f"  MAPE relative difference {abs(wm.mape - lm.mape) / lm.mape:.2e}\n")
        print(metrics_table(linux, windows))
        linux_probe = subprocess.run(
            [str(probes["linux64"])], capture_output=True, text=True, check=True
        )
        print("\nlibm, MinGW-w64 against glibc, on the same arguments:")
        for name, (count, differ, ulps) in libm_differences(
            linux_probe.stdout, windows_probe.stdout
        ).items():
            print(
                f"  {name}: {differ} of {count} results differ ({100 * differ / count:.3f} %), "
                f"by at most {ulps} ulp"
            )


if __name__ == "__main__":
    main()
