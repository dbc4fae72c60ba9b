"""The validator node: /locoman/validate_plan (service), the validation layer.

Thin: it reads the Plan message into the validator's PlanInput, runs the simulation, and
turns the report into response fields. It builds its plant once, at start.
"""

from __future__ import annotations

import time
from dataclasses import fields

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
from locoman_planner.ros.runtime import (ConfigurationError, DEFAULT_NAMESPACE, declare_float,
                                         declare_string, guarded, load_scene_parameter,
                                         run_node)
from locoman_validator.simulate import LatchCommand, PlanInput, ValidationOptions, Validator

# Parameter descriptions; every ValidationOptions field is a parameter of the same name.
_DESCRIPTIONS = {
    "rate": "Forward-dynamics integration rate, Hz.",
    "kp": "Controller position gain on top of inverse dynamics, 1/s^2.",
    "kd": "Controller velocity gain, 1/s.",
    "collision_period": "Plan time between collision checks, s.",
    "clearance_period": "Plan time between clearance measurements, s.",
    "position_tolerance": "Tolerance on joint position limits, rad (0 = exact).",
    "velocity_tolerance": "Tolerance on joint velocity limits, fraction (0 = exact).",
    "acceleration_tolerance": "Tolerance on joint acceleration limits, fraction (0 = exact).",
    "torque_tolerance": "Tolerance on drive torque limits, fraction (0 = exact).",
    "wrench_tolerance": "Tolerance on SI load limits, fraction (0 = exact).",
    "tracking_tolerance": "Largest allowed tracking error of the controller, rad.",
    "contact_penetration": "Overlap of touching bodies not counted as a collision, m.",
    "latch_position_tolerance": "Capture range of a latch, m.",
    "latch_angle_tolerance": "Capture range of a latch, rad.",
    "rest_velocity_tolerance": "Joint speed below which the robot is at rest for a latch, rad/s.",
    "model_uncertainty": "Plant masses and inertias this much heavier than the model's, fraction.",
    "max_plan_duration": "Longest plan accepted, s.",
    "max_points": "Most trajectory points accepted.",
}
_RANGES = {"rate": (100.0, 100000.0), "max_points": (2.0, 1e8)}


class ValidatorNode(Node):
    def __init__(self) -> None:
        super().__init__("validator", namespace=DEFAULT_NAMESPACE)
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, scene_file)
        defaults = ValidationOptions()
        values = {}
        for f in fields(ValidationOptions):
            low, high = _RANGES.get(f.name, (0.0, 1e9))
            value = declare_float(self, f.name, float(getattr(defaults, f.name)),
                                  _DESCRIPTIONS[f.name], low, high)
            values[f.name] = int(value) if isinstance(getattr(defaults, f.name), int) else value
        try:
            self.options = ValidationOptions(**values)
        except ValueError as error:
            raise ConfigurationError(f"validator parameters: {error}") from error
        self.validator = Validator(self.scene, self.options)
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
        tolerances = self.options.tolerances()
        response.tolerance_names = list(tolerances)
        response.tolerance_values = [float(v) for v in tolerances.values()]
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
        response.max_velocity_ratio = float(report.max_velocity_ratio)
        response.max_acceleration_ratio = float(report.max_acceleration_ratio)
        response.min_clearance = float(report.min_clearance)
        response.clearance_pair = report.clearance_pair
        response.simulated_duration = float(report.simulated_duration)
        if request.include_profiles:
            profile = JointTrajectory(joint_names=list(self.scene.robot.joint_names))
            profile.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                                   effort=tau.tolist(), time_from_start=duration_msg(t))
                              for t, q, v, tau in zip(report.profile_times, report.positions,
                                                      report.velocities, report.torques)]
            response.torque_profile = profile
            wrenches: dict[str, WrenchProfile] = {}
            for t, interface, w in report.wrenches:
                entry = wrenches.setdefault(interface, WrenchProfile(interface=interface))
                entry.time.append(float(t))
                message = Wrench()
                message.force.x, message.force.y, message.force.z = map(float, w[:3])
                message.torque.x, message.torque.y, message.torque.z = map(float, w[3:])
                entry.wrench.append(message)
            response.wrench_profiles = list(wrenches.values())
        return response

    def _run(self, request: ValidatePlan.Request) -> Outcome:
        plan = request.plan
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
        if len(points) > self.options.max_points:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"The trajectory has {len(points)} points; this validator "
                                   f"takes at most {self.options.max_points} (max_points).")
        joints = len(plan.trajectory.joint_names)

        def column(name):
            rows = [list(getattr(p, name)) for p in points]
            return np.array(rows, dtype=float) if all(len(r) == joints for r in rows) else None

        q = column("positions")
        if q is None:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "Every trajectory point needs one position per joint.")
        plan_input = PlanInput(
            list(plan.trajectory.joint_names),
            np.array([seconds(p.time_from_start) for p in points]), q, column("velocities"),
            column("accelerations"),
            [LatchCommand(seconds(c.time_from_start), c.interface_a, c.interface_b,
                          int(c.rotation_index), bool(c.latch)) for c in plan.latch_commands],
            state.value, plan.robot, plan.scene)
        return self.validator.validate(plan_input, profiles=request.include_profiles)


def main(args: list[str] | None = None) -> int:
    return run_node(ValidatorNode, args)
