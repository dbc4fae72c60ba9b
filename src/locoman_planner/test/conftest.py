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
