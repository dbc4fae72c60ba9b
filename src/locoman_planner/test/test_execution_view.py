"""What the executor shows a viewer (execution.view) and plays with simulate
(execution.simulated): the /tf tree at a state chains to the planner's own link poses, an
object is drawn where the world has it, and a simulated motion replaces the reference."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.errors import ErrorCode
from locoman_common.spatial import mating_frame
from locoman_planner.execution.simulated import Tracking, simulated_plan
from locoman_planner.execution.stop import position_at
from locoman_planner.execution.view import Contact, PlayedContact, WorldView
from locoman_planner.execution.world import WorldState
from locoman_planner.report.bag_tf import object_frame


def _chained(tree, frame):
    """The world pose (4x4) of ``frame`` by chaining the tree's edges."""
    parents = {e.child: e for e in tree.dynamic + tree.static}
    h = np.eye(4)
    while frame in parents:
        edge = parents[frame]
        x, y, z, qx, qy, qz, qw = np.asarray(edge.poses).reshape(-1)[:7]
        step = pin.XYZQUATToSE3(np.array([x, y, z, qx, qy, qz, qw])).homogeneous
        h = step @ h
        frame = edge.parent
    return h


def _planner_pose(scene, contact, q, link):
    rooted = scene.robot.rooted(contact.grounded_end_effector)
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
    base = mating_frame(scene.supports[contact.base_support].pose, contact.base_rotation_index)
    return (base * data.oMf[rooted.frame_id(link)]).homogeneous


def test_the_tree_chains_to_the_planners_link_poses_along_a_walk(wm_scene, walk):
    view = WorldView(wm_scene)
    world = WorldState.initial(wm_scene)
    steps = [(s.start_time, s.grounded_end_effector) for s in walk.steps]
    played = PlayedContact(wm_scene, world, steps)
    sent, grounded = 0, set()
    for k in range(0, len(walk.trajectory.t), max(1, len(walk.trajectory.t) // 25)):
        tau = float(walk.trajectory.t[k])
        while sent < len(walk.latches) and walk.latches[sent].time <= tau:
            played.sent(walk.latches[sent])
            sent += 1
        contact = played.at(tau)
        grounded.add(contact.grounded_end_effector)
        q = walk.trajectory.q[k]
        tree = view.tree(contact, q)
        for link in wm_scene.robot.tree.links:
            gap = np.abs(_chained(tree, link) - _planner_pose(wm_scene, contact, q, link))
            assert gap.max() < 1e-9, (tau, link)
    # After the walk the world stands on ee_b (the plan's end): the tree hangs from it.
    after = world.after(wm_scene, walk.latches, steps, float(walk.trajectory.t[-1]), walk.end)
    contact = Contact.of(after.contact)
    assert contact.grounded_end_effector not in grounded
    tree = view.tree(contact, after.contact.q)
    for link in wm_scene.robot.tree.links:
        gap = _chained(tree, link) - _planner_pose(wm_scene, contact, after.contact.q, link)
        assert np.abs(gap).max() < 1e-9, link


def test_an_object_is_drawn_where_the_world_has_it(wm_scene):
    world = WorldState.initial(wm_scene)
    contact = world.contact
    latch = contact.object_latches["module_1"]
    contact.object_latches["module_1"] = dataclasses.replace(latch, support="client/c1")
    view = WorldView(wm_scene)
    c = Contact.of(contact)
    expected = wm_scene.object_pose("module_1", contact.object_latches["module_1"])
    markers = [m for m in view.markers(c, contact.q, {"sec": 1, "nanosec": 0})["markers"]
               if m["ns"] == "objects" and m["text"] == ""]
    shown = {}
    for m in markers:
        p, o = m["pose"]["position"], m["pose"]["orientation"]
        shown[m["id"]] = np.array([p["x"], p["y"], p["z"], o["x"], o["y"], o["z"], o["w"]])
    index = list(wm_scene.objects).index("module_1")
    assert markers[index]["header"]["frame_id"] == wm_scene.frame_id
    assert np.abs(shown[index][:3] - expected.translation).max() < 1e-9
    h = _chained(view.tree(c, contact.q), object_frame("module_1"))
    assert np.abs(h - expected.homogeneous).max() < 1e-9


def test_a_simulated_motion_replaces_the_reference(wm_scene, walk):
    ref = walk.trajectory
    t = np.arange(0.0, ref.t[-1] - 0.005, 0.01)
    offset = np.linspace(0, 1e-3, len(t))[:, None] * np.ones(ref.q.shape[1])
    q = np.array([position_at(ref.t, ref.q, ref.v, x) for x in t]) + offset
    v = np.array([np.interp(t, ref.t, ref.v[:, j]) for j in range(ref.q.shape[1])]).T
    simulated = simulated_plan(walk, t, q, v)
    assert simulated.ok, simulated.message
    plan = simulated.value
    assert plan.trajectory.t[-1] == ref.t[-1]  # held to the plan's end
    assert np.array_equal(plan.end.q, q[-1]) and np.array_equal(walk.end.q, ref.q[-1])
    tracking = Tracking(ref, list(wm_scene.robot.joint_names))
    for k in range(len(t)):
        tracking.add(float(t[k]), q[k])
    assert abs(tracking.error - offset[-1, 0]) < 1e-12 and tracking.joint
    short = simulated_plan(walk, t[: len(t) // 2], q[: len(t) // 2], v[: len(t) // 2])
    assert not short.ok and short.code == ErrorCode.VALIDATION_FAILED
    assert "stopped early" in short.message
    diverged = simulated_plan(walk, t, q * np.nan, v)
    assert not diverged.ok and "NaN" in diverged.message


@pytest.mark.parametrize("shape", [(2, 3), (1, 7)])
def test_a_malformed_simulation_is_an_internal_error(wm_scene, walk, shape):
    t = np.arange(shape[0]) * 0.01
    result = simulated_plan(walk, t, np.zeros(shape), np.zeros(shape))
    assert not result.ok and result.code == ErrorCode.INTERNAL_ERROR
