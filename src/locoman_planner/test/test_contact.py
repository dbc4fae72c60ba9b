"""The contact-planning layer in the core: costs by hand, the shape of plans, bounds."""

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.errors import ErrorCode
from locoman_common.state import ContactState
from locoman_planner.contact.loco_manipulation import c_l
from locoman_planner.contact.locomotion import LocomotionOptions
from locoman_planner.contact.manipulation import Task
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.contact.validated import plan_validated
from locoman_planner.contact.walk_bounds import remaining_c_v


@pytest.fixture(scope="module")
def planner(wm_scene):
    return TaskPlanner(wm_scene, TaskOptions())


def _at(scene, base, ee="ee_a"):
    state = ContactState.initial(scene)
    state.base_support, state.grounded_end_effector = base, ee
    return state


def test_relocation_cost_of_eq_2_by_hand(planner, wm_scene):
    """c_l(b) = |b - b_start| / |sigma_m - b_start|. b = s3 (-0.6, -0.2, 0.2), b_start = s1
    (-1.0, -0.2, 0.2); pick: module_4's centre (-0.2, -0.2, 0.375), place: client/c1
    (0.2, -0.2, 0.3), so sigma_m = (0, -0.2, 0.3375) and c_l = 0.4 / sqrt(1 + 0.1375^2)."""
    goal = planner.check_goal(TaskGoal(3, ContactState.initial(wm_scene), object_id="module_4",
                                       place_support="client/c1")).value
    b_start = wm_scene.supports["servicer/s1"].pose.translation
    cost = c_l(wm_scene, goal, Task("module_4", "client/c1"), "servicer/s3", b_start)
    assert cost == pytest.approx(0.4 / np.sqrt(1 + 0.1375 ** 2), rel=1e-12)


def test_locomotion_cost_is_the_papers_sum(planner, wm_scene):
    """cost_v = cost_parent + w_v |b_i - b_t| / |b_parent - b_t| + w_e max torque ratio, the
    step's c_e being the largest torque ratio over its retreat, transfer and approach; the
    steps' costs add up to the plan's exactly."""
    # servicer/v1, the vertical face behind s1: a step off the plane the WM starts on.
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/v1", seed=1)
    result = planner.plan(goal, Progress(60))
    assert result.ok, result.message
    plan = result.value.plan
    target = wm_scene.supports["servicer/v1"].pose.translation
    base = wm_scene.supports["servicer/s1"].pose.translation
    expected, grounded = 0.0, "ee_a"
    transfers = [s for s in plan.steps if s.kind == "transfer"]
    assert len(transfers) == plan.walking_steps() >= 1
    for step in transfers:
        reached = wm_scene.supports[step.to_interface].pose.translation
        c_v = np.linalg.norm(reached - target) / np.linalg.norm(base - target)
        motion = [s for s in plan.steps if s.contact_index == step.contact_index
                  and s.kind in ("retreat", "transfer", "approach")]
        expected += c_v + max(s.max_torque_ratio for s in motion)
        assert step.grounded_end_effector == grounded  # walking alternates end effectors
        grounded = step.moving_end_effector
        base = reached
        assert step.max_torque_ratio <= 1.0
    assert plan.cost == pytest.approx(expected, rel=1e-9)
    assert sum(s.cost for s in plan.steps) == plan.cost
    assert plan.end.base_support == "servicer/v1"


def _check_step_figures(planner, plan):
    """Each step's figures are its own window's: recomputed here sample by sample by RNEA."""
    paths = planner.paths
    t = plan.trajectory.t
    for step in plan.steps:
        inside = (t >= step.start_time - 1e-9) & (t <= step.end_time + 1e-9)
        if step.state is None:  # a rest: still, with a static load that is not zero
            assert np.allclose(plan.trajectory.v[inside], 0.0)
            assert 0 < step.max_torque_ratio < 1 and 0 < step.max_wrench_ratio < 1
            continue
        context = paths.context(step.state)
        dynamics, rooted = context.dynamics, context.rooted
        ratios = [np.max(np.abs(dynamics.torques(rooted.to_model(q), rooted.to_model(v),
                                                 rooted.to_model(a))) / dynamics.effort_limit)
                  for q, v, a in zip(plan.trajectory.q[inside], plan.trajectory.v[inside],
                                     plan.trajectory.a[inside])]
        # The step's figure also counts its motion's first instant, where the acceleration
        # has already jumped (the plan's sample there carries the previous piece's): so at
        # least the samples' max, and close to it.
        assert max(ratios) - 1e-12 <= step.max_torque_ratio <= max(ratios) * (1 + 1e-3)
    assert plan.max_torque_ratio == max(s.max_torque_ratio for s in plan.steps)
    assert plan.max_wrench_ratio == max(s.max_wrench_ratio for s in plan.steps)


def test_each_step_reports_its_own_window_and_rests_their_static_load(planner, wm_scene):
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/v1", seed=1)
    plan = planner.plan(goal, Progress(60)).value.plan
    _check_step_figures(planner, plan)
    motion = [s for s in plan.steps if s.state is not None]
    assert len({s.max_torque_ratio for s in motion}) == len(motion)  # not one shared figure
    # The latch rest holds still where the approach ended, in the approach's contact state.
    rest = next(s for s in plan.steps if s.kind == "latch")
    approach = next(s for s in plan.steps if s.kind == "approach")
    context = planner.paths.context(approach.state)
    q = context.rooted.to_model(plan.trajectory.q[-1])
    assert rest.max_torque_ratio == pytest.approx(
        context.dynamics.torque_ratio(context.dynamics.torques(q)), rel=1e-12)


def test_a_slowed_plan_is_evaluated_again(planner, wm_scene):
    from locoman_planner.contact.plan import slowed

    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/v1", seed=1)
    plan = planner.plan(goal, Progress(60)).value.plan
    slow = slowed(plan, 3.0, planner.paths)
    _check_step_figures(planner, slow)
    # Slower means less inertial torque in the motions; a rest holds still either way.
    lower = 0
    for fast, slowly in zip(plan.steps, slow.steps):
        if fast.state is None:
            assert slowly.max_torque_ratio == fast.max_torque_ratio
        else:
            assert slowly.max_torque_ratio <= fast.max_torque_ratio + 1e-9
            lower += slowly.max_torque_ratio < fast.max_torque_ratio - 1e-6
    assert lower >= 1
    assert slow.cost == plan.cost


def test_a_motions_first_and_last_segments_carry_the_rests_at_its_ends(planner, wm_scene):
    """The plan's samples at a motion's ends hold the robot still, so the segments there
    count the static load of those rests (the whole window a step reports)."""
    import dataclasses

    from locoman_planner.contact.plan import PlanBuilder
    from locoman_planner.motion.loads import Loads
    from locoman_planner.motion.path_planner import PathRequest

    start = ContactState.initial(wm_scene)
    planned = planner.paths.plan(PathRequest(start, goal_interface="servicer/s3", seed=1))
    assert planned.ok, planned.message
    segments = planned.value.segments
    assert len(segments) >= 2
    heavy = dataclasses.replace(planned.value, start_rest=Loads(0.9, 0.8), end_rest=Loads(0.7, 0.6))
    builder = PlanBuilder(wm_scene.robot.name, wm_scene.name, start, 0.01, 2.0)
    builder.motion(heavy, 1, 0, start.grounded_end_effector)
    first, *middle, last = builder.steps
    assert (first.max_torque_ratio, first.max_wrench_ratio) == (
        max(segments[0].max_torque_ratio, 0.9), max(segments[0].max_wrench_ratio, 0.8))
    assert (last.max_torque_ratio, last.max_wrench_ratio) == (
        max(segments[-1].max_torque_ratio, 0.7), max(segments[-1].max_wrench_ratio, 0.6))
    for step, segment in zip(middle, segments[1:-1]):
        assert step.max_torque_ratio == segment.max_torque_ratio


def test_static_bound_never_exceeds_the_planned_cost(planner, wm_scene):
    start = _at(wm_scene, "servicer/s3")
    task = Task("module_2", "client/c2", place_rotation_index=1)
    moving = planner.manipulation.check(start, task).value
    candidates, _ = planner.manipulation.candidates(start, task, moving, Progress(60))
    assert len(candidates) == 4  # one per tip rotation index
    assert [c.bound for c in candidates] == sorted(c.bound for c in candidates)
    for candidate in candidates:
        planned = planner.manipulation.plan(start, task, moving, candidate, 1, Progress(60))
        assert planned.ok, planned.message
        assert candidate.bound <= planned.value.cost + 1e-9


@pytest.mark.slow
def test_a_heavier_module_is_too_heavy_where_a_lighter_one_is_not(planner, wm_scene):
    start = _at(wm_scene, "servicer/s3")
    heavy = planner.plan(TaskGoal(2, start, object_id="module_3", place_support="client/c2"),
                         Progress(60))
    assert heavy.code == ErrorCode.PAYLOAD_TOO_HEAVY and "12.7 kg" in heavy.message
    light = planner.plan(TaskGoal(2, start, object_id="module_2", place_support="client/c2"),
                         Progress(60))
    assert light.ok, light.message


def test_canceled_and_timed_out_searches(planner, wm_scene):
    goal = TaskGoal(3, ContactState.initial(wm_scene), object_id="module_4",
                    place_support="client/c1")
    assert planner.plan(goal, Progress(60, canceled=lambda: True)).code == ErrorCode.CANCELED
    assert planner.plan(goal, Progress(0.01)).code == ErrorCode.TIMED_OUT


@pytest.mark.parametrize("bad", [{"w_vertex": -1.0}, {"max_nodes": -1}])
def test_locomotion_options_are_validated(bad):
    with pytest.raises(ValueError):
        LocomotionOptions(**bad)


def _fake_validator(accept_after: int, violation="broken"):
    """A validator that rejects the first ``accept_after`` plans it sees with
    ``violation``."""
    seen = []

    def check(plan):
        from locoman_common.errors import Outcome
        from locoman_planner.contact.validated import Verdict

        seen.append(plan)
        valid = len(seen) > accept_after
        return Outcome.success(Verdict(valid, [] if valid else [violation],
                                       "valid" if valid else "1 violation"))
    return check, seen


def test_validation_retries_slower_then_replanned_then_the_next_candidate(planner, wm_scene):
    goal = TaskGoal(2, _at(wm_scene, "servicer/s3"), object_id="module_2",
                    place_support="client/c2", place_rotation_index=1, seed=1)
    check, seen = _fake_validator(accept_after=4)
    result = plan_validated(planner, goal, Progress(120), check)
    assert result.ok, result.message
    labels = [a.split(":")[0] for a in result.value.attempts]
    assert labels == ["plan as planned", "plan as planned, timing slowed 2x",
                      "paths planned again", "paths planned again, timing slowed 2x",
                      "candidate plan 2"]
    slow, fast = seen[1], seen[0]
    assert slow.trajectory.duration == pytest.approx(2 * fast.trajectory.duration)
    assert np.max(np.abs(slow.trajectory.v)) == pytest.approx(np.max(np.abs(fast.trajectory.v)) / 2)
    assert [e.time for e in slow.latches] == pytest.approx([2 * e.time for e in fast.latches])


def test_validation_that_never_passes_is_validation_failed(planner, wm_scene):
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    check, seen = _fake_validator(accept_after=10**6)
    result = plan_validated(planner, goal, Progress(120), check)
    assert result.code == ErrorCode.VALIDATION_FAILED
    assert result.value.violations == ["broken"] and len(result.value.attempts) == len(seen)
    assert "plan as planned" in result.message


def test_validation_that_only_ever_finds_an_si_overload_is_a_wrench_limit(planner, wm_scene):
    class Overload:  # a violation as the validator reports it: WRENCH_LIMIT is 7
        code = 7

    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    check, _ = _fake_validator(accept_after=10**6, violation=Overload())
    result = plan_validated(planner, goal, Progress(120), check)
    assert result.code == ErrorCode.WRENCH_LIMIT and "overloads an SI" in result.message


def test_manipulation_cost_sits_on_the_segment_of_the_largest_torque(mar_scene):
    """c_m is the largest torque ratio of pick, carry and release: the whole
    w_manipulation c_m is on the one segment where it occurs, and the steps add up."""
    planner = TaskPlanner(mar_scene, TaskOptions())
    goal = TaskGoal(2, ContactState.initial(mar_scene), object_id="tile_04",
                    place_support="backplane/pm3m2", seed=1, w_manipulation=2.0)
    result = planner.plan(goal, Progress(60))
    assert result.ok, result.message
    plan = result.value.plan
    assert sum(s.cost for s in plan.steps) == plan.cost
    carrying = [s for s in plan.steps if s.cost != 0.0]
    assert len(carrying) == 1
    motions = [s for s in plan.steps if s.state is not None]
    assert carrying[0].cost == pytest.approx(2.0 * max(s.max_torque_ratio for s in motions))
    assert carrying[0].max_torque_ratio == max(s.max_torque_ratio for s in motions)
    _check_step_figures(planner, plan)


def _robot_latches_over_time(scene, plan, also_latched):
    """(time, {end effector: support}) after each latch command, from the plan's start
    (where the grounded end effector and those in ``also_latched`` are latched)."""
    robot = scene.robot
    latched = {plan.start.grounded_end_effector: plan.start.base_support, **also_latched}
    history = [(-1.0, dict(latched))]
    for event in plan.latches:
        if event.interface_a in robot.end_effectors and event.interface_b in scene.supports:
            if event.latch:
                latched[event.interface_a] = event.interface_b
            else:
                assert latched.pop(event.interface_a) == event.interface_b
        history.append((event.time, dict(latched)))
    return history


def _assert_no_closed_chain_motion(scene, plan, also_latched=None):
    """Independently of the planner: along every motion, every end effector latched to a
    support (by the plan's latch commands, from ``also_latched`` at the start) keeps its
    SI where it is, seen from the grounded one."""
    import pinocchio as pin

    robot = scene.robot
    history = _robot_latches_over_time(scene, plan, also_latched or {})
    t = plan.trajectory.t
    for step in plan.steps:
        if step.state is None:
            continue
        latched = [h for time, h in history if time <= step.start_time + 1e-9][-1]
        grounded = step.grounded_end_effector
        assert grounded in latched
        rooted = robot.rooted(grounded)
        data = rooted.model.createData()
        inside = np.flatnonzero((t >= step.start_time - 1e-9) & (t <= step.end_time + 1e-9))
        for ee in latched:
            if ee == grounded:
                continue
            frame = rooted.frame_id(robot.end_effectors[ee].interface_link)
            positions = []
            for k in inside:
                pin.framesForwardKinematics(rooted.model, data, rooted.to_model(plan.trajectory.q[k]))
                positions.append(data.oMf[frame].translation.copy())
            drift = np.max(np.linalg.norm(np.array(positions) - positions[0], axis=1))
            assert drift < 1e-9, (f"{step.kind} of {step.moving_end_effector} drags {ee}, latched "
                                  f"on {latched[ee]}, by {drift * 1000:.1f} mm")


def test_torso_manipulation_after_a_walk_unlatches_the_trailing_arm_first(mar_scene):
    """A walk leaves both MAR arms latched. A torso manipulation then moves arm joints,
    so the trailing arm is unlatched (and retreated) before any motion: never a closed
    chain (issue 10, item 2)."""
    planner = TaskPlanner(mar_scene, TaskOptions())
    start = ContactState.initial(mar_scene)
    start.base_support, start.q = "backplane/pp3m1", mar_scene.robot.home.copy()
    walked = planner.plan(TaskGoal(1, start, target_support="backplane/pp3m2", seed=1),
                          Progress(60))
    assert walked.ok, walked.message
    after = walked.value.plan.end
    assert after.grounded_end_effector == "ee_r" and after.base_support == "backplane/pp3m2"
    # Both arms are latched now: ee_l on the support it started on.
    assert planner.paths.leaving(after, "ee_l", after.q)[0] == "backplane/pp3m1"
    result = planner.plan(TaskGoal(2, after, object_id="tile_19", place_support="backplane/pp4m2",
                                   end_effector="torso_ee", seed=1), Progress(60))
    assert result.ok, result.message
    plan = result.value.plan
    first = plan.latches[0]
    assert (first.interface_a, first.interface_b, first.latch) == ("ee_l", "backplane/pp3m1", False)
    assert plan.steps[1].kind == "retreat" and plan.steps[1].moving_end_effector == "ee_l"
    _assert_no_closed_chain_motion(mar_scene, walked.value.plan)
    _assert_no_closed_chain_motion(mar_scene, plan, {"ee_l": "backplane/pp3m1"})
    _check_step_figures(planner, plan)


def test_a_motion_that_drags_a_latched_end_effector_is_refused(mar_scene):
    """The plan builder itself refuses a closed-chain motion, and the decision is per SI
    from the joints: an SI whose joints the motion may not move can stay latched."""
    from locoman_planner.contact.latches import RobotLatch, stays_latched
    from locoman_planner.motion.path_planner import PathRequest

    planner = TaskPlanner(mar_scene, TaskOptions())
    start = ContactState.initial(mar_scene)
    start.base_support, start.q = "backplane/pp3m1", mar_scene.robot.home.copy()
    walked = planner.plan(TaskGoal(1, start, target_support="backplane/pp3m2", seed=1),
                          Progress(60)).value.plan.end
    pick = planner.paths.plan(PathRequest(walked, goal_interface="tile_19/grasp",
                                          moving_end_effector="torso_ee", seed=1))
    assert pick.ok, pick.message
    builder = planner.services().builder(walked)
    with pytest.raises(ValueError, match="closed chain"):
        builder.motion(pick.value, 2, 0, "ee_r")
    robot = mar_scene.robot
    latch = RobotLatch("ee_l", "backplane/pp3m1", 1)
    assert not stays_latched(robot, "ee_r", latch, np.arange(robot.nq))
    torso_only = np.array([robot.joint_index("torso_j1")])
    assert stays_latched(robot, "ee_r", latch, torso_only)


def test_a_plan_found_but_not_validated_in_time_says_so(planner, wm_scene):
    """TIMED_OUT is "no plan found in time" only: when the budget runs out during
    validation of a plan already found, the answer says a plan was found."""
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    progress = Progress(120)

    def out_of_budget(plan):  # the budget runs out while this plan is being validated
        from locoman_common.errors import Outcome
        from locoman_planner.contact.validated import Verdict

        progress.deadline = progress.started - 1.0
        return Outcome.success(Verdict(False, ["broken"], "1 violation"))
    result = plan_validated(planner, goal, progress, out_of_budget)
    assert result.code == ErrorCode.TIMED_OUT
    assert "A plan was found" in result.message and "before a plan passed validation" in result.message
    assert result.value.attempts and result.value.violations == ["broken"]

    def validator_too_slow(plan):
        from locoman_common.errors import Outcome
        return Outcome.failure(ErrorCode.TIMED_OUT, "The validator did not answer within 60 s.")
    result = plan_validated(planner, goal, Progress(120), validator_too_slow)
    assert result.code == ErrorCode.TIMED_OUT
    assert "A plan was found" in result.message and "did not answer" in result.message
    # Nothing found in time is still the plain TIMED_OUT.
    nothing = plan_validated(planner, goal, Progress(0.0001), validator_too_slow)
    assert nothing.code == ErrorCode.TIMED_OUT and "A plan was found" not in nothing.message


@pytest.mark.parametrize("bad", [{"optimality_gap": -0.1}, {"optimality_gap": float("nan")}])
def test_task_options_are_validated(bad):
    with pytest.raises(ValueError):
        TaskOptions(**bad)


@pytest.mark.slow
def test_a_smaller_optimality_gap_never_gives_a_costlier_loco_manipulation(wm_scene):
    """gap inf is the paper's loop (the first plan found, bases in bound order); gap 0
    goes on until no grounding left can beat the best plan."""
    goal = TaskGoal(3, ContactState.initial(wm_scene), object_id="module_4",
                    place_support="client/c1", seed=1)
    costs = {}
    for gap in (float("inf"), 1.0, 0.0):
        result = TaskPlanner(wm_scene, TaskOptions(optimality_gap=gap)).plan(goal, Progress(600))
        assert result.ok, result.message
        costs[gap] = result.value.plan.cost
    assert costs[0.0] <= costs[1.0] + 1e-12 and costs[1.0] <= costs[float("inf")] + 1e-12


@pytest.mark.slow
def test_a_search_with_a_plan_stops_improving_it_when_time_is_kept_for_validation(
        planner, wm_scene):
    """improve_until: once a plan is found, the search returns it from then on (without a
    plan it would go on to the deadline). D1's manipulation finds four plans; kept short,
    the first one."""
    goal = TaskGoal(2, _at(wm_scene, "servicer/s3"), object_id="module_2",
                    place_support="client/c2", max_alternatives=3, seed=1)
    full = planner.plan(goal, Progress(120))
    assert full.ok, full.message
    hurried = Progress(120)
    hurried.improve_until = hurried.started
    first = planner.plan(goal, hurried)
    assert first.ok, first.message
    assert 1 + len(full.value.alternatives) > 1 and first.value.alternatives == []
    assert first.value.plan.cost >= full.value.plan.cost - 1e-9


def _line_of_supports(*xs):
    """A scene-like object with supports s0, s1, ... at (x, 0, 0) m."""
    return SimpleNamespace(supports={
        f"s{k}": SimpleNamespace(pose=pin.SE3(np.eye(3), np.array([x, 0.0, 0.0])))
        for k, x in enumerate(xs)})


def test_the_c_v_left_is_the_cheapest_walk_over_the_supports_in_reach():
    """Supports at x = 0, 1, 2, 3 m, the target at 3, steps of at most 1.5 m: from 2 the
    last step costs 0; from 1, c_v = 1/2 onto 2, then 0; from 0, 2/3 + 1/2. A support 10 m
    away has no walk; with 2 occupied, 1 has none either (3 is 2 m away)."""
    scene = _line_of_supports(0.0, 1.0, 2.0, 3.0, 10.0)
    reach = {"a": 1.5, "b": 1.5}
    left = remaining_c_v(scene, "s3", ["a", "b"], ("a", "b"), reach, set())
    for ee in "ab":
        assert left[ee, "s3"] == 0.0 and left[ee, "s2"] == pytest.approx(0.0)
        assert left[ee, "s1"] == pytest.approx(0.5)
        assert left[ee, "s0"] == pytest.approx(2 / 3 + 1 / 2)
        assert (ee, "s4") not in left
    blocked = remaining_c_v(scene, "s3", ["a", "b"], ("a", "b"), reach, {"s2"})
    assert ("a", "s1") not in blocked and ("a", "s0") not in blocked
    # Standing on b, only a 1.0 m step: from 0 the walk must land on 1 first, a on it
    # (b reaches 1.5 m from there); the bound follows whose turn it is.
    uneven = remaining_c_v(scene, "s3", ["a", "b"], ("a", "b"), {"a": 1.5, "b": 1.0}, set())
    assert uneven["b", "s0"] == pytest.approx(2 / 3 + 1 / 2)  # a moves 0 -> 1 (b grounded)
    assert uneven["a", "s1"] == pytest.approx(1 / 2)  # b moves 1 -> 2, a moves 2 -> 3
