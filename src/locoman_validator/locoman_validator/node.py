"""The validator node: /locoman/validate_plan (service), the validation layer.

Thin: it reads the Plan message into the validator's PlanInput, runs the simulation, and
turns the report into response fields. It uses only the planner core's model layer.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import Wrench
from locoman_msgs.msg import Violation, WrenchProfile
from locoman_msgs.srv import ValidatePlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.model.state import build_contact_state
from locoman_planner.ros.durations import duration_msg, seconds
from locoman_planner.ros.runtime import (DEFAULT_NAMESPACE, declare_float, declare_string,
                                         guarded, load_scene_parameter, run_node)
from locoman_validator.simulate import LatchCommand, PlanInput, ValidationOptions, validate


class ValidatorNode(Node):
    def __init__(self) -> None:
        super().__init__("validator", namespace=DEFAULT_NAMESPACE)
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, scene_file)
        rate = declare_float(self, "simulation_rate", 1000.0,
                             "Forward-dynamics integration rate in Hz.", 100.0, 100000.0)
        tolerance = declare_float(self, "tracking_tolerance", 0.02,
                                  "Largest allowed tracking error, rad.", 1e-4, 1.0)
        self.options = ValidationOptions(rate=rate, tracking_tolerance=tolerance)
        self._service = self.create_service(
            ValidatePlan, "validate_plan", self._validate,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"ready: validate_plan ({self.scene.name}, {self.scene.robot.name})")

    def _validate(self, request: ValidatePlan.Request, response: ValidatePlan.Response):
        began = time.monotonic()
        outcome = guarded(self, lambda: self._run(request))
        response.error_code = int(outcome.code)
        response.error_message = outcome.message
        response.validation_time = time.monotonic() - began
        if not outcome.ok:
            response.valid = False
            return response
        report = outcome.value
        response.valid = report.valid
        response.violations = [Violation(code=v.code, time=float(v.time), subject=v.subject,
                                         value=float(v.value), limit=float(v.limit),
                                         message=v.message) for v in report.violations]
        response.max_torque_ratio = float(report.max_torque_ratio)
        response.max_wrench_ratio = float(report.max_wrench_ratio)
        response.simulated_duration = float(report.simulated_duration)
        if request.include_profiles:
            profile = JointTrajectory(joint_names=list(self.scene.robot.joint_names))
            profile.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                                   effort=tau.tolist(), time_from_start=duration_msg(t))
                              for t, q, v, tau in zip(report.torque_times, report.positions,
                                                      report.velocities, report.torques)]
            response.torque_profile = profile
            wrenches: dict[str, WrenchProfile] = {}
            for t, interface, w in zip(report.torque_times, report.wrench_interface,
                                       report.wrenches):
                entry = wrenches.setdefault(interface, WrenchProfile(interface=interface))
                entry.time.append(float(t))
                message = Wrench()
                message.force.x, message.force.y, message.force.z = map(float, w.linear)
                message.torque.x, message.torque.y, message.torque.z = map(float, w.angular)
                entry.wrench.append(message)
            response.wrench_profiles = list(wrenches.values())
        return response

    def _run(self, request: ValidatePlan.Request) -> Outcome:
        plan = request.plan
        if plan.robot and plan.robot != self.scene.robot.name:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"The plan is for {plan.robot}; this validator checks "
                                   f"{self.scene.robot.name} plans.")
        start = plan.start
        state = build_contact_state(
            self.scene, start.grounded_end_effector, start.base_support,
            int(start.base_rotation_index), list(start.joint_state.name),
            list(start.joint_state.position), start.held_object, start.holding_end_effector,
            start.grasp_interface, int(start.tip_rotation_index))
        if not state.ok:
            return state
        points = plan.trajectory.points
        if not points:
            return Outcome.failure(ErrorCode.INVALID_GOAL, "The plan has no trajectory points.")
        joints = len(plan.trajectory.joint_names)

        def column(name):
            rows = [list(getattr(p, name)) for p in points]
            return np.array(rows) if all(len(r) == joints for r in rows) else None

        q = column("positions")
        if q is None:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "Every trajectory point needs one position per joint.")
        plan_input = PlanInput(
            list(plan.trajectory.joint_names), np.array([seconds(p.time_from_start) for p in points]),
            q, column("velocities"), column("accelerations"),
            [LatchCommand(seconds(c.time_from_start), c.interface_a, c.interface_b,
                          int(c.rotation_index), bool(c.latch)) for c in plan.latch_commands],
            state.value)
        return validate(self.scene, plan_input, self.options, profiles=request.include_profiles)


def main(args: list[str] | None = None) -> int:
    return run_node(ValidatorNode, args)
