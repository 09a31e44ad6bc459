"""The full margins study of the README: the package defaults beside version 0.1's.

Runs ``mtn-fmu margins`` (:func:`mtn_fmu.studies.margins.run_margins`, the native FMUs, two worker
processes) for the presets ``default`` and ``levant-v0.1`` on the hydraulic plant, writes
each study's ``margins.csv``, ``margins.md`` and ``margins.png`` into ``docs/margins/<preset>/``
(committed) and prints the README's side-by-side table and each study's wall time.

Run ``python benchmarks/margins_study.py [--workers 2] [--output-dir docs/margins]``: the
default study takes 30 s on two cores (482 runs of 10 s and 20 s, in ``cosimulate``'s
native loop), version 0.1's 92 s.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

from controller_fmu.native.toolchain import LINUX64
from controller_fmu.variables import parameter_values
from mtn_fmu.build import build_native_fmus
from mtn_fmu.presets import preset
from mtn_fmu.studies.margins import GROUPS, MarginRow, MarginsResult, run_margins

PRESETS = ("default", "levant-v0.1")


def run(name: str, output_dir: Path, workers: int) -> MarginsResult:
    chosen = preset(name)
    with tempfile.TemporaryDirectory() as tmp:
        controller, plant = build_native_fmus(tmp, chosen.structure, (2,), (LINUX64,))
        values = parameter_values(chosen.parameters(), chosen.structure, changed=True)
        return run_margins(
            controller,
            plant,
            controller_parameters=values,
            workers=workers,
            output_dir=output_dir / name,
            title=f"preset {name}",
        )


def _summary(rows: list[MarginRow]) -> str:
    if not rows:
        return "-"
    diverged = sum(r.diverged for r in rows)
    missed = sum(not r.passed for r in rows)
    finals = [r.metrics.get("final_error", math.nan) for r in rows if not r.diverged]
    ripples = [r.metrics.get("u_ripple", math.nan) for r in rows if not r.diverged]
    worst_final = max(finals, default=math.nan)
    worst_ripple = max(ripples, default=math.nan)
    return (
        f"{len(rows) - missed}/{len(rows)} ok, {diverged} diverged; final error <= "
        f"{worst_final:.1e}, u ripple <= {worst_ripple:.1e}"
    )


def side_by_side(results: dict[str, MarginsResult]) -> str:
    """One row per case group and scenario: how many runs meet their targets, for each."""
    header = "| scenario | cases | " + " | ".join(f"`{n}`" for n in results) + " |"
    lines = [header, "|---|---|" + "---|" * len(results)]
    scenarios = list(dict.fromkeys(r.scenario for r in next(iter(results.values())).rows))
    for scenario in scenarios:
        for group in GROUPS:
            cells = []
            for result in results.values():
                rows = [r for r in result.rows if r.scenario == scenario and r.case.group == group]
                cells.append(_summary(rows))
            lines.append(f"| {scenario} | {group} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output-dir", type=Path, default=Path("docs/margins"))
    parser.add_argument("--presets", nargs="+", default=list(PRESETS))
    args = parser.parse_args(argv)
    results = {}
    for name in args.presets:
        t0 = time.perf_counter()
        results[name] = run(name, args.output_dir, args.workers)
        print(f"{name}: {results[name].headline()} (wall {time.perf_counter() - t0:.0f} s)")
    print()
    print(side_by_side(results))


if __name__ == "__main__":
    main()
