"""The /tf tree of a plan: world -> grounded SI -> the URDF's root link -> every link by its
URDF joint, and world -> each object's frame.

The robot's part is computed from the URDF's joints as robot_state_publisher would (a
child's frame in its parent's = the joint's origin, turned by q about the joint's axis), not
from the Timeline's link poses, so chaining the tree back to a link is a check of both. The
grounded SI's frame ("grounded_si") hangs from world; the root link hangs from it by the
inverse of the root-to-SI-link chain at q, so the tree stays one tree when the grounding
switches. Poses are (x, y, z, qx, qy, qz, qw), m; rotations as unit quaternions with qw >= 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from locoman_planner.report.timeline import pose7

if TYPE_CHECKING:
    from locoman_common.urdf import RobotTree
    from locoman_planner.report.timeline import Timeline

GROUNDED_SI = "grounded_si"


def object_frame(object_id: str) -> str:
    return f"object/{object_id}"


def support_frame(support_id: str) -> str:
    return f"support/{support_id}"


@dataclass(frozen=True)
class Edge:
    """One transform of the tree: ``child`` in ``parent``; poses (N, 7), or (7,) if fixed."""
    parent: str
    child: str
    poses: np.ndarray


@dataclass(frozen=True)
class TfTree:
    dynamic: list[Edge]  # on /tf, a pose per trajectory point
    static: list[Edge]  # on /tf_static, once


class TreeError(ValueError):
    """The transforms do not form one tree."""


def _axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(N, 4, 4) rotations by ``angles`` (rad) about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    h = np.tile(np.eye(4), (len(angles), 1, 1))
    h[:, :3, :3] = np.eye(3) + s * k + (1 - c) * (k @ k)
    return h


def joint_transforms(tree: RobotTree, joint_names: list[str], q: np.ndarray
                     ) -> dict[str, np.ndarray]:
    """Each URDF joint's child frame in its parent's at every point of ``q`` (N, nq, physical
    order of ``joint_names``): (N, 4, 4), fixed joints too."""
    result = {}
    for joint in tree.joints:
        origin = np.asarray(joint.origin.homogeneous)
        if joint.kind == "fixed":
            result[joint.name] = np.broadcast_to(origin, (len(q), 4, 4))
        else:
            angles = q[:, joint_names.index(joint.name)]
            result[joint.name] = origin @ _axis_rotations(np.asarray(joint.axis, float), angles)
    return result


def root_link(tree: RobotTree) -> str:
    children = {j.child for j in tree.joints}
    roots = [name for name in tree.links if name not in children]
    if len(roots) != 1:
        raise TreeError(f"the URDF has {len(roots)} root links ({roots}), not one")
    return roots[0]


def build_tree(timeline: Timeline, rows: np.ndarray) -> TfTree:
    """The tree at the trajectory points ``rows`` (indices into ``timeline.t``)."""
    robot = timeline.scene.robot
    tree = robot.tree
    q = timeline.q[rows]
    joints = joint_transforms(tree, timeline.joint_names, q)
    root = root_link(tree)
    # every link in the root link's frame, parents before children
    in_root = {root: np.tile(np.eye(4), (len(rows), 1, 1))}
    pending = list(tree.joints)
    while pending:
        ready = [j for j in pending if j.parent in in_root]
        if not ready:
            raise TreeError(f"the URDF's joints {[j.name for j in pending]} do not hang from "
                            f"its root link {root}")
        for joint in ready:
            in_root[joint.child] = in_root[joint.parent] @ joints[joint.name]
            pending.remove(joint)
    si_link = {ee: spec.interface_link for ee, spec in robot.end_effectors.items()}
    grounded = [timeline.states[k].grounded_end_effector for k in rows]
    root_in_si = np.linalg.inv(np.stack([in_root[si_link[ee]][i]
                                         for i, ee in enumerate(grounded)]))
    dynamic = [Edge(timeline.scene.frame_id, GROUNDED_SI, timeline.grounded_si_poses[rows]),
               Edge(GROUNDED_SI, root, pose7(root_in_si))]
    static = []
    for joint in tree.joints:
        if joint.kind == "fixed":
            static.append(Edge(joint.parent, joint.child, pose7(joints[joint.name][0])))
        else:
            dynamic.append(Edge(joint.parent, joint.child, pose7(joints[joint.name])))
    for i, object_id in enumerate(timeline.object_ids):
        dynamic.append(Edge(timeline.scene.frame_id, object_frame(object_id),
                            timeline.object_poses[rows, i]))
    for support in timeline.scene.supports.values():
        static.append(Edge(timeline.scene.frame_id, support_frame(support.id),
                           pose7(np.asarray(support.pose.homogeneous))))
    check_tree(timeline.scene.frame_id, [(e.parent, e.child) for e in dynamic + static])
    return TfTree(dynamic, static)


def check_tree(root: str, edges: list[tuple[str, str]]) -> None:
    """TreeError unless ``edges`` (parent, child) form one tree rooted at ``root``: each
    child has one parent, and every frame reaches the root without a cycle."""
    parent: dict[str, str] = {}
    for a, b in edges:
        if b in parent:
            raise TreeError(f"the frame {b} has two parents, {parent[b]} and {a}")
        if b == root:
            raise TreeError(f"the root frame {root} has a parent, {a}")
        parent[b] = a
    for start in parent:
        frame, seen = start, {start}
        while frame != root:
            frame = parent.get(frame)
            if frame is None:
                raise TreeError(f"the frame {start} does not hang from {root}")
            if frame in seen:
                raise TreeError(f"the frames around {frame} form a cycle")
            seen.add(frame)
