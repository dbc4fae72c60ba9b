"""The validator node answers ValidatePlan with measure_robustness: the robustness fields
filled, and left empty when not asked. In process (the service callback called directly,
on an isolated ROS domain), so that no launch is needed."""

import os

import numpy as np
import pytest
from validator_hand_plans import standing

pytest.importorskip("rclpy")

import rclpy  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from locoman_msgs.msg import Plan  # noqa: E402
from locoman_msgs.srv import ValidatePlan  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from locoman_planner.ros.conversions import contact_state_msg  # noqa: E402
from locoman_validator.inputs import ValidationOptions  # noqa: E402
from locoman_validator.node import _DESCRIPTIONS, ValidatorNode  # noqa: E402


@pytest.fixture(scope="module")
def node():
    # Under pytest-xdist this process may have run the cross-package tests already, whose
    # client keeps rclpy initialized on the session's domain (test/conftest.py): no request
    # goes over DDS here, so that context serves as well.
    owned = not rclpy.ok()
    if owned:
        rclpy.init(domain_id=150 + os.getpid() % 80)  # alone on its domain
    validator = ValidatorNode()
    yield validator
    validator.destroy_node()
    if owned:
        rclpy.try_shutdown()


def plan_msg(scene, plan) -> Plan:
    msg = Plan(robot=scene.robot.name, scene=scene.name)
    msg.trajectory = JointTrajectory(joint_names=list(plan.joint_names))
    for t, q, v, a in zip(plan.t, plan.q, plan.v, plan.a):
        sec = int(np.floor(t))
        msg.trajectory.points.append(JointTrajectoryPoint(
            positions=q.tolist(), velocities=v.tolist(), accelerations=a.tolist(),
            time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))))
    msg.start = contact_state_msg(scene, plan.start)
    return msg


def test_every_option_is_a_documented_parameter(node):
    for name in ("ki", "transfer_time"):
        assert name in _DESCRIPTIONS
        assert node.get_parameter(name).value == getattr(ValidationOptions(), name)


def test_a_request_with_measure_robustness_is_answered(node, scene):
    request = ValidatePlan.Request(plan=plan_msg(scene, standing(scene, seconds=0.2)))
    plain = node._answer(request, ValidatePlan.Response())
    assert plain.error_code == 0 and plain.valid, plain.error_message
    assert not plain.robustness_measured and plain.robustness_binding == ""
    request.measure_robustness = True
    response = node._answer(request, ValidatePlan.Response())
    assert response.error_code == 0 and response.valid, response.error_message
    # Standing, its largest load is the grounded SI's, about 0.55 of its limit: valid even
    # 50 % heavier.
    assert response.robustness_measured and response.robustness == 0.5
    assert "at least 50.0 %" in response.robustness_binding
