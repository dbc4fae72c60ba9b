"""Fixtures for cross-package tests: the nodes started by scripts/launch.sh, and a client."""

from __future__ import annotations

import os

import pytest
from ros_harness import Launched


@pytest.fixture(scope="module")
def launched(tmp_path_factory):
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
