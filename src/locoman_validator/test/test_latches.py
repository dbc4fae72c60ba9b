"""The latch graph on its own: what is grounded, fixed, carried or unsupported after each
latch and unlatch, and the commands it refuses."""

import pytest

from locoman_validator.latches import LatchGraph


@pytest.fixture
def graph(scene):
    g = LatchGraph(scene)
    start = scene.initial
    assert g.latch(start.grounded_end_effector, start.base_support, start.base_rotation_index) is None
    for latch in scene.object_latches.values():
        assert g.latch(latch.interface, latch.support, latch.rotation_index) is None
    return g


def test_the_start_is_grounded_with_every_object_fixed(scene, graph):
    assert graph.grounded() and graph.unsupported() == [] and graph.carried() == set()
    assert graph.fixed_objects() == set(scene.objects)
    assert graph.anchored_end_effectors() == [scene.initial.grounded_end_effector]


def test_a_pick_and_a_place(scene, graph):
    module, latch = next(iter(scene.object_latches.items()))
    ee = next(e for e in scene.robot.end_effectors if e != scene.initial.grounded_end_effector)
    free = next(s for s in scene.supports if not scene.occupant(s))
    grasp = next(i for i in scene.objects[module].interfaces if i != latch.interface)
    assert graph.latch(ee, grasp, 2) is None
    # Grasped while still on its support: the end effector is tied to the structure too.
    assert graph.anchored_end_effectors() == [scene.initial.grounded_end_effector, ee]
    assert graph.unlatch(latch.interface, latch.support, latch.rotation_index) is None
    assert graph.carried() == {module} and graph.holder(module) == ee
    assert graph.anchored_end_effectors() == [scene.initial.grounded_end_effector]
    assert graph.latch(latch.interface, free, 3) is None
    assert graph.unlatch(ee, grasp, 2) is None
    assert graph.fixed_objects() == set(scene.objects) and graph.unsupported() == []


def test_what_it_refuses(scene, graph):
    start = scene.initial
    ee = next(e for e in scene.robot.end_effectors if e != start.grounded_end_effector)
    assert "already latched" in graph.latch(ee, start.base_support, 1)
    free = [s for s in scene.supports if not scene.occupant(s)]
    assert "both belong to the structure" in graph.latch(free[0], free[1], 1)
    assert "not latched" in graph.unlatch(ee, start.base_support, 1)
    assert "rotation index" in graph.unlatch(start.grounded_end_effector, start.base_support,
                                             start.base_rotation_index % 4 + 1)


def test_letting_go_of_everything(scene, graph):
    module, latch = next(iter(scene.object_latches.items()))
    graph.unlatch(latch.interface, latch.support, latch.rotation_index)
    assert graph.unsupported() == [module]
    start = scene.initial
    graph.unlatch(start.grounded_end_effector, start.base_support, start.base_rotation_index)
    assert not graph.grounded() and graph.anchored_end_effectors() == []
