"""`locoman report` and `locoman export`: look at a plan file.

    locoman report PLAN --html OUT.html [--png-dir DIR] [--graph GRAPH] [--validate]
    locoman export PLAN --mcap OUT.mcap

Both work offline on a plan file written by `locoman plan --output` (and the graph file of
`locoman plan --graph`). `report --validate` asks the validator node for its verdict and
profiles; `--validate offline` runs the validator in this process, with the parameters of
config/validator.yaml.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import yaml
from locoman_msgs.msg import Plan
from locoman_msgs.srv import ValidatePlan

from locoman_common.config import ConfigError
from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.parameters import resolve_config_path
from locoman_common.ros.state_messages import plan_scene_from_msg
from locoman_planner.model.scene import load_scene
from locoman_planner.report.bag import BagOptions, write_bag_dir, write_mcap
from locoman_planner.report.data import ReportOptions, report_data
from locoman_planner.report.figures import write_figures
from locoman_planner.report.html import write_html
from locoman_planner.report.timeline import Timeline, load_data_file, load_plan_file
from locoman_planner.ros.client import LocomanClient, LocomanError
from locoman_planner.ros.exit_codes import BAD_INPUT, NO_PLAN, NO_SERVER, PLANNED, fail
from locoman_planner.ros.fields import FieldError, set_fields, to_data
from locoman_planner.ros.output_files import check_output
from locoman_validator.node import fill_response, plan_input_from_msg
from locoman_validator.simulate import ValidationOptions, Validator

VALIDATOR_PARAMETERS = "config/validator.yaml"
STUDY_KEY = "dispersions"  # a plan file's dispersion study, written by locoman validate


def add_parsers(commands, connection) -> None:
    """The `report` and `export` subcommands; ``connection``: the parser of --namespace and
    --timeout (for --validate)."""
    report = commands.add_parser(
        "report", parents=[connection],
        help="an HTML report of a plan file (3D replay, plots, graph), PNG figures",
        description="Write a self-contained HTML report of a plan file (opens offline in any "
                    "browser): a 3D replay, joint torque/velocity/acceleration and SI-load "
                    "plots, the locomotion graph and the summary; --png-dir writes the plots "
                    "as PNG figures.")
    report.add_argument("plan_file", metavar="PLAN", help="a plan file (locoman plan --output)")
    report.add_argument("--html", metavar="OUT.html", help="write the HTML report here")
    report.add_argument("--png-dir", metavar="DIR", help="write the plots as PNG files here")
    report.add_argument("--graph", metavar="FILE",
                        help="the locomotion graph (locoman plan --graph FILE)")
    report.add_argument("--scene", metavar="FILE",
                        help="the plan's scene file (default: config/scenes/<plan's scene>.yaml)")
    report.add_argument("--validate", nargs="?", const="node", choices=("node", "offline"),
                        help="include the validator's verdict and profiles: from the "
                             "validator node (default), or offline in this process")
    export = commands.add_parser(
        "export", help="a plan file as a ROS 2 bag (MCAP) for Foxglove and ros2 bag",
        description="Write a plan file as a ROS 2 bag in MCAP: /joint_states, /tf, "
                    "/tf_static, /robot_description, /locoman/latch_events, /locoman/scene.")
    export.add_argument("plan_file", metavar="PLAN", help="a plan file (locoman plan --output)")
    target = export.add_mutually_exclusive_group(required=True)
    target.add_argument("--mcap", metavar="OUT.mcap", help="the bag to write, one MCAP file")
    target.add_argument("--bag-dir", metavar="DIR",
                        help="write a rosbag2 bag directory: DIR/<DIR>_0.mcap and its "
                             "metadata.yaml (as `ros2 bag record -s mcap` does)")
    export.add_argument("--scene", metavar="FILE",
                        help="the plan's scene file (default: config/scenes/<plan's scene>.yaml)")
    export.add_argument("--start-time", type=float, default=0.0, metavar="S",
                        help="bag time of the plan's start, s since the Unix epoch (default 0: "
                             "the bag starts on 1970-01-01; e.g. $(date +%%s) for now)")


def report_command(args, node_factory) -> int:
    """Write the report; ``node_factory()`` gives a ROS node (for --validate node)."""
    if not args.html and not args.png_dir:
        return fail("give --html OUT.html, --png-dir DIR or both", BAD_INPUT, "report")
    problem = check_output(args.html, "--html", (".html", ".htm")) if args.html else ""
    if not problem and args.png_dir and os.path.exists(args.png_dir) \
            and not os.path.isdir(args.png_dir):
        problem = f"--png-dir {args.png_dir} is not a directory"
    if problem:
        return fail(problem, BAD_INPUT, "report")
    loaded = load_plan_and_scene(args)
    if not loaded.ok:
        return fail(loaded.message, BAD_INPUT, "report")
    scene, timeline = loaded.value
    graph = None
    if args.graph:
        graph = _read_graph(args.graph)
        if not graph.ok:
            return fail(graph.message, BAD_INPUT, "report")
        graph = graph.value
    validation = None
    if args.validate:
        verdict = (validate_offline(scene, timeline.plan) if args.validate == "offline"
                   else _validate_by_node(node_factory(), args, timeline.plan))
        if not verdict.ok:
            code = NO_SERVER if verdict.code in (ErrorCode.NOT_AVAILABLE, ErrorCode.TIMED_OUT) \
                else NO_PLAN
            return fail(f"validation: {verdict.message}", code, "report")
        validation = verdict.value
    data = report_data(timeline, ReportOptions(), graph, validation, _task_of(timeline))
    written = []
    try:
        if args.html:
            write_html(data, args.html)
            written.append(args.html)
        if args.png_dir:
            os.makedirs(args.png_dir, exist_ok=True)
            written += [str(p) for p in write_figures(data, args.png_dir)]
    except OSError as error:
        return fail(f"cannot write the report: {error.strerror or error}", NO_PLAN, "report")
    if validation is not None:
        verdict = "valid" if validation.get("valid") else \
            f"{len(validation.get('violations') or [])} violations"
        print(f"validation ({args.validate}): {verdict}")
    for path in written:
        print(f"wrote {path}")
    return PLANNED


def export_command(args) -> int:
    problem = check_output(args.mcap, "--mcap", (".mcap",)) if args.mcap else ""
    if args.bag_dir and os.path.exists(args.bag_dir) and not os.path.isdir(args.bag_dir):
        problem = f"--bag-dir {args.bag_dir} is a file, not a directory"
    if problem:
        return fail(problem, BAD_INPUT, "export")
    try:
        options = BagOptions(start_time_ns=round(args.start_time * 1e9)
                             if math.isfinite(args.start_time) else -1)
    except ValueError as error:
        return fail(f"--start-time {args.start_time:g}: {error}", BAD_INPUT, "export")
    loaded = load_plan_and_scene(args)
    if not loaded.ok:
        return fail(loaded.message, BAD_INPUT, "export")
    _, timeline = loaded.value
    written = write_mcap(timeline, args.mcap, options) if args.mcap else \
        write_bag_dir(timeline, args.bag_dir, options)
    if not written.ok:
        return fail(written.message, NO_PLAN, "export")
    where = args.mcap or f"{written.value.path} and {Path(args.bag_dir) / 'metadata.yaml'}"
    print(f"wrote {where}: {written.value}")
    return PLANNED


def load_plan_and_scene(args) -> Outcome:
    """(scene, timeline) of the plan file, or why not."""
    plan = load_plan_file(args.plan_file)
    if not plan.ok:
        return plan
    name = plan.value.get("scene") or ""
    if args.scene:
        path = Path(args.scene)
    elif name and "/" not in name:
        path = resolve_config_path(f"config/scenes/{name}.yaml")
    else:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"{args.plan_file} names no scene; give "
                                                       "its scene file with --scene")
    try:
        scene = load_scene(path, check_start=False)  # the plan's start is checked, not the scene's
    except ConfigError as error:
        hint = "" if args.scene else " (give the plan's scene file with --scene)"
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"{error}{hint}")
    message = plan_message(plan.value)
    if message.ok:  # a bad field is the timeline's to name
        # A plan for an assembly that a reconfiguration left is drawn in that arrangement.
        arranged = plan_scene_from_msg(scene, message.value)
        if not arranged.ok:
            return Outcome.failure(arranged.code, f"{args.plan_file}: {arranged.message}")
        scene = arranged.value
    timeline = Timeline.build(scene, plan.value)
    if not timeline.ok:
        return Outcome.failure(timeline.code, f"{args.plan_file}: {timeline.message}")
    return Outcome.success((scene, timeline.value))


def _read_graph(path: str) -> Outcome[dict]:
    return load_data_file(path, "graph file", "nodes", "locoman plan --graph FILE")


def _task_of(timeline) -> int:
    """The kind of task from the plan's segments: a walk, a manipulation, or both; both arms
    moving at once, a dual-arm manipulation; a walk between manipulation segments (with the
    object held), a pick-relocate-place."""
    segments = timeline.segments
    if any(len(s.moving_end_effectors) > 1 for s in segments):
        return 5
    phases = [s.phase for s in segments]
    if 2 in phases and 1 in phases[phases.index(2):]:
        return 4
    return {frozenset({1}): 1, frozenset({2}): 2, frozenset({1, 2}): 3}.get(frozenset(phases), 0)


def _validate_by_node(node, args, plan: dict) -> Outcome[dict]:
    message = plan_message(plan)
    if not message.ok:
        return message
    # A long plan takes the validator seconds per minute of plan: wait for that too.
    try:
        response = LocomanClient(node, args.namespace, args.timeout).validate_plan(
            message.value, include_profiles=True).result(max(args.timeout, 120.0))
    except LocomanError as error:
        return Outcome.failure(ErrorCode(error.code), error.message)
    if response.error_code != ErrorCode.SUCCESS:
        return Outcome.failure(ErrorCode(response.error_code), response.error_message)
    return Outcome.success(to_data(response))


def plan_file_message(path: str) -> Outcome[Plan]:
    """The plan file at ``path`` as a Plan message, or INVALID_GOAL naming the file."""
    data = load_plan_file(path)
    if not data.ok:
        return data
    message = plan_message(data.value)
    if not message.ok:
        return Outcome.failure(message.code, message.message.replace("the plan file", path, 1))
    return message


def plan_for_nodes(path: str, scene_now) -> Outcome[Plan]:
    """The plan file at ``path`` as a Plan message, checked to be of the scene the nodes
    run, which ``scene_now()`` gives (it may raise LocomanError); INVALID_GOAL (a
    sentence naming the file) or the error's code otherwise."""
    message = plan_file_message(path)
    if not message.ok:
        return message
    try:
        scene = scene_now()
    except LocomanError as error:
        return Outcome.failure(ErrorCode(error.code), error.message)
    if message.value.scene != scene:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"{path} is a plan for scene {message.value.scene!r}; the nodes "
                               f"run {scene!r} (start them on its scene file: scripts/"
                               f"launch.sh -p scene_file:=config/scenes/"
                               f"{message.value.scene or 'SCENE'}.yaml)")
    return message


def validate_offline(scene, plan: dict) -> Outcome[dict]:
    """The validator run in this process with the parameters of config/validator.yaml; its
    answer as the node gives it (plain data of a ValidatePlan response). There is no world
    state here: the plan is checked in the world it records it starts in (its
    start_latches; a plan without them, in the scene file's initial placement), not against
    where the objects are now."""
    prepared = offline_input(scene, plan)
    if not prepared.ok:
        return prepared
    options, plan_input = prepared.value
    outcome = Validator(scene, options).validate(plan_input, profiles=True)
    if not outcome.ok:
        return outcome
    tolerances = options.tolerances()
    response = ValidatePlan.Response(tolerance_names=list(tolerances),
                                     tolerance_values=[float(v) for v in tolerances.values()])
    fill_response(response, outcome.value, scene.robot.joint_names, True)
    return Outcome.success(to_data(response))


def validator_options() -> Outcome[ValidationOptions]:
    """The validator's options from config/validator.yaml, or why not."""
    names = {f.name for f in dataclasses.fields(ValidationOptions)}
    try:
        with open(resolve_config_path(VALIDATOR_PARAMETERS)) as f:
            sections = yaml.safe_load(f) or {}
        parameters = next(iter(sections.values()))["ros__parameters"]
        return Outcome.success(
            ValidationOptions(**{k: v for k, v in parameters.items() if k in names}))
    except (OSError, yaml.YAMLError, KeyError, StopIteration, TypeError, ValueError) as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"cannot read the validator's parameters {VALIDATOR_PARAMETERS}: "
                               f"{error}")


def offline_input(scene, plan: dict) -> Outcome:
    """(the validator's options from config/validator.yaml, the plan file's PlanInput),
    or why not."""
    read = validator_options()
    if not read.ok:
        return read
    options = read.value
    message = plan_message(plan)
    if not message.ok:
        return message
    plan_input = plan_input_from_msg(scene, message.value, options.max_points, world=None)
    if not plan_input.ok:
        return plan_input
    return Outcome.success((options, plan_input.value))


def plan_message(plan: dict) -> Outcome[Plan]:
    """A plan file's data as a Plan message, or INVALID_GOAL naming the bad field."""
    message = Plan()
    try:
        # A dispersion study's results (locoman validate --output) are not Plan fields.
        set_fields(message, {k: v for k, v in plan.items() if k != STUDY_KEY})
    except FieldError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"the plan file: {error}")
    return Outcome.success(message)
