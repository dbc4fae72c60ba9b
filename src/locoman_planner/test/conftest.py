"""Fixtures of the core's tests: the project's two scenes, loaded once."""

import pytest
from project_paths import MAR_SCENE, WM_SCENE

from locoman_planner.model.scene import load_scene


@pytest.fixture(scope="session")
def wm_scene():
    return load_scene(WM_SCENE)


@pytest.fixture(scope="session")
def mar_scene():
    return load_scene(MAR_SCENE)


@pytest.fixture(params=["wm", "mar"])
def any_scene(request, wm_scene, mar_scene):
    return wm_scene if request.param == "wm" else mar_scene


@pytest.fixture(scope="session")
def walk(wm_scene):
    """One walking step of the WM: ee_b from its start onto servicer/s3 (ee_a stays on s1)."""
    from locoman_common.state import ContactState
    from locoman_planner.contact.progress import Progress
    from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner

    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    result = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    return result.value.plan
