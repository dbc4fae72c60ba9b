"""Plans to validate: made by the planner (the tests may use it; the validator may not)."""

from pathlib import Path

import pytest

from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene
from locoman_planner.model.state import ContactState

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def scene():
    return load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")


@pytest.fixture(scope="session")
def d1(scene):
    start = ContactState.initial(scene)
    start.base_support = "servicer/s3"
    goal = TaskGoal(2, start, object_id="module_2", place_support="client/c2",
                    place_rotation_index=1, seed=1)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    assert outcome.ok, outcome.message
    return outcome.value.plan


@pytest.fixture(scope="session")
def d4(scene):
    goal = TaskGoal(1, ContactState.initial(scene), target_support="client/c5", seed=1)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    assert outcome.ok, outcome.message
    return outcome.value.plan
