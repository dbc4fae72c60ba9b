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

if TYPE_CHECKING:
    from locoman_planner.model.urdf import RobotTree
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


def pose7(h: np.ndarray) -> np.ndarray:
    """(..., 4, 4) transforms as (..., 7) poses (Shepperd's method, qw >= 0)."""
    h = np.asarray(h, dtype=float)
    r = h[..., :3, :3].reshape(-1, 3, 3)
    q = np.zeros((len(r), 4))  # x, y, z, w
    trace = np.trace(r, axis1=1, axis2=2)
    # the largest of w, x, y, z is computed from the diagonal, the rest from it: no loss
    choice = np.argmax(np.stack([trace, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1), axis=1)
    for case in range(4):
        m = r[choice == case]
        if not len(m):
            continue
        if case == 0:
            s = 2 * np.sqrt(1 + np.trace(m, axis1=1, axis2=2))
            q[choice == case] = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / s,
                                          (m[:, 0, 2] - m[:, 2, 0]) / s,
                                          (m[:, 1, 0] - m[:, 0, 1]) / s, s / 4], axis=1)
        else:
            i = case - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2 * np.sqrt(1 + m[:, i, i] - m[:, j, j] - m[:, k, k])
            v = np.zeros((len(m), 4))
            v[:, i] = s / 4
            v[:, j] = (m[:, j, i] + m[:, i, j]) / s
            v[:, k] = (m[:, k, i] + m[:, i, k]) / s
            v[:, 3] = (m[:, k, j] - m[:, j, k]) / s
            q[choice == case] = v
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return np.concatenate([h[..., :3, 3], q.reshape(h.shape[:-2] + (4,))], axis=-1)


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
