"""One simulation of a checked plan on the validator's plant, stage by stage: between
latch commands the latch state (anchors, payloads, the controller's base) is fixed and the
plant is integrated in chunks (``stepping``) and checked (``report``); at a command the
world changes (``world.Replay``) and the controller hands over: a new base's feed-forward
blended in over ``transfer_time``, the integral carried or set so that a released SI's
load passes to the drives without a jump. Joint vectors in physical order unless named
rooted (the controller's) or plant order; units: s, rad, N m, N.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_validator.checks import TRACKING_ERROR, Recorder
from locoman_validator.geometry import GeometryContext
from locoman_validator.inputs import PlanInput
from locoman_validator.plant import LOCAL, Payload, Stage
from locoman_validator.reference import tracked_reference
from locoman_validator.report import Report, ReportWriter, ValidatorModels
from locoman_validator.stepping import Sensing, Steps, free_steps, held_steps, settle
from locoman_validator.world import Replay, World

CHUNK = 20000  # simulation steps checked at once (bounds the memory of a long plan)


class Simulation:
    """One simulation of one plan (scratch state of ``Validator.validate``)."""

    def __init__(self, validator: ValidatorModels, plan: PlanInput, v_ref: np.ndarray,
                 a_ref: np.ndarray, recorder: Recorder, report: Report, profiles: bool,
                 should_stop) -> None:
        self.models = validator
        self.scene, self.options = validator.scene, validator.options
        self.plan, self.v_ref, self.a_ref = plan, v_ref, a_ref
        self.recorder, self.report, self.should_stop = recorder, report, should_stop
        self.writer = ReportWriter(validator, plan, v_ref, a_ref, recorder, report, profiles)
        self.replay = Replay(self.scene, validator.nominal, plan, v_ref, self.options, recorder)
        # The last step of a segment (physical order): the torques applied, the PD part of
        # the acceleration asked for, and each anchored SI's load, for ``hand_over``.
        self.last: dict | None = None
        self.integral_old = np.zeros(len(validator.limits.names))
        # The controller's integral of the joint position errors (rad s, physical order),
        # carried across chunks and latch states.
        self.integral = np.zeros(len(validator.limits.names))
        self.transfer_start = 0.0  # s: when the transfer of the current stage began
        sample = validator.actual.sample
        self.sensing = None if sample is None or (not sample.sensor_sigma and not sample.delay) \
            else Sensing(sample.sensor_sigma, sample.delay,
                         np.random.default_rng(sample.noise_seed))

    # --- the simulation -----------------------------------------------------------------

    def stage(self, world: World) -> tuple[Stage, GeometryContext]:
        scene = self.scene
        payloads = tuple(Payload(ee, o, pin.Inertia(scene.objects[o].mass, np.zeros(3),
                                                    scene.objects[o].inertia), in_si)
                         for o, (ee, in_si) in sorted(world.carried.items()))
        stage = Stage(self.models.nominal, self.models.actual, payloads, world.anchors,
                      world.controller, world.transfer[0] if world.transfer else None,
                      1.0 / self.options.rate)
        return stage, GeometryContext(self.models.geometry, scene, world.fixed, world.carried)

    def simulate(self) -> Outcome[None]:
        plan, report = self.plan, self.report
        world, q = self.replay.start()
        v = np.zeros(self.models.nominal.model.nv)
        if self.models.actual is not self.models.nominal:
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
                if self.sensing is not None:
                    # The controller that sends a latch command hands over in the same
                    # period: its delay applies within a latch state, not across it.
                    self.sensing.pending.clear()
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
        model, data, actual = stage.plant_model, stage.plant_data, self.models.actual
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
        model, actual = stage.plant_model, self.models.actual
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
        effort = self.models.limits.effort[stage.rooted.physical_of_model]
        q, v, z = settle(self.options, stage, effort, q, v, longest)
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
        steps = Steps(count, stage)
        effort = self.models.limits.effort[to_rooted]
        to_physical = stage.rooted.model_of_physical
        z = self.integral[to_rooted]
        first, free = 0, not stage.exact  # the first step on the free-floating plant
        if stage.exact:
            # The plant is the controller's tree held at its base SI: integrate its joints.
            # If a drive turns out to saturate, the steps from there are simulated again on
            # the free-floating plant, under the torques the drives give.
            qr, vr = q[7:][stage.plant_of_rooted], v[6:][stage.plant_of_rooted]
            done, qr, vr, z_held = held_steps(options, stage, steps, qr, vr, reference, targets,
                                              still_until, z, dt)
            saturated = np.nonzero((np.abs(steps.tau[:done]) > effort).any(axis=1))[0]
            if len(saturated):
                first, free = int(saturated[0]), True
                qr, vr, z = steps.q[first], steps.v[first], steps.z[first].copy()
            else:
                first, z = done, z_held  # all of them, or up to where it ran away
            q, v = self.models.nominal.held_state(qr[to_physical], vr[to_physical],
                                                  stage.anchors[0])
        steps.held = done = first
        if free:
            done, q, v, z = free_steps(options, stage, steps, q, v, reference, targets,
                                       still_until, effort, dt, first, z, blend,
                                       self.integral_old[to_rooted], self.sensing)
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
        self.writer.record(stage, geometry, world, times[:done], steps, done, effort)
        return q, v, ok


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 before 0, 1 after 1, 3x^2 - 2x^3 between: a blend with no jump in its rate."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)
