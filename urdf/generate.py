#!/usr/bin/env python3
"""Writes mosar_wm.urdf and mirror_mar.urdf from the numbers below.

The numbers are those of ../shared/design/robots-and-scenes.md; where nothing is published
they are this project's assumptions, each marked ASSUMPTION. Edit them here and re-run
(`python urdf/generate.py`); a test checks that the committed URDFs match this script.

Conventions: every link frame sits on its parent joint's axis; in the zero configuration
each arm is straight along its own z axis, except that the WM's elbow shifts the B half of
the arm sideways along the elbow axis (``WM_ELBOW_OFFSET``): the two halves are parallel.
An SI frame has z out of the mating face.
Inertias are computed from solid primitives (cylinders, spheres, boxes) with the parallel
axis theorem, so each link's mass, centre of mass and inertia are consistent.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# --- published and assumed numbers -----------------------------------------------------------

HOTDOCK_RADIUS = 0.06  # Ø 0.12 m (ASSUMPTION, not published)
HOTDOCK_HEIGHT = 0.06
HOTDOCK_MASS = 1.3  # active HOTDOCK (ASSUMPTION)

# Joint torque limits (N m), ASSUMPTION: roll 60, yaw 150, pitch and elbow 200.
EFFORT = {"roll": 60.0, "yaw": 150.0, "pitch": 200.0}
VELOCITY = 0.35  # rad/s (20 deg/s), ASSUMPTION
# Joint position limits (rad), ASSUMPTION: rolls +-270 deg, yaw and pitch +-150 deg,
# elbow +-165 deg (without an elbow offset, as on the MAR, the booms collide before that).
POSITION = {"roll": math.radians(270), "yaw": math.radians(150), "pitch": math.radians(150),
            "elbow": math.radians(165)}
AXIS = {"roll": (0, 0, 1), "yaw": (1, 0, 0), "pitch": (0, 1, 0), "elbow": (0, 1, 0)}
# Lateral offset (m) of the WM's elbow along the elbow axis (+y of wm_l3), ASSUMPTION (not
# published): in the SSRMS/ERA pattern the two booms sit side by side at the elbow so that
# they fold past each other. Without it the in-line booms (radius 0.04 m) meet at an elbow of
# about 131 deg, short of the ~137 deg a 0.4 m step on one plane needs. At 0.10 m the booms'
# axes lie in parallel planes 0.10 m apart, so they clear by 0.02 m at every elbow angle up
# to the 165 deg limit. The elbow housing's halves: wm_l4's sphere (radius 0.055 m, on the
# elbow axis) clears the end of wm_l3's boom by 0.037 m, wm_l3's (radius 0.05 m, 0.10 m
# beside it) clears wm_l4's boom by 0.01 m at every elbow angle (the two spheres always
# overlap, so that pair is not checked); the B wrist housing (radius 0.05 m) clears the A
# boom by 0.01 m.
WM_ELBOW_OFFSET = 0.10


@dataclass
class Mass:
    """A solid primitive's mass at a point of the link frame (z along the arm)."""
    kg: float
    z: float
    shape: tuple  # ("cylinder", r, length) along z, ("sphere", r), or ("box", lx, ly, lz)
    xy: tuple = (0.0, 0.0)


@dataclass
class Link:
    name: str
    masses: list[Mass] = field(default_factory=list)
    collisions: list[tuple] = field(default_factory=list)  # (shape, xyz, rpy)
    visual_color: str = "grey"


@dataclass
class Joint:
    name: str
    kind: str  # roll, yaw, pitch, elbow, fixed
    parent: str
    child: str
    xyz: tuple
    rpy: tuple = (0.0, 0.0, 0.0)


def primitive_inertia(mass: Mass) -> np.ndarray:
    kind, *dims = mass.shape
    if kind == "cylinder":
        r, h = dims
        ixx = mass.kg * (3 * r * r + h * h) / 12
        return np.diag([ixx, ixx, mass.kg * r * r / 2])
    if kind == "sphere":
        (r,) = dims
        return np.eye(3) * 2 * mass.kg * r * r / 5
    lx, ly, lz = dims
    return np.diag([ly * ly + lz * lz, lx * lx + lz * lz, lx * lx + ly * ly]) * mass.kg / 12


def combined_inertia(masses: list[Mass]) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, centre of mass and inertia about the centre of mass (link frame)."""
    total = sum(m.kg for m in masses)
    points = [np.array([m.xy[0], m.xy[1], m.z]) for m in masses]
    com = sum(m.kg * p for m, p in zip(masses, points)) / total
    inertia = np.zeros((3, 3))
    for m, p in zip(masses, points):
        d = p - com
        inertia += primitive_inertia(m) + m.kg * (d @ d * np.eye(3) - np.outer(d, d))
    return total, com, inertia


# --- the arm pattern shared by both robots ----------------------------------------------------

def arm(prefix: str, base: str, scale: float, joint_kg: float, boom_kg: float, tip: str,
        base_offset: float, base_xyz=(0.0, 0.0, 0.0),
        base_rpy=(0.0, 0.0, 0.0), elbow_offset: float = 0.0) -> tuple[list[Link], list[Joint]]:
    """A 7-DoF roll-yaw-pitch, elbow pitch, pitch-yaw-roll arm (the SSRMS/ERA pattern).

    Lengths are the WM's times ``scale``: wrist joints 0.05 m apart, booms of 0.55 m, and
    0.15 m (HOTDOCK + wrist offset) from the last roll joint to the tip SI face. The first
    joint sits ``base_offset`` along z from the base link's mounting frame. The elbow joint
    sits ``elbow_offset`` (m, not scaled) along its own axis (+y) from the end of the first
    boom, so the second half of the arm runs beside the first; 0 keeps the arm in line.
    """
    s = scale
    wrist, boom, tip_offset = 0.05 * s, 0.55 * s, 0.15 * s
    boom_r, ball_r = 0.04 * s, 0.05 * s
    kinds = ["roll", "yaw", "pitch", "elbow", "pitch", "yaw", "roll"]
    # Distance from each joint to the next one, along z of the joint's child link.
    gaps = [wrist, wrist, boom, boom, wrist, wrist]
    names = [f"{prefix}_l{i}" for i in range(1, 7)] + [tip]
    links = [Link(n) for n in names]
    # A side of the wrist: J2 and J3 housings on l1, l2; booms on l3, l4 with half the elbow
    # housing each; B side: J5, J6 housings on l5, l6; the tip link carries J7's housing and
    # the HOTDOCK. Masses are symmetric about the elbow in the zero configuration.
    links[0].masses = [Mass(joint_kg, wrist, ("sphere", ball_r))]
    links[1].masses = [Mass(joint_kg, wrist, ("sphere", ball_r))]
    links[2].masses = [Mass(boom_kg, boom / 2, ("cylinder", boom_r, boom)),
                       Mass(joint_kg / 2, boom, ("sphere", ball_r))]
    links[3].masses = [Mass(boom_kg, boom / 2, ("cylinder", boom_r, boom)),
                       Mass(joint_kg / 2, 0.0, ("sphere", ball_r))]
    links[4].masses = [Mass(joint_kg, 0.0, ("sphere", ball_r))]
    links[5].masses = [Mass(joint_kg, 0.0, ("sphere", ball_r))]
    links[6].masses = [Mass(joint_kg, 0.03 * s, ("cylinder", ball_r, 0.06 * s)),
                       Mass(HOTDOCK_MASS, tip_offset - HOTDOCK_HEIGHT / 2,
                            ("cylinder", HOTDOCK_RADIUS, HOTDOCK_HEIGHT))]
    # Collision geometry: spheres for wrist housings, cylinders for booms kept short of the
    # joints (bodies two joints apart are kept apart by the joint limits), cylinders for the
    # wrist offset and the HOTDOCK.
    links[0].collisions = [(("sphere", ball_r), (0, 0, wrist), (0, 0, 0))]
    links[1].collisions = [(("sphere", ball_r), (0, 0, wrist), (0, 0, 0))]
    links[2].collisions = [(("cylinder", boom_r, boom - 0.14 * s), (0, 0, boom / 2), (0, 0, 0))]
    links[3].collisions = [(("sphere", 1.1 * ball_r), (0, 0, 0), (0, 0, 0)),
                           (("cylinder", boom_r, boom - 0.14 * s), (0, 0, boom / 2), (0, 0, 0))]
    if elbow_offset:
        # Side by side, the first boom's half of the elbow housing no longer lies inside
        # the sphere on the elbow axis (wm_l4's), so it gets its own sphere.
        links[2].collisions.append((("sphere", ball_r), (0, 0, boom), (0, 0, 0)))
    links[4].collisions = [(("sphere", ball_r), (0, 0, 0), (0, 0, 0))]
    links[5].collisions = [(("sphere", ball_r), (0, 0, 0), (0, 0, 0))]
    offset = tip_offset - HOTDOCK_HEIGHT
    links[6].collisions = [
        (("cylinder", ball_r, offset), (0, 0, offset / 2), (0, 0, 0)),
        (("cylinder", HOTDOCK_RADIUS, HOTDOCK_HEIGHT), (0, 0, tip_offset - HOTDOCK_HEIGHT / 2),
         (0, 0, 0)),
    ]
    links[6].visual_color = "orange"
    joints = []
    parent = base
    for i, kind in enumerate(kinds):
        if i == 0:
            origin = tuple(np.add(base_xyz, _rotate(base_rpy, (0, 0, base_offset))))
            rpy = base_rpy
        else:
            # Only the elbow (i == 3) is shifted sideways; its axis is y.
            side = elbow_offset if kinds[i] == "elbow" else 0.0
            origin, rpy = (0.0, side, gaps[i - 1]), (0.0, 0.0, 0.0)
        joints.append(Joint(f"{prefix}_j{i + 1}", kind, parent, names[i], origin, rpy))
        parent = names[i]
    joints.append(Joint(f"{tip}_si_joint", "fixed", tip, f"{tip}_si", (0, 0, tip_offset)))
    return links, joints


def _rotate(rpy, v):
    return _rpy_matrix(rpy) @ np.asarray(v, dtype=float)


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _rpy_from_z(normal) -> tuple:
    """rpy of a frame whose z axis is ``normal``, turned from the parent's by the least angle."""
    z = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    axis = np.cross([0, 0, 1], z)
    s, c = np.linalg.norm(axis), z[2]
    if s < 1e-12:
        return (0.0, 0.0, 0.0) if c > 0 else (math.pi, 0.0, 0.0)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + s * kx + (1 - c) * kx @ kx
    pitch = math.asin(-rot[2, 0])
    roll = math.atan2(rot[2, 1], rot[2, 2])
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    return (roll, pitch, yaw)


# --- the robots -------------------------------------------------------------------------------

def mosar_wm() -> tuple[str, list[Link], list[Joint]]:
    """MOSAR walking manipulator: 7 DoF, 1.6 m SI face to SI face, 14 kg, HOTDOCK at each end.

    Masses (ASSUMPTION, published total 14 kg): HOTDOCKs 1.3 kg each, joint housings
    0.85 kg each, booms 2.725 kg each. The elbow is offset 0.10 m along its axis
    (``WM_ELBOW_OFFSET``): in the zero configuration ee_b's SI is at (0, 0.10, 1.6) m from
    ee_a's. The URDF root is ee_a; the planner re-roots it.
    """
    joint_kg, boom_kg = 0.85, 2.725
    base = Link("ee_a", visual_color="orange")
    base.masses = [Mass(HOTDOCK_MASS, HOTDOCK_HEIGHT / 2,
                        ("cylinder", HOTDOCK_RADIUS, HOTDOCK_HEIGHT)),
                   Mass(joint_kg, 0.12, ("cylinder", 0.05, 0.06))]
    offset = 0.15 - HOTDOCK_HEIGHT
    base.collisions = [
        (("cylinder", HOTDOCK_RADIUS, HOTDOCK_HEIGHT), (0, 0, HOTDOCK_HEIGHT / 2), (0, 0, 0)),
        (("cylinder", 0.05, offset), (0, 0, HOTDOCK_HEIGHT + offset / 2), (0, 0, 0)),
    ]
    links, joints = arm("wm", "ee_a", 1.0, joint_kg, boom_kg, "ee_b", base_offset=0.15,
                        elbow_offset=WM_ELBOW_OFFSET)
    # ee_a's SI: at the base face, z out of the face, i.e. opposite to the arm.
    joints.append(Joint("ee_a_si_joint", "fixed", "ee_a", "ee_a_si", (0, 0, 0), (math.pi, 0, 0)))
    return "mosar_wm", [base, *links, Link("ee_a_si"), Link("ee_b_si")], joints


# Truncated tetrahedron: the 12 vertices are the even-sign permutations of (3, 1, 1), whose
# edge is 2*sqrt(2); the four hexagonal faces have outward normals along the even-sign
# (1, 1, 1) directions.
TORSO_EDGE = 0.45  # ASSUMPTION
TORSO_UNIT = TORSO_EDGE / (2 * math.sqrt(2))
TORSO_HEX_FACE = 5 / math.sqrt(3) * TORSO_UNIT  # centre to hexagonal face, 0.459 m


def torso_rotation() -> np.ndarray:
    """Turns the solid so that one hexagonal face looks down (-z), for the torso EE, and a
    second looks back (towards -x, upwards): the two left carry the arms, at +-60 deg of
    azimuth from +x, mirror images of each other about the x-z plane."""
    hexn = np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
    axis = np.cross(hexn, [0, 0, -1])
    s, c = np.linalg.norm(axis), hexn @ np.array([0, 0, -1])
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    down = np.eye(3) + s * kx + (1 - c) * kx @ kx
    back = down @ (np.array([1.0, -1.0, -1.0]) / math.sqrt(3))
    turn = math.pi - math.atan2(back[1], back[0])
    rz = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0],
                   [0, 0, 1]])
    return rz @ down


def mirror_mar() -> tuple[str, list[Link], list[Joint]]:
    """MIRROR multi-arm robot: a truncated-tetrahedron torso (0.45 m edge) with a roll joint
    and HOTDOCK on one hexagonal face, and two 7-DoF 1.8 m arms on two others.

    Masses (ASSUMPTION): torso 18 kg including its EE (1.3 kg HOTDOCK), arms 16 kg each
    including their HOTDOCK (joint housings 1.0 kg, booms 3.85 kg). The URDF root is the torso.
    """
    rot = torso_rotation()
    hex_normals = [rot @ (np.array(v) / math.sqrt(3))
                   for v in [(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)]]
    down = [n for n in hex_normals if n[2] < -0.99][0]
    left = max(hex_normals, key=lambda n: n[1])
    right = min(hex_normals, key=lambda n: n[1])
    scale = 1.8 / 1.6
    joint_kg, boom_kg = 1.0, 3.85
    torso = Link("torso", visual_color="steelblue")
    # The two shoulder blocks (J1 housings) ride on the torso, which weighs 18 - 1.3 kg.
    torso.masses = [Mass(18.0 - HOTDOCK_MASS, 0.0, ("sphere", TORSO_HEX_FACE))]
    for n in (left, right):
        p = n * (TORSO_HEX_FACE + 0.08 * scale)
        torso.masses.append(Mass(joint_kg, p[2], ("sphere", 0.05 * scale), (p[0], p[1])))
    # Collision: the sphere tangent to the hexagonal faces (URDF has no convex solids; the
    # corners stick out 0.07 m beyond it, the triangular faces lie within it).
    torso.collisions = [(("sphere", TORSO_HEX_FACE), (0, 0, 0), (0, 0, 0))]
    links, joints = [torso], []
    for side, n in (("l", left), ("r", right)):
        rpy = _rpy_from_z(n)
        arm_links, arm_joints = arm(
            f"arm_{side}", "torso", scale, joint_kg, boom_kg, f"ee_{side}",
            base_offset=0.15 * scale, base_xyz=tuple(n * TORSO_HEX_FACE), base_rpy=rpy)
        arm_links[0].collisions.insert(
            0, (("cylinder", 0.05 * scale, 0.15 * scale), (0, 0, -0.075 * scale), (0, 0, 0)))
        links += arm_links + [Link(f"ee_{side}_si")]
        joints += arm_joints
    # Torso EE: a roll joint on the downward face, then wrist offset and HOTDOCK (0.15 m).
    ee = Link("torso_ee", visual_color="orange")
    ee.masses = [Mass(HOTDOCK_MASS, 0.15 - HOTDOCK_HEIGHT / 2,
                      ("cylinder", HOTDOCK_RADIUS, HOTDOCK_HEIGHT))]
    ee.collisions = [
        (("cylinder", 0.05, 0.09), (0, 0, 0.045), (0, 0, 0)),
        (("cylinder", HOTDOCK_RADIUS, HOTDOCK_HEIGHT), (0, 0, 0.15 - HOTDOCK_HEIGHT / 2),
         (0, 0, 0)),
    ]
    joints.append(Joint("torso_j1", "roll", "torso", "torso_ee", tuple(down * TORSO_HEX_FACE),
                        _rpy_from_z(down)))
    joints.append(Joint("torso_ee_si_joint", "fixed", "torso_ee", "torso_ee_si", (0, 0, 0.15)))
    links += [ee, Link("torso_ee_si")]
    return "mirror_mar", links, joints


# --- URDF text --------------------------------------------------------------------------------

def _n(value: float) -> str:
    """The shortest text that reads back as the same double (rounding noise to 0)."""
    return repr(0.0 if abs(value) < 5e-13 else float(value))


def _f(values) -> str:
    return " ".join(_n(v) for v in values)


def _geometry(shape) -> str:
    kind, *dims = shape
    if kind == "cylinder":
        return f'<cylinder radius="{_n(dims[0])}" length="{_n(dims[1])}"/>'
    if kind == "sphere":
        return f'<sphere radius="{_n(dims[0])}"/>'
    if kind == "box":
        return f'<box size="{_f(dims)}"/>'
    raise ValueError(kind)


def urdf_text(name: str, links: list[Link], joints: list[Joint]) -> str:
    out = ['<?xml version="1.0"?>',
           "<!-- Generated by urdf/generate.py; edit that script, not this file. -->",
           f'<robot name="{name}">']
    for link in links:
        out.append(f'  <link name="{link.name}">')
        if link.masses:
            mass, com, inertia = combined_inertia(link.masses)
            out.append("    <inertial>")
            out.append(f'      <origin xyz="{_f(com)}" rpy="0 0 0"/>')
            out.append(f'      <mass value="{_n(mass)}"/>')
            i = inertia
            out.append(f'      <inertia ixx="{_n(i[0, 0])}" ixy="{_n(i[0, 1])}" '
                       f'ixz="{_n(i[0, 2])}" iyy="{_n(i[1, 1])}" iyz="{_n(i[1, 2])}" '
                       f'izz="{_n(i[2, 2])}"/>')
            out.append("    </inertial>")
        for shape, xyz, rpy in link.collisions:
            for tag in ("visual", "collision"):
                out.append(f"    <{tag}>")
                out.append(f'      <origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>')
                out.append(f"      <geometry>{_geometry(shape)}</geometry>")
                if tag == "visual":
                    out.append(f'      <material name="{link.visual_color}"/>')
                out.append(f"    </{tag}>")
        out.append("  </link>")
    for joint in joints:
        kind = "fixed" if joint.kind == "fixed" else "revolute"
        out.append(f'  <joint name="{joint.name}" type="{kind}">')
        out.append(f'    <parent link="{joint.parent}"/>')
        out.append(f'    <child link="{joint.child}"/>')
        out.append(f'    <origin xyz="{_f(joint.xyz)}" rpy="{_f(joint.rpy)}"/>')
        if kind == "revolute":
            limit = POSITION[joint.kind]
            effort = EFFORT["pitch" if joint.kind == "elbow" else joint.kind]
            out.append(f'    <axis xyz="{_f(AXIS[joint.kind])}"/>')
            out.append(f'    <limit lower="{_n(-limit)}" upper="{_n(limit)}" '
                       f'effort="{_n(effort)}" velocity="{_n(VELOCITY)}"/>')
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def generated() -> dict[str, str]:
    return {f"{name}.urdf": urdf_text(name, links, joints)
            for name, links, joints in (mosar_wm(), mirror_mar())}


def main() -> int:
    for filename, text in generated().items():
        (HERE / filename).write_text(text)
        print(f"wrote {HERE / filename}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
