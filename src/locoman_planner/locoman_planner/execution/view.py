"""What a viewer (RViz, Foxglove) shows of the robot and the world at one instant: the /tf
tree at a contact state and joint positions, and the scene's markers with every object
where it is. ROS-free; the tree is report.bag_tf's and the markers report.bag_scene's (the
MCAP export's), computed here for one configuration at a time.

The robot floats: world -> grounded SI is the grounded end effector's support pose (its
mating frame at the base rotation index), the links hang from it by the URDF's joints at q.
An object on a support is at its latched pose; a held one rides on the holding end
effector's SI. Poses are (x, y, z, qx, qy, qz, qw) in the scene's world frame, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoman_common.scene import Latch, Scene
from locoman_common.spatial import mating_frame
from locoman_common.state import Grasp, ReplayError, held_object_poses
from locoman_planner.contact.plan import LatchEvent
from locoman_planner.contact.replay import replay_states
from locoman_planner.report.bag import BagOptions
from locoman_planner.report.bag_scene import scene_markers
from locoman_planner.report.bag_tf import TfTree, build_tree, object_frame
from locoman_planner.report.timeline import pose7

OBJECT_NAMESPACES = ("objects", "object_labels")  # bag_scene's namespaces of object markers


@dataclass(frozen=True)
class Contact:
    """Where the robot stands and what is latched: the fields of a ContactState or of a
    contact.replay SampleState that the view needs."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    grasps: tuple[Grasp, ...]  # the objects held
    object_latches: tuple[tuple[str, Latch], ...]  # objects on supports: (object id, latch)

    @staticmethod
    def of(state) -> Contact:
        """From a ContactState (object_latches a dict) or a SampleState (pairs)."""
        latches = state.object_latches
        pairs = tuple(sorted(latches.items())) if isinstance(latches, dict) else tuple(latches)
        return Contact(state.grounded_end_effector, state.base_support,
                       int(state.base_rotation_index), state.grasps(), pairs)


@dataclass(frozen=True)
class _TreeScene:
    """The fields of a Scene that bag_tf.build_tree reads; with no supports, it leaves out
    their /tf_static edges (a fifth of a ms each; they never change)."""
    robot: object
    frame_id: str
    supports: dict


@dataclass
class _Snapshot:
    """The fields of report.timeline.Timeline that bag_tf.build_tree reads, for one row."""
    scene: _TreeScene
    joint_names: list[str]
    q: np.ndarray  # (1, nq)
    states: list[Contact]
    grounded_si_poses: np.ndarray  # (1, 7)
    object_ids: list[str]
    object_poses: np.ndarray  # (1, O, 7)


class WorldView:
    """The tree and the markers of one scene; object poses are remembered, so that an
    object latched to nothing (a half-done stop) stays where it was last seen."""

    def __init__(self, scene: Scene, disc_radius: float = BagOptions.support_radius,
                 disc_thickness: float = BagOptions.support_thickness) -> None:
        self.scene = scene
        self.disc_radius, self.disc_thickness = disc_radius, disc_thickness
        self._last = {o: scene.object_pose(o) for o in scene.objects}

    def object_poses(self, contact: Contact, q: np.ndarray) -> dict[str, pin.SE3]:
        """World pose of every object: on its support, in the hand, or where it was last."""
        scene = self.scene
        for object_id, latch in contact.object_latches:
            self._last[object_id] = scene.object_pose(object_id, latch)
        if contact.grasps:
            rooted = scene.robot.rooted(contact.grounded_end_effector)
            data = rooted.model.createData()
            pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
            base = mating_frame(scene.supports[contact.base_support].pose,
                                contact.base_rotation_index)
            self._last.update(held_object_poses(scene, base, contact.grasps, rooted, data))
        return dict(self._last)

    def tree(self, contact: Contact, q: np.ndarray, supports: bool = True) -> TfTree:
        """The /tf (dynamic, one pose each) and /tf_static edges at ``contact`` and joint
        positions ``q`` (physical order, rad); without the supports' static edges unless
        ``supports``."""
        scene = self.scene
        poses = self.object_poses(contact, q)
        ids = list(scene.objects)
        base = mating_frame(scene.supports[contact.base_support].pose,
                            contact.base_rotation_index)
        tree_scene = _TreeScene(scene.robot, scene.frame_id,
                                scene.supports if supports else {})
        snapshot = _Snapshot(tree_scene, list(scene.robot.joint_names),
                             np.asarray(q, dtype=float)[None, :], [contact],
                             pose7(np.asarray(base.homogeneous))[None, :], ids,
                             pose7(np.stack([np.asarray(poses[o].homogeneous) for o in ids])
                                   )[None, :] if ids else np.zeros((1, 0, 7)))
        return build_tree(snapshot, np.array([0]))

    def markers(self, contact: Contact, q: np.ndarray, stamp: dict) -> dict:
        """bag_scene's MarkerArray (plain data) with every object where it is: one on a
        support drawn in the world frame at its pose, a held one in its own tf frame,
        frame-locked, so that it moves with the hand on /tf."""
        scene = self.scene
        data = scene_markers(scene, stamp, self.disc_radius, self.disc_thickness)
        poses = self.object_poses(contact, q)
        held = {g.object_id for g in contact.grasps}
        for marker in data["markers"]:
            if marker["ns"] not in OBJECT_NAMESPACES:
                continue
            object_id = marker["header"]["frame_id"][len(object_frame("")):]
            if object_id in held:
                continue
            x, y, z, qx, qy, qz, qw = (float(v) for v in
                                       pose7(np.asarray(poses[object_id].homogeneous)))
            marker["header"]["frame_id"] = scene.frame_id
            marker["pose"] = {"position": {"x": x, "y": y, "z": z},
                              "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}
            marker["frame_locked"] = False
        return data


class PlayedContact:
    """The contact state of a robot playing a plan from ``world``: the latch commands sent
    so far, grounded as the plan's ``steps`` ((start time, grounded end effector)) say up
    to the plan time asked."""

    def __init__(self, scene: Scene, world, steps: list[tuple[float, str]]) -> None:
        self.scene, self.world, self.steps = scene, world, steps
        self.events: list[LatchEvent] = []
        self._key: tuple[int, int] | None = None
        self._contact = Contact.of(world.contact)

    def sent(self, command: LatchEvent) -> None:
        self.events.append(command)

    def at(self, tau: float) -> Contact:
        """The contact at plan time ``tau`` (s); the last one known if the plan's commands
        do not fit the scene (the player reports that when it ends)."""
        key = (len(self.events), sum(1 for start, _ in self.steps if start <= tau + 1e-9))
        if key != self._key:
            self._key = key
            try:
                self._contact = Contact.of(replay_states(
                    self.scene, self.world.contact, self.events, self.steps,
                    np.array([tau]), self.world.latched)[0])
            except ReplayError:
                pass
        return self._contact
