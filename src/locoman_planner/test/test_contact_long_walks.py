"""Searches without fixed caps: a walk longer than the old 20-cost cap plans, and a
search that stops on a limit it was given says which (issue 10, item 3)."""

import pytest
import yaml
from project_paths import ROOT

from locoman_common.errors import ErrorCode
from locoman_common.state import ContactState
from locoman_planner.contact.locomotion import LocomotionOptions
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene

SUPPORTS, PITCH = 25, 1.0  # m


def beam_scene(path, supports: int = SUPPORTS, pitch: float = PITCH):
    """The WM on a straight beam with ``supports`` HOTDOCKs ``pitch`` apart on its top face
    (z = 0), standing on the first, 1 g."""
    length = (supports - 1) * pitch + 1.0
    scene = {
        "name": f"beam_{supports}",
        "robot": str(ROOT / "config" / "robots" / "mosar_wm.yaml"),
        "gravity": [0.0, 0.0, -9.81],
        "bodies": [{"id": "beam", "pose": {"xyz": [length / 2 - 0.5, 0.0, -0.1]},
                    "shape": {"box": [length, 0.3, 0.2]}}],
        "supports": [{"id": f"beam/b{k:02d}", "body": "beam",
                      "pose": {"xyz": [k * pitch - (length / 2 - 0.5), 0.0, 0.1]},
                      "si_type": "hotdock"} for k in range(supports)],
        "initial_state": {"grounded_end_effector": "ee_a", "base_support": "beam/b00",
                          "base_rotation_index": 1, "joint_positions": {}},
    }
    file = path / "beam.yaml"
    file.write_text(yaml.safe_dump(scene))
    return load_scene(file)


@pytest.fixture(scope="module")
def beam(tmp_path_factory):
    return beam_scene(tmp_path_factory.mktemp("beam"))


@pytest.mark.slow
def test_a_walk_of_more_than_20_steps_plans(beam):
    """24 steps of 1 m (the WM reaches 1.6 m, so it cannot skip a support): the old
    max_branch_cost of 20 pruned every branch before the end of the beam."""
    planner = TaskPlanner(beam, TaskOptions())
    goal = TaskGoal(1, ContactState.initial(beam), target_support=f"beam/b{SUPPORTS - 1:02d}",
                    seed=1)
    result = planner.plan(goal, Progress(1200))
    assert result.ok, result.message
    plan = result.value.plan
    assert plan.walking_steps() == SUPPORTS - 1 > 20
    assert plan.cost > 20.0  # what the old cap cut off
    assert plan.end.base_support == f"beam/b{SUPPORTS - 1:02d}"


@pytest.mark.parametrize("limit, named", [({"max_nodes": 3}, "max_nodes"),
                                          ({"max_branch_cost": 1.5}, "max_branch_cost")])
def test_a_search_stopped_on_a_limit_says_which(beam, limit, named):
    options = TaskOptions(locomotion=LocomotionOptions(**limit))
    planner = TaskPlanner(beam, options)
    goal = TaskGoal(1, ContactState.initial(beam), target_support="beam/b06", seed=1)
    result = planner.plan(goal, Progress(600))
    assert result.code == ErrorCode.TIMED_OUT
    assert named in result.message and "no plan was found" in result.message


@pytest.mark.parametrize("bad", [{"max_nodes": -1}, {"max_branch_cost": -1.0},
                                 {"step_planning_time": 0.0}])
def test_negative_limits_are_refused(bad):
    with pytest.raises(ValueError):
        LocomotionOptions(**bad)
