"""The ``mtn-fmu`` subcommands: each ``cmd_<name>(args)`` runs one and returns its exit
code; :mod:`mtn_fmu.cli` defines the options and maps exceptions to exit codes."""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path
from xml.etree import ElementTree

from fmpy.util import write_csv
from fmpy.validation import validate_fmu

from controller_fmu.export import read_build_options
from controller_fmu.native.build import build_native_fmu, controller_model
from controller_fmu.native.toolchain import LINUX64, platform_report, select_platforms
from controller_fmu.variables import (
    controller_spec,
    parameter_values,
    parameters_from_file_values,
)
from mtn_fmu.build import build_all, build_native_fmus, variable_docs
from mtn_fmu.commissioning import (
    TuneError,
    TuneInputError,
    TuneRequest,
    tune,
    write_tuned_parameters,
)
from mtn_fmu.cosim import CosimulationError, cosimulate
from mtn_fmu.cosim.checks import hydraulic_design_warning
from mtn_fmu.cosim.labels import control_limits, run_title, signal_units
from mtn_fmu.cosim.loader import FmuLoadError, describe_interface, interface_of, read_description
from mtn_fmu.cosim.model_exchange import ModelExchangeSettings
from mtn_fmu.cosim.native_loop import LoopUnavailableError, library_path
from mtn_fmu.cosim.ssp import check_ssp_plant, write_ssp
from mtn_fmu.errors import InputError
from mtn_fmu.outputs import atomic_write_text
from mtn_fmu.parameter_file import check_parameter_types, read_parameter_file
from mtn_fmu.parameters import ControllerStructure
from mtn_fmu.presets import preset
from mtn_fmu.reference import Reference, SineReference, StepReference, TableReference
from mtn_fmu.studies.margins import (
    MarginSpec,
    MarginsResult,
    plant_constants,
    run_margins,
    tuned_study,
)
from mtn_fmu.studies.regress import run_regression
from mtn_fmu.studies.scenario import Connections, load_scenario
from mtn_fmu.studies.sweep import run_sweep
from plant_models.c_plants import build_example_plants

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
#: ``mtn-fmu sweep`` stopped by ``--max-runs`` with runs to go (none failed so far): a
#: script must not take a partial study for a finished one
EXIT_INCOMPLETE = 3


class UsageError(InputError):
    """Unusable command-line input (exit code 2)."""


def _structure(args: argparse.Namespace):
    return ControllerStructure(
        n=args.order,
        t=args.degree,
        approximator=args.approximator,
        centres=args.centres,
        hidden=args.hidden,
    )


def cmd_build(args: argparse.Namespace) -> int:
    structure = _structure(args)
    params = None
    if args.parameters is not None:
        tuned = read_parameter_file(args.parameters)
        if tuned.structure is not None:
            if _structure_given(args) and tuned.structure != structure:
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


def _structure_given(args: argparse.Namespace) -> bool:
    """Whether the command line set a structure option (not just the defaults)."""

    return _structure(args) != ControllerStructure()


def _parse_assignments(items: Sequence[str]) -> dict[str, float | int | bool | str]:
    out: dict[str, float | int | bool | str] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise UsageError(f"expected NAME=VALUE, got {item!r}")
        value: float | int | bool | str
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = int(text)
            except ValueError:
                try:
                    value = float(text)
                except ValueError:
                    value = text
        out[name] = value
    return out


def _parse_connections(items: Sequence[str], default: dict[str, str]) -> dict[str, str]:
    if not items:
        return dict(default)
    out = {}
    for item in items:
        src, sep, dst = item.partition("->")
        if not sep or not src.strip() or not dst.strip():
            raise UsageError(f"expected SOURCE->TARGET, got {item!r}")
        out[src.strip()] = dst.strip()
    return out


def _reference(args: argparse.Namespace) -> Reference:
    kind = args.reference
    if kind == "step":
        return StepReference(final=args.step_value, time=args.step_time)
    if kind == "sine":
        return SineReference(args.sine_offset, args.sine_amplitude, args.sine_omega)
    if kind.startswith("csv:"):
        try:
            return TableReference.from_csv(kind[4:])
        except (OSError, ValueError) as exc:
            raise UsageError(str(exc)) from exc
    raise UsageError(f"--reference must be step, sine or csv:FILE, got {kind!r}")


def _default_fmu(given: str | None, identifier: str) -> Path:
    """``given``, or ``dist/<identifier>-native-fmi2.fmu`` when it exists (no Python
    needed by the host, what ``--ssp`` then packs), else the Python ``dist/<identifier>.fmu``."""
    if given is not None:
        return Path(given)
    native = Path("dist") / f"{identifier}-native-fmi2.fmu"
    return native if native.is_file() else Path("dist") / f"{identifier}.fmu"


def cmd_cosim(args: argparse.Namespace) -> int:
    controller = _default_fmu(args.controller, "MTNController")
    plant = _default_fmu(args.plant, "HydraulicServo")
    if args.build and not (controller.is_file() and plant.is_file()):
        build_all(controller.parent, _structure(args))
    reference = _reference(args)
    p2c = _parse_connections(args.feedback, {"y": "y"})
    c2p = _parse_connections(args.drive, {"u": "u"})
    ctrl_params: dict = {}
    step_size = args.step_size
    if args.parameters is not None:
        if not controller.is_file():
            raise UsageError(f"FMU not found: {controller}")
        _, ctrl_params = _parameters_file(
            args.parameters, _fmu_structure(controller), fmu=controller
        )
        if step_size is None and "sample_time" in ctrl_params:
            step_size = float(ctrl_params["sample_time"])  # one sample per communication step
    ctrl_params.update(_parse_assignments(args.set_controller))
    plant_params = _parse_assignments(args.set_plant)
    _check_times(args.stop_time, args.step_size)
    me_settings = _me_settings(args, plant)
    if args.ssp and plant.is_file():  # refused before the run, not after it
        check_ssp_plant(plant)
    # said once the FMUs took the input: after the run, or with its failure
    warning = hydraulic_design_warning(controller, plant, ctrl_params)
    try:
        result = cosimulate(
            controller,
            plant,
            reference,
            args.stop_time,
            step_size,
            plant_to_controller=p2c,
            controller_to_plant=c2p,
            controller_parameters=ctrl_params,
            plant_parameters=plant_params,
            debug_logging=args.debug_logging,
            loop=args.loop,
            plant_interface=args.plant_interface,
            plant_me_settings=me_settings,
        )
    except LoopUnavailableError as exc:
        raise UsageError(str(exc)) from exc
    except CosimulationError as exc:
        if warning:
            print(f"mtn-fmu cosim: {warning}", file=sys.stderr)
        print(f"mtn-fmu cosim: {exc}", file=sys.stderr)
        if exc.partial is not None and args.csv:
            Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
            write_csv(args.csv, exc.partial)
            print(f"partial result written to {args.csv}", file=sys.stderr)
        return EXIT_FAILED
    if warning:
        print(f"mtn-fmu cosim: {warning}", file=sys.stderr)
    m = result.metrics()
    mape = "undefined (the reference is zero somewhere)" if m.mape != m.mape else f"{m.mape:.4f} %"
    print(f"RMSE {m.rmse:.5f}  MAE {m.mae:.5f}  MAPE {mape}")
    print(f"controller: {controller}")
    ran = describe_interface(result.plant_interface, me_settings)
    print(f"plant: {plant}" + (f", through {ran}" if result.plant_interface == "me" else ""))
    print(f"loop: {result.loop} ({_LOOP_WHERE[result.loop]})")
    if args.csv:
        print(f"result: {result.write_csv(args.csv)}")
    if args.plot:
        scenario = _reference_text(reference)
        title = run_title(
            controller, plant, result.loop, scenario, result.step_size, args.stop_time
        )
        units = signal_units(controller, plant, p2c, c2p)
        limits = {name: control_limits(controller, ctrl_params) for name in c2p}
        print(f"plot: {result.plot(args.plot, title=title, units=units, limits=limits)}")
    if args.ssp:
        constant = args.reference == "step" and args.step_time == 0.0
        path = write_ssp(
            args.ssp,
            controller,
            plant,
            plant_to_controller=p2c,
            controller_to_plant=c2p,
            controller_parameters=ctrl_params,
            plant_parameters=plant_params,
            stop_time=args.stop_time,
            step_size=result.step_size,
            reference_value=args.step_value if constant else None,
        )
        there = " (its masters run the plant through co-simulation)"
        print(f"ssp: {path}" + (there if result.plant_interface == "me" else ""))
    return EXIT_OK


def _me_settings(args: argparse.Namespace, plant: Path) -> ModelExchangeSettings | None:
    """The model-exchange settings ``--me-tolerance`` gives (``None`` without it), refused
    for a plant that runs through co-simulation (it would change nothing)."""
    if args.me_tolerance is None:
        return None
    try:
        settings = ModelExchangeSettings(relative_tolerance=args.me_tolerance)
    except InputError as exc:
        raise UsageError(str(exc).replace("relative_tolerance", "--me-tolerance")) from exc
    if plant.is_file() and interface_of(plant, args.plant_interface) != "me":
        raise UsageError(
            f"--me-tolerance is for a model-exchange plant; {plant.name} runs through "
            "co-simulation (add --plant-interface me to integrate it here)"
        )
    return settings


def _check_times(stop_time: float, step_size: float | None) -> None:
    """Refuse a ``--stop-time`` or ``--step-size`` that is not a finite number > 0, by its
    option's name."""
    for option, value in (("--stop-time", stop_time), ("--step-size", step_size)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{option} must be a finite number > 0, got {value:g}")


#: Where ``cosimulate``'s loop ran, as ``mtn-fmu cosim`` prints it.
_LOOP_WHERE = {"native": "in C, over the FMUs' own binaries", "python": "in Python, through FMPy"}


def _reference_text(reference: Reference) -> str:
    """The reference in words, for a figure's title."""
    if isinstance(reference, StepReference):
        return f"step {reference.initial:g} -> {reference.final:g} at {reference.time:g} s"
    if isinstance(reference, SineReference):
        return f"sine {reference.offset:g} + {reference.amplitude:g} sin({reference.omega:g} t)"
    if isinstance(reference, TableReference):
        return f"table reference ({len(reference.times)} points)"
    return type(reference).__name__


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
    report = run_regression(
        args.files,
        args.report_dir,
        update_golden=args.update_golden,
        build_dir=args.build_dir,
    )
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
        result = run_sweep(
            scenario,
            args.output_dir,
            workers=args.workers,
            scheduler=args.scheduler,
            max_runs=args.max_runs,
            progress=not args.no_progress,
            overwrite=args.overwrite,
            check_thresholds=args.stop_time is None,
        )
    except KeyboardInterrupt:
        print("mtn-fmu sweep: interrupted; run the same command again to resume", file=sys.stderr)
        return EXIT_FAILED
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


def _parameters_file(path: Path | None, structure, fmu: Path | None = None):
    """``(structure, values)`` of a parameters file (``mtn-fmu tune``'s output): the file's
    structure must be the controller's."""

    if path is None:
        return structure, {}
    tuned = read_parameter_file(path)
    if fmu is not None:  # its names and value types against the FMU's parameters
        variables = read_description(fmu, validate=False).modelVariables
        types = {v.name: v.type for v in variables if v.causality == "parameter"}
        check_parameter_types(tuned, types, f"the controller FMU {fmu.name}")
    if tuned.structure is not None and structure is not None and tuned.structure != structure:
        raise UsageError(
            f"{path} is for a controller with {tuned.structure}; this one has {structure} "
            f"(build one for it: mtn-fmu build --parameters {path})"
        )
    return tuned.structure or structure, tuned.values


def _controller_values(args: argparse.Namespace, structure) -> dict:
    """The controller's start values: the preset's changes, then ``--set-controller``."""

    chosen = preset(args.preset)
    if chosen.structure != structure:
        raise UsageError(
            f"preset {chosen.name!r} is for {chosen.structure}; the controller FMU is {structure}"
        )
    values = parameter_values(chosen.parameters(), structure, changed=True)
    values.update(_parse_assignments(args.set_controller))
    return values


def _fmu_structure(path: Path):
    """The controller structure an FMU was built with (its BuildOptions)."""

    try:
        read_description(path, validate=False)  # a refused archive or a bomb: FmuLoadError
        with zipfile.ZipFile(path) as z:
            options = read_build_options(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as exc:
        raise UsageError(f"{path} is not a valid FMU: {exc}") from exc
    if not options:
        raise UsageError(f"{path} was not built by mtn-fmu (no BuildOptions): give its parameters")
    return ControllerStructure(
        n=int(options["n"]),
        t=int(options["t"]),
        approximator=options["approximator"],
        centres=int(options.get("centres", 3)),
        hidden=int(options.get("hidden", 20)),
    )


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
    plant_values = _parse_assignments(args.set_plant)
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
    values.update(_parse_assignments(args.set_controller))
    _me_settings(args, plant)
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
        built_for = _fmu_structure(controller)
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


def cmd_margins(args: argparse.Namespace) -> int:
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
        _me_settings(args, plant)
        structure = _fmu_structure(controller)
        values = _controller_values(args, structure)
        connections = Connections(
            plant_to_controller=tuple(_parse_connections(args.feedback, {"y": "y"}).items()),
            controller_to_plant=tuple(_parse_connections(args.drive, {"u": "u"}).items()),
        )
        result = run_margins(
            controller,
            plant,
            spec=spec,
            controller_parameters=values,
            plant_parameters=_parse_assignments(args.set_plant),
            connections=connections,
            workers=args.workers,
            scheduler=args.scheduler,
            output_dir=args.output_dir,
            progress=not args.no_progress,
            title=f"preset {chosen.name}, {controller.name} on {plant.name}",
            plant_interface=args.plant_interface,
            me_tolerance=args.me_tolerance,
        )
    return _margins_report(result, args.output_dir)


#: The request's fields as the library's messages name them, and their options.
_TUNE_FIELDS = re.compile(r"\b(u_min|u_max|y_step|sample_time)\b|^(bandwidth|order)(?= must)")


def _tune_flags(message: str) -> str:
    """A commissioning message in the terms of ``mtn-fmu tune``: ``u_min`` -> ``--u-min``."""
    return _TUNE_FIELDS.sub(lambda m: "--" + m.group(0).replace("_", "-"), message)


def cmd_tune(args: argparse.Namespace) -> int:
    (output, feedback), *more = _parse_connections(args.feedback, {"y": "y"}).items()
    (drive, plant_input), *more_drive = _parse_connections(args.drive, {"u": "u"}).items()
    if more or more_drive or feedback != "y" or drive != "u":
        raise UsageError("tune connects one plant output to y and u to one plant input")
    _me_settings(args, Path(args.plant))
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
            plant_parameters=tuple(_parse_assignments(args.set_plant).items()),
            plant_interface=args.plant_interface,
            me_tolerance=args.me_tolerance,
        )
        result = tune(request, progress=lambda text: print(text, file=sys.stderr))
    except TuneInputError as exc:
        raise UsageError(_tune_flags(str(exc))) from exc
    except TuneError as exc:
        print(f"mtn-fmu tune: {_tune_flags(str(exc))}", file=sys.stderr)
        return EXIT_FAILED
    print(result.report())
    if args.plot:
        print(f"plot: {result.plot(args.plot)}")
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
