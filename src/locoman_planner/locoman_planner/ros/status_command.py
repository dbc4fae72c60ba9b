"""`locoman status`: call each of the nodes' endpoints once and print what it answered, a
line each."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from locoman_msgs.action import ExecutePlan, PlanTask
from locoman_msgs.srv import GetScene, PlanPath, SetWorldState, ValidatePlan
from rclpy.node import Node

from locoman_common.errors import ErrorCode, code_name
from locoman_planner.ros.calls import call_action, call_service
from locoman_planner.ros.exit_codes import NO_SERVER, PLANNED


def add_parser(commands, connection) -> None:
    """The `status` subcommand; ``connection``: the parser of --namespace and --timeout."""
    commands.add_parser("status", help="check that every endpoint is up and answers",
                        parents=[connection])


def status_command(node: Node, args: argparse.Namespace) -> int:
    """Print every endpoint's answer; PLANNED when each one answered, else NO_SERVER."""
    reports = status(node, args.namespace, args.timeout)
    for report in reports:
        print(report.line())
    return PLANNED if all(r.answered for r in reports) else NO_SERVER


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
        return (f"{self.name:28} {self.type_name:36} answered   "
                f"{code_name(self.error_code)}: {self.message}")


def status(node: Node, namespace: str, timeout: float) -> list[EndpointReport]:
    """Call each endpoint once (waiting at most ``timeout`` s for each) and report what it
    answered."""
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
