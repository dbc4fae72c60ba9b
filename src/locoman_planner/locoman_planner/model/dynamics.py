"""Joint torques and the load on the grounded SI, for one contact state.

Torques come from RNEA on the model rooted at the grounded end effector, with gravity
expressed in the grounded SI's frame (the model's universe) and a held object as a payload
on the holding end effector. The load on the grounded SI is the wrench the structure
applies to the robot through it, in the SI's frame (z out of the end effector's face):
the spatial forces transmitted by the joints next to the root, plus what holds up the
bodies that ride on the root itself.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from locoman_planner.model.robot import RootedModel
from locoman_planner.model.scene import Scene
from locoman_planner.model.state import Grasp


class GroundedDynamics:
    """Dynamics of the robot standing on one SI, with or without a payload.

    Holds its own copy of the rooted model (gravity and payload differ per contact state);
    every call uses scratch data of its own, so one instance can serve one thread.
    """

    def __init__(self, rooted: RootedModel, scene: Scene, base_pose: pin.SE3,
                 grasp: Grasp | None = None) -> None:
        self.rooted = rooted
        self.model = pin.Model(rooted.model)
        gravity_si = base_pose.rotation.T @ scene.gravity
        self.model.gravity = pin.Motion(gravity_si, np.zeros(3))
        self.root_inertia = pin.Inertia(rooted.root_inertia)
        self._payload = None  # (joint, payload inertia in the joint frame, SI frame in it)
        if grasp is not None:
            ee = scene.robot.end_effectors[grasp.end_effector]
            frame = rooted.model.frames[rooted.frame_id(ee.interface_link)]
            payload = scene.objects[grasp.object_id].spatial_inertia()
            placement = frame.placement * grasp.object_in_ee_si(scene)
            self.model.appendBodyToJoint(frame.parentJoint, payload, placement)
            self._payload = (frame.parentJoint, placement.act(payload), frame.placement)
            self.grasp_limits = scene.robot.si_limits(grasp.end_effector)
            if frame.parentJoint == 0:
                self.root_inertia += placement.act(payload)
        self.data = self.model.createData()
        self.effort_limit = self.model.effortLimit.copy()
        self.si_limits = scene.robot.si_limits(rooted.root.id)
        self._top_joints = [j for j in range(1, self.model.njoints) if self.model.parents[j] == 0]
        self._zero = np.zeros(self.model.nv)
        # What holds up the bodies that ride on the root: constant for a contact state.
        self._root_force = self.root_inertia * (-self.model.gravity)

    @property
    def holds_object(self) -> bool:
        return self._payload is not None

    def torques(self, q: np.ndarray, v: np.ndarray | None = None,
                a: np.ndarray | None = None) -> np.ndarray:
        """Joint torques (N m, model order) for positions q (rad), velocities v (rad/s) and
        accelerations a (rad/s^2); v and a default to zero (a static pose)."""
        v = self._zero if v is None else v
        a = self._zero if a is None else a
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def torque_ratio(self, tau: np.ndarray) -> float:
        """max_i |tau_i| / tau_limit_i: the paper's normalised torque saturation."""
        return float(np.max(np.abs(tau) / self.effort_limit))

    def si_wrench(self) -> pin.Force:
        """The structure's wrench on the robot through the grounded SI (N, N m, SI frame),
        for the state of the last ``torques`` call."""
        wrench = pin.Force(self._root_force)
        for j in self._top_joints:
            # RNEA fills liMi, not oMi; for a joint on the root the two are the same.
            wrench += self.data.liMi[j].act(self.data.f[j])
        return wrench

    def grasp_wrench(self) -> pin.Force | None:
        """The wrench the holding end effector applies to the held object through their SIs
        (N, N m, in the end effector's SI frame), for the last ``torques`` call; None when
        nothing is held. In a static hold it is the object's weight, upwards."""
        if self._payload is None:
            return None
        joint, payload, si = self._payload
        v, a = self.data.v[joint], self.data.a_gf[joint]  # a_gf: with gravity, as RNEA uses
        return si.actInv(payload * a + v.cross(payload * v))

    def si_wrench_ratio(self) -> float:
        """Largest SI load component over its limit, for the last ``torques`` call."""
        return self.si_limits.ratio(self.si_wrench())

    def grasp_wrench_ratio(self) -> float:
        """Largest load component over its limit at the grasp (the holding end effector's
        SI), for the last ``torques`` call; 0 when nothing is held."""
        wrench = self.grasp_wrench()
        return 0.0 if wrench is None else self.grasp_limits.ratio(wrench)

    def latched_si_ratio(self) -> float:
        """Largest load ratio over the robot's latched SIs (grounded and grasp), for the
        last ``torques`` call."""
        return max(self.si_wrench_ratio(), self.grasp_wrench_ratio())
