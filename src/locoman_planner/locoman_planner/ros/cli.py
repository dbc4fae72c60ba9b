"""`locoman`: the command-line client of the locoman nodes, for machines without the ros2 CLI.

    locoman status      check that every endpoint is up and answers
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


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    if args.command == "scene":
        return scene_command(args)
    rclpy.init(args=argv)
    try:
        node = Node(f"locoman_cli_{os.getpid()}")
        if args.command == "status":
            reports = status(node, args.namespace, args.timeout)
            for report in reports:
                print(report.line())
            return 0 if all(r.answered for r in reports) else 1
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
