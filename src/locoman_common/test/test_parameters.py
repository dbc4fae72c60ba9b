"""A parameter given with the wrong type or out of its range stops a node with a sentence."""

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from locoman_common.ros.parameters import ConfigurationError, declare_float, declare_int


@pytest.fixture
def context(monkeypatch):
    # An isolated domain on localhost: the node below talks to nobody.
    monkeypatch.setenv("ROS_DOMAIN_ID", "93")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.shutdown(context=context)


def node_with(context, **overrides) -> Node:
    return Node("parameters_test", context=context,
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_an_integer_for_a_float_is_refused_with_what_to_write(context):
    node = node_with(context, validation_timeout=600)
    try:
        with pytest.raises(ConfigurationError, match="validation_timeout must be a number with a "
                                                     r"decimal point \(e.g. 60.0\)"):
            declare_float(node, "validation_timeout", 60.0, "s")
    finally:
        node.destroy_node()


def test_a_value_out_of_range_is_refused(context):
    node = node_with(context, tries=-3)
    try:
        with pytest.raises(ConfigurationError, match=r"tries must be an integer in \[0, 10\]"):
            declare_int(node, "tries", 1, "count", high=10)
    finally:
        node.destroy_node()


def test_a_good_value_is_taken(context):
    node = node_with(context, validation_timeout=600.0)
    try:
        assert declare_float(node, "validation_timeout", 60.0, "s") == 600.0
    finally:
        node.destroy_node()
