"""``mtn-fmu``: one command line with subcommands.

* ``mtn-fmu build``: write every FMU the project makes into ``--output-dir`` (``dist/``);
  ``--example-plants`` adds the example plant FMUs written in C (``plant_models/c``).
* ``mtn-fmu cosim``: co-simulate the controller FMU with a plant FMU through FMPy, print the
  metrics, write the result (CSV), a plot (PNG) and optionally an SSP of the loop.
* ``mtn-fmu validate``: FMPy's validation of FMUs.
* ``mtn-fmu docs``: the FMU variable tables as Markdown (``docs/fmu-variables.md``).
* ``mtn-fmu regress``: scenario files against their thresholds and golden results
  (Markdown summary, JUnit XML).
* ``mtn-fmu sweep``: the parameter grid or Monte Carlo study of a scenario file, in worker
  processes or on a Dask cluster; resumable.
* ``mtn-fmu margins``: the robustness margins of a controller setup on a plant FMU (plant
  constants, noise, quantisation, delay, an input limit), judged by the robustness targets.
* ``mtn-fmu tune``: commission a plant FMU: experiments, identification, a design, its check;
  the parameter values written to a file that ``cosim``, ``build``, scenario files take.

Exit codes: 0 success; 1 the run failed (an FMU refused a step, crashed or hung past the
wall-time bound, validation found problems); 2 unusable input (bad options, missing or
malformed files, unknown variables, an output folder that cannot be written); ``cosim`` and
``tune``: 130 / 143 interrupted by SIGINT / SIGTERM (``cosim`` keeps its partial result).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from controller_fmu.native.toolchain import add_platforms_option
from mtn_fmu import __version__
from mtn_fmu.cli.arguments import EXIT_FAILED, EXIT_USAGE
from mtn_fmu.cli.commands import (
    cmd_build,
    cmd_docs,
    cmd_margins,
    cmd_regress,
    cmd_sweep,
    cmd_tune,
    cmd_validate,
)
from mtn_fmu.cli.cosim_command import cmd_cosim
from mtn_fmu.cosim.model_exchange import RELATIVE_TOLERANCE
from mtn_fmu.errors import InputError, MTNError
from mtn_fmu.parameters import ControllerStructure

__all__ = ["build_parser", "main"]


def _add_structure_options(p: argparse.ArgumentParser) -> None:
    d = ControllerStructure()
    p.add_argument("-n", "--order", type=int, default=d.n, help=f"system order n (default {d.n})")
    p.add_argument("-t", "--degree", type=int, default=d.t, help=f"MTN degree t (default {d.t})")
    p.add_argument(
        "--approximator",
        default=d.approximator,
        help="mtn (default), rbf or bpnn (the paper's comparison)",
    )
    p.add_argument(
        "--centres",
        type=int,
        default=d.centres,
        help=f"RBF centres per input (default {d.centres})",
    )
    p.add_argument(
        "--hidden", type=int, default=d.hidden, help=f"BPNN hidden neurons (default {d.hidden})"
    )


def _add_interface_options(p: argparse.ArgumentParser, plant_interface: bool = True) -> None:
    """``--plant-interface`` (unless ``plant_interface`` is false) and ``--me-tolerance``."""
    if plant_interface:
        p.add_argument(
            "--plant-interface",
            choices=("cs", "me"),
            default=None,
            help="run the plant through co-simulation (cs) or model exchange (me: CVODE "
            "integrates it here); default: co-simulation where the plant FMU has it, else "
            "model exchange",
        )
    p.add_argument(
        "--me-tolerance",
        type=float,
        default=None,
        metavar="RTOL",
        help=f"CVODE's relative tolerance for a model-exchange plant (default "
        f"{RELATIVE_TOLERANCE:g}; the absolute one is it times each state's nominal)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mtn-fmu",
        description="The adaptive MTN tracking controller of Sun et al. (2023) as FMUs: "
        "build them, co-simulate, regress, sweep, measure margins, commission a plant.",
        epilog="Exit codes: 0 success; 1 the run failed (an FMU refused a step, crashed or "
        "hung, a check or a target was missed); 2 unusable input (bad options, missing or "
        "malformed files, unknown variables); 130/143 cosim or tune interrupted by "
        "SIGINT/SIGTERM.",
    )
    parser.add_argument("--version", action="version", version=f"mtn-fmu {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build the controller and plant FMUs")
    b.add_argument("--output-dir", type=Path, default=Path("dist"))
    _add_structure_options(b)
    b.add_argument(
        "--native",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also build the native C FMUs (default: yes; needs a C compiler)",
    )
    b.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        action="append",
        default=None,
        help="FMI versions of the native FMUs (repeatable; default 2 and 3)",
    )
    add_platforms_option(b)
    b.add_argument(
        "--parameters",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="the controller's start values (and structure) from a file (mtn-fmu tune's): "
        "the FMUs run tuned with no parameters set",
    )
    b.add_argument(
        "--plants",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also build the hydraulic plant FMUs (default: yes, but not with --parameters, "
        "which tunes the controller only)",
    )
    b.add_argument(
        "--example-plants",
        action="store_true",
        help="also build the example plant FMUs in C (plant_models/c; needs a C compiler)",
    )
    b.set_defaults(func=cmd_build)

    c = sub.add_parser("cosim", help="co-simulate the controller FMU with a plant FMU")
    c.add_argument(
        "--controller",
        default=None,
        help="controller FMU (default dist/MTNController-native-fmi2.fmu if built, else "
        "dist/MTNController.fmu)",
    )
    c.add_argument(
        "--plant",
        default=None,
        help="plant FMU (default dist/HydraulicServo-native-fmi2.fmu if built, else "
        "dist/HydraulicServo.fmu)",
    )
    c.add_argument("--build", action="store_true", help="build the FMUs first if missing")
    _add_structure_options(c)
    c.add_argument("--reference", default="step", help="step | sine | csv:FILE (time,value)")
    c.add_argument("--step-value", type=float, default=1.0, help="step: final value (1)")
    c.add_argument("--step-time", type=float, default=0.0, help="step: when [s] (0)")
    c.add_argument("--sine-offset", type=float, default=1.0, help="sine: offset (1)")
    c.add_argument("--sine-amplitude", type=float, default=0.1, help="sine: amplitude (0.1)")
    c.add_argument("--sine-omega", type=float, default=1.0, help="sine: [rad/s] (1)")
    c.add_argument("--stop-time", type=float, default=10.0, help="[s] (10)")
    c.add_argument(
        "--step-size",
        type=float,
        default=None,
        help="communication step [s] (default: the controller FMU's default step, its sample time)",
    )
    c.add_argument(
        "--feedback",
        action="append",
        default=[],
        metavar="PLANT_OUT->CTRL_IN",
        help="plant output to controller input (default y->y); repeatable",
    )
    c.add_argument(
        "--drive",
        action="append",
        default=[],
        metavar="CTRL_OUT->PLANT_IN",
        help="controller output to plant input (default u->u); repeatable",
    )
    c.add_argument(
        "--parameters",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="controller parameter values from a file (mtn-fmu tune's); --set-controller "
        "overrides them; its sample time is the default --step-size",
    )
    c.add_argument("--set-controller", action="append", default=[], metavar="NAME=VALUE")
    c.add_argument("--set-plant", action="append", default=[], metavar="NAME=VALUE")
    c.add_argument("--csv", default="out/cosim.csv", help="result CSV ('' for none)")
    c.add_argument("--plot", default="out/cosim.png", help="plot PNG ('' for none)")
    c.add_argument(
        "--ssp",
        default="",
        help="also write the loop as an SSP file (the FMUs that ran, the step size; a step "
        "at t = 0 as the controller's start value, so that libcosim loads it)",
    )
    c.add_argument("--debug-logging", action="store_true", help="FMU debug logging on")
    c.add_argument(
        "--loop",
        choices=("auto", "python", "native"),
        default="auto",
        help="where the communication loop runs: in C when both FMUs are native (auto, "
        "the default), or forced; the same numbers either way",
    )
    c.add_argument(
        "--plant-interface",
        choices=("cs", "me"),
        default=None,
        help="run the plant through co-simulation (cs) or model exchange (me: CVODE "
        "integrates it, in the Python loop); default: co-simulation where the plant FMU has "
        "it, else model exchange",
    )
    c.add_argument(
        "--isolate",
        action="store_true",
        help="run the co-simulation in a child process: an FMU that crashes (SIGSEGV, abort) "
        "or hangs ends it with exit 1 and its partial result kept, not the tool",
    )
    c.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="wall-time bound of the run (default: 60 s + 1 ms per communication point); past "
        "it the run ends with exit 1, its partial result kept",
    )
    _add_interface_options(c, plant_interface=False)
    c.set_defaults(func=cmd_cosim)

    d = sub.add_parser("docs", help="write the FMU variable tables as Markdown")
    d.add_argument("--output", type=Path, default=Path("docs/fmu-variables.md"))
    d.set_defaults(func=cmd_docs)

    r = sub.add_parser(
        "regress",
        help="run scenario files against their thresholds and golden results",
        description="Run scenario files (TOML, scenarios/README.md) through the FMPy runner; "
        "compare with their golden CSVs and metric thresholds; write summary.md and "
        "junit.xml. Each run in a worker process: a crash or a hang fails that scenario only. "
        "Exit 0 all passed, 1 something regressed, crashed or timed out, 2 unusable input, "
        "130/143 interrupted by SIGINT/SIGTERM (reports written for the scenarios run).",
    )
    r.add_argument("files", nargs="+", help="scenario files or directories of them")
    r.add_argument("--report-dir", type=Path, default=Path("out/regress"))
    r.add_argument(
        "--update-golden", action="store_true", help="rewrite the golden files from this run"
    )
    r.add_argument("--build-dir", type=Path, default=None, help="where to build FMUs")
    r.add_argument(
        "--run-timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="kill a scenario's run after this long (it FAILED: timeout); default max(60 s, "
        "50 x steps x 1e-4 s)",
    )
    r.set_defaults(func=cmd_regress)

    w = sub.add_parser(
        "sweep",
        help="run the parameter grid or Monte Carlo study of a scenario file",
        description="Run the [sweep] of a scenario file in worker processes or on a Dask "
        "cluster; results.csv, summary.md and plots in --output-dir; rerun to resume. "
        "Exit 0 all runs ok, 1 a run failed, crashed, timed out or broke a threshold, 2 "
        "unusable input, 3 incomplete (--max-runs stopped it with runs to go, none failed), "
        "130/143 interrupted by SIGINT/SIGTERM (the runs done kept).",
    )
    w.add_argument("scenario", help="scenario file with a [sweep] table")
    w.add_argument("--output-dir", type=Path, default=None, help="default out/sweep/NAME")
    w.add_argument("--workers", type=int, default=None, help="local processes (default: CPUs)")
    w.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    w.add_argument("--runs", type=int, default=None, help="Monte Carlo runs (overrides file)")
    w.add_argument("--seed", type=int, default=None, help="sweep seed (overrides file)")
    w.add_argument("--stop-time", type=float, default=None, help="override the stop time")
    w.add_argument("--max-runs", type=int, default=None, help="stop after N new runs")
    w.add_argument("--overwrite", action="store_true", help="discard earlier results")
    w.add_argument("--no-progress", action="store_true", help="no progress bar")
    w.add_argument(
        "--run-timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="kill a run after this long (status timeout); default max(60 s, 50 x steps x 1e-4 s)",
    )
    w.add_argument(
        "--retry-failed",
        action="store_true",
        help="also redo the runs recorded failed (crashed and timeout runs are always redone)",
    )
    w.set_defaults(func=cmd_sweep)

    g = sub.add_parser(
        "margins",
        help="measure a controller setup's robustness margins on a plant FMU",
        description="Co-simulate the controller against the plant over the margins study "
        "(each plant constant x0.5..x2, a Monte Carlo of all of them, sensor noise, "
        "quantisation, loop delay, a u limit; on the step and the sine scenario), judge each "
        "run by the robustness targets and write margins.csv, margins.md and margins.png. "
        "Exit 0 every run meets its targets, 1 some run does not (or crashed or timed out), "
        "2 unusable input, 130/143 interrupted by SIGINT/SIGTERM (the runs done kept; the "
        "same command again resumes).",
    )
    g.add_argument("--controller", default=None, help="controller FMU (default: native, built)")
    g.add_argument("--plant", default=None, help="plant FMU (default: the native hydraulic one)")
    g.add_argument("--preset", default="default", help="controller setup (default, levant-v0.1)")
    g.add_argument("--set-controller", action="append", default=[], metavar="NAME=VALUE")
    g.add_argument("--set-plant", action="append", default=[], metavar="NAME=VALUE")
    g.add_argument("--feedback", action="append", default=[], metavar="PLANT_OUT->CTRL_IN")
    g.add_argument("--drive", action="append", default=[], metavar="CTRL_OUT->PLANT_IN")
    g.add_argument("--quick", action="store_true", help="the short study of the tests")
    g.add_argument("--runs", type=int, default=None, help="Monte Carlo variants (default 200)")
    g.add_argument("--seed", type=int, default=None, help="seed of the variants and the noise")
    g.add_argument("--travel", type=float, default=None, help="sensor range (default 2)")
    g.add_argument("--u-limit", type=float, default=None, help="the u limit case (default 0.5)")
    g.add_argument("--workers", type=int, default=None, help="local processes (default: CPUs)")
    g.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    g.add_argument("--output-dir", type=Path, default=Path("out/margins"))
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument(
        "--run-timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="kill a run after this long (it then misses its targets); default max(60 s, "
        "50 x steps x 1e-4 s)",
    )
    g.add_argument(
        "--overwrite", action="store_true", help="start afresh: discard the runs kept there"
    )
    g.add_argument(
        "--parameters",
        type=Path,
        default=None,
        help="a file of mtn-fmu tune: the study of the plant it was tuned for (--plant), its "
        "controller values and structure, cases scaled to its step and input range",
    )
    g.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="NAME",
        help="with --parameters: a plant parameter to perturb (repeatable; default: every "
        "real parameter that is not an initial state)",
    )
    _add_interface_options(g)
    g.set_defaults(func=cmd_margins)

    tu = sub.add_parser(
        "tune",
        help="commission a plant FMU: design the controller from experiments on it",
        description="Run experiments on the plant FMU (from its initial state each time), "
        "identify its chain form, design the controller from it and check the design in "
        "co-simulation (step, sine, noise, a sample of delay, the input gain x0.5 and x2); "
        "write the parameter values by FMU variable name to --output. Exit 0 a design "
        "passed its check, 1 none did (what failed on stderr), 2 unusable input.",
    )
    tu.add_argument(
        "--plant",
        required=True,
        help="the plant FMU (FMI 2.0 or 3.0, co-simulation or model exchange)",
    )
    tu.add_argument("--feedback", action="append", default=[], metavar="PLANT_OUT->y")
    tu.add_argument("--drive", action="append", default=[], metavar="u->PLANT_IN")
    tu.add_argument("--u-min", type=float, required=True, help="lower limit of the input")
    tu.add_argument("--u-max", type=float, required=True, help="upper limit of the input")
    tu.add_argument(
        "--y-step",
        type=float,
        default=None,
        help="size of the reference steps to design and check for (default: the largest "
        "the input range allows, halved)",
    )
    tu.add_argument("--bandwidth", type=float, default=None, help="wanted loop bandwidth [rad/s]")
    tu.add_argument("--sample-time", type=float, default=None, help="controller sample time [s]")
    tu.add_argument("--order", type=int, default=None, help="relative degree n (default: found)")
    tu.add_argument(
        "--y-min",
        type=float,
        default=None,
        help="lower end of the safe output range: every experiment stops before it (needed "
        "for an output that does not settle, an integrator, without --y-step)",
    )
    tu.add_argument("--y-max", type=float, default=None, help="upper end of the safe output range")
    tu.add_argument(
        "--max-time",
        type=float,
        default=600.0,
        help="the longest the whole run may take [s of wall time] (default 600): exit 1 "
        "naming the stage reached",
    )
    tu.add_argument("--set-plant", action="append", default=[], metavar="NAME=VALUE")
    tu.add_argument("--output", type=Path, required=True, metavar="FILE.toml")
    tu.add_argument("--plot", default="", help="also plot the experiments and the check (PNG)")
    tu.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="wall-time bound of the whole tune (default 3600 s); the experiments and the "
        "check run in a child process: a plant FMU that crashes or hangs ends the tune with "
        "exit 1, naming the experiment and the plant time",
    )
    _add_interface_options(tu)
    tu.set_defaults(func=cmd_tune)

    v = sub.add_parser("validate", help="validate FMUs with FMPy")
    v.add_argument("fmus", nargs="+")
    v.set_defaults(func=cmd_validate)
    return parser


#: A negative number as argparse does not recognise one (it knows ``-1`` and ``-.5``, not
#: ``-1e-4``, ``-inf`` or ``-nan``), so that it takes the number for an option.
_NEGATIVE_NUMBER = re.compile(r"-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|-(inf|infinity|nan)", re.I)


def _attach_negative_numbers(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``argv`` with ``--option -1e-4`` as ``--option=-1e-4`` for each option of the chosen
    subcommand that takes one value: argparse would take ``-1e-4`` for an option and say
    "expected one argument"; joined, the option's own check refuses the value by name."""
    takes_value: dict[str, bool] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            chosen = next((a for a in argv if a in action.choices), None)
            actions = action.choices[chosen]._actions if chosen is not None else []
        else:
            actions = [action]
        for a in actions:
            for option in a.option_strings:
                takes_value[option] = a.nargs is None
    out: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token == "--":
            return out + argv[i:]
        following = argv[i + 1] if i + 1 < len(argv) else ""
        if takes_value.get(token) and _NEGATIVE_NUMBER.fullmatch(following):
            out.append(f"{token}={following}")
            i += 2
        else:
            out.append(token)
            i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mtn-fmu`` with ``argv`` (default: the process's arguments); return the exit code.

    :class:`~mtn_fmu.errors.InputError` (and a missing file) is the user's to fix: exit 2
    with its message. Any other :class:`~mtn_fmu.errors.MTNError` is a run that failed:
    exit 1 with its message. Anything else is a bug and propagates with its traceback.
    """
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(_attach_negative_numbers(parser, argv))
    try:
        return args.func(args)
    except (InputError, FileNotFoundError) as exc:
        print(f"mtn-fmu {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except MTNError as exc:
        print(f"mtn-fmu {args.command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
