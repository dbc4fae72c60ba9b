"""ros2_control conformance: the trajectory of every shipped task (config/tasks/, the 22), as
the planner returns it in its Plan message, and every controller goal cut from it at the
latch commands, pass joint_trajectory_controller's (Jazzy) acceptance rules
(ros/controller_rules.py). The rules and the cutting are checked first on trajectories a
person can read."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Duration
from mar_plans import plan_task, scene_of
from ros_harness import ROOT
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from locoman_planner.contact.plan import LatchEvent
from locoman_planner.contact.task_planner import TaskOptions
from locoman_planner.execution.segments import MotionSegment, controller_steps
from locoman_planner.model.scene import load_scene
from locoman_planner.ros.controller_rules import segment_msg, trajectory_problems
from locoman_planner.ros.conversions import plan_msg

TASKS = ROOT / "config" / "tasks"
# The assembly tasks (A*, issue 26) are checked against the same rules in test_assemblies;
# R1 (a detach) is here: its last segment ends at the unlatch of a module's mate.
SHIPPED = sorted(p.stem for p in TASKS.glob("*.yaml") if not p.stem.startswith("A"))
# The first plan found (the paper's loop), not the search for a cheaper one (bench/tasks.py
# times that): the trajectory's form comes from the same timing layer whichever plan wins,
# and the 22 tasks take a quarter of the time.
OPTIONS = TaskOptions(optimality_gap=math.inf)


def point(t: float, q: list[float], v: list[float] | None = None) -> JointTrajectoryPoint:
    whole = int(t)
    return JointTrajectoryPoint(positions=q, velocities=v if v is not None else [0.0] * len(q),
                                time_from_start=Duration(sec=whole,
                                                         nanosec=round((t - whole) * 1e9)))


def good() -> JointTrajectory:
    return JointTrajectory(joint_names=["a", "b"], points=[
        point(0.0, [0.0, 0.0]), point(0.5, [0.1, 0.2], [0.3, 0.3]), point(1.0, [0.2, 0.4])])


def test_a_trajectory_that_keeps_every_rule_passes():
    assert trajectory_problems(good(), ["b", "a"]) == []  # any order of the joints


@pytest.mark.parametrize("change, words", [
    (lambda t: t.joint_names.pop(), "missing"),
    (lambda t: t.joint_names.append("c"), "does not have"),
    (lambda t: setattr(t, "joint_names", ["a", "a"]), "named twice"),
    (lambda t: setattr(t, "points", []), "no points"),
    (lambda t: setattr(t.points[2], "time_from_start", Duration(sec=0, nanosec=500_000_000)),
     "not strictly increasing at point 2"),
    (lambda t: t.points[1].positions.pop(), "point 1 has 1 positions for 2 joints"),
    (lambda t: setattr(t.points[1], "accelerations", [1.0]), "accelerations are neither"),
    (lambda t: setattr(t.points[0], "effort", [1.0, 2.0]), "effort"),
    (lambda t: setattr(t.points[2], "velocities", [0.0, 0.1]), "last point's velocity"),
])
def test_each_broken_rule_is_named(change, words):
    trajectory = good()
    change(trajectory)
    problems = trajectory_problems(trajectory, ["a", "b"])
    assert any(words in p for p in problems), problems


def test_a_plan_is_cut_at_its_latch_commands():
    """Points at 0, 1, 2, 3, 4 s; a latch at 1 s and an unlatch and a latch at 3 s: motion
    0-1, latch, motion 1-3, unlatch, latch, motion 3-4."""
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    events = [LatchEvent(3.0, "x", "y", 1, False), LatchEvent(1.0, "a", "b", 2, True),
              LatchEvent(3.0, "c", "d", 1, True)]
    steps = controller_steps(t, events)
    shape = [(s.motion.first, s.motion.last) if s.motion else s.latch.interface_a for s in steps]
    assert shape == [(0, 1), "a", (1, 3), "x", "c", (3, 4)]
    with pytest.raises(ValueError, match="on no trajectory point"):
        controller_steps(t, [LatchEvent(1.5, "a", "b", 1, True)])


def test_a_segment_starts_at_zero_and_scales_with_the_time_scale():
    """At time scale 0.5 the segment 0.5-1.0 s lasts 1 s, at half the velocity."""
    trajectory = good()
    goal = segment_msg(trajectory, MotionSegment(1, 2, 0.5, 1.0), scale=0.5)
    assert [(p.time_from_start.sec, p.time_from_start.nanosec) for p in goal.points] == \
        [(0, 0), (1, 0)]
    assert list(goal.points[0].velocities) == [0.15, 0.15]
    assert trajectory_problems(goal, ["a", "b"]) == []


@pytest.fixture(scope="module")
def scenes():
    return {}


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_tasks_trajectory_and_segments_pass_the_controllers_rules(name, scenes):
    path = scene_of(name)
    scene = scenes.setdefault(path, load_scene(path))
    _, result = plan_task(scene, name, OPTIONS)
    robot_joints = list(scene.robot.joint_names)
    for plan in [result.plan, *result.alternatives]:  # all it returns
        message = plan_msg(scene, plan)
        assert sorted(message.trajectory.joint_names) == sorted(robot_joints)
        assert trajectory_problems(message.trajectory, robot_joints) == []
        steps = controller_steps(plan.trajectory.t, plan.latches)
        motions = [s.motion for s in steps if s.motion]
        assert len([s for s in steps if s.latch]) == len(message.latch_commands)
        assert motions[0].start == 0.0 and motions[-1].end == plan.trajectory.t[-1]
        for segment in motions:
            assert trajectory_problems(segment_msg(message.trajectory, segment),
                                       robot_joints) == []
