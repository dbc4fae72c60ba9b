"""Poses and the HOTDOCK mating geometry. Lengths in m, angles in rad, frames as named."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from locoman_common.config import Section

ROTATION_INDICES = (1, 2, 3, 4)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention."""
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)


def pose(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> pin.SE3:
    return pin.SE3(rpy_matrix(*rpy), np.asarray(xyz, dtype=float))


def section_pose(section: Section | None) -> pin.SE3:
    """The pose a file gives as {xyz, rpy} (either key may be left out; no section: the
    identity)."""
    if section is None:
        return pin.SE3.Identity()
    result = pose(section.vector("xyz", 3, (0.0, 0.0, 0.0)),
                  section.vector("rpy", 3, (0.0, 0.0, 0.0)))
    section.done()
    return result


def rot_z(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", angle), np.zeros(3))


_FLIP = pin.SE3(pin.utils.rotate("x", math.pi), np.zeros(3))


def mating_frame(support: pin.SE3, rotation_index: int) -> pin.SE3:
    """Pose of an SI latched on ``support`` with ``rotation_index`` (1..4).

    Both SI frames have z out of their mating face, so the mating SI faces the support:
    its frame is the support's turned by (r - 1) * 90 deg about the support's z, then
    half a turn about x (z opposed, faces touching).
    """
    if rotation_index not in ROTATION_INDICES:
        raise ValueError(f"rotation index must be one of 1..4, not {rotation_index}")
    return support * rot_z((rotation_index - 1) * math.pi / 2) * _FLIP


def rotation_index_of(support: pin.SE3, mated: pin.SE3) -> tuple[int, float, float]:
    """The rotation index that best explains ``mated`` on ``support``.

    Returns (index, position error in m, angle error in rad) of the best of the four.
    """
    best = None
    for r in ROTATION_INDICES:
        error = mating_frame(support, r).actInv(mated)
        angle = float(np.linalg.norm(pin.log3(error.rotation)))
        distance = float(np.linalg.norm(error.translation))
        if best is None or angle < best[2]:
            best = (r, distance, angle)
    return best


def se3_distance(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    """Translation (m) and rotation (rad) between two poses."""
    error = a.actInv(b)
    return float(np.linalg.norm(error.translation)), float(np.linalg.norm(pin.log3(error.rotation)))
