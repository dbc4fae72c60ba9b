"""The validator's own reading of how two SIs mate, written from the SI's definition, not
taken from the planner, so that a mistake in the planner's geometry shows up as a
violation instead of being repeated here.

Every SI frame has z out of its mating face. Two latched SIs face each other: the mated
SI's z axis is opposite the support's, and its x axis is the support's x axis turned by
(r - 1) quarter turns about the support's z, for rotation index r in 1..4. Poses in m.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

ROTATION_INDICES = (1, 2, 3, 4)


def mated_pose(support: pin.SE3, rotation_index: int) -> pin.SE3:
    """The world pose of an SI latched on ``support`` (world pose) with ``rotation_index``."""
    if rotation_index not in ROTATION_INDICES:
        raise ValueError(f"rotation index must be one of 1..4, not {rotation_index}")
    turn = (rotation_index - 1) * math.pi / 2
    x = np.array([math.cos(turn), math.sin(turn), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    in_support = np.column_stack([x, np.cross(z, x), z])  # the axes in the support's frame
    return pin.SE3(support.rotation @ in_support, support.translation.copy())


def nearest_rotation_index(support: pin.SE3, mated: pin.SE3) -> int:
    """The rotation index whose quarter turn is nearest the mated SI's x axis about the
    support's z (its x axis projected on the support's face)."""
    x = support.rotation.T @ mated.rotation[:, 0]
    quarter_turns = round(math.atan2(x[1], x[0]) / (math.pi / 2)) % 4
    return quarter_turns + 1
