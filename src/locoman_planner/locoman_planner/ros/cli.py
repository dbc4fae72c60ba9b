"""`locoman`: the command-line client of the locoman nodes, for machines without the ros2 CLI.

    locoman status      check that every endpoint is up and answers
    locoman plan [GOAL] plan a task: GOAL in the YAML syntax of `ros2 action send_goal`,
                        or --goal-file, or flags; --output writes the plan (YAML or JSON)
    locoman scene FILE  print a scene summary; with --png, draw the robot standing in it

"scene" works offline; the other commands talk to the nodes over ROS 2.

Arguments after --ros-args are ROS arguments (e.g. remappings), as for any ROS 2 program.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

from locoman_planner.errors import ErrorCode
from locoman_planner.ros.runtime import DEFAULT_NAMESPACE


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
    parser = argparse.ArgumentParser(prog="locoman", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--namespace", default=f"/{DEFAULT_NAMESPACE}",
                        help="namespace of the locoman nodes (default: %(default)s)")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for each endpoint (default: %(default)s)")
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("status", help="check that every endpoint is up and answers")
    plan = commands.add_parser(
        "plan", help="plan a task and print the plan's summary",
        description="Send a PlanTask goal and show its progress on one line; Ctrl-C cancels it.")
    plan.add_argument("goal", nargs="?", default="",
                      help='the goal as YAML, e.g. "{task: 1, target_support: servicer/s3}"')
    plan.add_argument("--goal-file", help="a YAML file holding the goal (see config/tasks/)")
    plan.add_argument("--task", choices=sorted(TASKS), help="the kind of task")
    plan.add_argument("--target-support", help="locomotion: the support to walk to")
    plan.add_argument("--object", dest="object_id", help="the object to move")
    plan.add_argument("--place", dest="place_support", help="the support to put it on")
    plan.add_argument("--end-effector", help="the end effector that manipulates")
    plan.add_argument("--seed", type=int, help="seed of every random choice")
    plan.add_argument("--max-time", type=float, dest="max_planning_time",
                      help="planning budget, s")
    plan.add_argument("--alternatives", type=int, dest="max_alternatives",
                      help="how many alternative plans to return")
    plan.add_argument("--validate", action="store_true",
                      help="have the validation layer check the plan before it is returned")
    plan.add_argument("--output", help="write the plan to this file (.yaml, .yml or .json)")
    scene = commands.add_parser("scene", help="print a scene summary, optionally draw it (PNG)")
    scene.add_argument("file", help="scene YAML, e.g. config/scenes/mosar_demonstrator.yaml")
    scene.add_argument("--png", help="write a picture of the robot in the scene to this file")
    scene.add_argument("--grounded", help="grounded end effector (default: the scene's start)")
    scene.add_argument("--base", help="support it stands on (default: the scene's start)")
    scene.add_argument("--rotation", type=int, choices=(1, 2, 3, 4),
                       help="rotation index on the base support (default: the scene's start)")
    scene.add_argument("--joint", action="append", default=[], metavar="NAME=RAD",
                       help="a joint position in rad; repeat for several (others: the start's)")
    return parser


def scene_command(args) -> int:
    """Offline: load a scene, print its summary, and draw it when asked."""
    from locoman_planner.model.config import ConfigError
    from locoman_planner.model.scene import load_scene
    from locoman_planner.view import RobotPose, describe_scene, render_png

    try:
        scene = load_scene(args.file)
    except (ConfigError, ValueError) as error:
        print(f"locoman scene: {error}", file=sys.stderr)
        return 1
    print(describe_scene(scene))
    if not args.png:
        return 0
    pose = RobotPose.initial(scene)
    robot = scene.robot
    if args.grounded:
        if args.grounded not in robot.end_effectors:
            print(f"locoman scene: {robot.name} has no end effector {args.grounded!r} "
                  f"(it has {', '.join(robot.end_effectors)})", file=sys.stderr)
            return 1
        pose.grounded_end_effector = args.grounded
    if args.base:
        if args.base not in scene.supports:
            print(f"locoman scene: no support {args.base!r} in {scene.name}", file=sys.stderr)
            return 1
        pose.base_support = args.base
    pose.base_rotation_index = args.rotation or pose.base_rotation_index
    for item in args.joint:
        name, _, value = item.partition("=")
        if name not in robot.joint_names:
            print(f"locoman scene: {robot.name} has no joint {name!r}", file=sys.stderr)
            return 1
        try:
            pose.q[robot.joint_index(name)] = float(value)
        except ValueError:
            print(f"locoman scene: --joint {item!r}: the position must be a number in rad",
                  file=sys.stderr)
            return 1
    print(f"wrote {render_png(scene, pose, args.png)}")
    return 0


def status(node, namespace: str, timeout: float) -> list[EndpointReport]:
    """Call each of the four endpoints once and report what it answered."""
    from locoman_msgs.action import PlanTask
    from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan

    from locoman_planner.ros.calls import call_action, call_service

    ns = namespace.rstrip("/")
    reports = []
    for name, srv_type, type_name in (
        ("get_scene", GetScene, "locoman_msgs/srv/GetScene"),
        ("plan_path", PlanPath, "locoman_msgs/srv/PlanPath"),
        ("validate_plan", ValidatePlan, "locoman_msgs/srv/ValidatePlan"),
    ):
        outcome = call_service(node, srv_type, f"{ns}/{name}", srv_type.Request(), timeout)
        report = _report(f"{ns}/{name}", type_name, outcome, lambda answer: answer)
        if name == "get_scene" and report.error_code == ErrorCode.SUCCESS:
            scene = outcome.value
            report.message = (f"scene {scene.scene}, robot {scene.robot}: "
                              f"{len(scene.supports)} supports, {len(scene.objects)} objects")
        reports.append(report)
    # An empty goal: whatever the layer's state, the server must answer it with a result.
    outcome = call_action(node, PlanTask, f"{ns}/plan_task", PlanTask.Goal(), timeout)
    reports.append(_report(f"{ns}/plan_task", "locoman_msgs/action/PlanTask", outcome,
                           lambda answer: answer.result))
    return reports


def _report(name: str, type_name: str, outcome, fields) -> EndpointReport:
    if not outcome.ok:
        return EndpointReport(name, type_name, False, message=outcome.message)
    answer = fields(outcome.value)
    return EndpointReport(name, type_name, True, answer.error_code, answer.error_message)


TASKS = {"locomotion": 1, "manipulation": 2, "loco_manipulation": 3}


def build_goal(args):
    """A PlanTask goal from the command line: YAML first (string or file), flags on top."""
    import yaml
    from locoman_msgs.action import PlanTask

    from locoman_planner.ros.fields import set_fields

    goal = PlanTask.Goal()
    text = args.goal
    if args.goal_file:
        try:
            text = open(args.goal_file).read()
        except OSError as error:
            raise ValueError(f"cannot read {args.goal_file}: {error.strerror}") from error
    if text:
        try:
            values = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"the goal is not valid YAML: {error}") from error
        set_fields(goal, values or {})
    if args.task:
        goal.task = TASKS[args.task]
    if args.validate:
        goal.validate = True
    for name in ("target_support", "object_id", "place_support", "end_effector", "seed",
                 "max_planning_time", "max_alternatives"):
        value = getattr(args, name)
        if value is not None:
            setattr(goal, name, value)
    return goal


def describe_result(result, planning_seconds: float) -> str:
    """A plan's summary: steps, latch commands, cost, torque ratio, timings."""
    from locoman_planner.ros.durations import seconds

    code = ErrorCode(result.error_code).name if result.error_code in set(ErrorCode) else \
        str(result.error_code)
    tried = [f"  validation: {a}" for a in result.validation_attempts]
    if result.error_code != ErrorCode.SUCCESS:
        violations = [f"    {v.time:7.2f} s {v.subject}: {v.message}" for v in result.violations[:10]]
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
                     f"{step.moving_end_effector:8} {step.from_interface or '-':16} -> "
                     f"{step.to_interface or '-':16} torque {step.max_torque_ratio:.3f}")
    for command in plan.latch_commands:
        lines.append(f"    {seconds(command.time_from_start):7.2f} s "
                     f"{'latch  ' if command.latch else 'unlatch'} {command.interface_a} "
                     f"<-> {command.interface_b} (r = {command.rotation_index})")
    points = plan.trajectory.points
    lines += [f"  cost {plan.cost:.3f}; max torque ratio {plan.max_torque_ratio:.3f}; "
              f"max SI load ratio {plan.max_wrench_ratio:.3f}",
              f"  trajectory: {len(points)} points, {seconds(points[-1].time_from_start):.2f} s "
              f"of motion; planned in {result.planning_time:.2f} s (round trip "
              f"{planning_seconds:.2f} s); graph nodes {result.graph_nodes}, candidates "
              f"{result.candidates}, alternatives {len(result.alternatives)}"]
    if result.validation_attempts:
        lines += tried + [f"  validated in {result.validation_time:.2f} s"]
    return "\n".join(lines)


def plan_command(node, args) -> int:
    import json
    import time

    import rclpy
    import yaml
    from locoman_msgs.action import PlanTask
    from rclpy.action import ActionClient

    from locoman_planner.ros.fields import FieldError, to_data

    try:
        goal = build_goal(args)
    except (FieldError, ValueError) as error:
        print(f"locoman plan: {error}", file=sys.stderr)
        return 2
    name = f"{args.namespace.rstrip('/')}/plan_task"
    client = ActionClient(node, PlanTask, name)
    if not client.wait_for_server(timeout_sec=args.timeout):
        print(f"locoman plan: no action server {name}; are the nodes running "
              "(scripts/launch.sh) on this ROS_DOMAIN_ID?", file=sys.stderr)
        return 1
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
    sent = client.send_goal_async(goal, feedback_callback=on_feedback)
    handle = None
    try:
        rclpy.spin_until_future_complete(node, sent, timeout_sec=args.timeout)
        handle = sent.result() if sent.done() else None
        if handle is None or not handle.accepted:
            print(f"locoman plan: {name} did not accept the goal (it plans one goal at a time)",
                  file=sys.stderr)
            return 1
        result_future = handle.get_result_async()
        while not result_future.done():
            rclpy.spin_until_future_complete(node, result_future, timeout_sec=0.1)
    except KeyboardInterrupt:
        if handle is not None:
            print("\nlocoman plan: canceling the goal", file=sys.stderr)
            cancel = handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, cancel, timeout_sec=5.0)
            result_future = handle.get_result_async()
            rclpy.spin_until_future_complete(node, result_future, timeout_sec=5.0)
        return 130
    if live:
        print(file=sys.stderr)
    result = result_future.result().result
    print(describe_result(result, time.monotonic() - began))
    if args.output and result.error_code == ErrorCode.SUCCESS:
        data = to_data(result.plan)
        with open(args.output, "w") as f:
            if args.output.endswith(".json"):
                json.dump(data, f)
            else:
                yaml.safe_dump(data, f, sort_keys=False)
        print(f"wrote {args.output}")
    return 0 if result.error_code == ErrorCode.SUCCESS else 1


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    if args.command == "scene":
        return scene_command(args)
    # Ctrl-C must reach us as KeyboardInterrupt with ROS still up, so that the goal can be
    # canceled: no rclpy signal handler.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node(f"locoman_cli_{os.getpid()}")
        if args.command == "status":
            reports = status(node, args.namespace, args.timeout)
            for report in reports:
                print(report.line())
            return 0 if all(r.answered for r in reports) else 1
        if args.command == "plan":
            return plan_command(node, args)
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
