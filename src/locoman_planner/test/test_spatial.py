"""The HOTDOCK mating geometry."""

import math

import numpy as np
import pytest

from locoman_common.spatial import mating_frame, pose, rotation_index_of


def test_the_four_rotation_indices_are_90_degrees_apart_about_the_support_axis():
    support = pose((0.3, -0.2, 0.5), (0.1, -0.4, 0.7))
    frames = [mating_frame(support, r) for r in (1, 2, 3, 4)]
    z_support = support.rotation[:, 2]
    for r, frame in enumerate(frames, start=1):
        # Faces touch: same origin, z axes opposed.
        assert np.allclose(frame.translation, support.translation)
        assert np.allclose(frame.rotation[:, 2], -z_support)
        following = frames[r % 4]
        cos = frame.rotation[:, 0] @ following.rotation[:, 0]
        assert math.degrees(math.acos(np.clip(cos, -1, 1))) == pytest.approx(90.0)
        # ... turned the positive way about the support's z.
        turn = np.cross(frame.rotation[:, 0], following.rotation[:, 0])
        assert turn @ z_support == pytest.approx(1.0)


def test_rotation_index_one_on_a_floor_support_faces_down_with_the_same_x():
    frame = mating_frame(pose(), 1)
    assert np.allclose(frame.rotation, np.diag([1.0, -1.0, -1.0]))


@pytest.mark.parametrize("r", [1, 2, 3, 4])
def test_rotation_index_is_recovered_from_a_mated_pose(r):
    support = pose((1.0, 2.0, 3.0), (0.0, -math.pi / 2, 0.0))
    found, distance, angle = rotation_index_of(support, mating_frame(support, r))
    assert (found, distance, angle) == (r, pytest.approx(0.0, abs=1e-12), pytest.approx(0.0, abs=1e-7))


@pytest.mark.parametrize("bad", [0, 5, -1])
def test_rotation_index_outside_1_to_4_is_refused(bad):
    with pytest.raises(ValueError, match="1..4"):
        mating_frame(pose(), bad)
