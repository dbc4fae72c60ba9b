"""The latch state with two held objects (the dual-arm mode, issue 14): each carried object
hangs on its own hand, and an object held by two hands at once is found."""

from pathlib import Path

import pytest

from locoman_planner.model.scene import load_scene
from locoman_validator.latches import LatchGraph

SCENE = Path(__file__).resolve().parents[3] / "config" / "scenes" / "mirror_telescope_assembly.yaml"


@pytest.fixture(scope="module")
def mar():
    return load_scene(SCENE)


@pytest.fixture
def graph(mar):
    g = LatchGraph(mar)
    assert g.latch("torso_ee", "backplane/pp3p0", 1) is None
    for latch in mar.object_latches.values():
        assert g.latch(latch.interface, latch.support, latch.rotation_index) is None
    return g


def test_two_objects_carried_each_by_its_hand(mar, graph):
    assert graph.latch("ee_r", "tile_17/grasp", 3) is None
    assert graph.latch("ee_l", "tile_19/grasp", 2) is None
    assert graph.unlatch("tile_17/mount", "backplane/pp5m3", 1) is None
    assert graph.carried() == {"tile_17"}  # tile_19 is still on its support
    assert graph.unlatch("tile_19/mount", "backplane/pp3p2", 1) is None
    assert graph.carried() == {"tile_17", "tile_19"} and graph.unsupported() == []
    assert graph.holder("tile_17") == "ee_r" and graph.holder("tile_19") == "ee_l"
    assert graph.robot_latches("tile_17") == ["ee_r"] and graph.grounded()
    # One hand lets go of its tile in the air: that tile, only, is unsupported.
    assert graph.unlatch("ee_l", "tile_19/grasp", 2) is None
    assert graph.unsupported() == ["tile_19"] and graph.carried() == {"tile_17"}


def test_two_hands_on_one_object(mar, graph):
    assert graph.latch("ee_r", "tile_17/grasp", 3) is None
    assert graph.latch("ee_l", "tile_17/mount", 1) is not None  # the mount is on its support
    assert graph.unlatch("tile_17/mount", "backplane/pp5m3", 1) is None
    assert graph.latch("ee_l", "tile_17/mount", 1) is None
    assert graph.robot_latches("tile_17") == ["ee_r", "ee_l"]
    assert graph.carried() == {"tile_17"}
