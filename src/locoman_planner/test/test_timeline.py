"""A plan replayed on its timeline: contact states from the latch commands, world poses of
links and objects, and the grounded SI's load, checked against weights and frames by hand."""

import copy

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.errors import ErrorCode
from locoman_common.spatial import mating_frame
from locoman_planner.report.timeline import Timeline, load_plan_file, pose7


@pytest.fixture(scope="module")
def d3(d3):
    """The paper's D3's Timeline: one walking step, then module_4 (11 kg) from servicer/s5 to
    client/c1 (conftest.py)."""
    return d3[1]


def _at(timeline, time):
    return int(np.searchsorted(timeline.t, time - 1e-9))


def _latch_time(timeline, a, b, latch):
    return next(e.time for e in timeline.latch_events
                if {e.interface_a, e.interface_b} == {a, b} and e.latch == latch)


def test_pose7_of_a_quarter_turn_about_z():
    """A 90 deg turn about z is the quaternion (0, 0, sin 45, cos 45)."""
    h = np.eye(4)
    h[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    h[:3, 3] = [1, 2, 3]
    assert pose7(h) == pytest.approx([1, 2, 3, 0, 0, np.sqrt(0.5), np.sqrt(0.5)])


def test_grounded_load_at_rest_is_the_weight_and_steps_by_the_module(d3, wm_scene):
    """At rest |Fz| at the grounded SI is the robot's weight, 14.0 kg x 9.81 = 137.34 N (the
    supports are level), and 11 kg x 9.81 = 107.91 N more while module_4 is held: the load
    is the structure's push on the robot, along the end effector's -z (out of its face)."""
    g = 9.81
    robot_weight = wm_scene.robot.total_mass * g
    module_weight = wm_scene.objects["module_4"].mass * g
    assert wm_scene.robot.total_mass == pytest.approx(14.0)
    at_rest = np.all(np.abs(d3.v) < 1e-12, axis=1) & np.all(np.abs(d3.a) < 1e-12, axis=1)
    held = np.array([s.grasp is not None for s in d3.states])
    assert at_rest[0] and (at_rest & held).any() and (at_rest & ~held).sum() > 1
    assert d3.si_wrench[at_rest & ~held, 2] == pytest.approx(-robot_weight, rel=1e-9)
    assert d3.si_wrench[at_rest & held, 2] == pytest.approx(-(robot_weight + module_weight),
                                                            rel=1e-9)
    # Level supports: no shear, no torsion at rest.
    assert np.abs(d3.si_wrench[at_rest][:, [0, 1, 5]]).max() < 1e-9


def test_contact_states_follow_the_latch_commands(d3):
    """The walk moves the grounding from ee_a on s1 to ee_b on s3 when ee_a unlatches;
    module_4 is held from when it leaves servicer/s5 until it latches on client/c1."""
    assert d3.states[0].grounded_end_effector == "ee_a"
    assert d3.states[0].base_support == "servicer/s1"
    assert d3.states[-1].grounded_end_effector == "ee_b"
    released = _latch_time(d3, "module_4/bottom", "servicer/s5", False)
    placed = _latch_time(d3, "module_4/bottom", "client/c1", True)
    k0, k1 = _at(d3, released), _at(d3, placed)
    assert d3.states[k0 - 1].grasp is None and d3.states[k0].grasp.object_id == "module_4"
    assert d3.states[k1 - 1].grasp is not None and d3.states[k1].grasp is None


def test_the_held_module_moves_with_the_hand(d3, wm_scene):
    """While held, module_4's pose in the hand's SI frame is constant, and the object is where
    its SI mates with the hand's; on the supports it stays where its latch puts it."""
    hand = d3.link_names.index(wm_scene.robot.end_effectors["ee_a"].interface_link)
    module = d3.object_ids.index("module_4")
    held = [k for k, s in enumerate(d3.states) if s.grasp is not None]
    assert len(held) > 10
    relative = []
    for k in held[:: max(1, len(held) // 20)]:
        hand_pose = pin.XYZQUATToSE3(d3.link_poses[k, hand])
        module_pose = pin.XYZQUATToSE3(d3.object_poses[k, module])
        relative.append((hand_pose.inverse() * module_pose).homogeneous)
    assert np.abs(np.array(relative) - relative[0]).max() < 1e-9
    start = pin.XYZQUATToSE3(d3.object_poses[0, module])
    assert np.allclose(start.homogeneous, wm_scene.object_pose("module_4").homogeneous)
    # The module moved: it ends on client/c1.
    end = pin.XYZQUATToSE3(d3.object_poses[-1, module])
    assert np.linalg.norm(end.translation - start.translation) > 0.2


def test_the_grounded_si_sits_on_its_support(d3, wm_scene):
    """The grounded end effector's SI link is at the mating frame of its support, at every
    sample: the robot does not drift."""
    for k in range(0, len(d3.t), 97):
        state = d3.states[k]
        link = wm_scene.robot.end_effectors[state.grounded_end_effector].interface_link
        expected = mating_frame(wm_scene.supports[state.base_support].pose,
                                state.base_rotation_index)
        pose = pin.XYZQUATToSE3(d3.link_poses[k, d3.link_names.index(link)])
        assert np.allclose(pose.homogeneous, expected.homogeneous, atol=1e-9)
        assert np.allclose(d3.grounded_si_poses[k], pose7(expected.homogeneous), atol=1e-9)


def test_inconsistent_plans_are_refused_with_the_reason(d3, wm_scene, tmp_path):
    plan = copy.deepcopy(d3.plan)
    plan["scene"] = "elsewhere"
    outcome = Timeline.build(wm_scene, plan)
    assert outcome.code == ErrorCode.INVALID_GOAL and "elsewhere" in outcome.message
    plan = copy.deepcopy(d3.plan)
    plan["latch_commands"][0]["interface_b"] = "servicer/nowhere"
    outcome = Timeline.build(wm_scene, plan)
    assert outcome.code == ErrorCode.INVALID_GOAL and "servicer/nowhere" in outcome.message
    plan = copy.deepcopy(d3.plan)
    plan["trajectory"]["points"][3]["time_from_start"] = {"sec": 0, "nanosec": 0}
    assert "strictly increase" in Timeline.build(wm_scene, plan).message
    (tmp_path / "bad.yaml").write_text("steps: [1, 2\n")
    outcome = load_plan_file(tmp_path / "bad.yaml")
    assert outcome.code == ErrorCode.INVALID_GOAL and "bad.yaml" in outcome.message
    assert "no such file" in load_plan_file(tmp_path / "missing.yaml").message


def test_chains_group_the_joints_by_end_effector(wm_scene, mar_scene):
    from locoman_planner.report.timeline import joint_chains

    assert [(c.name, len(c.joints)) for c in joint_chains(wm_scene.robot)] == [("wm", 7)]
    mar = {c.name: c.joints for c in joint_chains(mar_scene.robot)}
    assert {name: len(joints) for name, joints in mar.items()} == {"arm_l": 7, "arm_r": 7,
                                                                   "torso": 1}


def test_the_reports_plot_shows_the_weight_and_the_modules_step(d3, wm_scene):
    """The data behind the report's SI-load plot (report_data's series): Fz, the robot's
    push on the grounded SI, is +137.34 N (14.0 kg x 9.81) wherever the robot rests without
    the module, and 107.91 N (11 kg x 9.81) more wherever it rests holding it; the axial
    ratio is Fz over HOTDOCK's 250 N."""
    from locoman_planner.report.data import ReportOptions, report_data

    data = report_data(d3, ReportOptions(max_plot_points=len(d3.t)), task=3)
    load = data["series"]["si_load"]
    assert load["times"] == pytest.approx(d3.t.tolist())
    fz = np.array(load["force"]["fz"])
    at_rest = np.all(np.abs(d3.v) < 1e-12, axis=1) & np.all(np.abs(d3.a) < 1e-12, axis=1)
    held = np.array([s.grasp is not None for s in d3.states])
    assert fz[at_rest & ~held] == pytest.approx(14.0 * 9.81, abs=1e-5)
    assert fz[at_rest & held] == pytest.approx((14.0 + 11.0) * 9.81, abs=1e-5)
    axial = np.array(load["ratios"]["axial"])
    assert axial[at_rest & held] == pytest.approx(25.0 * 9.81 / 250.0, abs=1e-5)
    # The grounding switch is where the plot marks it: from ee_a on s1 to ee_b on s3.
    assert [(g["end_effector"], g["support"]) for g in data["groundings"]] == [
        ("ee_a", "servicer/s1"), ("ee_b", "servicer/s3")]
    switch = data["groundings"][1]["start"]
    assert switch == pytest.approx(_latch_time(d3, "ee_a", "servicer/s1", False))
    assert load["end_effector"][_at(d3, switch) - 1] == "ee_a"
    assert load["end_effector"][_at(d3, switch)] == "ee_b"


def test_the_replay_keeps_every_latch_and_caps_its_frames(d3):
    from locoman_planner.report.data import ReportOptions, report_data

    data = report_data(d3, ReportOptions(max_frames=300), task=3)
    times = data["replay"]["times"]
    assert len(times) <= 300 + len(d3.latch_events) and times[0] == 0.0
    assert times[-1] == pytest.approx(d3.duration)
    for event in d3.latch_events:
        assert min(abs(t - event.time) for t in times) < 1e-6
    moving = [s for s in data["replay"]["shapes"] if s["poses"] is not None]
    assert moving and all(len(s["poses"]) == len(times) for s in moving)
    assert {s["role"] for s in data["replay"]["shapes"]} == {"body", "object", "robot",
                                                             "end_effector"}
