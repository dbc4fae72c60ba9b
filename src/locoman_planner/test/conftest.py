"""Fixtures of the core's tests: the project's two scenes, loaded once."""

from pathlib import Path

import pytest

from locoman_planner.model.scene import load_scene

ROOT = Path(__file__).resolve().parents[3]
WM_SCENE = ROOT / "config" / "scenes" / "mosar_demonstrator.yaml"
MAR_SCENE = ROOT / "config" / "scenes" / "mirror_telescope.yaml"


@pytest.fixture(scope="session")
def wm_scene():
    return load_scene(WM_SCENE)


@pytest.fixture(scope="session")
def mar_scene():
    return load_scene(MAR_SCENE)


@pytest.fixture(params=["wm", "mar"])
def any_scene(request, wm_scene, mar_scene):
    return wm_scene if request.param == "wm" else mar_scene
