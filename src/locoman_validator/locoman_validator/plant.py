"""The validator's own plant: the robot as one free-floating body, held by rigid 6-D
constraints at its latched SIs, and the joint controller that drives it.

Everything here is built from the URDF by Pinocchio's own parser with a free-flyer root,
in the scene's world frame with the scene's gravity: nothing of the planner's model layer
(re-rooted trees, its dynamics) is used, so a planner-side dynamics error shows up as a
violation instead of being repeated here.

Constraint forces are the SI loads: ``forward`` returns, for each anchored SI, the wrench
the structure applies to the robot through it (N, N m, in that SI's frame, z out of its
mating face). A closed chain (two SIs latched to the structure) is simulated as one, and a
robot with no anchor floats.

Units: m, rad, s, kg. State vectors are Pinocchio's: q = (base position, base quaternion
xyzw, joints), v = (base twist in the base frame, joints), the joints in the model's
order; ``physical_of_model`` maps them to the robot's physical order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class Anchor:
    """An SI of the robot held still in the world: end effector id, frame, world pose."""
    interface: str
    frame: int
    pose: pin.SE3


@dataclass(frozen=True)
class Payload:
    """A carried object: its spatial inertia about its own frame and that frame's pose in
    the holding end effector's SI frame."""
    end_effector: str
    object_id: str
    inertia: pin.Inertia
    in_si: pin.SE3


class RobotPlant:
    """The free-floating robot of one URDF (immutable after construction)."""

    def __init__(self, urdf: Path, joint_names: list[str], interface_links: dict[str, str],
                 gravity: np.ndarray, mass_scale: float = 1.0) -> None:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        self.mass_scale = mass_scale
        for i in range(1, model.njoints):
            model.inertias[i] = self.scaled(model.inertias[i])
        model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
        self.model = model
        self.urdf = Path(urdf)
        self.joint_names = list(joint_names)
        model_names = [model.names[i] for i in range(2, model.njoints)]
        if sorted(model_names) != sorted(joint_names) or model.nq != 7 + len(joint_names) \
                or model.nv != 6 + len(joint_names):
            raise ValueError(f"{urdf}: its joints are not the revolute joints "
                             f"{', '.join(joint_names)}")
        # Joint vectors inside the simulation are in the model's order (q[7:], v[6:]).
        self.physical_of_model = np.array([joint_names.index(n) for n in model_names])
        self.model_of_physical = np.argsort(self.physical_of_model)
        self.lower = model.lowerPositionLimit[7:][self.model_of_physical].copy()
        self.upper = model.upperPositionLimit[7:][self.model_of_physical].copy()
        self.velocity_limit = model.velocityLimit[6:][self.model_of_physical].copy()
        self.effort_limit = model.effortLimit[6:][self.model_of_physical].copy()
        self.si_frame = {ee: model.getFrameId(link) for ee, link in interface_links.items()}
        self.mass = sum(model.inertias[i].mass for i in range(1, model.njoints))

    def with_payloads(self, payloads: tuple[Payload, ...]) -> pin.Model:
        """A copy of the model that carries ``payloads`` (scaled like the robot's links)."""
        model = pin.Model(self.model)
        for payload in payloads:
            frame = model.frames[self.si_frame[payload.end_effector]]
            model.appendBodyToJoint(frame.parentJoint, self.scaled(payload.inertia),
                                    frame.placement * payload.in_si)
        return model

    def scaled(self, inertia: pin.Inertia) -> pin.Inertia:
        """``inertia`` as this plant carries it (its masses are ``mass_scale`` times)."""
        if self.mass_scale == 1.0:
            return inertia
        return pin.Inertia(inertia.mass * self.mass_scale, inertia.lever,
                           inertia.inertia * self.mass_scale)

    def state(self, joints: np.ndarray, base: pin.SE3) -> np.ndarray:
        """q from joint positions (physical order) and the base's world pose."""
        q = pin.neutral(self.model)
        q[:7] = pin.SE3ToXYZQUAT(base)
        q[7:] = np.asarray(joints, dtype=float)[self.physical_of_model]
        return q

    def placed_on(self, joints: np.ndarray, interface: str, pose: pin.SE3) -> np.ndarray:
        """q with the joints at ``joints`` and the base placed so that ``interface``'s SI
        frame is at the world pose ``pose``."""
        data = self.model.createData()
        q = self.state(joints, pin.SE3.Identity())
        frame = self.si_frame[interface]
        pin.framesForwardKinematics(self.model, data, q)
        return self.state(joints, pose * data.oMf[frame].inverse())


class Stage:
    """The plant in one latch state: the controller's model and the plant's model (the
    same but for ``model_uncertainty``), both with the payloads carried, the anchored SIs,
    and the SI the controller takes as its fixed base."""

    def __init__(self, nominal: RobotPlant, actual: RobotPlant, payloads: tuple[Payload, ...],
                 anchors: list[Anchor], controller_frame: int) -> None:
        self.control_model = nominal.with_payloads(payloads)
        self.control_data = self.control_model.createData()
        self.plant_model = self.control_model if actual is nominal \
            else actual.with_payloads(payloads)
        self.plant_data = self.plant_model.createData()
        self.payloads = payloads
        self._held = []  # (joint, payload inertia in the joint's frame, SI frame in it)
        for payload in payloads:
            frame = self.plant_model.frames[actual.si_frame[payload.end_effector]]
            self._held.append((frame.parentJoint,
                               (frame.placement * payload.in_si).act(actual.scaled(payload.inertia)),
                               frame.placement))
        self.anchors = anchors
        self.frame = controller_frame
        self.nv = self.control_model.nv
        self._a = np.zeros(self.nv)
        self._tau = np.zeros(self.nv)
        self.constraints = pin.StdVec_RigidConstraintModel()
        for anchor in anchors:
            frame = self.plant_model.frames[anchor.frame]
            constraint = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, self.plant_model,
                                                  frame.parentJoint, frame.placement, 0,
                                                  anchor.pose, LOCAL)
            # Baumgarte terms hold the anchored SI on its pose against integration drift.
            constraint.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(100.0, 20.0))
            self.constraints.append(constraint)
        self.constraint_data = pin.StdVec_RigidConstraintData()
        for constraint in self.constraints:
            self.constraint_data.append(constraint.createData())
        if anchors:
            pin.initConstraintDynamics(self.plant_model, self.plant_data, self.constraints,
                                       self.constraint_data)
        self._settings = pin.ProximalSettings(1e-12, 1e-12, 3)
        # With equal models, one anchor and that anchor the controller's base, forward
        # dynamics of the controller's torques gives back its accelerations exactly (to the
        # constraint solver's precision, 1e-9): ``exact`` lets the caller skip it.
        self.exact = actual is nominal and len(anchors) == 1 and anchors[0].frame == controller_frame
        frame = self.control_model.frames[controller_frame]
        self._on_base = frame.parentJoint == 1
        self._to_base = frame.placement.action

    def control(self, q: np.ndarray, v: np.ndarray, joint_acceleration: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The controller's inverse dynamics: the joint torques (model joint order, N m) that
        give ``joint_acceleration`` with the controller's base SI held still, the whole
        acceleration that results, and the base SI's constraint wrench (SI frame)."""
        model, data, frame, a = self.control_model, self.control_data, self.frame, self._a
        a[:6] = 0.0
        a[6:] = joint_acceleration
        pin.forwardKinematics(model, data, q, v, a)
        alpha = pin.getFrameAcceleration(model, data, frame, LOCAL).vector
        # Motion transform from the SI's frame to the base's: the SI's acceleration is the
        # base's carried over, plus what the joints and velocities give (alpha); the base
        # acceleration that keeps the SI still cancels it.
        if self._on_base:  # an SI on the base body: no joint moves it
            to_base = self._to_base
        else:
            pin.updateFramePlacement(model, data, frame)
            to_base = data.oMi[1].actInv(data.oMf[frame]).action
        a[:6] = -(to_base @ alpha)
        generalized = pin.rnea(model, data, q, v, a)
        wrench = to_base.T @ generalized[:6]  # the base's wrench, as the SI's
        if self._on_base:
            return generalized[6:].copy(), a.copy(), wrench
        jacobian = pin.computeFrameJacobian(model, data, q, frame, LOCAL)
        return generalized[6:] - jacobian[:, 6:].T @ wrench, a.copy(), wrench

    def forward(self, q: np.ndarray, v: np.ndarray, torques: np.ndarray
                ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The plant's constrained forward dynamics under joint ``torques``: the whole
        acceleration, and each anchor's constraint wrench (SI frame)."""
        tau = self._tau
        tau[6:] = torques
        if not self.anchors:
            return pin.aba(self.plant_model, self.plant_data, q, v, tau).copy(), []
        a = pin.constraintDynamics(self.plant_model, self.plant_data, q, v, tau,
                                   self.constraints, self.constraint_data, self._settings)
        forces = self.plant_data.lambda_c
        return a.copy(), [forces[6 * k:6 * k + 6].copy() for k in range(len(self.anchors))]

    def grasp_wrenches(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> list[np.ndarray]:
        """The wrench each holding end effector applies to its payload (N, N m, in that end
        effector's SI frame): the payload's inertia times its acceleration against gravity."""
        if not self.payloads:
            return []
        model, data = self.plant_model, self.plant_data
        pin.forwardKinematics(model, data, q, v, a)
        found = []
        for joint, inertia, si in self._held:
            gravity = data.oMi[joint].rotation.T @ model.gravity.linear
            acceleration = pin.Motion(data.a[joint].linear - gravity, data.a[joint].angular)
            velocity = data.v[joint]
            force = inertia * acceleration + velocity.cross(inertia * velocity)
            found.append(si.actInv(force).vector)
        return found


def project_on_anchor(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray,
                      anchor: Anchor) -> None:
    """Put the base where ``anchor`` holds it: the anchored SI exactly on its pose and at
    rest (in place). A rigid latch does this; the integration only approaches it."""
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacement(model, data, anchor.frame)
    world_si = data.oMf[anchor.frame]
    world_base = data.oMi[1]
    base_si = world_base.actInv(world_si)
    velocity = pin.getFrameVelocity(model, data, anchor.frame, LOCAL)
    q[:7] = pin.SE3ToXYZQUAT(anchor.pose * base_si.inverse())
    v[:6] -= base_si.act(velocity).vector
