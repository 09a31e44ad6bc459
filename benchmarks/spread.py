"""The spread of the cross-implementation results over builds and kernels.

Where two implementations compute the same quantity (the native C FMUs against the
NumPy/SciPy core, win64 under Wine against linux64), their results agree only to rounding,
and which rounding depends on the compiler's settings, on the BLAS kernel OpenBLAS picks for
the CPU, on NumPy's SIMD dispatch and on the libm. The spread between two CPUs cannot be
reached from one machine, but the variants here move the same last bits:

* the native FMUs built with other compiler settings (``BUILD_VARIANTS`` of
  ``controller_fmu/native/toolchain.py``: gcc -O0/-O3, -march=native, FMA contraction, clang,
  clang -O3 -march=native with FMA);
* the Python side with other kernels (``OPENBLAS_CORETYPE`` Prescott, Haswell, Zen, SkylakeX;
  ``NPY_DISABLE_CPU_FEATURES`` without NumPy's X86_V3/V4 dispatch);
* the win64 build under Wine (another libm), through ``tests/test_windows.py``.

Each variant runs the suite's agreement tests in a fresh process with
``MTN_FMU_SPREAD_LOG`` set: every :func:`agreement.assert_agrees` logs what it measured.
The script prints, per quantity of ``tests/agreement.py``'s ``TOLERANCES``, the worst
deviation of each variant, the worst of all, the tolerance and its margin over that worst,
warns where a tolerance has less than ``--margin`` (100) of margin, and exits 1 if a
variant's tests failed or a tolerance has less than ``--fail-margin`` (10): the spread of one
run on one machine is one sample, and CI must not fail on a machine where every test passes.
``--quick`` runs three variants (release, fma-contract, OPENBLAS_CORETYPE=Prescott), as
``.ci/run`` does.

Run: ``python benchmarks/spread.py`` (about 10 minutes on 2 cores) or ``--quick``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from agreement import SPREAD_LOG_ENV, TOLERANCES  # noqa: E402

from controller_fmu.native.toolchain import BUILD_VARIANT_ENV, BUILD_VARIANTS  # noqa: E402

#: The agreement tests: every test that calls ``assert_agrees``.
AGREEMENT_TESTS = ("tests/test_native_fmu.py",)
#: Those of Wine, run once (with the release build; they build the win64 binaries).
WINE_TESTS = ("tests/test_windows.py",)
#: Selects the agreement tests of those files (the rest of them is not about agreement).
AGREEMENT_FILTER = (
    "agree or back_to_back or like_the or finer_communication_step or retune or continues_from or "
    "smallest_and_largest or other_order or closed_loops or windows_metrics"
)


@dataclass(frozen=True)
class Variant:
    """One way of computing the same numbers: a build of the native FMUs and an
    environment of the Python side."""

    name: str
    env: dict[str, str] = field(default_factory=dict)
    wine: bool = False


def variants(quick: bool) -> list[Variant]:
    """Every variant (``quick``: three of them)."""
    builds = [
        Variant(f"build {name}", {BUILD_VARIANT_ENV: name}, wine=name == "release")
        for name in BUILD_VARIANTS
    ]
    kernels = [
        Variant(f"OPENBLAS_CORETYPE={core}", {"OPENBLAS_CORETYPE": core})
        for core in ("Prescott", "Haswell", "Zen", "SkylakeX")
    ]
    kernels.append(
        Variant(
            "NumPy without X86_V3/V4 dispatch",
            {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"},
        )
    )
    everything = builds + kernels
    if quick:
        keep = {"build release", "build fma-contract", "OPENBLAS_CORETYPE=Prescott"}
        return [v for v in everything if v.name in keep]
    return everything


@dataclass
class Measured:
    """What one variant's run measured."""

    variant: Variant
    worst: dict[str, float]
    passed: bool
    seconds: float
    summary: str


def run_variant(variant: Variant, work: Path) -> Measured:
    """The agreement tests under one variant, in a fresh Python process."""
    log = work / (variant.name.replace(" ", "_").replace("/", "_") + ".jsonl")
    env = {**os.environ, **variant.env, SPREAD_LOG_ENV: str(log)}
    files = [*AGREEMENT_TESTS, *(WINE_TESTS if variant.wine else ())]
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *files]
    command += ["-m", "", "-k", AGREEMENT_FILTER]
    started = time.perf_counter()
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    worst: dict[str, float] = {}
    if log.exists():
        for line in log.read_text("utf-8").splitlines():
            record = json.loads(line)
            q = record["quantity"]
            worst[q] = max(worst.get(q, 0.0), record["deviation"])
    lines = result.stdout.strip().splitlines()
    summary = lines[-1] if lines else result.stderr.strip()[-200:]
    return Measured(variant, worst, result.returncode == 0, seconds, summary)


def table(found: list[Measured]) -> str:
    """The worst deviation per quantity and variant, then the tolerance and its margin."""
    quantities = list(TOLERANCES)
    lines = ["| variant | " + " | ".join(quantities) + " |"]
    lines.append("|---" * (len(quantities) + 1) + "|")
    for m in found:
        cells = [f"{m.worst[q]:.1e}" if q in m.worst else "-" for q in quantities]
        lines.append(f"| {m.variant.name} | " + " | ".join(cells) + " |")
    overall = {
        q: max((m.worst[q] for m in found if q in m.worst), default=None) for q in quantities
    }
    worst = ["-" if overall[q] is None else f"{overall[q]:.1e}" for q in quantities]
    lines.append("| **worst** | " + " | ".join(worst) + " |")
    limits = [f"{TOLERANCES[q].limit:g}" for q in quantities]
    lines.append("| tolerance | " + " | ".join(limits) + " |")
    margins = [
        "-" if not overall[q] else f"{TOLERANCES[q].limit / overall[q]:.0f}" for q in quantities
    ]
    lines.append("| margin | " + " | ".join(margins) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three variants only")
    parser.add_argument(
        "--margin",
        type=float,
        default=100.0,
        help="the tolerance / worst case below which a warning is printed (100)",
    )
    parser.add_argument(
        "--fail-margin",
        type=float,
        default=10.0,
        help="the tolerance / worst case below which the script fails (10): one run on one "
        "machine measures one spread, so a thin margin is a warning, a vanishing one a failure",
    )
    args = parser.parse_args(argv)
    found = []
    with tempfile.TemporaryDirectory(prefix="mtn_spread_") as tmp:
        for variant in variants(args.quick):
            m = run_variant(variant, Path(tmp))
            print(f"{variant.name}: {m.summary} ({m.seconds:.0f} s)", flush=True)
            found.append(m)
    print()
    print(table(found))
    failed = [m.variant.name for m in found if not m.passed]

    def below(margin: float) -> list[str]:
        return [
            q
            for q, tol in TOLERANCES.items()
            if any(q in m.worst for m in found)
            and tol.limit < margin * max(m.worst.get(q, 0.0) for m in found)
        ]

    thin, vanishing = below(args.margin), below(args.fail_margin)
    if failed:
        print(f"\nagreement tests failed under: {', '.join(failed)}")
    if thin:
        print(
            f"\nwarning: less than {args.margin:g} times the worst case: {', '.join(thin)} "
            "(set the tolerance from spreads measured on more machines)"
        )
    if vanishing:
        print(f"\nless than {args.fail_margin:g} times the worst case: {', '.join(vanishing)}")
    return 1 if failed or vanishing else 0


if __name__ == "__main__":
    sys.exit(main())
