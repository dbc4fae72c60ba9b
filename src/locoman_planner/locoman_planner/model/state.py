"""Contact states: where the robot stands, how it is posed, and what it holds."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from locoman_planner.model.scene import Latch, Scene
from locoman_planner.model.spatial import mating_frame


@dataclass(frozen=True)
class Grasp:
    """An object held by an end effector: its SI ``interface`` latched to the end effector's
    SI with ``rotation_index``."""
    object_id: str
    end_effector: str
    interface: str
    rotation_index: int

    def object_in_ee_si(self, scene: Scene) -> pin.SE3:
        """Pose of the object's frame in the holding end effector's SI frame."""
        obj = scene.objects[self.object_id]
        return mating_frame(obj.interfaces[self.interface].pose, self.rotation_index).inverse()


@dataclass
class ContactState:
    """The robot latched by ``grounded_end_effector`` on ``base_support`` with
    ``base_rotation_index``, at joint positions ``q`` (physical order, rad), holding
    ``grasp`` (or nothing); ``object_latches`` says where every object that is not held is."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    q: np.ndarray
    grasp: Grasp | None = None
    object_latches: dict[str, Latch] = field(default_factory=dict)

    @staticmethod
    def initial(scene: Scene) -> ContactState:
        start = scene.initial
        return ContactState(start.grounded_end_effector, start.base_support,
                            start.base_rotation_index, start.q.copy(), None,
                            dict(scene.object_latches))

    def base_pose(self, scene: Scene) -> pin.SE3:
        """World pose of the grounded end effector's SI (the rooted model's universe)."""
        return mating_frame(scene.supports[self.base_support].pose, self.base_rotation_index)

    def object_poses(self, scene: Scene) -> dict[str, pin.SE3]:
        """World poses of the objects that are not held."""
        return {object_id: scene.object_pose(object_id, latch)
                for object_id, latch in self.object_latches.items()
                if self.grasp is None or object_id != self.grasp.object_id}

    def occupant(self, support_id: str) -> str:
        """What is latched to a support in this state: an end effector, an object's SI, or ""."""
        if support_id == self.base_support:
            return self.grounded_end_effector
        for latch in self.object_latches.values():
            if latch.support == support_id:
                return latch.interface
        return ""
