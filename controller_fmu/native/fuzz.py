"""Fuzz the native FMUs with libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer.

One fuzzer per native FMU: the controller and the plant, FMI 2.0 and FMI 3.0
(:data:`TARGETS`). Each is the harness ``fuzzing/fuzz_fmu.c`` linked with the FMU's own sources
(as :func:`controller_fmu.native.generate.prepare_sources` lays them out, with the real
instantiation token) and built by clang with ``-fsanitize=fuzzer,address,undefined``. The
harness reads its input as a program of FMI calls (see its header comment): call sequences
in any order, hostile values and strings, and serialised states corrupted with and without
a valid checksum.

* ``fuzzing/corpus/<target>/``: the committed seed corpus (small programs, written by
  :func:`seed_programs`; ``--write-seeds`` rewrites them);
* ``fuzzing/regressions/<target>/``: every input that once crashed a build, replayed by the
  tests (:func:`replay`): what the fuzzer finds becomes a regression test.

The fuzzers are built from a :class:`~controller_fmu.native.generate.NativeModel`
(:func:`build_fuzzer`); the project's, the plant's among them, are put together by
:mod:`mtn_fmu.fuzz` (``plant_models`` is not imported here). Run ``python -m mtn_fmu.fuzz
--seconds 600`` (see :func:`mtn_fmu.fuzz.main`): every target in turn, one job at a time, for
the given time each; new corpus entries go to ``out/fuzz/<target>/corpus``, crashing inputs
to ``out/fuzz/<target>/``. The test suite
runs each target for a few seconds (``tests/test_native_robustness.py``).
"""

from __future__ import annotations

import re
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from controller_fmu.native.generate import NativeModel, prepare_sources
from controller_fmu.native.toolchain import compile_library, fmi_headers, sanitizer_compiler
from mtn_fmu.errors import RunError

__all__ = [
    "CORPUS_DIR",
    "FUZZ_FLAGS",
    "HARNESS",
    "REGRESSION_DIR",
    "TARGETS",
    "FuzzRun",
    "build_fuzzer",
    "fuzz_target",
    "regression_inputs",
    "replay",
    "run_fuzzer",
    "seed_programs",
    "write_seeds",
]

FUZZ_DIR = Path(__file__).resolve().parent / "fuzzing"
#: The libFuzzer harness (one source, the FMI version a macro).
HARNESS = FUZZ_DIR / "fuzz_fmu.c"
#: The committed seed corpus, one folder per target.
CORPUS_DIR = FUZZ_DIR / "corpus"
#: Inputs that crashed a build once, one folder per target, replayed by the tests.
REGRESSION_DIR = FUZZ_DIR / "regressions"

#: The fuzzers: ``name -> (model, FMI version)``.
TARGETS: dict[str, tuple[str, int]] = {
    "controller-fmi2": ("controller", 2),
    "controller-fmi3": ("controller", 3),
    "plant-fmi2": ("plant", 2),
    "plant-fmi3": ("plant", 3),
}

#: Added to the release :data:`~controller_fmu.native.toolchain.CFLAGS` (less ``-shared`` and
#: ``-fPIC``: an executable): libFuzzer's main and coverage, ASan and UBSan; every report
#: aborts.
FUZZ_FLAGS: tuple[str, ...] = (
    "-g",
    "-fno-omit-frame-pointer",
    "-fsanitize=fuzzer,address,undefined",
    "-fno-sanitize-recover=all",
)

#: libFuzzer options of every run: inputs up to 4 KiB, no input may take 20 s (a step takes
#: one controller sample at most), a leak is a failure.
_LIBFUZZER_OPTIONS = ("-max_len=4096", "-timeout=20", "-detect_leaks=1", "-print_final_stats=1")


def fuzz_target(model: NativeModel, fmi_version: int) -> str:
    """The name of the fuzzer of ``model`` and FMI ``fmi_version``, e.g. ``plant-fmi2`` (a key
    of :data:`TARGETS` for the project's models)."""
    return f"{model.directory}-fmi{fmi_version}"


def build_fuzzer(
    model: NativeModel, fmi_version: int, output_dir: str | Path, compiler: str | None = None
) -> Path:
    """Compile the fuzzer of one native FMU.

    Parameters
    ----------
    model : NativeModel
        The FMU's model (for the project's :data:`TARGETS`: ``mtn_fmu.fuzz.fuzz_targets``).
    fmi_version : {2, 3}
        Its FMI version.
    output_dir : path
        Where to write the executable (``fuzz-<target>``, :func:`fuzz_target`).
    compiler : str, optional
        clang (default: the one on ``PATH``).

    Returns
    -------
    Path
        The fuzzer executable.

    Raises
    ------
    RuntimeError
        No clang, or the compilation failed (with the command and its stderr).
    """
    target = fuzz_target(model, fmi_version)
    cc = compiler or sanitizer_compiler()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    exe = output_dir / f"fuzz-{target}"
    with tempfile.TemporaryDirectory(prefix="mtn_fuzz_") as tmp:
        work = Path(tmp)
        _, sources = prepare_sources(model, fmi_version, work)
        flags = [*FUZZ_FLAGS, f"-DFUZZ_FMI_VERSION={fmi_version}"]
        try:
            compile_library(
                [HARNESS, *sources], [work, fmi_headers()], exe, cc, flags, shared=False
            )
        except RuntimeError as exc:
            raise RunError(f"the {target} fuzzer: {exc}") from None
    return exe


@dataclass(frozen=True)
class FuzzRun:
    """What one fuzzing run (or replay) did.

    Attributes
    ----------
    returncode : int
        The fuzzer's exit code (0: no crash, no sanitizer report, no leak).
    output : str
        Its stderr (libFuzzer's log and any report).
    runs : int
        Inputs executed.
    crashes : tuple of Path
        Inputs that crashed (libFuzzer's artifacts).
    """

    returncode: int
    output: str
    runs: int
    crashes: tuple[Path, ...]

    @property
    def clean(self) -> bool:
        """No crash, no sanitizer report, no leak."""
        return self.returncode == 0 and not self.crashes and not _REPORT.search(self.output)


_REPORT = re.compile(r"ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:")


def _runs(output: str) -> int:
    found = re.findall(r"stat::number_of_executed_units:\s*(\d+)", output)
    if found:
        return int(found[-1])
    return len(re.findall(r"^Executed ", output, flags=re.MULTILINE))


def run_fuzzer(
    exe: str | Path,
    seconds: float,
    corpus_dir: str | Path,
    artifact_dir: str | Path,
    seed_dirs: Sequence[str | Path] = (),
    timeout: float | None = None,
) -> FuzzRun:
    """Fuzz for ``seconds`` (one job), from ``corpus_dir`` and the seeds.

    Parameters
    ----------
    exe : path
        A fuzzer from :func:`build_fuzzer`.
    seconds : float
        libFuzzer's ``-max_total_time`` (rounded up to whole seconds).
    corpus_dir : path
        Where libFuzzer keeps the inputs it finds (created; the seed folders are only read).
    artifact_dir : path
        Where crashing inputs are written (created).
    seed_dirs : sequence of path
        Further corpus folders to start from, e.g. the target's :data:`CORPUS_DIR` folder.
    timeout : float, optional
        Kill the fuzzer after this many seconds of wall time (default: ``seconds`` + 120).

    Returns
    -------
    FuzzRun
    """
    corpus_dir, artifact_dir = Path(corpus_dir), Path(artifact_dir)
    corpus_dir.mkdir(parents=True, exist_ok=True)
    artifact_dir.mkdir(parents=True, exist_ok=True)
    before = set(artifact_dir.iterdir())
    command = [str(exe), *_LIBFUZZER_OPTIONS, f"-max_total_time={max(1, round(seconds))}"]
    command += [f"-artifact_prefix={artifact_dir}/", str(corpus_dir)]
    command += [str(d) for d in seed_dirs if Path(d).is_dir()]
    result = subprocess.run(
        command,
        capture_output=True,
        text=True,
        errors="replace",
        check=False,
        timeout=timeout if timeout is not None else seconds + 120,
    )
    crashes = tuple(sorted(set(artifact_dir.iterdir()) - before))
    return FuzzRun(result.returncode, result.stderr, _runs(result.stderr), crashes)


def replay(exe: str | Path, inputs: Sequence[str | Path], timeout: float = 120) -> FuzzRun:
    """Run the fuzzer once on each file of ``inputs`` (libFuzzer's reproduction mode)."""
    if not inputs:
        return FuzzRun(0, "", 0, ())
    command = [str(exe), *_LIBFUZZER_OPTIONS, *(str(p) for p in inputs)]
    result = subprocess.run(
        command, capture_output=True, text=True, errors="replace", check=False, timeout=timeout
    )
    return FuzzRun(result.returncode, result.stderr, _runs(result.stderr), ())


def regression_inputs(target: str) -> list[Path]:
    """The committed inputs that once crashed ``target`` (or a sibling: they are programs for
    the same harness)."""
    folder = REGRESSION_DIR / target
    return sorted(p for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []


# -- the seed corpus ---------------------------------------------------------------------------

# opcodes of fuzz_fmu.c (the enum order there)
_OP = {
    name: code
    for code, name in enumerate(
        (
            "setup",
            "enter_init",
            "exit_init",
            "set_real",
            "set_integer",
            "set_boolean",
            "set_string",
            "get",
            "step",
            "run",
            "get_state",
            "set_state",
            "free_state",
            "serialize",
            "deserialize_raw",
            "reset",
            "terminate",
            "debug_logging",
            "other",
            "reinstantiate",
            "fail_allocation",
        )
    )
}


def _program(*calls: tuple[str, bytes]) -> bytes:
    # first byte: instantiate with the right token, logging on (bit 3)
    return bytes([0x08]) + b"".join(bytes([_OP[name]]) + args for name, args in calls)


# the flags of the serialize op's third byte (the low five bits choose the corruption:
# 0 truncate, 1 extend, 2 flip bytes, 3 overwrite a field, 4 none)
_USE, _CRC_FIXED = 0x20, 0x80


def _serialize(kind: int, *payload: int, flags: int = _USE) -> tuple[str, bytes]:
    """Serialise state slot 0, corrupt the copy, deserialise it into slot 1 (and use it)."""
    return ("serialize", bytes([0, 1, kind | flags, *payload]))


def _position(at: int) -> tuple[int, ...]:
    return tuple(at.to_bytes(4, "big"))


def seed_programs(model: str) -> dict[str, bytes]:
    """The seed inputs for ``model`` (``"controller"`` or ``"plant"``): short programs that
    initialise the FMU, step it, and save, serialise, corrupt and restore its state.

    The encoding is that of ``fuzzing/fuzz_fmu.c``: an opcode byte, then its arguments."""
    # op "setup": start-time double (kind 0: interesting value 0.0), tolerance flag and
    # double, stop flag and double
    setup = ("setup", bytes(8))
    init = [setup, ("enter_init", b""), ("exit_init", b"")]
    # op "run": 40 steps, y near 0.0 (interesting value 0) with a small wobble
    run = ("run", bytes([39, 0, 0, 3]))
    save = ("get_state", bytes([0]))
    # four flips: in the flags, the values, and twice in the model state
    flips = (3, *_position(81), 0x11, *_position(200), 0x41, *_position(1000), 0x05)
    flips += (*_position(5000), 0x81)
    programs = {
        "init-run": _program(*init, run),
        "run-save-restore": _program(*init, run, save, run, ("set_state", bytes([0])), run),
        "serialize-intact": _program(*init, run, save, _serialize(4, 0)),
        "serialize-flipped": _program(*init, run, save, _serialize(2, *flips)),
        "serialize-flipped-crc-fixed": _program(
            *init, run, save, _serialize(2, *flips, flags=_USE | _CRC_FIXED)
        ),
        # the mode byte (offset 80) overwritten with 7, the checksum made right
        "serialize-mode-crc-fixed": _program(
            *init, run, save, _serialize(3, *_position(80), 0, 7, flags=_USE | _CRC_FIXED)
        ),
        "serialize-truncated": _program(*init, run, save, _serialize(0, *_position(400))),
        "serialize-extended": _program(*init, run, save, _serialize(1, 9, *range(1, 10))),
        # a huge step: interesting value 1e300 (index 9); it hung the controller once
        "huge-step": _program(*init, ("step", bytes([0, 9, 0]))),
        "calls-out-of-order": _program(
            ("step", bytes([1, 0, 0])),
            ("exit_init", b""),
            ("terminate", b""),
            *init,
            ("reset", b""),
            ("get", bytes([0, 3, 0, 0, 0, 0, 0, 0, 0])),
            run,
        ),
    }
    if model == "controller":
        # a tunable parameter changed between steps (a real of the table), saved with the
        # retune pending; strings of odd bytes
        programs["retune-pending"] = _program(
            *init, run, ("set_real", bytes([1, 0, 8, 0, 24, 0, 0, 0, 0])), save, _serialize(4, 0)
        )
        programs["strings"] = _program(
            ("set_string", bytes([2, 0, 0, 0, 1, 0, 1, 1, 8, 0, 0, 0, 0, 1, 3])), *init, run
        )
    return programs


def write_seeds(root: str | Path = CORPUS_DIR) -> list[Path]:
    """Write :func:`seed_programs` of every target to ``root/<target>/``."""
    written = []
    for target, (model, _) in TARGETS.items():
        folder = Path(root) / target
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in seed_programs(model).items():
            path = folder / name
            path.write_bytes(data)
            written.append(path)
    return written
