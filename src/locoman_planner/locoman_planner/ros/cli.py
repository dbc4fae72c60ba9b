"""`locoman`: the command-line client of the locoman nodes, for machines without the ros2 CLI.

    locoman status      check that every endpoint is up and answers
    locoman plan [GOAL] plan a task: GOAL in the YAML syntax of `ros2 action send_goal`,
                        or --goal-file, or flags; --output writes the plan (YAML or JSON)
    locoman scene FILE  print a scene summary; with --png, draw the robot standing in it
    locoman report PLAN --html OUT.html   a plan file's report: 3D replay, plots, graph;
                        --png-dir DIR for the plots as PNG figures
    locoman export PLAN --mcap OUT.mcap   a plan file as a ROS 2 bag (Foxglove, ros2 bag)
    locoman campaign FILE   plan, validate and execute a campaign's tasks one after another
                        (config/campaigns/); --resume continues an interrupted one
    locoman world [--set FILE]  print the executor's world state (YAML), or set it

"scene", "report" and "export" work offline ("report --validate" asks the validator node);
"status", "plan", "campaign" and "world" talk to the nodes over ROS 2.

Arguments after --ros-args are ROS arguments (e.g. remappings), as for any ROS 2 program.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from dataclasses import dataclass

from locoman_common.errors import ErrorCode
from locoman_common.ros.runtime import DEFAULT_NAMESPACE

# Exit codes, distinct so that scripts can tell what happened.
PLANNED = 0       # plan found (status: every endpoint answered; scene: done)
NO_PLAN = 1       # the planner answered without a plan (its error code is printed), the
#                   --result-timeout ran out, or the plan could not be written to --output
BAD_INPUT = 2     # the command line, the goal or a file is wrong (nothing was sent)
NO_SERVER = 3     # no server, busy (goal rejected), gone while planning, or NOT_AVAILABLE
INTERRUPTED = 130  # Ctrl-C (the goal is canceled)
TERMINATED = 143   # SIGTERM (the goal is canceled)
BROKEN_PIPE = 141  # stdout closed by the reader (e.g. `| head`), as a writer killed by SIGPIPE
EXIT_CODES = f"""exit codes:
  {PLANNED}    plan found; status: every endpoint answered; scene: done
  {NO_PLAN}    no plan: the planner's error code and sentence are printed (also: TIMED_OUT
       after --result-timeout, the goal canceled; or the plan could not be written to
       --output, then it is saved in the temporary directory and the line says where)
  {BAD_INPUT}    bad input: an argument, a goal field (named), an unreadable or non-UTF-8
       file, an --output that cannot be written; nothing was sent
  {NO_SERVER}    no server within --timeout, busy (the goal was rejected: one goal at a time),
       the server went away while planning, or it answered NOT_AVAILABLE (a node it needs
       is missing, or it is shutting down); status: an endpoint did not answer.
       Start the nodes, or try again later
  {INTERRUPTED}  interrupted (Ctrl-C; {TERMINATED} for SIGTERM); the goal is canceled
  {BROKEN_PIPE}  the output's reader went away (e.g. `locoman scene FILE | head`)"""


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is (the goal is canceled), with its own exit code."""


def _terminate(signum, frame) -> None:
    raise Terminated()


class _Parser(argparse.ArgumentParser):
    """argparse, but its errors are one line (exit status 2 as usual)."""

    def error(self, message: str):
        self.exit(BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _number(kind: type, low: float, high: float, what: str):
    """An argparse type: a finite number of ``kind`` within [low, high]."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"{text} is not {what}")
        return value
    parse.__name__ = what
    return parse


UINT32_MAX = (1 << 32) - 1
SEED = _number(int, 0, UINT32_MAX, f"an integer 0..{UINT32_MAX}")
COUNT = _number(int, 0, UINT32_MAX, "an integer >= 0")
BUDGET = _number(float, 0.0, math.inf, "a finite number of seconds >= 0")
WAIT = _number(float, 1e-3, math.inf, "a finite number of seconds > 0")
MARGIN = _number(float, 0.0, 0.4999999, "a fraction in [0, 0.5)")


@dataclass
class EndpointReport:
    name: str
    type_name: str
    answered: bool
    error_code: int = -1
    message: str = ""

    def line(self) -> str:
        if not self.answered:
            return f"{self.name:28} {self.type_name:36} NO ANSWER  {self.message}"
        try:
            code = ErrorCode(self.error_code).name
        except ValueError:
            code = str(self.error_code)
        return f"{self.name:28} {self.type_name:36} answered   {code}: {self.message}"


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="locoman", description=__doc__, epilog=EXIT_CODES,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    # --namespace and --timeout may come before or after the command; after it, they are
    # set only when given (SUPPRESS), so that they do not reset what came before it.
    connection = _Parser(add_help=False)
    for target, default in ((parser, True), (connection, False)):
        target.add_argument("--namespace",
                            default=f"/{DEFAULT_NAMESPACE}" if default else argparse.SUPPRESS,
                            help=f"namespace of the locoman nodes (default: /{DEFAULT_NAMESPACE})")
        target.add_argument("--timeout", type=WAIT, default=10.0 if default else argparse.SUPPRESS,
                            help="seconds to wait for each endpoint to appear and to accept a "
                            "goal or answer a call (default: 10)")
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("status", help="check that every endpoint is up and answers",
                        parents=[connection])
    plan = commands.add_parser(
        "plan", parents=[connection], help="plan a task and print the plan's summary",
        description="Send a PlanTask goal and show its progress on one line; Ctrl-C cancels it. "
        "Every field is checked against its type before anything is sent. While it waits, "
        "the server is watched: if it disappears, the command ends (exit 3).",
        epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    plan.add_argument("goal", nargs="?", default="",
                      help='the goal as YAML, e.g. "{task: 1, target_support: servicer/s3}"')
    plan.add_argument("--goal-file", help="a YAML file holding the goal (see config/tasks/)")
    plan.add_argument("--task", choices=sorted(TASKS), help="the kind of task")
    plan.add_argument("--target-support", help="locomotion: the support to walk to")
    plan.add_argument("--object", dest="object_id", help="the object to move")
    plan.add_argument("--place", dest="place_support", help="the support to put it on")
    plan.add_argument("--end-effector", help="the end effector that manipulates")
    plan.add_argument("--second-object", dest="second_object_id",
                      help="dual_arm_manipulation: the object the other arm moves")
    plan.add_argument("--second-place", dest="second_place_support",
                      help="dual_arm_manipulation: the support to put the second object on")
    plan.add_argument("--seed", type=SEED, metavar="N",
                      help=f"seed of every random choice, 0..{UINT32_MAX}")
    plan.add_argument("--max-time", type=BUDGET, dest="max_planning_time", metavar="S",
                      help="planning budget, s (0: the node's default)")
    plan.add_argument("--alternatives", type=COUNT, dest="max_alternatives", metavar="N",
                      help="how many alternative plans to return")
    plan.add_argument("--result-timeout", type=WAIT, metavar="S",
                      help="wait at most S seconds for the result once the goal is accepted, "
                      "then cancel it (exit 1, TIMED_OUT); default: as long as the server "
                      "lives")
    plan.add_argument("--validate", action="store_true",
                      help="have the validation layer check the plan before it is returned")
    plan.add_argument("--margin", type=MARGIN, metavar="F",
                      help="headroom: the fraction of every limit the plan keeps free, in "
                      "[0, 0.5) (default: the node's margin parameter)")
    plan.add_argument("--robustness", action="store_true",
                      help="--validate, and have the validator measure the largest model "
                      "uncertainty (the robot heavier than its model) the plan stays valid "
                      "under")
    plan.add_argument("--output", metavar="FILE",
                      help="write the plan to this file (.yaml, .yml or .json); checked "
                      "before planning")
    plan.add_argument("--graph", metavar="FILE",
                      help="ask for the locomotion graph and write it to this file (.yaml, "
                      ".yml or .json), for `locoman report --graph`")
    scene = commands.add_parser("scene", help="print a scene summary, optionally draw it (PNG)")
    scene.add_argument("file", help="scene YAML, e.g. config/scenes/mosar_demonstrator.yaml")
    scene.add_argument("--png", help="write a picture of the robot in the scene to this file")
    scene.add_argument("--grounded", help="grounded end effector (default: the scene's start)")
    scene.add_argument("--base", help="support it stands on (default: the scene's start)")
    scene.add_argument("--rotation", type=int, choices=(1, 2, 3, 4),
                       help="rotation index on the base support (default: the scene's start)")
    scene.add_argument("--joint", action="append", default=[], metavar="NAME=RAD",
                       help="a joint position in rad; repeat for several (others: the start's)")
    from locoman_planner.ros import campaign_command, report_command, world_command

    report_command.add_parsers(commands, connection)
    campaign_command.add_parser(commands, connection)
    world_command.add_parser(commands, connection)
    return parser


def scene_command(args) -> int:
    """Offline: load a scene, print its summary (with the pose asked for, if any), and draw
    it when asked."""
    from locoman_common.config import ConfigError
    from locoman_planner.model.scene import load_scene, start_problem
    from locoman_planner.view import RobotPose, describe_scene, render_png

    try:
        # A start in collision is drawn (to see it) but still reported, as the nodes refuse it.
        scene = load_scene(args.file, check_start=False)
    except (ConfigError, ValueError, OSError) as error:
        # One line, whatever the loader's message spans (YAML errors span several).
        text = " ".join(line.strip() for line in str(error).splitlines() if line.strip())
        return _fail(text or repr(error), BAD_INPUT, "scene")
    problem = start_problem(scene)
    if problem:
        print(f"locoman scene: {problem} (the nodes refuse this scene)", file=sys.stderr)
    pose = RobotPose.initial(scene)
    robot = scene.robot
    if args.grounded:
        if args.grounded not in robot.end_effectors:
            return _fail(f"{robot.name} has no end effector {args.grounded!r} (it has "
                         f"{', '.join(robot.end_effectors)})", BAD_INPUT, "scene")
        pose.grounded_end_effector = args.grounded
    if args.base:
        if args.base not in scene.supports:
            return _fail(f"no support {args.base!r} in {scene.name}", BAD_INPUT, "scene")
        pose.base_support = args.base
    pose.base_rotation_index = args.rotation or pose.base_rotation_index
    for item in args.joint:
        name, _, value = item.partition("=")
        if name not in robot.joint_names:
            return _fail(f"{robot.name} has no joint {name!r}", BAD_INPUT, "scene")
        try:
            position = float(value)
        except ValueError:
            position = math.nan
        if not math.isfinite(position):
            return _fail(f"--joint {item!r}: the position must be a finite number in "
                         "rad", BAD_INPUT, "scene")
        pose.q[robot.joint_index(name)] = position
    posed = bool(args.grounded or args.base or args.rotation or args.joint)
    print(describe_scene(scene, pose if posed else None, drawn=bool(args.png)))
    if args.png:
        print(f"wrote {render_png(scene, pose, args.png)}")
    return BAD_INPUT if problem else PLANNED


def status(node, namespace: str, timeout: float) -> list[EndpointReport]:
    """Call each endpoint once and report what it answered."""
    from locoman_msgs.action import ExecutePlan, PlanTask
    from locoman_msgs.srv import GetScene, PlanPath, SetWorldState, ValidatePlan

    from locoman_planner.ros.calls import call_action, call_service

    ns = namespace.rstrip("/")
    reports = []
    for name, srv_type, type_name in (
        ("get_scene", GetScene, "locoman_msgs/srv/GetScene"),
        ("plan_path", PlanPath, "locoman_msgs/srv/PlanPath"),
        ("validate_plan", ValidatePlan, "locoman_msgs/srv/ValidatePlan"),
        # An empty world is refused (INVALID_GOAL): the world state is left as it is.
        ("set_world_state", SetWorldState, "locoman_msgs/srv/SetWorldState"),
    ):
        outcome = call_service(node, srv_type, f"{ns}/{name}", srv_type.Request(), timeout)
        report = _report(f"{ns}/{name}", type_name, outcome, lambda answer: answer)
        if name == "get_scene" and report.error_code == ErrorCode.SUCCESS:
            scene = outcome.value
            report.message = (f"scene {scene.scene}, robot {scene.robot}: "
                              f"{len(scene.supports)} supports, {len(scene.objects)} objects")
        reports.append(report)
    # An empty goal: whatever the layer's state, the server must answer it with a result.
    for name, action_type, type_name in (
        ("plan_task", PlanTask, "locoman_msgs/action/PlanTask"),
        ("execute_plan", ExecutePlan, "locoman_msgs/action/ExecutePlan"),
    ):
        outcome = call_action(node, action_type, f"{ns}/{name}", action_type.Goal(), timeout)
        reports.append(_report(f"{ns}/{name}", type_name, outcome, lambda answer: answer.result))
    return reports


def _report(name: str, type_name: str, outcome, fields) -> EndpointReport:
    if not outcome.ok:
        return EndpointReport(name, type_name, False, message=outcome.message)
    answer = fields(outcome.value)
    return EndpointReport(name, type_name, True, answer.error_code, answer.error_message)


TASKS = {"locomotion": 1, "manipulation": 2, "loco_manipulation": 3, "pick_relocate_place": 4,
         "dual_arm_manipulation": 5}


def build_goal(args):
    """A PlanTask goal from the command line: YAML first (string or file), flags on top.
    Raises FieldError (ValueError) with one line that names the field or the file."""
    import yaml
    from locoman_msgs.action import PlanTask

    from locoman_common.config import read_text, yaml_problem
    from locoman_planner.ros.fields import set_fields

    goal = PlanTask.Goal()
    source, text = "the goal", args.goal
    if args.goal_file:
        source, text = args.goal_file, read_text(args.goal_file, "goal file")
    if text:
        try:
            values = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"{source} is not valid YAML: {yaml_problem(error)}") from error
        set_fields(goal, {} if values is None else values)
    flags = {name: getattr(args, name) for name in (
        "target_support", "object_id", "place_support", "end_effector", "second_object_id",
        "second_place_support", "seed", "max_planning_time", "max_alternatives", "margin")
        if getattr(args, name) is not None}
    if args.task:
        flags["task"] = TASKS[args.task]
    if args.validate:
        flags["validate"] = True
    if args.robustness:
        flags["validate"] = flags["measure_robustness"] = True
    if args.graph:
        flags["include_graph"] = True
    set_fields(goal, flags)
    return goal


OUTPUT_SUFFIXES = (".yaml", ".yml", ".json")


def check_output(path: str, flag: str = "--output",
                 suffixes: tuple[str, ...] = OUTPUT_SUFFIXES) -> str:
    """Why a file could not be written to ``path``, or "" if it can: checked before the
    work, so that a plan is not lost after it."""
    if not path.endswith(suffixes):
        names = ", ".join(suffixes[:-1]) + f" or {suffixes[-1]}" if len(suffixes) > 1 \
            else suffixes[0]
        return f"{flag} {path}: the file name must end in {names}"
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        return f"{flag} {path}: no directory {directory}"
    if os.path.isdir(path):
        return f"{flag} {path} is a directory"
    # Try it rather than ask os.access: root passes every access check, yet cannot
    # create files in /proc or on a read-only mount.
    try:
        if os.path.exists(path):
            with open(path, "r+b"):
                pass
        else:
            with open(path, "xb"):
                pass
            os.unlink(path)
    except OSError as error:
        return f"{flag} {path}: cannot write there ({error.strerror or error})"
    return ""


def write_plan(data, path: str) -> None:
    """Write plain data as JSON or YAML (libyaml's C emitter when present: the pure-Python
    one takes several times as long on a 3,000-point plan). The file appears whole or not
    at all: it is written beside ``path`` and renamed, so that a full disk leaves no
    truncated plan for a controller to read."""
    import json
    import tempfile

    import yaml

    directory = os.path.dirname(os.path.abspath(path))
    descriptor, partial = tempfile.mkstemp(prefix=".locoman_plan_", dir=directory)
    try:
        with os.fdopen(descriptor, "w") as f:
            if path.endswith(".json"):
                json.dump(data, f)
            else:
                yaml.dump(data, f, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                          sort_keys=False)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(partial, 0o666 & ~umask)  # as open() would have made it, not mkstemp's 0600
        os.replace(partial, path)
    except BaseException:
        if os.path.exists(partial):
            os.unlink(partial)
        raise


def save_plan(data, path: str) -> tuple[str, str]:
    """Write the plan to ``path``, or if that fails after all, to a file in the temporary
    directory. Returns (the path written or "", why ``path`` failed or "")."""
    import tempfile

    try:
        write_plan(data, path)
        return path, ""
    except OSError as error:
        why = f"cannot write {path}: {error.strerror or error}"
    descriptor, fallback = tempfile.mkstemp(prefix="locoman_plan_",
                                            suffix=os.path.splitext(path)[1] or ".yaml")
    os.close(descriptor)
    try:
        write_plan(data, fallback)
    except OSError:
        return "", why
    return fallback, why


def describe_result(result, planning_seconds: float) -> str:
    """A plan's summary: steps, latch commands, cost, torque ratio, timings."""
    from locoman_common.ros.durations import seconds

    code = ErrorCode(result.error_code).name if result.error_code in set(ErrorCode) else \
        str(result.error_code)
    tried = [f"  validation: {a}" for a in result.validation_attempts]
    if result.error_code != ErrorCode.SUCCESS:
        violations = [f"    {v.time:7.2f} s {v.subject}: {v.message}"
                      for v in result.violations[:10]]
        return "\n".join([f"{code}: {result.error_message}", *tried, *violations])
    plan = result.plan
    walking = {s.contact_index for s in plan.steps if s.phase == 1}
    from locoman_planner.contact.plan import KINDS

    kinds = {code: name for name, code in KINDS.items()}
    lines = [f"SUCCESS: {plan.robot} in {plan.scene}",
             f"  walking steps: {len(walking)}; segments: {len(plan.steps)}; "
             f"latch commands: {len(plan.latch_commands)}"]
    for step in plan.steps:
        if step.kind in (4, 5):
            continue
        lines.append(f"    {seconds(step.start_time):7.2f}-{seconds(step.end_time):7.2f} s "
                     f"{'walk' if step.phase == 1 else 'manipulate':10} {kinds[step.kind]:8} "
                     f"{'+'.join(step.moving_end_effectors) or step.moving_end_effector:8} "
                     f"{step.from_interface or '-':16} -> "
                     f"{step.to_interface or '-':16} torque {step.max_torque_ratio:.3f}")
    for command in plan.latch_commands:
        lines.append(f"    {seconds(command.time_from_start):7.2f} s "
                     f"{'latch  ' if command.latch else 'unlatch'} {command.interface_a} "
                     f"<-> {command.interface_b} (r = {command.rotation_index})")
    points = plan.trajectory.points
    motion = seconds(points[-1].time_from_start) if points else 0.0
    lines += [f"  cost {plan.cost:.3f}; max torque ratio {plan.max_torque_ratio:.3f}; "
              f"max SI load ratio {plan.max_wrench_ratio:.3f}",
              f"  margin {plan.margin:g} asked; kept: velocity {plan.velocity_margin:.3f}, "
              f"acceleration {plan.acceleration_margin:.3f}, torque {plan.torque_margin:.3f}, "
              f"SI load {plan.wrench_margin:.3f}",
              f"  trajectory: {len(points)} points, {motion:.2f} s "
              f"of motion; planned in {result.planning_time:.2f} s (round trip "
              f"{planning_seconds:.2f} s); graph nodes {result.graph_nodes}, candidates "
              f"{result.candidates}, alternatives {len(result.alternatives)}"]
    if result.validation_attempts:
        lines += tried + [f"  validated in {result.validation_time:.2f} s"]
    if result.robustness_measured:
        lines.append(f"  robustness: valid with the robot up to {100 * result.robustness:.1f} % "
                     f"heavier than its model; {result.robustness_binding}")
    return "\n".join(lines)


def plan_command(node, args) -> int:
    """Send the goal, show its feedback, wait for its result (watching the server) and print
    it; the exit code is one of EXIT_CODES."""
    import time

    from locoman_msgs.action import PlanTask
    from rclpy.action import ActionClient

    from locoman_planner.ros.calls import send_goal, wait_for_result
    from locoman_planner.ros.fields import to_data

    problems = [check_output(path, flag) for flag, path in (("--output", args.output),
                                                            ("--graph", args.graph)) if path]
    if args.output and args.graph and os.path.abspath(args.output) == os.path.abspath(args.graph):
        problems.append("--graph and --output name the same file")
    problem = next((p for p in problems if p), "")
    if problem:
        return _fail(problem, BAD_INPUT)
    try:
        goal = build_goal(args)
    except ValueError as error:  # FieldError included
        return _fail(str(error), BAD_INPUT)
    name = f"{args.namespace.rstrip('/')}/plan_task"
    client = ActionClient(node, PlanTask, name)
    if not client.wait_for_server(timeout_sec=args.timeout):
        return _fail(f"no action server {name} within {args.timeout:g} s; are the nodes "
                     "running (scripts/launch.sh) on this ROS_DOMAIN_ID?", NO_SERVER)
    live = sys.stderr.isatty()
    last = [0.0]

    def on_feedback(message) -> None:
        f = message.feedback
        text = (f"{f.stage:24} nodes {f.nodes_expanded:4}  candidates {f.candidates_evaluated:4}"
                f"  best cost {f.best_cost:7.3f}  elapsed {f.elapsed:6.1f} s")
        if live:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
        elif f.elapsed - last[0] >= 1.0:
            last[0] = f.elapsed
            print(text, file=sys.stderr, flush=True)

    began = time.monotonic()
    handle = None
    try:
        handle = send_goal(node, client, goal, on_feedback, args.timeout)
        if handle is None:
            return _fail(f"{name} neither accepted nor rejected the goal within "
                         f"{args.timeout:g} s; is the node overloaded or stuck?", NO_SERVER)
        if not handle.accepted:
            return _fail(f"{name} is busy: it rejected the goal because it plans one goal at "
                         "a time; send it again when the running goal is done", NO_SERVER)
        result_timeout = args.result_timeout if args.result_timeout is not None else math.inf
        outcome = wait_for_result(node, client, handle, name, result_timeout)
    except KeyboardInterrupt as stop:
        if handle is not None and handle.accepted:
            _cancel(node, client, handle, name)
        return TERMINATED if isinstance(stop, Terminated) else INTERRUPTED
    if live:
        print(file=sys.stderr)
    if not outcome.ok:
        if outcome.code == ErrorCode.TIMED_OUT:
            print(f"TIMED_OUT: no result within --result-timeout {args.result_timeout:g} s; "
                  "the goal was canceled")
            return NO_PLAN
        return _fail(outcome.message, NO_SERVER)
    result = outcome.value.result
    print(describe_result(result, time.monotonic() - began))
    if result.error_code != ErrorCode.SUCCESS:
        return NO_SERVER if result.error_code == ErrorCode.NOT_AVAILABLE else NO_PLAN
    for path, value, what in ((args.output, result.plan, "plan"),
                              (args.graph, result.graph, "graph")):
        if not path:
            continue
        written, why = save_plan(to_data(value), path)
        if why:
            saved = f"; the {what} is saved in {written}" if written else f"; the {what} is lost"
            return _fail(f"{why}{saved}", NO_PLAN)
        print(f"wrote {written}")
    return PLANNED


def _cancel(node, client, handle, name: str) -> None:
    """After Ctrl-C: cancel the goal and wait a little for it to end (a second Ctrl-C stops
    waiting)."""
    import rclpy

    from locoman_planner.ros.calls import wait_for_result

    print(f"\nlocoman plan: canceling the goal on {name}", file=sys.stderr)
    try:
        cancel = handle.cancel_goal_async()
        rclpy.spin_until_future_complete(node, cancel, timeout_sec=5.0)
        outcome = wait_for_result(node, client, handle, name, 5.0)
        if outcome.ok:
            print(f"locoman plan: the goal ended: "
                  f"{_code_name(outcome.value.result.error_code)}", file=sys.stderr)
        else:
            print(f"locoman plan: {outcome.message}", file=sys.stderr)
    except KeyboardInterrupt:
        pass


def _code_name(code: int) -> str:
    try:
        return ErrorCode(code).name
    except ValueError:
        return str(code)


def _fail(message: str, code: int, command: str = "plan") -> int:
    print(f"locoman {command}: {message}", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    """Run the command line (``argv`` as sys.argv) and return the exit code; a closed
    stdout (``locoman scene ... | head``) ends quietly with 141, as a killed writer would."""
    try:
        code = _main(sys.argv if argv is None else argv)
        sys.stdout.flush()
        return code
    except KeyboardInterrupt as stop:  # before ROS was up (while importing it)
        return TERMINATED if isinstance(stop, Terminated) else INTERRUPTED
    except BrokenPipeError:
        # Python flushes stdout again at exit; point it at /dev/null so that no second
        # BrokenPipeError is printed.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return BROKEN_PIPE


def _main(argv: list[str]) -> int:
    from rclpy.utilities import remove_ros_args

    try:
        ours = remove_ros_args(argv)[1:]
    except Exception as error:  # rclpy's argument errors have no common base
        print(f"locoman: bad ROS arguments: {str(error).splitlines()[0]}", file=sys.stderr)
        return BAD_INPUT
    args = _parser().parse_args(ours)
    if args.command == "scene":
        return scene_command(args)
    if args.command == "export":
        from locoman_planner.ros.report_command import export_command

        return export_command(args)
    if args.command == "report" and args.validate != "node":
        from locoman_planner.ros.report_command import report_command

        return report_command(args, node_factory=None)
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    # Ctrl-C must reach us as KeyboardInterrupt with ROS still up, so that the goal can be
    # canceled: no rclpy signal handler.
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # rclpy's errors for bad --ros-args have no common base
        return _fail(f"cannot start ROS: {str(error).splitlines()[0]}", BAD_INPUT,
                     args.command)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        node = Node(f"locoman_cli_{os.getpid()}")
        if args.command == "status":
            reports = status(node, args.namespace, args.timeout)
            for report in reports:
                print(report.line())
            return PLANNED if all(r.answered for r in reports) else NO_SERVER
        if args.command == "plan":
            return plan_command(node, args)
        if args.command == "campaign":
            from locoman_planner.ros.campaign_command import campaign_command

            return campaign_command(node, args)
        if args.command == "report":
            from locoman_planner.ros.report_command import report_command

            return report_command(args, node_factory=lambda: node)
        if args.command == "world":
            from locoman_planner.ros.world_command import world_command

            return world_command(node, args)
        return BAD_INPUT
    except KeyboardInterrupt as stop:
        return TERMINATED if isinstance(stop, Terminated) else INTERRUPTED
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
