"""``mtn-fmu cosim``: co-simulate the controller FMU with a plant FMU, guarded against
interrupts, crashes and hangs, and write the metrics, the CSV, the figure and the SSP."""

from __future__ import annotations

import argparse
import math
import sys

from mtn_fmu.build import build_all
from mtn_fmu.cli.arguments import (
    EXIT_FAILED,
    EXIT_OK,
    UsageError,
    default_fmu,
    fmu_structure,
    me_settings_of,
    parameters_file,
    parse_assignments,
    parse_connections,
    reference_of,
    structure_of,
    timeout_option,
)
from mtn_fmu.cosim import CosimulationError, cosimulate
from mtn_fmu.cosim.checks import hydraulic_design_warning
from mtn_fmu.cosim.guard import Interrupted, RunGuard, RunRecord, signal_name
from mtn_fmu.cosim.isolation import IsolatedRunError, kept_csv, run_isolated, write_result_csv
from mtn_fmu.cosim.labels import control_limits, run_title, signal_units
from mtn_fmu.cosim.loader import describe_interface
from mtn_fmu.cosim.native_loop import LoopUnavailableError
from mtn_fmu.cosim.ssp import check_ssp_plant, write_ssp
from mtn_fmu.outputs import check_writable_file, save_figure
from mtn_fmu.reference import Reference, SineReference, StepReference, TableReference

__all__ = ["cmd_cosim"]


def cmd_cosim(args: argparse.Namespace) -> int:
    controller = default_fmu(args.controller, "MTNController")
    plant = default_fmu(args.plant, "HydraulicServo")
    if args.build and not (controller.is_file() and plant.is_file()):
        build_all(controller.parent, structure_of(args))
    reference = reference_of(args)
    p2c = parse_connections(args.feedback, {"y": "y"})
    c2p = parse_connections(args.drive, {"u": "u"})
    ctrl_params: dict = {}
    step_size = args.step_size
    if args.parameters is not None:
        if not controller.is_file():
            raise UsageError(f"FMU not found: {controller}")
        _, ctrl_params = parameters_file(args.parameters, fmu_structure(controller), fmu=controller)
        if step_size is None and "sample_time" in ctrl_params:
            step_size = float(ctrl_params["sample_time"])  # one sample per communication step
    ctrl_params.update(parse_assignments(args.set_controller))
    plant_params = parse_assignments(args.set_plant)
    _check_times(args.stop_time, args.step_size)
    timeout = timeout_option(args.timeout)
    for path in (args.csv, args.plot, args.ssp):
        if path:
            check_writable_file(path)  # before the run: exit 2, nothing simulated
    me_settings = me_settings_of(args, plant)
    if args.ssp and plant.is_file():  # refused before the run, not after it
        check_ssp_plant(plant)
    # said once the FMUs took the input: after the run, or with its failure
    warning = hydraulic_design_warning(controller, plant, ctrl_params)

    def say_warning() -> None:
        if warning:
            print(f"mtn-fmu cosim: {warning}", file=sys.stderr)

    def run(_guard: object = None):
        return cosimulate(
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

    def abandoned(reason: str, signum: int, record: RunRecord | None) -> None:
        # the watchdog's: the main thread is stuck in an FMU's native code
        role, t = record.position() if record is not None else ("", None)
        kept = kept_csv(args.csv, record.partial() if record is not None else None)
        who = f"the {role} FMU" if role else "the run"
        at = f" at t = {t:.6g} s" if t is not None else ""
        if reason == "timeout":
            text = (
                f"no result within {guard.deadline_seconds:.3g} s (the wall-time bound, "
                f"--timeout): {who} still running{at}"
            )
        else:
            text = f"interrupted ({signal_name(signum)}){at}: {who} did not return from its call"
        print(f"mtn-fmu cosim: {text}; {kept}", file=sys.stderr, flush=True)

    with RunGuard(math.inf if args.isolate else timeout, abandoned) as guard:
        try:
            result = run_isolated(run, timeout) if args.isolate else run()
            guard.disarm()
        except LoopUnavailableError as exc:
            raise UsageError(str(exc)) from exc
        except CosimulationError as exc:
            say_warning()
            print(f"mtn-fmu cosim: {exc}", file=sys.stderr)
            if exc.partial is not None and args.csv:
                write_result_csv(args.csv, exc.partial)
                print(f"partial result written to {args.csv}", file=sys.stderr)
            return EXIT_FAILED
        except Interrupted as exc:
            at = f" at t = {exc.reached:.6g} s" if exc.reached is not None else ""
            kept = kept_csv(args.csv, exc.partial)
            print(f"mtn-fmu cosim: interrupted ({exc}){at}; {kept}", file=sys.stderr)
            return exc.exit_code
        except IsolatedRunError as exc:
            print(
                f"mtn-fmu cosim: {exc}; {kept_csv(args.csv, exc.outcome.partial)}", file=sys.stderr
            )
            return EXIT_FAILED
        say_warning()
        try:
            return _cosim_outputs(
                args, result, reference, controller, plant, p2c, c2p, ctrl_params, plant_params,
                me_settings,
            )  # fmt: skip
        except Interrupted as exc:
            print(f"mtn-fmu cosim: interrupted ({exc}) while writing the outputs", file=sys.stderr)
            return exc.exit_code


def _cosim_outputs(
    args, result, reference, controller, plant, p2c, c2p, ctrl_params, plant_params, me_settings
) -> int:
    """Print the metrics of a finished ``cosim`` and write its CSV, plot and SSP."""
    m = result.metrics()
    mape = "undefined (the reference is zero somewhere)" if m.mape != m.mape else f"{m.mape:.4f} %"
    print(f"RMSE {m.rmse:.5f}  MAE {m.mae:.5f}  MAPE {mape}")
    print(f"controller: {controller}")
    ran = describe_interface(result.plant_interface, me_settings)
    print(f"plant: {plant}" + (f", through {ran}" if result.plant_interface == "me" else ""))
    print(f"loop: {result.loop} ({_LOOP_WHERE[result.loop]})")
    if args.csv:
        print(f"result: {write_result_csv(args.csv, result.data)}")
    if args.plot:
        scenario = _reference_text(reference)
        title = run_title(
            controller, plant, result.loop, scenario, result.step_size, args.stop_time
        )
        units = signal_units(controller, plant, p2c, c2p)
        limits = {name: control_limits(controller, ctrl_params) for name in c2p}
        figure = result.figure(title=title, units=units, limits=limits)
        print(f"plot: {save_figure(figure, args.plot, dpi=110)}")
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
