"""Validation by simulation: the whole plan on the validator's own free-floating plant,
held by rigid constraints at its latched SIs, under a joint controller, with the latch
commands replayed against the latch graph and every constraint checked.

The controller tracks the reference with PID plus inverse-dynamics feed-forward (computed
torque, on the validator's nominal model, taking a latched SI as its fixed base: the one
that stays latched longest); its torques are saturated at the drives' limits. The integral
term (``ki``, with anti-windup at the drives' limits) takes out the sag of a plant heavier
than the model; when the base moves to another SI while both hold, the feed-forward is
blended from the old base's model to the new one's over ``transfer_time`` (bumpless
transfer). The plant integrates the
constrained forward dynamics at ``rate`` (velocities by Euler, positions by the trapezoidal
rule: exact for a step's constant acceleration), and its constraint forces are the SI loads. Where the controller's torques are within the limits, the models are
equal and one SI holds the robot, forward dynamics of those torques gives back the
controller's accelerations exactly, so it is not run again. A stretch where the reference
stands still and the simulated robot is stationary (joint and base velocities below 1e-9,
accelerations below 1e-6) is a fixed point: it is copied, not integrated again.

Independent of the planner: nothing here uses the planner's search, motion or physics;
from locoman_planner it takes error codes and scene data only.
Units: s, rad, rad/s, rad/s^2, N m, N, m.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.model.scene import Scene
from locoman_validator.checks import (COLLISION, SELF_COLLISION, TRACKING_ERROR, JointLimits,
                                      Recorder, Violation, check_joints, check_loads,
                                      check_torques, check_tracking, check_trajectory)
from locoman_validator.geometry import GeometryContext, RobotGeometry
from locoman_validator.inputs import LatchCommand, PlanInput, ValidationOptions, check_plan
from locoman_validator.plant import LOCAL, Payload, RobotPlant, Stage, project_on_anchor
from locoman_validator.reference import tracked_reference
from locoman_validator.robustness import Robustness, robustness
from locoman_validator.world import Replay, World

__all__ = ["LatchCommand", "PlanInput", "Report", "Robustness", "ValidationOptions", "Validator",
           "Violation"]

CHUNK = 20000  # simulation steps checked at once (bounds the memory of a long plan)
STILL_VELOCITY, STILL_ACCELERATION = 1e-9, 1e-6  # a stationary robot, for the fixed point
RUNAWAY = 50.0  # rad/s or m/s: the simulation has diverged


@dataclass
class Report:
    violations: list[Violation] = field(default_factory=list)
    max_torque_ratio: float = 0.0
    max_wrench_ratio: float = 0.0
    max_velocity_ratio: float = 0.0
    max_acceleration_ratio: float = 0.0
    min_clearance: float = float("inf")  # m, the arm's (see GeometryContext.clearance)
    clearance_pair: str = ""
    simulated_duration: float = 0.0
    tolerances: dict[str, float] = field(default_factory=dict)
    profile_times: list[float] = field(default_factory=list)  # when asked, every 10 ms
    positions: list[np.ndarray] = field(default_factory=list)  # physical order, rad
    velocities: list[np.ndarray] = field(default_factory=list)
    torques: list[np.ndarray] = field(default_factory=list)  # applied, N m
    wrenches: list[tuple[float, str, np.ndarray]] = field(default_factory=list)  # (t, SI, [f, m])

    @property
    def valid(self) -> bool:
        return not self.violations


class Validator:
    """Checks plans in one scene; the plant and its collision model are built once."""

    def __init__(self, scene: Scene, options: ValidationOptions) -> None:
        self.scene, self.options = scene, options
        config = scene.robot.config
        names = list(scene.robot.joint_names)
        interface_links = {ee.id: ee.interface_link for ee in config.end_effectors.values()}
        self.nominal = RobotPlant(config.urdf, names, interface_links, scene.gravity)
        self.actual = self.nominal if options.model_uncertainty == 0 else RobotPlant(
            config.urdf, names, interface_links, scene.gravity, 1.0 + options.model_uncertainty)
        home = np.array([config.home.get(n, 0.0) for n in names])
        self.geometry = RobotGeometry(self.nominal, home, options.contact_penetration)
        default = config.acceleration_limits["*"]
        self.limits = JointLimits(names, self.nominal.lower, self.nominal.upper,
                                  self.nominal.velocity_limit,
                                  np.array([config.acceleration_limits.get(n, default)
                                            for n in names]), self.nominal.effort_limit)
        self.si_limits = {ee.id: config.si_limits[ee.si_type]
                          for ee in config.end_effectors.values()}

    # --- the plan -------------------------------------------------------------------

    def validate(self, plan: PlanInput, profiles: bool = False,
                 should_stop=None) -> Outcome[Report]:
        """Simulate ``plan`` and report every constraint it breaks; INVALID_GOAL when it
        cannot be simulated, CANCELED when ``should_stop()`` turns true."""
        options = self.options
        checked = check_plan(self.scene, plan, options)
        if not checked.ok:
            return checked
        if len(plan.t) == 1:
            plan = held_one_period(plan, 1.0 / options.rate)
        order = [plan.joint_names.index(n) for n in self.limits.names]
        plan = copy.copy(plan)
        plan.q = np.asarray(plan.q, dtype=float)[:, order]
        plan.v = None if plan.v is None or np.shape(plan.v) != plan.q.shape \
            else np.asarray(plan.v, dtype=float)[:, order]
        plan.a = None if plan.a is None or np.shape(plan.a) != plan.q.shape \
            else np.asarray(plan.a, dtype=float)[:, order]
        recorder = Recorder()
        report = Report(tolerances=options.tolerances())
        if not check_trajectory(recorder, self.limits.names, plan.t, plan.q, plan.v, plan.a,
                                self.limits.velocity):
            report.violations = recorder.violations()
            return Outcome.success(report)
        v_ref = plan.v if plan.v is not None else np.gradient(plan.q, plan.t, axis=0)
        a_ref = plan.a if plan.a is not None else np.gradient(v_ref, plan.t, axis=0)
        check_joints(recorder, self.limits, plan.t, plan.q, v_ref, a_ref, options, commanded=True)
        run = _Run(self, plan, v_ref, a_ref, recorder, report, profiles, should_stop)
        outcome = run.simulate()
        if not outcome.ok:
            return outcome
        report.violations = recorder.violations()
        return Outcome.success(report)

    def robustness(self, plan: PlanInput, should_stop=None) -> Outcome[Robustness]:
        """The largest model uncertainty (fraction, to 0.005, in [0, 0.5]) under which
        ``plan`` stays valid and the limit that binds first: see ``robustness.py``."""
        return robustness(self, plan, should_stop)


def held_one_period(plan: PlanInput, period: float) -> PlanInput:
    """A plan of one point (the empty plan of a goal already met: its start at 0 s) as
    that point held for one control ``period`` (s): what the robot does while it runs, so
    every check of a rest applies to it (limits, collisions, torques and SI loads of
    holding still, grounding, the start). Velocities and accelerations given are kept: a
    point that claims to move is not at rest, and the checks say so."""
    held = copy.copy(plan)
    held.t = np.array([0.0, period])
    held.q = np.repeat(np.asarray(plan.q, dtype=float), 2, axis=0)
    held.v = None if plan.v is None else np.repeat(np.asarray(plan.v, dtype=float), 2, axis=0)
    held.a = None if plan.a is None else np.repeat(np.asarray(plan.a, dtype=float), 2, axis=0)
    return held


class _Run:
    """One simulation of one plan (scratch state of ``Validator.validate``)."""

    def __init__(self, validator: Validator, plan: PlanInput, v_ref: np.ndarray,
                 a_ref: np.ndarray, recorder: Recorder, report: Report, profiles: bool,
                 should_stop) -> None:
        self.v = validator
        self.scene, self.options = validator.scene, validator.options
        self.plan, self.v_ref, self.a_ref = plan, v_ref, a_ref
        self.recorder, self.report = recorder, report
        self.profiles, self.should_stop = profiles, should_stop
        self.replay = Replay(self.scene, validator.nominal, plan, v_ref, self.options, recorder)
        # The last step of a segment (physical order): the torques applied, the PD part of
        # the acceleration asked for, and each anchored SI's load, for ``hand_over``.
        self.last: dict | None = None
        self.integral_old = np.zeros(len(validator.limits.names))
        # The controller's integral of the joint position errors (rad s, physical order),
        # carried across chunks and latch states.
        self.integral = np.zeros(len(validator.limits.names))
        self.transfer_start = 0.0  # s: when the transfer of the current stage began

    # --- the simulation -----------------------------------------------------------------

    def stage(self, world: World) -> tuple[Stage, GeometryContext]:
        scene = self.scene
        payloads = tuple(Payload(ee, o, pin.Inertia(scene.objects[o].mass, np.zeros(3),
                                                    scene.objects[o].inertia), in_si)
                         for o, (ee, in_si) in sorted(world.carried.items()))
        stage = Stage(self.v.nominal, self.v.actual, payloads, world.anchors,
                      world.controller, world.transfer[0] if world.transfer else None)
        return stage, GeometryContext(self.v.geometry, scene, world.fixed, world.carried)

    def simulate(self) -> Outcome[None]:
        plan, report = self.plan, self.report
        world, q = self.replay.start()
        v = np.zeros(self.v.nominal.model.nv)
        if self.v.actual is not self.v.nominal:
            q, v = self.settle_start(world, q, v)
        events = sorted(plan.latches, key=lambda e: e.time)
        boundaries = sorted({e.time for e in events} | {float(plan.t[-1])})
        begin, anchored, base = 0.0, [], world.controller.interface
        carried, previous = set(world.carried), None
        for boundary in boundaries:
            if self.should_stop is not None and self.should_stop():
                return Outcome.failure(ErrorCode.CANCELED, "Validation was canceled.")
            if boundary > begin:
                self.replay.check_closed_chain(world, begin, boundary)
                stage, geometry = self.stage(world)
                self.transfer_start = world.transfer[1] if world.transfer else 0.0
                if self.last is not None and self.options.ki > 0:
                    if world.controller.interface != base:
                        # A new base: what the integral learnt is the old base's model's
                        # error (its torques hold the robot from the other end), so the new
                        # one starts from 0; the old base's model keeps it for its share of
                        # the blend.
                        self.integral_old = self.integral
                        self.integral = np.zeros_like(self.integral)
                    else:
                        # The same base, its model changed (a payload taken or left): the
                        # integral's torque goes on, re-expressed in the new model.
                        self.integral = self.carried_integral(stage, q)
                released = [a for a in anchored if a not in {b.interface for b in world.anchors}
                            and a not in world.graph.mate]
                # Objects taken off their supports: their weight goes to the drives where
                # one SI holds the robot (in a closed chain the constraints share it out,
                # and the integral holds, as in ``free_steps``).
                taken = previous is not None and bool(set(world.carried) - carried) \
                    and len(stage.anchors) == 1
                if (released or taken) and world.grounded and self.last is not None \
                        and self.options.ki > 0 and self.options.transfer_time > 0:
                    self.hand_over(stage, q, v, self.released_load(stage, q, released)
                                   + (self.taken_load(stage, previous, q) if taken else 0.0))
                self.last, previous, carried = None, stage, set(world.carried)
                q, v, ok = self.segment(stage, geometry, world, q, v, begin, boundary)
                if self.should_stop is not None and self.should_stop():
                    return Outcome.failure(ErrorCode.CANCELED, "Validation was canceled.")
                report.simulated_duration = boundary
                if not ok or not world.grounded:
                    return Outcome.success(None)
            begin, base = boundary, world.controller.interface
            anchored = [a.interface for a in world.anchors]
            for event in [e for e in events if e.time == boundary]:
                world = self.replay.apply(world, q, v, event)
        return Outcome.success(None)

    def carried_integral(self, stage: Stage, q: np.ndarray) -> np.ndarray:
        """The integral (physical order) whose torque on ``stage``'s controller model at the
        plant's q is the one the last segment ended with (``last``)."""
        qr = q[7:][stage.plant_of_rooted]
        torque = self.last["integral_torque"][stage.rooted.physical_of_model]
        z = np.linalg.solve(stage.inertia(qr), torque) / self.options.ki
        return z[stage.rooted.model_of_physical]

    def released_load(self, stage: Stage, q: np.ndarray, released: list[str]) -> np.ndarray:
        """The generalized force (plant order) that the SIs ``released`` from the structure
        carried at the end of the last segment (``last``): what their release leaves to
        the drives and the SIs still latched."""
        model, data, actual = stage.plant_model, stage.plant_data, self.v.actual
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return sum((pin.getFrameJacobian(model, data, actual.si_frame[ee], LOCAL).T
                    @ self.last["loads"][ee] for ee in released), np.zeros(model.nv))

    def taken_load(self, stage: Stage, previous: Stage, q: np.ndarray) -> np.ndarray:
        """The generalized force (plant order) of the weight of the objects the robot
        took off their supports (carried in ``stage``, not in ``previous``), at q: what
        their release from the support leaves to the drives, as a grasp's force sensor
        measures it."""
        return (pin.computeGeneralizedGravity(stage.plant_model, stage.plant_data, q)
                - pin.computeGeneralizedGravity(previous.plant_model, previous.plant_data, q))

    def hand_over(self, stage: Stage, q: np.ndarray, v: np.ndarray, carried: np.ndarray
                  ) -> None:
        """Bumpless release: an SI that lets go of the structure (``released_load``), or
        of an object now carried (``taken_load``), leaves a load to the drives in one
        control period, and a plant heavier than the model (whose excess the released SI
        carried, unseen by the joints) would drop. As a controller releasing a latch does
        with the load it measures on it, the integral is set so that the torques right
        after the release are those before it plus that load (``carried``, a generalized
        force in plant order), with the SIs still latched taking the rest: the joint
        accelerations do not jump. With the model exact and the load moved off by the
        transfer (or a payload's weight the model knows), that change is what the
        feed-forward gives already, and the integral stays as it is."""
        model, actual = stage.plant_model, self.v.actual
        pin.computeJointJacobians(model, stage.plant_data, q)
        pin.updateFramePlacements(model, stage.plant_data)

        def jacobian(interface: str) -> np.ndarray:
            return pin.getFrameJacobian(model, stage.plant_data, actual.si_frame[interface],
                                        LOCAL)

        nv, nj = model.nv, model.nv - 6
        # The generalized force taken over (M a + h = S^T tau + sum J^T lambda), shared by
        # the joints (S^T) and the SIs still latched, least squares.
        actuation = np.zeros((nv, nj))
        actuation[6:] = np.eye(nj)
        columns = np.hstack([actuation] + [jacobian(a.interface).T for a in stage.anchors])
        change = np.linalg.lstsq(columns, carried, rcond=None)[0][:nj]  # plant order
        to_rooted, to_physical = stage.rooted.physical_of_model, stage.rooted.model_of_physical
        wanted = self.last["tau"][to_rooted] + change[stage.plant_of_rooted]
        qr, vr = q[7:][stage.plant_of_rooted], v[6:][stage.plant_of_rooted]
        z = self.integral[to_rooted]
        tau, _ = stage.control(qr, vr, self.last["a_pd"][to_rooted] + self.options.ki * z)
        z = z + np.linalg.solve(stage.inertia(qr), wanted - tau) / self.options.ki
        self.integral = z[to_physical]

    def settle_start(self, world: World, q: np.ndarray, v: np.ndarray, longest: float = 10.0
                     ) -> tuple[np.ndarray, np.ndarray]:
        """A plant that differs from the controller's model does not stand still where the
        model would: before the plan starts, let it settle under the controller holding the
        first point (up to ``longest`` s, unrecorded), as the real robot has settled before
        it is sent a plan."""
        stage, _ = self.stage(world)
        options, dt = self.options, 1.0 / self.options.rate
        to_rooted, to_plant = stage.plant_of_rooted, stage.rooted_of_plant
        target = q[7:][to_rooted].copy()
        effort = self.v.limits.effort[stage.rooted.physical_of_model]
        z = np.zeros(len(target))  # the integral, rooted order
        for k in range(int(longest * options.rate)):
            if k % 100 == 0:
                project_on_anchor(stage.plant_model, stage.plant_data, q, v,
                                  stage.si_frames[0], stage.anchors[0].pose)
            qr, vr = q[7:][to_rooted], v[6:][to_rooted]
            error = target - qr
            tau, _ = stage.control(qr, vr, options.kp * error - options.kd * vr + options.ki * z)
            acceleration, _ = stage.forward(q, v, np.clip(tau, -effort, effort)[to_plant])
            if np.abs(v).max() < STILL_VELOCITY \
                    and np.abs(acceleration).max() < STILL_ACCELERATION \
                    and options.ki * np.abs(error).max() < STILL_ACCELERATION:
                break
            z += _integrable(error, tau, effort) * dt
            v_next = v + acceleration * dt
            q = pin.integrate(stage.plant_model, q, (v + v_next) * dt / 2)
            v = v_next
        self.integral = z[stage.rooted.model_of_physical]
        return q, v

    def segment(self, stage: Stage, geometry: GeometryContext, world: World, q: np.ndarray,
                v: np.ndarray, begin: float, end: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """Simulate from ``begin`` to ``end`` (plan time) in one latch state."""
        options = self.options
        dt = 1.0 / options.rate
        times = np.arange(begin, end - 1e-12, dt)
        for start in range(0, len(times), CHUNK):
            if start and self.should_stop is not None and self.should_stop():
                return q, v, False  # simulate() sees the stop and answers CANCELED
            q, v, ok = self.chunk(stage, geometry, world, q, v, times[start:start + CHUNK], dt)
            if not ok:
                return q, v, False
        return q, v, True

    def chunk(self, stage: Stage, geometry: GeometryContext, world: World, q: np.ndarray,
              v: np.ndarray, times: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """Simulate the steps at ``times`` from the plant state q, v, then check them."""
        options = self.options
        count = len(times)
        # The reference at each step and one step on: the controller asks for the step's
        # average acceleration, which meets the reference velocity at the step's end even
        # where the plan's acceleration switches inside the step.
        ahead = np.append(times, times[-1] + dt)
        q_refs, v_refs, _, still = tracked_reference(self.plan.t, self.plan.q, self.v_ref,
                                                     self.a_ref, np.minimum(ahead, self.plan.t[-1]))
        to_rooted = stage.rooted.physical_of_model
        q_refs, v_refs = q_refs[:, to_rooted], v_refs[:, to_rooted]
        a_refs = np.diff(v_refs, axis=0) / dt
        reference = a_refs + options.kp * q_refs[:-1] + options.kd * v_refs[:-1]
        targets = q_refs[:-1]  # what the integral integrates the error to
        # The share of the new base's feed-forward at each step (the old base's is the rest).
        blend = None
        if stage.previous is not None:
            blend = _smoothstep((times - self.transfer_start) / options.transfer_time)
        # still_until[k]: the last step m such that the reference stands still over every
        # step from k to m (still[k] is about the step from times[k] to times[k] + dt).
        still_until = np.arange(count)
        for k in range(count - 2, -1, -1):
            if still[k] and still[k + 1]:
                still_until[k] = still_until[k + 1]
        steps = _Steps(count, stage)
        effort = self.v.limits.effort[to_rooted]
        to_physical = stage.rooted.model_of_physical
        z = self.integral[to_rooted]
        first, free = 0, not stage.exact  # the first step on the free-floating plant
        if stage.exact:
            # The plant is the controller's tree held at its base SI: integrate its joints.
            # If a drive turns out to saturate, the steps from there are simulated again on
            # the free-floating plant, under the torques the drives give.
            qr, vr = q[7:][stage.plant_of_rooted], v[6:][stage.plant_of_rooted]
            done, qr, vr, z_held = self.held_steps(stage, steps, qr, vr, reference, targets,
                                                   still_until, z, dt)
            saturated = np.nonzero((np.abs(steps.tau[:done]) > effort).any(axis=1))[0]
            if len(saturated):
                first, free = int(saturated[0]), True
                qr, vr, z = steps.q[first], steps.v[first], steps.z[first].copy()
            else:
                first, z = done, z_held  # all of them, or up to where it ran away
            q, v = self.v.nominal.held_state(qr[to_physical], vr[to_physical], stage.anchors[0])
        steps.held = done = first
        if free:
            done, q, v, z = self.free_steps(stage, steps, q, v, reference, targets, still_until,
                                            effort, dt, first, z, blend,
                                            self.integral_old[to_rooted])
        self.integral = z[to_physical]
        if done:
            k = done - 1
            self.last = {"tau": np.clip(steps.tau[k], -effort, effort)[to_physical],
                         "a_pd": (reference[k] - options.kp * steps.q[k]
                                  - options.kd * steps.v[k])[to_physical],
                         "loads": {a.interface: steps.anchor[k, i].copy()
                                   for i, a in enumerate(stage.anchors)},
                         "integral_torque": (stage.inertia(steps.q[k]) @ (options.ki * z)
                                             )[to_physical]}
        ok = done == count
        if not ok:
            self.recorder.add(TRACKING_ERROR, float(times[done - 1]), "robot", float("inf"),
                              options.tracking_tolerance,
                              "The simulated robot runs away from the plan (its drives cannot "
                              "hold it); the simulation stops here.")
        self.record(stage, geometry, world, times[:done], steps, done, effort)
        return q, v, ok

    def held_steps(self, stage: Stage, steps: _Steps, q: np.ndarray, v: np.ndarray,
                   reference: np.ndarray, targets: np.ndarray, still_until: np.ndarray,
                   z: np.ndarray, dt: float) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The robot held at the controller's base SI, with the controller's model: the
        joints do what the controller asks (rooted order). Returns how many steps ran
        (fewer when the simulation runs away), the joint state and the integral after
        them. (A drive that saturates sends the steps from there to ``free_steps``, so the
        integral's anti-windup does not apply here.)"""
        options = self.options
        kp, kd, ki, half_dt = options.kp, options.kd, options.ki, 0.5 * dt
        z = z.copy()
        Z = steps.z
        control, payloads = stage.control, stage.payloads
        check_every = max(1, int(round(options.collision_period * options.rate)))
        Q, V, A, T, L, G = steps.q, steps.v, steps.a, steps.tau, steps.anchor, steps.grasp
        count = len(reference)
        k = 0
        while k < count:
            Q[k], V[k], Z[k] = q, v, z
            error = targets[k] - q
            a = reference[k] - kp * q - kd * v + ki * z
            T[k], L[k, 0] = control(q, v, a)
            A[k] = a
            if payloads:
                G[k] = stage.control_grasps()
            end = still_until[k]
            if end > k and np.abs(v).max() < STILL_VELOCITY \
                    and np.abs(a).max() < STILL_ACCELERATION \
                    and ki * np.abs(error).max() * (end - k + 1) * dt < STILL_ACCELERATION:
                # A stationary robot on a still reference stays where it is (and so does
                # the integral, to within a change of the acceleration below the bound).
                rows = slice(k + 1, end + 1)
                Q[rows], V[rows], A[rows], T[rows], L[rows], G[rows] = q, v, a, T[k], L[k], G[k]
                Z[rows] = z
                z = z + error * (end - k + 1) * dt
                k = end + 1
                continue
            z = z + error * dt
            # Trapezoidal positions: exact for the constant acceleration of one step.
            v_next = v + a * dt
            q = q + (v + v_next) * half_dt
            v = v_next
            if k % check_every == 0 and not np.abs(v).max() <= RUNAWAY:  # NaN fails too
                return k + 1, q, v, z
            k += 1
        return count, q, v, z

    def free_steps(self, stage: Stage, steps: _Steps, q: np.ndarray, v: np.ndarray,
                   reference: np.ndarray, targets: np.ndarray, still_until: np.ndarray,
                   effort: np.ndarray, dt: float, first: int, z: np.ndarray,
                   blend: np.ndarray | None, z_old: np.ndarray
                   ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """The free-floating plant under constraints, from step ``first`` (plant state;
        recorded in rooted order), from the integral ``z`` (rooted order); ``blend``: the
        new base's share of the feed-forward at each step during a transfer, the old base's
        model asking with the integral ``z_old`` it had at the transfer. Returns the
        steps that ran, the state and the integral after them."""
        options = self.options
        kp, kd, ki, half_dt = options.kp, options.kd, options.ki, 0.5 * dt
        z = z.copy()
        Z = steps.z
        model, control, forward = stage.plant_model, stage.control, stage.forward
        # Rooted-order vectors from plant-order ones, and back.
        to_rooted, to_plant = stage.plant_of_rooted, stage.rooted_of_plant
        check_every = max(1, int(round(options.collision_period * options.rate)))
        project_every = max(1, int(round(options.clearance_period * options.rate)))
        primary = stage.anchors[0] if stage.anchors else None
        Q, V, A, T, L, G = steps.q, steps.v, steps.a, steps.tau, steps.anchor, steps.grasp
        F = steps.free_q
        # In a closed chain (two SIs or more on the structure) a joint's position error is
        # the chain's geometry the constraints hold (within the latches' capture range), not
        # a load the model misses: the integral holds, or it would wind up against them.
        integrating = 1.0 if len(stage.anchors) == 1 else 0.0
        count = len(reference)
        k = first
        while k < count:
            qr, vr = q[7:][to_rooted], v[6:][to_rooted]
            Q[k], V[k], F[k], Z[k] = qr, vr, q, z
            error = targets[k] - qr
            pd = reference[k] - kp * qr - kd * vr
            tau, _ = control(qr, vr, pd + ki * z)
            share = 1.0 if blend is None else blend[k]
            if share < 1.0:
                old = stage.control_previous(qr, vr, pd + ki * z_old)
                tau = old + share * (tau - old)
            T[k] = tau
            acceleration, wrenches = forward(q, v, np.clip(tau, -effort, effort)[to_plant])
            A[k] = acceleration[6:][to_rooted]
            for i, w in enumerate(wrenches):
                L[k, i] = w
            if stage.payloads:
                G[k] = stage.plant_grasps(q, v, acceleration)
            end = still_until[k]
            if blend is not None and blend[k] < 1.0:
                end = k  # the torques change during a transfer: no fixed point
            if end > k and np.abs(v).max() < STILL_VELOCITY \
                    and np.abs(acceleration).max() < STILL_ACCELERATION \
                    and (np.abs(tau) <= effort).all() \
                    and ki * np.abs(error).max() * (end - k + 1) * dt < STILL_ACCELERATION:
                rows = slice(k + 1, end + 1)
                Q[rows], V[rows], A[rows], T[rows], L[rows], G[rows] = \
                    qr, vr, A[k], tau, L[k], G[k]
                F[rows], Z[rows] = q, z
                z = z + integrating * error * (end - k + 1) * dt
                k = end + 1
                continue
            z = z + integrating * _integrable(error, tau, effort) * dt
            v_next = v + acceleration * dt
            q = pin.integrate(model, q, (v + v_next) * half_dt)
            v = v_next
            if k % check_every == 0 and not np.abs(v).max() <= RUNAWAY:
                return k + 1, q, v, z
            if primary is not None and k % project_every == 0:
                project_on_anchor(model, stage.plant_data, q, v,
                                  stage.si_frames[0], primary.pose)
            k += 1
        return count, q, v, z

    def record(self, stage: Stage, geometry: GeometryContext, world: World,
               times: np.ndarray, steps: _Steps, count: int, effort: np.ndarray) -> None:
        """Collisions, clearance, profiles and limits over the simulated steps."""
        options, plant = self.options, self.v.nominal
        check_every = max(1, int(round(options.collision_period * options.rate)))
        clearance_every = max(1, int(round(options.clearance_period * options.rate)))
        to_physical = stage.rooted.model_of_physical
        previous = None
        for k in range(0, count, check_every):
            if previous is not None and np.array_equal(steps.q[k], previous):
                continue  # the same state as the last check
            previous = steps.q[k]
            if k < steps.held:
                q, _ = plant.held_state(steps.q[k][to_physical], steps.v[k][to_physical],
                                        stage.anchors[0])
            else:
                q = steps.free_q[k]
            self.collisions(geometry, q, float(times[k]))
            if k % clearance_every == 0:
                self.clearance(geometry, q)
        if self.profiles:
            for k in range(0, count, max(1, int(round(0.01 * options.rate)))):
                self.profile(stage, world, float(times[k]), steps, k, effort)
        self.check(stage, world, times, steps.q[:count][:, to_physical],
                   steps.v[:count][:, to_physical], steps.a[:count][:, to_physical],
                   steps.tau[:count][:, to_physical], steps.anchor[:count], steps.grasp[:count])

    def check(self, stage, world, times, qs, vs, accs, taus, anchor_loads, grasp_loads) -> None:
        """Every limit over a simulated stretch (joint vectors in physical order)."""
        options, report, recorder, limits = self.options, self.report, self.recorder, self.v.limits
        q_refs = tracked_reference(self.plan.t, self.plan.q, self.v_ref, self.a_ref, times)[0]
        velocity, acceleration = check_joints(recorder, limits, times, qs, vs, accs, options,
                                              commanded=False)
        report.max_velocity_ratio = max(report.max_velocity_ratio, velocity)
        report.max_acceleration_ratio = max(report.max_acceleration_ratio, acceleration)
        report.max_torque_ratio = max(report.max_torque_ratio,
                                      check_torques(recorder, limits, times, taus, options))
        check_tracking(recorder, limits.names, times, qs, q_refs, options.tracking_tolerance)
        loaded = [(self.load_subject(world, anchor.interface), self.v.si_limits[anchor.interface],
                   anchor_loads[:, i]) for i, anchor in enumerate(stage.anchors)]
        loaded += [(f"{p.end_effector}|{self.grasp_interface(world, p)}",
                    self.v.si_limits[p.end_effector], grasp_loads[:, i])
                   for i, p in enumerate(stage.payloads)]
        for subject, limits_si, loads in loaded:
            worst = check_loads(recorder, times, loads, limits_si, subject, options.wrench_tolerance)
            report.max_wrench_ratio = max(report.max_wrench_ratio, worst)

    def load_subject(self, world: World, ee: str) -> str:
        mate = world.graph.mate.get(ee, ("",))[0]
        return ee if mate in self.scene.supports or not mate else f"{ee}|{mate}"

    def grasp_interface(self, world: World, payload: Payload) -> str:
        return world.graph.mate.get(payload.end_effector, (payload.object_id,))[0]

    def collisions(self, geometry: GeometryContext, q: np.ndarray, time: float) -> None:
        for a, b, self_collision in geometry.colliding_pairs(q):
            self.recorder.add(SELF_COLLISION if self_collision else COLLISION, time, f"{a}|{b}",
                              0.0, 0.0, f"{a} and {b} intersect.")

    def clearance(self, geometry: GeometryContext, q: np.ndarray) -> None:
        distance, pair = geometry.clearance(q)
        if distance < self.report.min_clearance:
            self.report.min_clearance, self.report.clearance_pair = distance, pair

    def profile(self, stage: Stage, world: World, time: float, steps: _Steps, k: int,
                effort: np.ndarray) -> None:
        report, to_physical = self.report, stage.rooted.model_of_physical
        report.profile_times.append(time)
        report.positions.append(steps.q[k][to_physical])
        report.velocities.append(steps.v[k][to_physical])
        report.torques.append(np.clip(steps.tau[k], -effort, effort)[to_physical])
        for i, anchor in enumerate(stage.anchors):
            report.wrenches.append((time, self.load_subject(world, anchor.interface),
                                    steps.anchor[k, i].copy()))
        for i, payload in enumerate(stage.payloads):
            report.wrenches.append((time, f"{payload.end_effector}|"
                                    f"{self.grasp_interface(world, payload)}",
                                    steps.grasp[k, i].copy()))


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 before 0, 1 after 1, 3x^2 - 2x^3 between: a blend with no jump in its rate."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _integrable(error: np.ndarray, tau: np.ndarray, effort: np.ndarray) -> np.ndarray:
    """The part of the position ``error`` the integral may take in (anti-windup): none on
    a joint whose drive saturates (asked more than ``effort``) in the direction the error
    would push the integral."""
    return np.where((np.abs(tau) > effort) & (error * tau > 0), 0.0, error)


class _Steps:
    """What the simulation records at each step of a chunk: joint vectors in the
    controller's rooted order; plant states for the steps past ``held``."""

    def __init__(self, count: int, stage: Stage) -> None:
        nj = stage.plant_model.nv - 6
        self.q, self.v, self.a, self.tau = (np.empty((count, nj)) for _ in range(4))
        self.anchor = np.zeros((count, len(stage.anchors), 6))
        self.grasp = np.zeros((count, len(stage.payloads), 6))
        self.free_q = np.empty((count, stage.plant_model.nq))
        self.z = np.empty((count, nj))  # the controller's integral before each step
        self.held = count  # steps before this one ran on the held model


