"""The robot's Pinocchio models, rooted at any of its end effectors (its description, read
from its files, is ``locoman_common.robot``).

A relocatable robot's fixed base is whichever end effector is latched to the structure. The
URDF is read once; for each end effector that can be grounded, ``Robot.rooted`` builds a
Pinocchio model whose universe is that end effector's SI frame (z out of the mating face).
Joints on the path from the URDF root are reversed: the joint sits at the old child's
frame, its axis is flipped, and the old parent's inertia and geometry move to the other
side of it. Flipping the axis keeps the joint variable equal to the physical one, so
moving between roots is a permutation of the joint vector, nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_common.config import ConfigError
from locoman_common.robot import EndEffector, RobotConfig, RobotDescription, load_robot_config
from locoman_common.urdf import JointSpec, Shape


@dataclass(frozen=True)
class LinkGeometry:
    link: str
    shape: Shape
    placement: pin.SE3  # in the frame of the model joint the link rides on
    joint_id: int
    frame_id: int


@dataclass
class RootedModel:
    """A Pinocchio model whose universe is one end effector's SI frame.

    ``model`` is a description shared by every user: never mutate it; per call scratch
    is ``model.createData()``. Joint vectors come in two orders: physical (``Robot.joint_names``)
    and model; ``to_model`` and ``to_physical`` convert.
    """
    root: EndEffector
    model: pin.Model
    physical_of_model: np.ndarray  # model q index -> physical index
    model_of_physical: np.ndarray
    link_frames: dict[str, int]  # URDF link name -> frame id (SI links included)
    link_joint: dict[str, int]  # URDF link name -> model joint it rides on
    geometry: list[LinkGeometry]
    root_inertia: pin.Inertia  # everything that rides on the universe, in the SI frame

    def to_model(self, q_physical: np.ndarray) -> np.ndarray:
        return np.asarray(q_physical, dtype=float)[self.physical_of_model]

    def to_physical(self, q_model: np.ndarray) -> np.ndarray:
        return np.asarray(q_model, dtype=float)[self.model_of_physical]

    def frame_id(self, link: str) -> int:
        return self.link_frames[link]

    def chain_joints(self, link: str) -> list[int]:
        """Model joint ids from the root to ``link`` (the joints that move it)."""
        joint = self.link_joint[link]
        return [j for j in self.model.supports[joint].tolist() if j != 0]

    def chain_q_indices(self, link: str) -> np.ndarray:
        return np.array([self.model.joints[j].idx_q for j in self.chain_joints(link)], dtype=int)


class Robot(RobotDescription):
    """A robot description with its Pinocchio models rooted at each end effector."""

    def __init__(self, config: RobotConfig) -> None:
        super().__init__(config)
        self._rooted: dict[str, RootedModel] = {}

    def rooted(self, ee_id: str) -> RootedModel:
        if ee_id not in self._rooted:
            self._rooted[ee_id] = _build_rooted(self, self.end_effectors[ee_id])
        return self._rooted[ee_id]




def _joint_model(axis: np.ndarray):
    for i, make in enumerate((pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)):
        if np.allclose(axis, np.eye(3)[i]):
            return make()
    return pin.JointModelRevoluteUnaligned(axis)


def _build_rooted(robot: Robot, root: EndEffector) -> RootedModel:
    tree = robot.tree
    neighbours: dict[str, list[tuple[JointSpec, bool]]] = {name: [] for name in tree.links}
    for joint in tree.joints:
        neighbours[joint.parent].append((joint, True))  # traversed parent -> child
        neighbours[joint.child].append((joint, False))
    model = pin.Model()
    model.name = f"{robot.name}@{root.id}"
    body_placement: dict[str, pin.SE3] = {}
    link_joint: dict[str, int] = {}
    link_frames: dict[str, int] = {}
    physical_of_model: list[int] = []
    root_inertia = pin.Inertia.Zero()
    # Depth first, each joint added when its child link is reached, so that every subtree
    # is a contiguous range of joints (Pinocchio's algorithms rely on it).
    stack: list[tuple[str, str | None, JointSpec | None, bool]] = [
        (root.interface_link, None, None, True)]
    visited = {root.interface_link}
    while stack:
        link, parent, joint, forward = stack.pop()
        if parent is None:
            jid, placement = 0, pin.SE3.Identity()
        else:
            jid, placement = link_joint[parent], body_placement[parent]
            # forward: link = parent * origin * R(axis, q)
            # reverse: link = parent * R(-axis, q) * origin^-1
            if joint.kind == "fixed":
                placement = placement * (joint.origin if forward else joint.origin.inverse())
            else:
                joint_placement = placement * joint.origin if forward else placement
                axis = joint.axis if forward else -joint.axis
                jid = model.addJoint(jid, _joint_model(axis), joint_placement, joint.name,
                                     np.array([joint.effort]), np.array([joint.velocity]),
                                     np.array([joint.lower]), np.array([joint.upper]))
                model.addJointFrame(jid)
                physical_of_model.append(robot.joint_index(joint.name))
                placement = pin.SE3.Identity() if forward else joint.origin.inverse()
        link_joint[link], body_placement[link] = jid, placement
        parent_frame = model.getFrameId(model.names[jid], pin.FrameType.JOINT) if jid else 0
        link_frames[link] = model.addFrame(
            pin.Frame(link, jid, parent_frame, placement, pin.FrameType.BODY))
        inertia = tree.links[link].inertia
        if inertia is not None:
            if jid == 0:
                root_inertia += placement.act(inertia)
            model.appendBodyToJoint(jid, inertia, placement)
        for next_joint, next_forward in reversed(neighbours[link]):
            other = next_joint.child if next_forward else next_joint.parent
            if other not in visited:
                visited.add(other)
                stack.append((other, link, next_joint, next_forward))
    if len(physical_of_model) != robot.nq or len(visited) != len(tree.links):
        raise ConfigError(f"{robot.config.urdf}: the links do not form one tree")
    physical_of_model_array = np.array(physical_of_model, dtype=int)
    geometry = []
    for name, link in tree.links.items():
        for shape, shape_pose in link.collisions:
            geometry.append(LinkGeometry(name, shape, body_placement[name] * shape_pose,
                                         link_joint[name], link_frames[name]))
    return RootedModel(root, model, physical_of_model_array,
                       np.argsort(physical_of_model_array), link_frames, link_joint, geometry,
                       root_inertia)


def load_robot(path: Path) -> Robot:
    return Robot(load_robot_config(Path(path)))
