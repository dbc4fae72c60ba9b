"""A plan says which world it starts in: made after a module moved, its start_latches carry
that placement through the Plan message and its plan file, the validator checks it against
the world it is given, and the report replays it with the module where it was."""

import numpy as np
import pytest

from locoman_common.scene import Latch
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.report.timeline import Timeline, load_plan_file

MODULE = "module_2"


@pytest.fixture(scope="module")
def moved(wm_scene):
    """The world after D1: module_2 moved from servicer/s4 onto client/c2; the WM on
    servicer/s3."""
    start = ContactState.initial(wm_scene)
    start.base_support = "servicer/s3"
    start.object_latches[MODULE] = Latch(f"{MODULE}/bottom", "client/c2", 1)
    return start


@pytest.fixture(scope="module")
def plan_back(wm_scene, moved):
    """module_2 planned back from client/c2 to its scene-file support, in the moved world."""
    goal = TaskGoal(2, moved, object_id=MODULE, place_support="servicer/s4",
                    place_rotation_index=1, seed=1)
    outcome = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(60))
    assert outcome.ok, outcome.message
    return outcome.value.plan


def test_start_latches_round_trip_through_the_message(wm_scene, moved, plan_back):
    from locoman_planner.ros.conversions import plan_msg, task_plan_from_msg

    msg = plan_msg(wm_scene, plan_back)
    pairs = {(latch.interface_a, latch.interface_b, latch.rotation_index) for latch in msg.start_latches}
    assert (f"{MODULE}/bottom", "client/c2", 1) in pairs
    assert ("ee_a", "servicer/s3", 1) in pairs
    assert len(pairs) == 1 + len(moved.object_latches)
    # Given the scene file's placement as "now", the plan still starts where it says.
    back = task_plan_from_msg(wm_scene, msg, dict(wm_scene.object_latches))
    assert back.ok, back.message
    assert back.value.start.object_latches == moved.object_latches
    # Its end has the module where the plan's latch commands leave it.
    assert back.value.end.object_latches[MODULE] == wm_scene.object_latches[MODULE]
    # A plan without the field (made before it) starts where the caller says the objects are.
    del msg.start_latches[:]
    old = task_plan_from_msg(wm_scene, msg, dict(moved.object_latches))
    assert old.ok and old.value.start.object_latches == moved.object_latches
    old = task_plan_from_msg(wm_scene, msg, dict(wm_scene.object_latches))
    assert old.ok and old.value.start.object_latches[MODULE] == wm_scene.object_latches[MODULE]


def test_a_start_latch_with_an_unknown_si_is_refused(wm_scene, plan_back):
    from locoman_msgs.msg import Latch as LatchMsg

    from locoman_common.errors import ErrorCode
    from locoman_planner.ros.conversions import plan_msg, task_plan_from_msg

    msg = plan_msg(wm_scene, plan_back)
    msg.start_latches.append(LatchMsg(interface_a="module_9/bottom", interface_b="client/c5",
                                      rotation_index=1))
    outcome = task_plan_from_msg(wm_scene, msg, dict(wm_scene.object_latches))
    assert outcome.code == ErrorCode.INVALID_GOAL and "module_9/bottom" in outcome.message


def test_the_validator_checks_it_against_the_world_it_is_given(wm_scene, moved, plan_back):
    from locoman_planner.ros.conversions import plan_msg
    from locoman_validator.checks import START_MISMATCH
    from locoman_validator.node import plan_input_from_msg
    from locoman_validator.simulate import ValidationOptions, Validator

    msg = plan_msg(wm_scene, plan_back)
    options = ValidationOptions()
    validator = Validator(wm_scene, options)
    in_moved = plan_input_from_msg(wm_scene, msg, options.max_points, dict(moved.object_latches))
    assert in_moved.ok, in_moved.message
    report = validator.validate(in_moved.value)
    assert report.ok and report.value.valid, report.value.violations
    in_file = plan_input_from_msg(wm_scene, msg, options.max_points,
                                  dict(wm_scene.object_latches))
    report = validator.validate(in_file.value).value
    mismatches = [v for v in report.violations if v.code == START_MISMATCH]
    assert [v.subject for v in mismatches] == [MODULE]
    assert "client/c2" in mismatches[0].message and "servicer/s4" in mismatches[0].message
    # Offline (no world state): checked in the world the plan records.
    offline = plan_input_from_msg(wm_scene, msg, options.max_points, None)
    assert offline.value.start.object_latches == moved.object_latches
    assert not [v for v in validator.validate(offline.value).value.violations
                if v.code == START_MISMATCH]


def test_the_report_replays_it_with_the_module_where_it_was(wm_scene, moved, plan_back,
                                                             tmp_path):
    from locoman_planner.ros.conversions import plan_msg
    from locoman_planner.ros.fields import to_data
    from locoman_planner.ros.output_files import write_plan

    path = tmp_path / "back.yaml"
    data = to_data(plan_msg(wm_scene, plan_back))
    write_plan(data, str(path))
    loaded = load_plan_file(path)
    assert loaded.ok, loaded.message
    timeline = Timeline.build(wm_scene, loaded.value)
    assert timeline.ok, timeline.message
    timeline = timeline.value
    i = timeline.object_ids.index(MODULE)
    expected = wm_scene.object_pose(MODULE, moved.object_latches[MODULE])
    pose = timeline.object_poses[0, i]
    assert np.allclose(pose[:3], expected.translation, atol=1e-9)
    # The same orientation (q and -q are one rotation).
    import pinocchio as pin
    q = pin.Quaternion(expected.rotation)
    assert min(np.abs(pose[3:] - [q.x, q.y, q.z, q.w]).max(),
               np.abs(pose[3:] + [q.x, q.y, q.z, q.w]).max()) < 1e-9
    # And it ends on its scene-file support, where the plan puts it back.
    back = wm_scene.object_pose(MODULE)
    assert np.allclose(timeline.object_poses[-1, i, :3], back.translation, atol=1e-6)
    # The same file without start_latches replays the module from the scene file's support.
    del data["start_latches"]
    old = Timeline.build(wm_scene, data).value
    assert np.allclose(old.object_poses[0, i, :3], back.translation, atol=1e-9)


def test_a_world_with_the_robot_on_a_support_a_module_has_left(wm_scene, moved):
    """The robot may stand where the scene file has a module once it has moved, and not
    where a module now is."""
    from builtin_interfaces.msg import Time

    from locoman_common.errors import ErrorCode
    from locoman_common.ros.state_messages import world_contact_from_msg
    from locoman_planner.execution.world import WorldState
    from locoman_planner.ros.conversions import world_state_msg

    freed = wm_scene.object_latches[MODULE].support
    for base, code in ((freed, ErrorCode.SUCCESS), ("client/c2", ErrorCode.START_STATE_INVALID)):
        contact = ContactState(**{**moved.__dict__, "base_support": base,
                                  "object_latches": dict(moved.object_latches)})
        msg = world_state_msg(wm_scene, WorldState(contact, contact.latched_pairs(), 1), Time())
        state = world_contact_from_msg(wm_scene, msg)
        assert state.code == code, state.message
        if state.ok:
            assert state.value.base_support == freed
            assert state.value.object_latches == moved.object_latches


def test_get_scene_poses_a_held_module_at_the_hand(wm_scene, moved, plan_back):
    """get_scene's object_poses: a held module where the report's replay has it."""
    from builtin_interfaces.msg import Time
    from locoman_msgs.srv import GetScene

    from locoman_planner.execution.world import WorldState
    from locoman_planner.ros.conversions import fill_scene_response, plan_msg, world_state_msg
    from locoman_planner.ros.fields import to_data

    timeline = Timeline.build(wm_scene, to_data(plan_msg(wm_scene, plan_back))).value
    k = next(k for k, s in enumerate(timeline.states)
             if s.grasp is not None and MODULE not in dict(s.object_latches))
    k = (k + len(timeline.t)) // 2  # well into the carry
    state = timeline.states[k]
    assert state.grasp is not None and state.grasp.object_id == MODULE
    contact = ContactState(state.grounded_end_effector, state.base_support,
                           state.base_rotation_index, timeline.q[k].copy(), state.grasp,
                           dict(state.object_latches))
    msg = world_state_msg(wm_scene, WorldState(contact, contact.latched_pairs(), 2), Time())
    response = fill_scene_response(wm_scene, GetScene.Response(), msg)
    assert response.world.revision == 2
    i = list(wm_scene.objects).index(MODULE)
    p = response.object_poses[i]
    got = np.array([p.position.x, p.position.y, p.position.z, p.orientation.x,
                    p.orientation.y, p.orientation.z, p.orientation.w])
    expected = timeline.object_poses[k, list(timeline.object_ids).index(MODULE)]
    assert np.allclose(got[:3], expected[:3], atol=1e-9)
    assert min(np.abs(got[3:] - expected[3:]).max(), np.abs(got[3:] + expected[3:]).max()) < 1e-9
    # Not where it was picked from, nor where it goes.
    for latch in (moved.object_latches[MODULE], wm_scene.object_latches[MODULE]):
        assert np.linalg.norm(got[:3] - wm_scene.object_pose(MODULE, latch).translation) > 0.01


@pytest.mark.slow
def test_a_plan_after_a_walk_starts_with_the_trailing_foot_latched(wm_scene, walk):
    """After a walk both feet are latched: the next plan records the trailing one in its
    start_latches and unlatches it first; the validator, told so, finds that valid, and
    the executor's core plan has it in start_latched."""
    from locoman_planner.ros.conversions import plan_msg, task_plan_from_msg
    from locoman_validator.checks import LATCH_STATE
    from locoman_validator.node import plan_input_from_msg
    from locoman_validator.simulate import ValidationOptions, Validator

    # D3's place, after its walking step.
    goal = TaskGoal(2, walk.end, object_id="module_4", place_support="client/c1",
                    place_rotation_index=1, seed=1)
    outcome = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(60))
    assert outcome.ok, outcome.message
    msg = plan_msg(wm_scene, outcome.value.plan)
    trailing = next((latch.interface_a, latch.interface_b) for latch in msg.start_latches
                    if latch.interface_a in wm_scene.robot.end_effectors
                    and latch.interface_a != msg.start.grounded_end_effector)
    assert trailing == ("ee_a", "servicer/s1")
    back = task_plan_from_msg(wm_scene, msg, dict(wm_scene.object_latches))
    assert back.ok and back.value.start_latched == outcome.value.plan.start_latched
    options = ValidationOptions()
    plan_input = plan_input_from_msg(wm_scene, msg, options.max_points,
                                     dict(wm_scene.object_latches))
    assert [f[:2] for f in plan_input.value.feet] == [trailing]
    report = Validator(wm_scene, options).validate(plan_input.value).value
    assert report.valid, [v.message for v in report.violations]
    # Not told of the trailing foot, the validator finds its unlatch impossible.
    plan_input.value.feet = ()
    report = Validator(wm_scene, options).validate(plan_input.value).value
    assert any(v.code == LATCH_STATE and "ee_a" in v.subject for v in report.violations)


def test_the_executor_refuses_it_in_the_scene_files_world(wm_scene, moved, plan_back):
    """Read back for execution, the plan keeps its recorded start: a world with module_2
    where the scene file has it differs, naming the module; the moved world does not."""
    from locoman_planner.execution.world import WorldState
    from locoman_planner.ros.conversions import plan_msg, task_plan_from_msg

    plan = task_plan_from_msg(wm_scene, plan_msg(wm_scene, plan_back),
                              dict(wm_scene.object_latches)).value
    contact = ContactState(**{**moved.__dict__, "object_latches": dict(wm_scene.object_latches)})
    in_file = WorldState(contact, contact.latched_pairs(), 0)
    difference = in_file.difference(plan.start, latched=plan.start_latched)
    assert MODULE in difference and "client/c2" in difference
    now = WorldState(moved, moved.latched_pairs(), 1)
    assert now.difference(plan.start, latched=plan.start_latched) == ""


def test_a_goal_or_an_old_plan_takes_the_objects_from_the_world(wm_scene, moved, plan_back):
    """A goal's own start gives the robot only, and a plan without start_latches starts in
    the world given: both find module_2 where the world has it."""
    from locoman_msgs.action import PlanTask

    from locoman_planner.ros.conversions import contact_state_msg, plan_msg, task_goal_from_msg
    from locoman_validator.node import plan_input_from_msg

    goal = PlanTask.Goal(task=1, start=contact_state_msg(wm_scene, moved),
                         target_support="servicer/s5")
    for world, expected in ((moved, moved.object_latches), (None, wm_scene.object_latches)):
        task_goal = task_goal_from_msg(wm_scene, goal, world)
        assert task_goal.ok, task_goal.message
        assert task_goal.value.start.object_latches == expected
    msg = plan_msg(wm_scene, plan_back)
    del msg.start_latches[:]
    for world, expected in ((dict(moved.object_latches), moved.object_latches),
                            (None, wm_scene.object_latches)):
        plan_input = plan_input_from_msg(wm_scene, msg, 10 ** 6, world)
        assert plan_input.ok and plan_input.value.start.object_latches == expected
