"""The validator's own plant: the robot as one free-floating body, held by rigid 6-D
constraints at its latched SIs, and the joint controller that drives it.

Everything here is built from the URDF by Pinocchio's own parser (with the validator's own
re-rooting, ``rooting.py``), in the scene's world frame with the scene's gravity: nothing
of the planner's model layer is used, so a planner-side dynamics error shows up as a
violation instead of being repeated here.

- The plant is the URDF's tree on a free-flyer root; ``Stage.forward`` integrates its
  constrained forward dynamics, whose constraint forces are the SI loads: for each anchored
  SI, the wrench the structure applies to the robot through it (N, N m, in that SI's frame,
  z out of its mating face). A closed chain is simulated as one; with no anchor it floats.
- The controller computes torques by inverse dynamics on the tree re-rooted at the SI it
  takes as its fixed base, on a free-flyer held at rest there, so that one RNEA gives both
  the joint torques and that SI's wrench.

Units: m, rad, s, kg. Each model keeps its joints in its own order; ``physical_of_model``
maps them to the robot's physical order. Free-flyer vectors: q = (base position, base
quaternion xyzw, joints), v = (base twist in the base frame, joints).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_validator.dispersion import PlantSample, dispersed_urdf, friction
from locoman_validator.rooting import rooted_urdf

LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class Anchor:
    """An SI of the robot held still in the world: end effector id and world pose."""
    interface: str
    pose: pin.SE3


@dataclass(frozen=True)
class Payload:
    """A carried object: its spatial inertia about its own frame and that frame's pose in
    the holding end effector's SI frame."""
    end_effector: str
    object_id: str
    inertia: pin.Inertia
    in_si: pin.SE3


class _Tree:
    """One Pinocchio model of the robot on a free-flyer, and its joint order."""

    def __init__(self, model: pin.Model, joint_names: list[str], source: str) -> None:
        names = [model.names[i] for i in range(2, model.njoints)]
        if sorted(names) != sorted(joint_names) or model.nq != 7 + len(names) \
                or model.nv != 6 + len(names):
            raise ValueError(f"{source}: its joints are not the revolute joints "
                             f"{', '.join(joint_names)}")
        self.model = model
        self.physical_of_model = np.array([joint_names.index(n) for n in names])
        self.model_of_physical = np.argsort(self.physical_of_model)


class RobotPlant:
    """The free-floating robot of one URDF, with masses and inertias ``mass_scale`` times
    the URDF's, or dispersed as ``sample`` says (links, payloads, joint friction), immutable
    after construction."""

    def __init__(self, urdf: Path, joint_names: list[str], interface_links: dict[str, str],
                 gravity: np.ndarray, mass_scale: float = 1.0,
                 sample: PlantSample | None = None, text: str | None = None) -> None:
        """``text``: the URDF to build (an assembly's); default: the file ``urdf``'s."""
        self.urdf = Path(urdf)
        # as the planner reads it
        self.source_text = self.urdf.read_text(encoding="utf-8") if text is None else text
        self.text = self.source_text
        self.sample = sample
        if sample is not None:
            self.text = dispersed_urdf(self.text, sample)
        self.joint_names = list(joint_names)
        self.interface_links = dict(interface_links)
        self.gravity = np.asarray(gravity, dtype=float)
        self.mass_scale = mass_scale
        tree = _Tree(self._build(self.text), self.joint_names, str(urdf))
        self.model = tree.model
        self.model.gravity = pin.Motion(self.gravity, np.zeros(3))
        self.physical_of_model = tree.physical_of_model
        self.model_of_physical = tree.model_of_physical
        limits = self.model
        self.lower = limits.lowerPositionLimit[7:][self.model_of_physical].copy()
        self.upper = limits.upperPositionLimit[7:][self.model_of_physical].copy()
        self.velocity_limit = limits.velocityLimit[6:][self.model_of_physical].copy()
        self.effort_limit = limits.effortLimit[6:][self.model_of_physical].copy()
        self.si_frame = {ee: self.model.getFrameId(link) for ee, link in interface_links.items()}
        self._rooted: dict[str, _Tree] = {}
        self._data = self.model.createData()  # scratch of held_state: one thread at a time

    def _build(self, text: str) -> pin.Model:
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
        for i in range(1, model.njoints):
            model.inertias[i] = self.scaled(model.inertias[i])
        return model

    def scaled(self, inertia: pin.Inertia) -> pin.Inertia:
        """``inertia`` as this plant carries it."""
        if self.mass_scale == 1.0:
            return inertia
        return pin.Inertia(inertia.mass * self.mass_scale, inertia.lever,
                           inertia.inertia * self.mass_scale)

    def rooted(self, interface: str) -> _Tree:
        """The tree re-rooted at ``interface``'s SI frame (the free-flyer's body is there)."""
        if interface not in self._rooted:
            text = rooted_urdf(self.text, self.interface_links[interface])
            self._rooted[interface] = _Tree(self._build(text), self.joint_names,
                                            f"{self.urdf} rooted at {interface}")
        return self._rooted[interface]

    def with_payloads(self, model: pin.Model, payloads: tuple[Payload, ...]
                      ) -> tuple[pin.Model, list[tuple[int, pin.Inertia, pin.SE3]]]:
        """A copy of ``model`` (one of this plant's trees) carrying ``payloads``, and for
        each: its joint, its inertia in that joint's frame, the holding SI's frame there."""
        model = pin.Model(model)
        held = []
        for payload in payloads:
            frame = model.frames[model.getFrameId(self.interface_links[payload.end_effector])]
            placement = frame.placement * payload.in_si
            inertia = self.scaled(payload.inertia)
            if self.sample is not None:
                inertia = self.sample.payload(inertia)
            model.appendBodyToJoint(frame.parentJoint, inertia, placement)
            held.append((frame.parentJoint, placement.act(inertia), frame.placement))
        return model, held

    def state(self, joints: np.ndarray, base: pin.SE3) -> np.ndarray:
        """Plant q from joint positions (physical order) and the base's world pose."""
        q = pin.neutral(self.model)
        q[:7] = pin.SE3ToXYZQUAT(base)
        q[7:] = np.asarray(joints, dtype=float)[self.physical_of_model]
        return q

    def held_state(self, joints: np.ndarray, velocities: np.ndarray, anchor: Anchor
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Plant q and v with the joints at ``joints`` and ``velocities`` (physical order)
        and the base where ``anchor`` holds it, at rest there."""
        q = self.state(joints, pin.SE3.Identity())
        v = np.zeros(self.model.nv)
        v[6:] = np.asarray(velocities, dtype=float)[self.physical_of_model]
        project_on_anchor(self.model, self._data, q, v, self.si_frame[anchor.interface],
                          anchor.pose)
        return q, v


class Stage:
    """The plant in one latch state: the controller (nominal model, rooted at the SI it
    takes as its base, gravity from that SI's pose) and the plant (the nominal model, or a
    heavier one for ``model_uncertainty``), both carrying the payloads, and the anchors."""

    def __init__(self, nominal: RobotPlant, actual: RobotPlant, payloads: tuple[Payload, ...],
                 anchors: list[Anchor], controller: Anchor, previous: Anchor | None = None,
                 dt: float = 1e-3) -> None:
        """``dt`` (s): the integration step (friction is bounded by what stops a joint in
        one)."""
        self.payloads, self.anchors, self.controller = payloads, anchors, controller
        rooted = nominal.rooted(controller.interface)
        self.rooted = rooted
        self.control_model, self._control_held = nominal.with_payloads(rooted.model, payloads)
        self.control_model.gravity = pin.Motion(controller.pose.rotation.T @ nominal.gravity,
                                                np.zeros(3))
        self.control_data = self.control_model.createData()
        self._q = pin.neutral(self.control_model)
        self._v = np.zeros(self.control_model.nv)
        self._a = np.zeros(self.control_model.nv)
        # A bumpless transfer from ``previous`` (the controller's former base, still
        # latched): its rooted model too, and the joint order from this one's to its.
        self.previous = previous
        if previous is not None:
            old = nominal.rooted(previous.interface)
            self._old_model, _ = nominal.with_payloads(old.model, payloads)
            self._old_model.gravity = pin.Motion(previous.pose.rotation.T @ nominal.gravity,
                                                 np.zeros(3))
            self._old_data = self._old_model.createData()
            self._old_q, self._old_v, self._old_a = (self._q.copy(), self._v.copy(),
                                                     self._a.copy())
            self._old_of_rooted = rooted.model_of_physical[old.physical_of_model]
            self._rooted_of_old = old.model_of_physical[rooted.physical_of_model]
        self.plant_model, self._held = actual.with_payloads(actual.model, payloads)
        self.plant_data = self.plant_model.createData()
        self.si_frames = [actual.si_frame[anchor.interface] for anchor in anchors]
        self.constraints = pin.StdVec_RigidConstraintModel()
        self.constraint_data = pin.StdVec_RigidConstraintData()
        for anchor, frame_id in zip(anchors, self.si_frames):
            frame = self.plant_model.frames[frame_id]
            constraint = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, self.plant_model,
                                                  frame.parentJoint, frame.placement, 0,
                                                  anchor.pose, LOCAL)
            # Baumgarte terms hold each anchored SI on its pose against integration drift.
            constraint.setBaumgarteCorrectorParameters(
                pin.BaumgarteCorrectorParameters(100.0, 20.0))
            self.constraints.append(constraint)
            self.constraint_data.append(constraint.createData())
        if anchors:
            pin.initConstraintDynamics(self.plant_model, self.plant_data, self.constraints,
                                       self.constraint_data)
        self._settings = pin.ProximalSettings(1e-12, 1e-12, 3)
        self._tau = np.zeros(self.plant_model.nv)
        # Joint orders: x_plant[self.plant_of_rooted] is x_plant in rooted order, and
        # x_rooted[self.rooted_of_plant] is x_rooted in plant order.
        self.plant_of_rooted = actual.model_of_physical[rooted.physical_of_model]
        self.rooted_of_plant = rooted.model_of_physical[actual.physical_of_model]
        # With equal models and one anchor that is the controller's base, the plant is the
        # controller's rooted tree held at that SI: its motion is the controller's own, and
        # forward dynamics would give back the controller's accelerations exactly.
        self.exact = actual is nominal and len(anchors) == 1 \
            and anchors[0].interface == controller.interface
        # The plant's joint friction (its sample's, physical order) and the orders to it.
        self._friction = actual.sample
        self._dt = dt
        self._physical_of_plant = actual.model_of_physical
        self._plant_of_physical = actual.physical_of_model

    def control(self, q: np.ndarray, v: np.ndarray, a: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Inverse dynamics on the controller's rooted tree: joint torques (N m) for joint
        positions, velocities and accelerations (rooted order) with its base SI at rest, and
        that SI's wrench from the structure."""
        self._q[7:], self._v[6:], self._a[6:] = q, v, a
        generalized = pin.rnea(self.control_model, self.control_data, self._q, self._v, self._a)
        return generalized[6:], generalized[:6]

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia (kg m^2) of the controller's rooted tree at joint
        positions ``q`` (rooted order), its base held."""
        self._q[7:] = q
        upper = pin.crba(self.control_model, self.control_data, self._q)[6:, 6:]
        return np.triu(upper) + np.triu(upper, 1).T

    def control_previous(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics on the former base's rooted tree during a transfer: the joint
        torques (N m) it gives for the same motion (vectors in this stage's rooted order)."""
        order = self._old_of_rooted
        self._old_q[7:], self._old_v[6:], self._old_a[6:] = q[order], v[order], a[order]
        generalized = pin.rnea(self._old_model, self._old_data, self._old_q, self._old_v,
                               self._old_a)
        return generalized[6:][self._rooted_of_old]

    def control_grasps(self) -> list[np.ndarray]:
        """After ``control``: the wrench each holding end effector applies to its payload
        (SI frame), the payload's inertia times its acceleration against gravity."""
        data = self.control_data
        return [_held_wrench(joint, inertia, si, data.v[joint], data.a_gf[joint])
                for joint, inertia, si in self._control_held]

    def forward(self, q: np.ndarray, v: np.ndarray, torques: np.ndarray
                ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The plant's constrained forward dynamics under joint ``torques`` (plant order):
        the whole acceleration, and each anchor's constraint wrench (SI frame)."""
        tau = self._tau
        tau[6:] = torques
        sample, joints = self._friction, self._physical_of_plant
        if sample is not None and sample.coulomb.any():
            # Coulomb friction opposes the velocity the step would reach without it (so
            # that it brings a joint to rest, never past it): a first solve without it.
            a, _ = self._solve(q, v, tau)
            inertia = np.diag(pin.crba(self.plant_model, self.plant_data, q))[6:]
            tau = tau.copy()
            tau[6:] -= friction(sample, (v[6:] + a[6:] * self._dt)[joints], inertia[joints],
                                self._dt)[self._plant_of_physical]
        elif sample is not None and sample.viscous.any():
            tau[6:] -= (sample.viscous * v[6:][joints])[self._plant_of_physical]
        return self._solve(q, v, tau)

    def _solve(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
               ) -> tuple[np.ndarray, list[np.ndarray]]:
        if not self.anchors:
            return pin.aba(self.plant_model, self.plant_data, q, v, tau).copy(), []
        a = pin.constraintDynamics(self.plant_model, self.plant_data, q, v, tau,
                                   self.constraints, self.constraint_data, self._settings)
        forces = self.plant_data.lambda_c
        return a.copy(), [forces[6 * k:6 * k + 6].copy() for k in range(len(self.anchors))]

    def plant_grasps(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> list[np.ndarray]:
        """The grasp wrenches on the plant at q, v, a (as ``control_grasps``)."""
        if not self.payloads:
            return []
        model, data = self.plant_model, self.plant_data
        pin.forwardKinematics(model, data, q, v, a)
        found = []
        for joint, inertia, si in self._held:
            gravity = data.oMi[joint].rotation.T @ model.gravity.linear
            acceleration = pin.Motion(data.a[joint].linear - gravity, data.a[joint].angular)
            found.append(_held_wrench(joint, inertia, si, data.v[joint], acceleration))
        return found


def _held_wrench(joint: int, inertia: pin.Inertia, si: pin.SE3, velocity: pin.Motion,
                 acceleration: pin.Motion) -> np.ndarray:
    force = inertia * acceleration + velocity.cross(inertia * velocity)
    return si.actInv(force).vector


def project_on_anchor(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray,
                      frame: int, pose: pin.SE3) -> None:
    """Put the base where a rigid latch holds the SI ``frame``: that SI exactly at ``pose``
    and at rest (in place). The integration only approaches it."""
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacement(model, data, frame)
    base_si = data.oMi[1].actInv(data.oMf[frame])
    velocity = pin.getFrameVelocity(model, data, frame, LOCAL)
    q[:7] = pin.SE3ToXYZQUAT(pose * base_si.inverse())
    v[:6] -= base_si.act(velocity).vector
