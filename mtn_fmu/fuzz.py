"""Fuzz every native FMU the project makes: the controller and the hydraulic plant, FMI 2.0
and 3.0, with libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer.

The fuzzing itself (the harness, the seeds, building and running a fuzzer) is
:mod:`controller_fmu.native.fuzz`; here its :data:`~controller_fmu.native.fuzz.TARGETS` get
their native models (:func:`fuzz_targets`: the controller's from ``controller_fmu``, the
plant's from ``plant_models``, which only a tool of layer 2 may import together).

Run ``python -m mtn_fmu.fuzz --seconds 600`` (see :func:`main`): every target in turn, one
job at a time, for the given time each; new corpus entries go to
``out/fuzz/<target>/corpus``, crashing inputs to ``out/fuzz/<target>/``. The test suite
runs each target for a few seconds (``tests/test_native_robustness.py``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from controller_fmu.native.build import controller_model
from controller_fmu.native.fuzz import (
    CORPUS_DIR,
    TARGETS,
    build_fuzzer,
    regression_inputs,
    replay,
    run_fuzzer,
    write_seeds,
)
from controller_fmu.native.generate import NativeModel
from plant_models.hydraulic_fmu import native_plant_model

__all__ = ["fuzz_targets", "main"]


def fuzz_targets() -> dict[str, tuple[NativeModel, int]]:
    """Every fuzzer of :data:`~controller_fmu.native.fuzz.TARGETS`: ``name -> (native model,
    FMI version)``, the arguments of :func:`~controller_fmu.native.fuzz.build_fuzzer`."""
    models = {"controller": controller_model(), "plant": native_plant_model()}
    return {name: (models[model], version) for name, (model, version) in TARGETS.items()}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mtn_fmu.fuzz``: build the fuzzers and run each in turn.

    Options: ``--seconds`` per target (default 60), ``--target`` (repeatable; default all of
    :data:`~controller_fmu.native.fuzz.TARGETS`), ``--work-dir`` (default ``out/fuzz``: the
    executables, each target's growing corpus and its crashing inputs), ``--write-seeds``
    (rewrite the committed seed corpus and stop). One fuzzing job at a time. Prints one line
    per target (inputs run, crashes); exit code 0 when every target ran clean, 1 otherwise
    (the report on stderr), 2 when the fuzzers cannot be built.
    """
    parser = argparse.ArgumentParser(
        prog="python -m mtn_fmu.fuzz",
        description="Fuzz the native FMUs (libFuzzer + ASan + UBSan), one target at a time.",
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="per target (default 60)")
    parser.add_argument("--target", action="append", choices=sorted(TARGETS))
    parser.add_argument("--work-dir", type=Path, default=Path("out") / "fuzz")
    parser.add_argument(
        "--write-seeds", action="store_true", help="rewrite fuzzing/corpus/ and stop"
    )
    args = parser.parse_args(argv)
    if args.write_seeds:
        for path in write_seeds():
            print(path)
        return 0
    targets = fuzz_targets()
    failed = False
    for target in args.target or list(TARGETS):
        folder = args.work_dir / target
        try:
            exe = build_fuzzer(*targets[target], folder)
        except (RuntimeError, OSError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        again = replay(exe, regression_inputs(target))
        run = run_fuzzer(exe, args.seconds, folder / "corpus", folder, [CORPUS_DIR / target])
        ok = run.clean and again.returncode == 0
        print(
            f"{target}: {run.runs} inputs "
            + (f"in {args.seconds:g} s, " if run.clean else "before the finding, ")
            + f"{len(regression_inputs(target))} regression inputs replayed, "
            + ("clean" if ok else f"FAILED ({len(run.crashes)} crashing inputs in {folder})")
        )
        if not ok:
            failed = True
            print(again.output + run.output, file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
