"""The paper's MAR tasks (config/tasks/L6..L10, M6..M10, LM6..LM10) planned through the core
planner as the contact_planner node plans a task file, and the shape each family's plan
must have. Shared by test/test_mar_tasks.py (a few tasks that guard each shape) and
bench/mar_task_shapes.py (all fifteen).

Planned with a budget of 120 s, not the default 30 s, so that a loaded machine does not turn
a success into TIMED_OUT: these check plans, not times (bench/tasks.py times them)."""

from __future__ import annotations

import yaml
from ros_harness import ROOT

from locoman_common.state import build_contact_state
from locoman_planner.contact.plan import MANIPULATION, TaskPlan
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner, TaskResult

TASKS = ROOT / "config" / "tasks"
SCENE = ROOT / "config" / "scenes" / "mirror_telescope.yaml"
BUDGET = 120.0  # s; generous on purpose (see the module's docstring)

# Walking steps a locomotion task must take (None: any number).
STEPS = {
    "L6": 1,  # the paper's L6 is one step (a graph of 2 nodes)
    "L7": None, "L8": None, "L9": None, "L10": None,
}
MANIPULATIONS = ("M6", "M7", "M8", "M9", "M10")
# Whether a loco-manipulation task must walk before it manipulates (None: either).
RELOCATES = {
    # From LM6's start the tile is within reach if the carry is slowed down to the torque
    # limits (the paper's fixed timing could not): eq. 2 then prefers not to walk.
    "LM6": None,
    "LM7": True,
    "LM8": True,
    # LM9: the kinetostatic postures (issue 21) let the start base reach the tile, and eq. 2
    # stops at that plan (cost 0.946 with seed 1) within its optimality gap of 1, before the
    # relocation (0.844) it found before: a walk is no longer needed.
    "LM9": None,
    "LM10": True,
}


def scene_of(name: str):
    """The scene a task file names on its first line ("# scene: config/scenes/X.yaml"),
    else the WM's for D*, the MAR's telescope for the paper's other tasks."""
    first = (TASKS / f"{name}.yaml").read_text().splitlines()[0]
    if first.startswith("# scene: "):
        return ROOT / first.removeprefix("# scene: ").split()[0]
    return ROOT / "config" / "scenes" / ("mosar_demonstrator.yaml" if name.startswith("D")
                                         else "mirror_telescope.yaml")


def task_file(name: str) -> dict:
    return yaml.safe_load((TASKS / f"{name}.yaml").read_text())


def task_goal(scene, name: str) -> TaskGoal:
    """The TaskGoal of the task file ``name`` in ``scene``, with the budget BUDGET."""
    data = task_file(name)
    data.pop("validate", None)
    start = data.pop("start", {})
    joints = start.get("joint_state", {})
    state = build_contact_state(scene, start.get("grounded_end_effector", ""),
                                start.get("base_support", ""), start.get("base_rotation_index", 0),
                                joints.get("name", []), joints.get("position", []))
    assert state.ok, state.message
    goal = TaskGoal(start=state.value, **data)
    goal.max_planning_time = BUDGET
    return goal


def plan_task(scene, name: str, options: TaskOptions | None = None
              ) -> tuple[TaskGoal, TaskResult]:
    """Plan the task file ``name`` as the contact_planner node would (a fresh planner, with
    ``options``: the node's defaults unless given)."""
    goal = task_goal(scene, name)
    outcome = TaskPlanner(scene, options or TaskOptions()).plan(goal, Progress(BUDGET))
    assert outcome.ok, f"{name}: {outcome.code.name}: {outcome.message}"
    return goal, outcome.value


def check_timeline(plan: TaskPlan) -> None:
    """Times increase, latches happen at rest, in order, with a rotation index 1..4."""
    t = plan.trajectory.t
    assert t[0] == 0.0 and all(b > a for a, b in zip(t, t[1:]))
    times = [e.time for e in plan.latches]
    assert times == sorted(times)
    assert all(1 <= e.rotation_index <= 4 for e in plan.latches)
    assert abs(plan.trajectory.v[-1]).max() == 0.0


def walk_latches(scene, plan: TaskPlan):
    """The latch commands of end effectors on supports, in order."""
    return [e for e in plan.latches if e.interface_b in scene.supports
            and e.interface_a in scene.robot.end_effectors]


def check_walk(scene, goal: TaskGoal, plan: TaskPlan) -> None:
    """Each step latches the other arm on a new support; the trailing arm unlatches from
    its support before it moves (both latched to supports at most between steps)."""
    steps = plan.walking_steps()
    latches = walk_latches(scene, plan)
    landed = [e.interface_a for e in latches if e.latch]
    assert len(landed) == steps
    assert landed[0] != goal.start.grounded_end_effector
    assert all(a != b for a, b in zip(landed, landed[1:]))  # the arms alternate
    assert set(landed) <= {"ee_l", "ee_r"}  # the torso never stands
    unlatched = [e for e in latches if not e.latch]
    # The start's free arm is in the air: every step but the first unlatches one first.
    assert len(unlatched) == steps - 1
    assert all(e.rotation_index in (1, 2, 3, 4) for e in latches)


def supports_latched_at(scene, plan: TaskPlan, when: float) -> set[str]:
    """End effectors latched to a support at time ``when`` (latch events before it)."""
    latched = {plan.start.grounded_end_effector}
    for event in plan.latches:
        if event.time >= when:
            break
        if event.interface_a in scene.robot.end_effectors and event.interface_b in scene.supports:
            (latched.add if event.latch else latched.discard)(event.interface_a)
    return latched


def check_pick_and_place(scene, goal: TaskGoal, plan: TaskPlan) -> None:
    """The four latch commands of a pick and place, in order, and no closed chain: when the
    manipulating end effector grasps, only the grounded end effector is on a support."""
    obj = goal.object_id
    manipulation = [e for e in plan.latches
                    if e.interface_a.startswith(obj) or e.interface_b.startswith(obj)]
    assert len(manipulation) == 4, [(e.interface_a, e.interface_b, e.latch) for e in manipulation]
    grasp, lift, place, release = manipulation
    ee = grasp.interface_a
    assert ee in scene.robot.end_effectors and grasp.interface_b == f"{obj}/grasp" and grasp.latch
    if goal.end_effector:
        assert ee == goal.end_effector
    start_support = scene.object_latches[obj].support
    assert (lift.interface_a, lift.interface_b, lift.latch) == (f"{obj}/mount", start_support, False)
    assert (place.interface_a, place.interface_b, place.latch) == (f"{obj}/mount",
                                                                  goal.place_support, True)
    if goal.place_rotation_index:
        assert place.rotation_index == goal.place_rotation_index
    assert (release.interface_a, release.interface_b, release.latch) == (ee, f"{obj}/grasp", False)
    assert plan.end.object_latches[obj].support == goal.place_support
    # No closed chain: when the grasp latches (and through the carry), the robot stands on
    # its grounded end effector alone.
    assert supports_latched_at(scene, plan, grasp.time + 1e-9) == {plan.end.grounded_end_effector}
    grounded = {s.grounded_end_effector for s in plan.steps if s.phase == MANIPULATION}
    assert grounded == {plan.end.grounded_end_effector} and ee not in grounded


def check_locomotion(scene, name: str, goal: TaskGoal, result: TaskResult) -> None:
    """L6..L10: the walk reaches its target, one step after the other (STEPS)."""
    plan = result.plan
    check_timeline(plan)
    steps = STEPS[name]
    assert plan.end.base_support == goal.target_support
    assert plan.walking_steps() >= 1 and (steps is None or plan.walking_steps() == steps)
    check_walk(scene, goal, plan)
    assert result.graph_nodes >= plan.walking_steps() + 1
    assert plan.notes["steps"] == plan.walking_steps()


def check_manipulation(scene, name: str, goal: TaskGoal, result: TaskResult) -> None:
    """M6..M10: the tile moved without walking, alternatives cheapest first."""
    plan = result.plan
    check_timeline(plan)
    assert plan.walking_steps() == 0
    assert plan.end.base_support == goal.start.base_support
    assert plan.end.grounded_end_effector == goal.start.grounded_end_effector
    check_pick_and_place(scene, goal, plan)
    assert len(plan.latches) == 4  # nothing latched or unlatched but the pick and place
    # Up to max_alternatives + 1 plans (the paper's 3 or 4 candidates), cheapest first.
    assert 1 <= 1 + len(result.alternatives) <= goal.max_alternatives + 1
    costs = [plan.cost] + [p.cost for p in result.alternatives]
    assert costs == sorted(costs)
    for alternative in result.alternatives:
        check_pick_and_place(scene, goal, alternative)


def check_loco_manipulation(scene, name: str, goal: TaskGoal, result: TaskResult) -> None:
    """LM6..LM10: a walk first where one is needed (RELOCATES), then the pick and place."""
    plan = result.plan
    check_timeline(plan)
    # The paper's LM plans relocate first; the walk comes before any manipulation.
    if RELOCATES[name]:
        assert plan.walking_steps() >= 1
    elif not plan.walking_steps():
        assert plan.end.base_support == goal.start.base_support
    assert plan.notes["steps"] == plan.walking_steps() and plan.notes["base"] == plan.end.base_support
    walk = [s for s in plan.steps if s.phase != MANIPULATION]
    first_manipulation = min(s.start_time for s in plan.steps if s.phase == MANIPULATION)
    assert max((s.end_time for s in walk), default=0.0) <= first_manipulation + 1e-9
    check_pick_and_place(scene, goal, plan)
    assert result.graph_nodes >= plan.walking_steps() + 1 or not plan.walking_steps()
    assert result.candidates >= 1


# Each task name and the check of its family, in the paper's order.
CHECKS = {**{name: check_locomotion for name in STEPS},
          **{name: check_manipulation for name in MANIPULATIONS},
          **{name: check_loco_manipulation for name in RELOCATES}}
