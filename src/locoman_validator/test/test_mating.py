"""The validator's own SI mating geometry, by hand."""

import math

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.spatial import mating_frame
from locoman_validator.mating import mated_pose, nearest_rotation_index


def test_a_mated_si_faces_its_support_turned_a_quarter_per_index():
    """A support at (1, 2, 3) facing world +z. Index 1: the mated SI's x is the support's
    x (world +x), its z opposes the support's (world -z), so y = z cross x = -y. Index 2: x
    turned a quarter about z, world +y; y = (-z) cross (+y) = +x."""
    support = pin.SE3(np.eye(3), np.array([1.0, 2.0, 3.0]))
    first = mated_pose(support, 1)
    assert np.allclose(first.rotation, np.diag([1.0, -1.0, -1.0]))
    assert np.allclose(first.translation, [1.0, 2.0, 3.0])
    second = mated_pose(support, 2)
    assert np.allclose(second.rotation[:, 0], [0.0, 1.0, 0.0])
    assert np.allclose(second.rotation[:, 1], [1.0, 0.0, 0.0])
    assert np.allclose(second.rotation[:, 2], [0.0, 0.0, -1.0])
    assert np.isclose(np.linalg.det(second.rotation), 1.0)


def test_a_turned_support_turns_the_mated_si_with_it():
    """A support facing world +x (turned 90 deg about y: its z is world +x, its x world
    -z). Index 3 turns the mated x half a turn from the support's: world +z; its z is
    world -x."""
    turned = pin.SE3(pin.utils.rotate("y", math.pi / 2), np.zeros(3))
    assert np.allclose(turned.rotation[:, 2], [1.0, 0.0, 0.0])
    mated = mated_pose(turned, 3)
    assert np.allclose(turned.rotation[:, 0], [0.0, 0.0, -1.0])
    assert np.allclose(mated.rotation[:, 0], [0.0, 0.0, 1.0])
    assert np.allclose(mated.rotation[:, 2], [-1.0, 0.0, 0.0])


@pytest.mark.parametrize("r", [1, 2, 3, 4])
def test_the_nearest_index_reads_back_the_index_even_a_little_off(r):
    support = pin.SE3(pin.utils.rotate("x", 0.3), np.array([0.5, 0.0, 1.0]))
    nudged = mated_pose(support, r) * pin.SE3(pin.utils.rotate("z", 0.2), np.zeros(3))
    assert nearest_rotation_index(support, nudged) == r


def test_a_rotation_index_outside_1_to_4_is_refused():
    with pytest.raises(ValueError):
        mated_pose(pin.SE3.Identity(), 5)


@pytest.mark.parametrize("r", [1, 2, 3, 4])
def test_the_planner_and_the_validator_read_a_latch_alike(r):
    """Two independent readings of the same SI definition agree (the planner's is
    model/spatial.py's mating_frame)."""
    support = pin.SE3(pin.rpy.rpyToMatrix(0.4, -1.1, 2.0), np.array([0.3, -0.7, 1.9]))
    assert np.allclose(mated_pose(support, r).homogeneous, mating_frame(support, r).homogeneous)
