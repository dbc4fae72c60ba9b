"""`locoman validate`: a plan file's verdict, and how often it holds on robots that differ
from the model (a dispersion study, on a Dask cluster).

    locoman validate PLAN [--node | --offline] [--dispersions N] [--seed S]
                          [--magnitude NAME=VALUE ...] [--scene FILE] [--scheduler ADDR]

By the node: the validator node (/locoman/validate_plan) gives its verdict, and runs a study
on its own dask_scheduler. Offline: the validator runs in this process with
config/validator.yaml's parameters, and the study's samples on a cluster started on this
machine (one worker per core), or on the cluster whose scheduler is at --scheduler
(docs/dispersions.md). By default the node is asked when it is on the ROS graph, else the
plan is validated offline; the first line says which. --scene, --scheduler, --workers and
--output are offline options.
"""

from __future__ import annotations

import dataclasses
import sys

from locoman_common.cluster import close_client, open_client
from locoman_common.errors import ErrorCode, code_name
from locoman_planner.report.data import VIOLATION_NAMES
from locoman_planner.ros.client import LocomanClient, LocomanError
from locoman_planner.ros.exit_codes import BAD_INPUT, NO_PLAN, NO_SERVER, PLANNED, fail
from locoman_planner.ros.output_files import check_output, save_plan
from locoman_planner.ros.report_command import (
    STUDY_KEY,
    load_plan_and_scene,
    offline_input,
    plan_file_message,
)
from locoman_validator.dispersion import DispersionOptions
from locoman_validator.simulate import Validator
from locoman_validator.study import RATIOS, StudyResult, run_study

MAX_DISPERSIONS = 10_000  # as the validator node's max_dispersions
NODE_LOOK = 3.0  # s to look for the validator node on the ROS graph before going offline


def add_parser(commands, connection) -> None:
    """The `validate` subcommand; ``connection``: the parser of --namespace and --timeout."""
    validate = commands.add_parser(
        "validate", parents=[connection],
        help="a plan file's verdict, and a dispersion study of it",
        description="A plan file's verdict from the validator node, or offline when no node "
                    "answers (or with --offline; config/validator.yaml's parameters); with "
                    "--dispersions N, also on N dispersed plants (masses, centres of mass, "
                    "payload, friction, sensor noise, delay) on a Dask cluster, and how many "
                    "are valid and the worst case.",
        epilog="exit codes: 0 valid (on every sample), 1 not valid, 2 bad input (an "
               "unreadable plan file, or one for another scene), 3 no validator node or "
               "Dask cluster")
    where = validate.add_mutually_exclusive_group()
    where.add_argument("--node", action="store_true",
                       help="ask the validator node (/locoman/validate_plan); exit 3 if none")
    where.add_argument("--offline", action="store_true",
                       help="validate in this process, whether a node runs or not")
    validate.add_argument("plan_file", metavar="PLAN", help="a plan file (locoman plan --output)")
    validate.add_argument("--scene", metavar="FILE",
                          help="the plan's scene file (default: config/scenes/<plan's scene>.yaml)")
    validate.add_argument("--dispersions", type=int, default=0, metavar="N",
                          help=f"dispersed plants to validate on (0..{MAX_DISPERSIONS}; "
                               "default 0: the nominal plant only)")
    validate.add_argument("--seed", type=int, default=1, metavar="S",
                          help="the study's seed: sample k depends only on (S, k) (default 1)")
    validate.add_argument("--scheduler", default="", metavar="ADDR",
                          help="a Dask scheduler (tcp://host:8786); default: a cluster on "
                               "this machine, one worker per core")
    validate.add_argument("--workers", type=int, default=0, metavar="N",
                          help="workers of the cluster on this machine (default: one per core)")
    validate.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                          help="seconds to wait for --scheduler to answer (default 10)")
    validate.add_argument("--output", metavar="FILE",
                          help="write the plan file again here, with the study's results "
                               "(locoman report shows them)")
    names = ", ".join(f.name for f in dataclasses.fields(DispersionOptions))
    validate.add_argument("--magnitude", action="append", default=[], metavar="NAME=VALUE",
                          help=f"a dispersion magnitude other than its default ({names})")


def offline(args) -> bool:
    """Whether the command validates offline for certain (no ROS needed)."""
    return args.offline or any((args.scene, args.scheduler, args.workers, args.output))


def validate_command(args, node=None) -> int:
    """Validate by the validator node, or offline (``node``: a client node; None: offline)."""
    problem = _check(args)
    if problem:
        return fail(problem, BAD_INPUT, "validate")
    magnitudes = _magnitudes(args.magnitude)
    if isinstance(magnitudes, str):
        return fail(magnitudes, BAD_INPUT, "validate")
    if node is not None:
        client = LocomanClient(node, args.namespace, args.timeout)
        if args.node or client.has_service("validate_plan", min(args.timeout, NODE_LOOK)):
            return _by_node(client, args, magnitudes)
        print(f"locoman validate: no validator node on {client.name('validate_plan')}; "
              "validating offline", file=sys.stderr)
    loaded = load_plan_and_scene(args)
    if not loaded.ok:
        return fail(loaded.message, BAD_INPUT, "validate")
    scene, timeline = loaded.value
    prepared = offline_input(scene, timeline.plan)
    if not prepared.ok:
        return fail(prepared.message, BAD_INPUT, "validate")
    options, plan = prepared.value
    validator = Validator(scene, options)
    nominal = validator.validate(plan)
    if not nominal.ok:
        return fail(nominal.message, BAD_INPUT, "validate")
    report = nominal.value
    print(f"nominal plant: {'valid' if report.valid else f'{len(report.violations)} violations'}"
          f" (torque {report.max_torque_ratio:.3f}, SI load {report.max_wrench_ratio:.3f} of "
          "their limits)")
    for violation in report.violations[:5]:
        print(f"  {VIOLATION_NAMES.get(violation.code, violation.code)} at "
              f"{violation.time:.2f} s: {violation.message}")
    if not args.dispersions:
        return PLANNED if report.valid else NO_PLAN
    client = open_client(args.scheduler, args.connect_timeout, args.workers)
    if not client.ok:
        return fail(client.message, NO_SERVER, "validate")
    try:
        where = args.scheduler or f"{len(client.value.scheduler_info()['workers'])} local workers"
        print(f"dispersions: {args.dispersions} samples, seed {args.seed}, on {where}")
        study = run_study(validator, plan, magnitudes, args.dispersions, args.seed,
                          client.value, on_progress=_progress)
    finally:
        close_client(client.value)
    print(file=sys.stderr)
    if not study.ok:
        code = NO_SERVER if study.code == ErrorCode.NOT_AVAILABLE else NO_PLAN
        return fail(study.message, code, "validate")
    print_study(study.value)
    if args.output:
        written, why = save_plan({**timeline.plan, STUDY_KEY: study_data(
            study.value, magnitudes, args.seed)}, args.output)
        if why:
            print(f"locoman validate: {why}", file=sys.stderr)
        if written:
            print(f"wrote {written}")
    return PLANNED if report.valid and study.value.valid == study.value.samples else NO_PLAN


def _by_node(client: LocomanClient, args, magnitudes: DispersionOptions) -> int:
    plan = plan_file_message(args.plan_file)
    if not plan.ok:
        return fail(plan.message, BAD_INPUT, "validate")
    fields = {"dispersions": args.dispersions, "dispersion_seed": args.seed}
    if args.magnitude:
        values = dataclasses.asdict(magnitudes)
        fields.update(magnitude_names=list(values), magnitude_values=list(values.values()))
    try:
        validation = client.validate_plan(plan.value, **fields)
        print(f"locoman validate: asked {validation.name}", file=sys.stderr)
        response = validation.result()
    except LocomanError as error:
        return fail(error.message, NO_SERVER, "validate")
    if response.error_code != ErrorCode.SUCCESS:
        # INVALID_GOAL: the plan is not one this validator can check (another scene, a
        # start off the world): bad input, as offline.
        code = {ErrorCode.NOT_AVAILABLE: NO_SERVER, ErrorCode.INVALID_GOAL: BAD_INPUT}.get(
            ErrorCode(response.error_code), NO_PLAN)
        return fail(f"{code_name(response.error_code)}: {response.error_message}", code,
                    "validate")
    print(f"validator node: {'valid' if response.valid else f'{len(response.violations)} violations'}")
    for name, value in (("torque", response.max_torque_ratio),
                        ("SI load", response.max_wrench_ratio),
                        ("velocity", response.max_velocity_ratio),
                        ("acceleration", response.max_acceleration_ratio)):
        print(f"  {name:13} {value:6.3f} of its limit (margin {1 - value:+.3f})")
    print(f"  clearance     {response.min_clearance:6.4f} m ({response.clearance_pair or '-'})")
    for violation in response.violations[:5]:
        print(f"  {VIOLATION_NAMES.get(violation.code, violation.code)} at "
              f"{violation.time:.2f} s: {violation.message}")
    valid = response.valid
    if response.dispersions_run:
        print(f"dispersions: valid {response.dispersion_valid} of "
              f"{response.dispersion_samples}; samples run again: {response.dispersion_retried}")
        for name, ratio, index in zip(response.dispersion_worst_names,
                                      response.dispersion_worst_ratios,
                                      response.dispersion_worst_samples):
            print(f"  worst {name:22} {ratio:8.3f}  sample {index}")
        valid = valid and response.dispersion_valid == response.dispersion_samples
    return PLANNED if valid else NO_PLAN


def print_study(result: StudyResult) -> None:
    """The table of a study's results."""
    print(f"valid: {result.valid} of {result.samples} ({100 * result.pass_rate:.1f} %); "
          f"samples run again after a worker was lost: {result.retried}")
    if result.by_code:
        print(f"{'violation':22} samples")
        for code, count in sorted(result.by_code.items(), key=lambda item: -item[1]):
            print(f"{VIOLATION_NAMES.get(code, str(code)):22} {count}")
    print(f"{'worst ratio':22} {'of its limit':>12}  sample")
    for name in RATIOS:
        ratio, index = result.worst[name]
        print(f"{name:22} {ratio:12.3f}  {index}")
    if result.first_failing >= 0:
        print(f"first failing sample: {result.first_failing}")
        for violation in result.first_violations[:5]:
            print(f"  {VIOLATION_NAMES.get(violation.code, violation.code)} at "
                  f"{violation.time:.2f} s: {violation.message}")


def study_data(result: StudyResult, magnitudes: DispersionOptions, seed: int) -> dict:
    """A study's results as a plan file keeps them (plain data)."""
    return {"samples": result.samples, "valid": result.valid, "seed": seed,
            "retried": result.retried, "magnitudes": dataclasses.asdict(magnitudes),
            "by_violation": {VIOLATION_NAMES.get(code, str(code)): count
                             for code, count in sorted(result.by_code.items())},
            "worst": {name: {"ratio": float(ratio), "sample": index}
                      for name, (ratio, index) in result.worst.items()},
            "first_failing": result.first_failing}


def _check(args) -> str:
    if not 0 <= args.dispersions <= MAX_DISPERSIONS:
        return f"--dispersions must be 0 to {MAX_DISPERSIONS}, not {args.dispersions}"
    if args.node and offline(args):
        return ("--node asks the validator node: --output, --scene, --scheduler and "
                "--workers are for offline validation")
    if args.output and not args.dispersions:
        return "--output writes a study's results: give --dispersions N too"
    if args.output:
        problem = check_output(args.output, "--output")
        if problem:
            return problem
    if not args.connect_timeout > 0:
        return f"--connect-timeout must be > 0, not {args.connect_timeout}"
    if args.workers < 0:
        return f"--workers must be >= 0, not {args.workers}"
    return ""


def _magnitudes(pairs: list[str]) -> DispersionOptions | str:
    """The study's magnitudes from NAME=VALUE pairs, or why not."""
    values = {}
    names = [f.name for f in dataclasses.fields(DispersionOptions)]
    for pair in pairs:
        name, _, text = pair.partition("=")
        if name not in names or not text:
            return f"--magnitude {pair}: give NAME=VALUE, NAME one of {', '.join(names)}"
        try:
            values[name] = float(text)
        except ValueError:
            return f"--magnitude {pair}: {text} is not a number"
    try:
        return DispersionOptions.of(values)
    except ValueError as error:
        return f"--magnitude: {error}"


def _progress(verdict, done: int, total: int) -> None:
    print(f"\r  {done}/{total} samples", end="", file=sys.stderr, flush=True)
