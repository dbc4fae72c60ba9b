"""Fixtures for cross-package tests: the nodes started by scripts/launch.sh, a client, and
plans for the validation tests."""

from __future__ import annotations

import os

import pytest
from ros_harness import Launched

from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner


@pytest.fixture(scope="session")
def launched(tmp_path_factory):
    """scripts/launch.sh as it starts (namespace /locoman), once per run: the tests that use
    it only send requests and goals, and leave the nodes as they found them. Its executor
    publishes /robot_description and /tf_static on the session's domain until the end."""
    nodes = Launched(tmp_path_factory.mktemp("launch") / "nodes.log")
    yield nodes
    nodes.stop()


@pytest.fixture(scope="session")
def ros_node():
    """A client node in this test process, on the session's isolated domain."""
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    node = Node(f"locoman_test_client_{os.getpid()}")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture(scope="session")
def scene(demonstrator):
    """The MOSAR demonstrator, for the validation tests."""
    return demonstrator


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
