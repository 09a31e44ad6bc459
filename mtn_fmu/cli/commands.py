"""The ``mtn-fmu`` subcommands: each ``cmd_<name>(args)`` runs one and returns its exit
code; :mod:`mtn_fmu.cli` defines the options and maps exceptions to exit codes."""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys
import tempfile
from pathlib import Path

from fmpy.validation import validate_fmu

from controller_fmu.native.build import build_native_fmu, controller_model
from controller_fmu.native.toolchain import LINUX64, platform_report, select_platforms
from controller_fmu.variables import (
    controller_spec,
    parameter_values,
    parameters_from_file_values,
)
from mtn_fmu.build import build_all, build_native_fmus, variable_docs
from mtn_fmu.cli.arguments import (
    EXIT_FAILED,
    EXIT_INCOMPLETE,
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    fmu_structure,
    me_settings_of,
    parse_assignments,
    parse_connections,
    structure_given,
    structure_of,
    timeout_option,
)
from mtn_fmu.commissioning import (
    TuneError,
    TuneInputError,
    TuneRequest,
    tune,
    write_tuned_parameters,
)
from mtn_fmu.cosim.guard import Interrupted, RunGuard
from mtn_fmu.cosim.isolation import IsolatedRunError, run_isolated
from mtn_fmu.cosim.loader import FmuLoadError, read_description
from mtn_fmu.cosim.native_loop import LoopUnavailableError, library_path
from mtn_fmu.outputs import atomic_write_text, check_writable_file, save_figure
from mtn_fmu.parameter_file import check_parameter_types, read_parameter_file
from mtn_fmu.presets import preset
from mtn_fmu.studies.margins import (
    MarginSpec,
    MarginsResult,
    plant_constants,
    run_margins,
    tuned_study,
)
from mtn_fmu.studies.regress import run_regression
from mtn_fmu.studies.runs import StudyInterrupted, stop_on_signals
from mtn_fmu.studies.scenario import Connections, load_scenario
from mtn_fmu.studies.sweep import run_sweep
from plant_models.c_plants import build_example_plants


def cmd_build(args: argparse.Namespace) -> int:
    structure = structure_of(args)
    params = None
    if args.parameters is not None:
        tuned = read_parameter_file(args.parameters)
        if tuned.structure is not None:
            if structure_given(args) and tuned.structure != structure:
                raise UsageError(
                    f"{args.parameters} is for {tuned.structure}, the options ask for {structure}"
                )
            structure = tuned.structure
        spec = controller_spec(structure).variables
        check_parameter_types(tuned, {v.name: v.type for v in spec if v.causality == "parameter"})
        params = parameters_from_file_values(tuned.values, structure)
    args.fmi_version = args.fmi_version or [2, 3]
    native = args.native and structure.approximator == "mtn"
    if native:
        try:  # before anything is written: a platform asked for but not buildable
            platforms, skipped = select_platforms(args.platforms)
        except RuntimeError as exc:
            print(f"mtn-fmu build: native FMUs: {exc}", file=sys.stderr)
            return EXIT_FAILED
    # a parameters file tunes the controller: the plant FMUs are the same as without it,
    # so they are written only when asked for (--plants)
    plants = args.plants if args.plants is not None else args.parameters is None
    for path in build_all(args.output_dir, structure, params, plants=plants):
        print(path)
    if not plants and args.plants is None:
        print(
            "mtn-fmu build: the controller FMUs only (--parameters tunes the controller; "
            "--plants also builds the plant FMUs)",
            file=sys.stderr,
        )
    if native:
        for line in platform_report(platforms, skipped):
            print(f"mtn-fmu build: {line}", file=sys.stderr)
        try:
            paths = build_native_fmus(
                args.output_dir,
                structure,
                tuple(args.fmi_version),
                platforms,
                params=params,
                plants=plants,
            )
        except (OSError, RuntimeError) as exc:  # a compilation failed
            print(f"mtn-fmu build: native FMUs: {exc}", file=sys.stderr)
            return EXIT_FAILED
        for path in paths:
            print(path)

        try:  # cosimulate's native loop, compiled once into the cache
            print(f"mtn-fmu build: cosimulate's native loop: {library_path()}", file=sys.stderr)
        except LoopUnavailableError as exc:
            print(f"mtn-fmu build: {exc}", file=sys.stderr)
    elif args.native:
        print(
            f"mtn-fmu build: no native FMU for approximator {structure.approximator!r} "
            "(the native controller is the MTN only)",
            file=sys.stderr,
        )
    if args.example_plants:
        try:
            paths = build_example_plants(args.output_dir)
        except (OSError, RuntimeError) as exc:  # no C compiler, or it failed
            print(f"mtn-fmu build: example plants: {exc}", file=sys.stderr)
            return EXIT_FAILED
        for path in paths:
            print(path)
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    status = EXIT_OK
    for path in args.fmus:
        if not Path(path).is_file():
            raise UsageError(f"FMU not found: {path}")
        try:
            # a refused archive (a bomb, an absolute or symlink entry), not a zip, no or
            # unparsable model description: exit 2; schema problems: exit 1, below
            read_description(path, validate=False)
            problems = validate_fmu(str(path))
        except FmuLoadError as exc:
            print(f"mtn-fmu validate: {exc}", file=sys.stderr)
            status = EXIT_USAGE
            continue
        except Exception as exc:  # FMPy's bare exceptions
            print(f"mtn-fmu validate: {path} is not a valid FMU: {exc}", file=sys.stderr)
            status = EXIT_USAGE
            continue
        if problems:
            status = max(status, EXIT_FAILED)
            print(f"mtn-fmu validate: {path}: {len(problems)} problem(s)", file=sys.stderr)
            for problem in problems:
                print(f"  {problem}", file=sys.stderr)
        else:
            print(f"{path}: no problems found")
    return status


def cmd_docs(args: argparse.Namespace) -> int:
    args.output.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.output, variable_docs())
    print(args.output)
    return EXIT_OK


def cmd_regress(args: argparse.Namespace) -> int:
    try:
        with stop_on_signals():
            report = run_regression(
                args.files,
                args.report_dir,
                update_golden=args.update_golden,
                build_dir=args.build_dir,
                run_timeout=args.run_timeout,
            )
    except KeyboardInterrupt as exc:  # SIGINT, SIGTERM: one line, what was kept, exit 130/143
        return _interrupted("regress", exc)
    for o in report.outcomes:
        stream = sys.stdout if o.status == "passed" else sys.stderr
        ran = "; plant through model exchange" if o.plant_interface.startswith("model") else ""
        print(f"{o.status.upper():6s} {o.name} ({o.duration:.1f} s{ran})", file=stream)
        if o.status != "passed":
            for line in o.details():
                print(f"       {line}", file=stream)
    md, junit = args.report_dir / "summary.md", args.report_dir / "junit.xml"
    if report.output_error:  # the verdicts above stand; the reports are not there
        print(f"{report.headline()}; no reports written", file=sys.stderr)
        print(f"mtn-fmu regress: {report.output_error}", file=sys.stderr)
    else:
        print(f"{report.headline()}; reports: {md}, {junit}")
    return report.exit_code


def cmd_sweep(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if scenario.sweep is None:
        raise UsageError(f"{args.scenario}: no [sweep] table (see scenarios/README.md)")
    for setup in (scenario.controller, scenario.plant):  # a refused FMU: exit 2 at once,
        if setup.path is not None:  # not one failed run after another
            read_description(setup.path, validate=False)
    changes = {}
    if args.runs is not None:
        if scenario.sweep.kind != "monte_carlo":
            raise UsageError("--runs is for a monte_carlo sweep (a grid has its size)")
        changes["runs"] = args.runs
    if args.seed is not None:
        changes["seed"] = args.seed
    if changes:
        scenario = dataclasses.replace(
            scenario, sweep=dataclasses.replace(scenario.sweep, **changes)
        )
    if args.stop_time is not None:
        scenario = scenario.with_changes(stop_time=args.stop_time)
        print("note: thresholds not checked, --stop-time changes the run", file=sys.stderr)
    try:
        with stop_on_signals():
            result = run_sweep(
                scenario,
                args.output_dir,
                workers=args.workers,
                scheduler=args.scheduler,
                max_runs=args.max_runs,
                progress=not args.no_progress,
                overwrite=args.overwrite,
                check_thresholds=args.stop_time is None,
                run_timeout=args.run_timeout,
                retry_failed=args.retry_failed,
                note=lambda text: print(f"mtn-fmu sweep: {text}", file=sys.stderr),
            )
    except KeyboardInterrupt as exc:  # SIGINT, SIGTERM: one line, what was kept, exit 130/143
        return _interrupted("sweep", exc)
    print(result.headline())
    print(f"plant: through {result.plant_interface}")
    print(f"table: {result.table_path}; summary: {result.output_dir / 'summary.md'}")
    if result.failed or result.violated:
        return EXIT_FAILED
    if not result.complete:
        print(
            f"mtn-fmu sweep: incomplete, {result.total - result.done} run(s) to go (exit "
            f"{EXIT_INCOMPLETE}); run the same command again to resume",
            file=sys.stderr,
        )
        return EXIT_INCOMPLETE
    return EXIT_OK


def _interrupted(command: str, exc: KeyboardInterrupt) -> int:
    """The one line of a study stopped by SIGINT or SIGTERM; its exit code (128 + signal)."""
    if isinstance(exc, StudyInterrupted):
        kept = (
            exc.kept or f"interrupted ({exc}) before the runs started; run the same command again"
        )
        print(f"mtn-fmu {command}: {kept}", file=sys.stderr)
        return exc.exit_code
    print(f"mtn-fmu {command}: interrupted; run the same command again", file=sys.stderr)
    return 130


def _controller_values(args: argparse.Namespace, structure) -> dict:
    """The controller's start values: the preset's changes, then ``--set-controller``."""

    chosen = preset(args.preset)
    if chosen.structure != structure:
        raise UsageError(
            f"preset {chosen.name!r} is for {chosen.structure}; the controller FMU is {structure}"
        )
    values = parameter_values(chosen.parameters(), structure, changed=True)
    values.update(parse_assignments(args.set_controller))
    return values


def _margins_tuned(args: argparse.Namespace) -> int:
    """``mtn-fmu margins --parameters FILE``: the study of the plant the file was tuned for
    (:func:`mtn_fmu.studies.margins.tuned_study`), its constants all, or those ``--vary`` names."""

    try:
        study = tuned_study(args.parameters, quick=args.quick)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    changes: dict = {}
    if args.runs is not None:
        changes["monte_carlo_runs"] = args.runs
    if args.seed is not None:
        changes["seed"] = args.seed
    spec = dataclasses.replace(study.spec, **changes)
    if args.plant is None:
        raise UsageError("--parameters needs --plant: the plant FMU the file was tuned for")
    plant = Path(args.plant)
    if not plant.is_file():
        raise UsageError(f"FMU not found: {plant}")
    plant_values = parse_assignments(args.set_plant)
    constants = plant_constants(plant)
    constants.update({k: float(v) for k, v in plant_values.items() if k in constants})
    if args.vary:
        unknown = [n for n in args.vary if n not in constants]
        if unknown:
            raise UsageError(
                f"--vary: {', '.join(unknown)} not a real parameter of {plant.name}; its "
                f"constants are: {', '.join(constants)}"
            )
        constants = {n: constants[n] for n in args.vary}
    values = dict(study.controller_parameters)
    values.update(parse_assignments(args.set_controller))
    me_settings_of(args, plant)
    with tempfile.TemporaryDirectory(prefix="mtn-fmu-margins-") as tmp:
        controller = Path(args.controller) if args.controller else None
        if controller is None:
            try:
                controller = build_native_fmu(
                    controller_model(study.structure), tmp, 2, platforms=(LINUX64,)
                )
            except (OSError, RuntimeError) as exc:
                raise UsageError(
                    f"cannot build the native controller (give --controller): {exc}"
                ) from exc
        if not controller.is_file():
            raise UsageError(f"FMU not found: {controller}")
        built_for = fmu_structure(controller)
        if built_for != study.structure:
            raise UsageError(
                f"{args.parameters} is for {study.structure}; {controller.name} is {built_for}"
            )
        result = run_margins(
            controller,
            plant,
            spec=spec,
            targets=study.targets,
            controller_parameters=values,
            plant_parameters=plant_values,
            connections=study.connections,
            constants=constants,
            workers=args.workers,
            scheduler=args.scheduler,
            output_dir=args.output_dir,
            progress=not args.no_progress,
            title=f"{args.parameters.name}: {controller.name} on {plant.name}",
            run_timeout=args.run_timeout,
            overwrite=args.overwrite,
            note=_margins_note,
            plant_interface=args.plant_interface,
            me_tolerance=args.me_tolerance,
        )
    return _margins_report(result, args.output_dir)


def _margins_report(result: MarginsResult, output_dir: Path) -> int:
    """Print a margins study's summary and headline; its exit code (1: a run missed)."""
    print(result.summary)
    print(result.headline())
    print(f"written: {output_dir / 'margins.csv'}, margins.md, margins.png")
    return EXIT_OK if result.passed else EXIT_FAILED


def _margins_note(text: str) -> None:
    print(f"mtn-fmu margins: {text}", file=sys.stderr)


def cmd_margins(args: argparse.Namespace) -> int:
    """``mtn-fmu margins``; SIGINT and SIGTERM: the runs done kept, one line, 130/143."""
    try:
        with stop_on_signals():
            return _cmd_margins(args)
    except KeyboardInterrupt as exc:
        return _interrupted("margins", exc)


def _cmd_margins(args: argparse.Namespace) -> int:
    if args.parameters is not None:
        return _margins_tuned(args)
    chosen = preset(args.preset)
    spec = MarginSpec.quick() if args.quick else MarginSpec()
    changes: dict = {}
    if args.runs is not None:
        changes["monte_carlo_runs"] = args.runs
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.travel is not None:
        changes["travel"] = args.travel
    if args.u_limit is not None:
        changes["u_limit"] = args.u_limit
    spec = dataclasses.replace(spec, **changes)
    with tempfile.TemporaryDirectory(prefix="mtn-fmu-margins-") as tmp:
        controller = Path(args.controller) if args.controller else None
        plant = Path(args.plant) if args.plant else None
        if controller is None or plant is None:
            try:
                built_c, built_p = build_native_fmus(tmp, chosen.structure, (2,), (LINUX64,))
            except (OSError, RuntimeError) as exc:
                raise UsageError(
                    f"cannot build the native FMUs (give --controller and --plant): {exc}"
                ) from exc
            controller = controller or built_c
            plant = plant or built_p
        for path in (controller, plant):
            if not path.is_file():
                raise UsageError(f"FMU not found: {path}")
        me_settings_of(args, plant)
        structure = fmu_structure(controller)
        values = _controller_values(args, structure)
        connections = Connections(
            plant_to_controller=tuple(parse_connections(args.feedback, {"y": "y"}).items()),
            controller_to_plant=tuple(parse_connections(args.drive, {"u": "u"}).items()),
        )
        result = run_margins(
            controller,
            plant,
            spec=spec,
            controller_parameters=values,
            plant_parameters=parse_assignments(args.set_plant),
            connections=connections,
            workers=args.workers,
            scheduler=args.scheduler,
            output_dir=args.output_dir,
            progress=not args.no_progress,
            title=f"preset {chosen.name}, {controller.name} on {plant.name}",
            run_timeout=args.run_timeout,
            overwrite=args.overwrite,
            note=_margins_note,
            plant_interface=args.plant_interface,
            me_tolerance=args.me_tolerance,
        )
    return _margins_report(result, args.output_dir)


#: ``mtn-fmu tune``'s default wall-time bound (s).
TUNE_TIMEOUT = 3600.0

#: The request's fields as the library's messages name them, and their options.
_TUNE_FIELDS = re.compile(
    r"\b(u_min|u_max|y_step|y_min|y_max|max_time|sample_time)\b|^(bandwidth|order)(?= must)"
)


def _tune_flags(message: str) -> str:
    """A commissioning message in the terms of ``mtn-fmu tune``: ``u_min`` -> ``--u-min``."""
    return _TUNE_FIELDS.sub(lambda m: "--" + m.group(0).replace("_", "-"), message)


def cmd_tune(args: argparse.Namespace) -> int:
    (output, feedback), *more = parse_connections(args.feedback, {"y": "y"}).items()
    (drive, plant_input), *more_drive = parse_connections(args.drive, {"u": "u"}).items()
    if more or more_drive or feedback != "y" or drive != "u":
        raise UsageError("tune connects one plant output to y and u to one plant input")
    me_settings_of(args, Path(args.plant))
    try:
        request = TuneRequest(
            Path(args.plant),
            output=output,
            input=plant_input,
            u_min=args.u_min,
            u_max=args.u_max,
            y_step=args.y_step,
            bandwidth=args.bandwidth,
            sample_time=args.sample_time,
            order=args.order,
            plant_parameters=tuple(parse_assignments(args.set_plant).items()),
            y_min=args.y_min,
            y_max=args.y_max,
            max_time=args.max_time,
            plant_interface=args.plant_interface,
            me_tolerance=args.me_tolerance,
        )
    except TuneInputError as exc:
        raise UsageError(_tune_flags(str(exc))) from exc
    timeout = timeout_option(args.timeout) or TUNE_TIMEOUT
    for path in (args.output, args.plot):
        if path:
            check_writable_file(path)  # before the experiments: exit 2
    # the experiments and the check in a child process: a plant FMU that crashes or hangs
    # ends it, not the tool; its temporary files (the compiler's too) go with the guard's
    with RunGuard(math.inf):
        try:
            result = run_isolated(
                lambda guard: tune(request, progress=lambda text: guard.say(_tune_flags(text))),
                timeout,
            )
        except TuneInputError as exc:
            raise UsageError(_tune_flags(str(exc))) from exc
        except TuneError as exc:
            print(f"mtn-fmu tune: {_tune_flags(str(exc))}", file=sys.stderr)
            return EXIT_FAILED
        except Interrupted as exc:
            where = f" {exc.where}" if exc.where else ""
            print(f"mtn-fmu tune: interrupted ({exc}){where}; nothing written", file=sys.stderr)
            return exc.exit_code
        except IsolatedRunError as exc:
            print(f"mtn-fmu tune: {exc}; nothing written", file=sys.stderr)
            return EXIT_FAILED
    print(result.report())
    if args.plot:
        print(f"plot: {save_figure(result.figure(), args.plot, dpi=100)}")
    if not result.passed:
        failed = [f"{c.name} ({'; '.join(c.failures)})" for c in result.checks if not c.passed]
        print(f"mtn-fmu tune: no design passed the check: {', '.join(failed)}", file=sys.stderr)
        print(
            "mtn-fmu tune: what could change: a smaller --y-step, a wider --u-min/--u-max, a "
            "lower --bandwidth, or a shorter --sample-time (see the report above)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    print(f"parameters: {write_tuned_parameters(result, args.output)}")
    return EXIT_OK
