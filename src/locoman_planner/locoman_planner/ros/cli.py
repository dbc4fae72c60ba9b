"""`locoman`: the command-line client of the locoman nodes, for machines without the ros2 CLI.

    locoman status      check that every endpoint is up and answers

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
    return parser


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
        reports.append(_report(f"{ns}/{name}", type_name, outcome, lambda answer: answer))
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
