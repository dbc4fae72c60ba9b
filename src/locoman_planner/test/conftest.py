"""Fixtures of the core's tests: the project's two scenes, loaded once (the demonstrator and
the plans on it come from the repository's conftest.py, shared with the other directories)."""

import pytest
from project_paths import MAR_SCENE

from locoman_planner.model.scene import load_scene


@pytest.fixture(scope="session")
def wm_scene(demonstrator):
    return demonstrator


@pytest.fixture(scope="session")
def mar_scene():
    return load_scene(MAR_SCENE)


@pytest.fixture(scope="session")
def d3(wm_scene, d3_result):
    """The paper's D3 (one walking step, then module_4 carried to client/c1) as plan data,
    as `locoman plan --output` writes it, and its Timeline."""
    from locoman_planner.report.timeline import Timeline
    from locoman_planner.ros.conversions import plan_msg
    from locoman_planner.ros.fields import to_data

    data = to_data(plan_msg(wm_scene, d3_result.plan))
    timeline = Timeline.build(wm_scene, data)
    assert timeline.ok, timeline.message
    return data, timeline.value


@pytest.fixture(params=["wm", "mar"])
def any_scene(request, wm_scene, mar_scene):
    return wm_scene if request.param == "wm" else mar_scene
