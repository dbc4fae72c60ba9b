"""Joint torques and the load on the grounded SI, for one contact state.

Torques come from RNEA on the model rooted at the grounded end effector, with gravity
expressed in the grounded SI's frame (the model's universe) and each held object as a
payload on its holding end effector (two in a dual-arm state). The load on the grounded SI
is the wrench the structure applies to the robot through it, in the SI's frame (z out of the
end effector's face):
the spatial forces transmitted by the joints next to the root, plus what holds up the
bodies that ride on the root itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoman_common.scene import Scene
from locoman_common.state import Grasp, grasps_of
from locoman_planner.model.robot import RootedModel


@dataclass
class RestDerivatives:
    """The static loads at one configuration and their derivatives by the joint positions
    (model order, per rad): what a posture search needs to follow the loads downhill.
    Wrenches as ``si_wrench`` and ``grasp_wrenches`` give them (force then moment, N and
    N m, each SI's frame); derivatives are (6, nv) and (nv, nv) arrays."""
    torques: np.ndarray  # N m
    torque_slopes: np.ndarray  # d tau_i / d q_j
    si_wrench: np.ndarray  # the grounded SI's
    si_slopes: np.ndarray  # its force is the weight (constant): only the moment rows move
    grasp_wrenches: list[np.ndarray]
    grasp_slopes: list[np.ndarray]


class GroundedDynamics:
    """Dynamics of the robot standing on one SI, with or without a payload.

    Holds its own copy of the rooted model (gravity and payload differ per contact state);
    every call uses scratch data of its own, so one instance can serve one thread.
    """

    def __init__(self, rooted: RootedModel, scene: Scene, base_pose: pin.SE3,
                 grasp: Grasp | tuple[Grasp, ...] | None = None) -> None:
        """``grasp``: the held object, or every held object (a dual-arm state)."""
        self.rooted = rooted
        self.model = pin.Model(rooted.model)
        gravity_si = base_pose.rotation.T @ scene.gravity
        self.model.gravity = pin.Motion(gravity_si, np.zeros(3))
        self.root_inertia = pin.Inertia(rooted.root_inertia)
        grasps = grasps_of(grasp)
        # Per held object: (joint, payload inertia in the joint frame, the holder's SI frame
        # in it) and the holder's SI limits.
        self._payloads: list[tuple[int, pin.Inertia, pin.SE3]] = []
        self._grasp_limits = []
        self._grasp_frames: list[int] = []  # each holder's SI frame
        for held in grasps:
            ee = scene.robot.end_effectors[held.end_effector]
            frame = rooted.model.frames[rooted.frame_id(ee.interface_link)]
            payload = scene.objects[held.object_id].spatial_inertia()
            placement = frame.placement * held.object_in_ee_si(scene)
            self.model.appendBodyToJoint(frame.parentJoint, payload, placement)
            self._payloads.append((frame.parentJoint, placement.act(payload), frame.placement))
            self._grasp_limits.append(scene.robot.si_limits(held.end_effector))
            self._grasp_frames.append(rooted.frame_id(ee.interface_link))
            if frame.parentJoint == 0:
                self.root_inertia += placement.act(payload)
        if self._grasp_limits:
            self.grasp_limits = self._grasp_limits[0]  # the first grasp's (one held object)
        self.data = self.model.createData()
        self.effort_limit = self.model.effortLimit.copy()
        self.si_limits = scene.robot.si_limits(rooted.root.id)
        self._top_joints = [j for j in range(1, self.model.njoints) if self.model.parents[j] == 0]
        self._zero = np.zeros(self.model.nv)
        # What holds up the bodies that ride on the root: constant for a contact state.
        self._root_force = self.root_inertia * (-self.model.gravity)

    @property
    def grasp_count(self) -> int:
        return len(self._payloads)

    @property
    def all_grasp_limits(self) -> list:
        """The SI limits of each holder, in the order of ``grasp_wrenches``."""
        return list(self._grasp_limits)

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

    def grasp_wrenches(self) -> list[pin.Force]:
        """Per held object, the wrench its holding end effector applies to it through their
        SIs (N, N m, in that end effector's SI frame), for the last ``torques`` call. In a
        static hold each is its object's weight, upwards."""
        wrenches = []
        for joint, payload, si in self._payloads:
            v, a = self.data.v[joint], self.data.a_gf[joint]  # a_gf: with gravity, as RNEA uses
            wrenches.append(si.actInv(payload * a + v.cross(payload * v)))
        return wrenches

    def grasp_wrench(self) -> pin.Force | None:
        """The first held object's ``grasp_wrenches``; None when nothing is held."""
        wrenches = self.grasp_wrenches()
        return wrenches[0] if wrenches else None

    def si_wrench_ratio(self) -> float:
        """Largest SI load component over its limit, for the last ``torques`` call."""
        return self.si_limits.ratio(self.si_wrench())

    def grasp_wrench_ratio(self) -> float:
        """Largest load component over its limit at the grasps (each holding end effector's
        SI against its own limits), for the last ``torques`` call; 0 when nothing is held."""
        return max((limits.ratio(w) for limits, w in zip(self._grasp_limits,
                                                         self.grasp_wrenches())), default=0.0)

    def rest_derivatives(self, q: np.ndarray) -> RestDerivatives:
        """The static loads holding still at ``q`` (rad, model order), with their
        derivatives. At rest the grounded SI carries the whole weight W (up, constant) at
        the centre of mass c: its moment is c x W, so d moment / dq = -[W]x J_c. A grasp
        carries its object's weight, seen from its SI frame: f = R^T W_o, m = c_o x f with
        c_o the object's centre of mass in that frame (fixed), so df/dq = [f]x J_w (J_w the
        SI frame's angular Jacobian, in that frame) and dm/dq = [c_o]x df/dq."""
        tau = self.torques(q)
        si = self.si_wrench().vector.copy()
        grasps = [w.vector.copy() for w in self.grasp_wrenches()]
        slopes = pin.computeGeneralizedGravityDerivatives(self.model, self.data, q).copy()
        com_jacobian = pin.jacobianCenterOfMass(self.model, self.data, q)
        # jacobianCenterOfMass's mass is the moving bodies' (what rides on the root is
        # fixed); mass * J_c is the sum of m_b J_b either way.
        weight = -self.data.mass[0] * self.model.gravity.linear
        si_slopes = np.zeros((6, self.model.nv))
        si_slopes[3:] = -pin.skew(weight) @ (com_jacobian)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        grasp_slopes = []
        for (_, payload, si_frame), frame, wrench in zip(self._payloads, self._grasp_frames,
                                                         grasps):
            angular = pin.getFrameJacobian(self.model, self.data, frame, pin.LOCAL)[3:]
            centre = si_frame.actInv(payload.lever)  # the object's centre of mass, SI frame
            force = pin.skew(wrench[:3]) @ angular
            grasp_slopes.append(np.vstack([force, pin.skew(centre) @ force]))
        return RestDerivatives(tau, slopes, si, si_slopes, grasps, grasp_slopes)
