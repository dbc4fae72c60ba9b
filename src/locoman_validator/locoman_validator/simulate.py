"""Validation by simulation: forward dynamics (Pinocchio ABA) of a whole plan under a joint
controller, checked against every constraint along the simulated motion.

The controller tracks the plan's reference with PD plus inverse-dynamics feed-forward (a
computed-torque law: RNEA of the reference acceleration plus the PD correction), and its
torques are saturated at the drives' limits, as a real drive would. The model is the
robot rooted at whichever end effector is grounded; it switches at the latch commands,
and a grasped object becomes a payload of the end effector that holds it.

Independent of the planner: this module uses only the planner core's model layer.
Units: s, rad, rad/s, rad/s^2, N m, N. Joint vectors at this module's boundary are in the
robot's physical order.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.model.collision import CollisionModel
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.scene import Latch, Scene
from locoman_planner.model.spatial import mating_frame, rotation_index_of
from locoman_planner.model.state import ContactState, Grasp

# Violation codes, as locoman_msgs/Violation.
COLLISION, SELF_COLLISION, POSITION_LIMIT, VELOCITY_LIMIT, ACCELERATION_LIMIT = 1, 2, 3, 4, 5
TORQUE_LIMIT, WRENCH_LIMIT, TRACKING_ERROR, DISCONTINUITY, LATCH_MISMATCH = 6, 7, 8, 9, 10


@dataclass
class ValidationOptions:
    rate: float = 1000.0  # Hz of the simulation (the robots' joint control runs at 1 kHz)
    kp: float = 400.0  # 1/s^2: PD gains, on top of the inverse-dynamics feed-forward
    kd: float = 40.0  # 1/s
    tracking_tolerance: float = 0.02  # rad between simulated and reference joint positions
    collision_period: float = 0.01  # s between collision checks along the simulation
    latch_position_tolerance: float = 2e-3  # m: how far from its SI a latch may start
    latch_angle_tolerance: float = 0.02  # rad
    limit_tolerance: float = 5e-3  # relative slack on every limit: the controller's transients
    # ride a plan that runs at its limits a hair over them

    def __post_init__(self) -> None:
        if self.rate <= 0 or self.kp < 0 or self.kd < 0 or self.tracking_tolerance <= 0:
            raise ValueError("rate and tracking_tolerance must be > 0, gains >= 0")
        if self.collision_period <= 0 or self.latch_position_tolerance <= 0 \
                or self.latch_angle_tolerance <= 0:
            raise ValueError("collision_period and the latch tolerances must be > 0")


@dataclass
class LatchCommand:
    time: float
    interface_a: str
    interface_b: str
    rotation_index: int
    latch: bool


@dataclass
class PlanInput:
    """A plan as the validator reads it (physical joint order)."""
    joint_names: list[str]
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, joints)
    v: np.ndarray | None
    a: np.ndarray | None
    latches: list[LatchCommand]
    start: ContactState


@dataclass
class Violation:
    code: int
    time: float
    subject: str
    value: float
    limit: float
    message: str


@dataclass
class Report:
    violations: list[Violation] = field(default_factory=list)
    max_torque_ratio: float = 0.0
    max_wrench_ratio: float = 0.0
    simulated_duration: float = 0.0
    torque_times: list[float] = field(default_factory=list)  # profiles, when asked
    torques: list[np.ndarray] = field(default_factory=list)  # physical order, N m
    positions: list[np.ndarray] = field(default_factory=list)
    velocities: list[np.ndarray] = field(default_factory=list)
    wrench_interface: list[str] = field(default_factory=list)
    wrenches: list[pin.Force] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return not self.violations


class _Recorder:
    """Keeps the first time and the worst value of each (code, subject)."""

    def __init__(self) -> None:
        self.found: dict[tuple[int, str], Violation] = {}

    def add(self, code: int, time: float, subject: str, value: float, limit: float, what: str):
        key = (code, subject)
        if key not in self.found:
            self.found[key] = Violation(code, time, subject, value, limit, what)
        elif abs(value) > abs(self.found[key].value):
            first = self.found[key]
            self.found[key] = Violation(code, first.time, subject, value, limit, first.message)

    def violations(self) -> list[Violation]:
        return sorted(self.found.values(), key=lambda v: (v.time, v.code, v.subject))


def check_input(scene: Scene, plan: PlanInput, recorder: _Recorder) -> bool:
    """The trajectory's own consistency; False when it cannot be simulated at all."""
    robot = scene.robot
    if sorted(plan.joint_names) != sorted(robot.joint_names):
        recorder.add(DISCONTINUITY, 0.0, "joint_names", 0.0, 0.0,
                     f"The trajectory's joints are not {robot.name}'s ({', '.join(robot.joint_names)}).")
        return False
    n = len(plan.t)
    if n < 2 or plan.q.shape != (n, robot.nq):
        recorder.add(DISCONTINUITY, 0.0, "points", float(n), 2.0,
                     "The trajectory needs at least two points, each with every joint's position.")
        return False
    for name, array in (("velocities", plan.v), ("accelerations", plan.a)):
        if array is None or array.shape != plan.q.shape:
            recorder.add(DISCONTINUITY, 0.0, name, 0.0, 0.0,
                         f"Every trajectory point needs {name} for every joint.")
    steps = np.diff(plan.t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        recorder.add(DISCONTINUITY, float(plan.t[k + 1]), "time_from_start", float(steps[k]), 0.0,
                     f"Times must increase strictly; point {k + 1} is not after point {k}.")
        return False
    # A position step larger than the velocity limit allows over that interval is a jump.
    allowed = robot.velocity_limit[None, :] * steps[:, None] * 1.5 + 1e-6
    jumps = np.abs(np.diff(plan.q, axis=0)) > allowed
    for k, j in zip(*np.nonzero(jumps)):
        recorder.add(DISCONTINUITY, float(plan.t[k + 1]), robot.joint_names[j],
                     float(abs(plan.q[k + 1, j] - plan.q[k, j])), float(allowed[k, j]),
                     f"{robot.joint_names[j]} jumps between points {k} and {k + 1}.")
    return True


def validate(scene: Scene, plan: PlanInput, options: ValidationOptions,
             profiles: bool = False, should_stop=None) -> Outcome[Report]:
    """Simulate ``plan`` and report every constraint it breaks."""
    robot = scene.robot
    recorder = _Recorder()
    report = Report()
    order = [plan.joint_names.index(n) for n in robot.joint_names] \
        if sorted(plan.joint_names) == sorted(robot.joint_names) else None
    if order is not None:
        plan = copy.copy(plan)
        plan.q = plan.q[:, order]
        plan.v = plan.v[:, order] if plan.v is not None and plan.v.shape == plan.q.shape else None
        plan.a = plan.a[:, order] if plan.a is not None and plan.a.shape == plan.q.shape else None
        plan.joint_names = list(robot.joint_names)
    if not check_input(scene, plan, recorder):
        report.violations = recorder.violations()
        return Outcome.success(report)
    v_ref_all = plan.v if plan.v is not None else np.gradient(plan.q, plan.t, axis=0)
    a_ref_all = plan.a if plan.a is not None else np.gradient(v_ref_all, plan.t, axis=0)
    dt = 1.0 / options.rate
    state = copy.deepcopy(plan.start)
    latched: dict[str, tuple[str, int]] = {state.grounded_end_effector: (state.base_support,
                                                                        state.base_rotation_index)}
    pending: dict[str, Grasp] = {}  # grasped objects still latched to their support
    events = sorted(plan.latches, key=lambda e: e.time)
    segment_start = 0.0
    q, v = plan.q[0].copy(), np.zeros(robot.nq)
    collision_models: dict[str, CollisionModel] = {}
    check_every = max(1, int(round(options.collision_period * options.rate)))
    for boundary in [e.time for e in events] + [float(plan.t[-1])]:
        if should_stop is not None and should_stop():
            return Outcome.failure(ErrorCode.CANCELED, "Validation was canceled.")
        rooted = robot.rooted(state.grounded_end_effector)
        base = state.base_pose(scene)
        dynamics = GroundedDynamics(rooted, scene, base, state.grasp)
        model = dynamics.model
        data = model.createData()
        if state.grounded_end_effector not in collision_models:
            collision_models[state.grounded_end_effector] = CollisionModel(rooted, scene)
        collision = collision_models[state.grounded_end_effector].context(
            base, state.object_poses(scene), state.grasp)
        effort = dynamics.effort_limit
        times = np.arange(segment_start, boundary - 1e-12, dt)
        count = len(times)
        # The reference at every simulation step, in model order, at once.
        q_refs = _interpolate_all(plan.t, plan.q, times)[:, rooted.physical_of_model]
        v_refs = _interpolate_all(plan.t, v_ref_all, times)[:, rooted.physical_of_model]
        a_refs = _interpolate_all(plan.t, a_ref_all, times)[:, rooted.physical_of_model]
        qs, vs, accelerations = np.empty((count, robot.nq)), np.empty((count, robot.nq)), \
            np.empty((count, robot.nq))
        commands = np.empty((count, robot.nq))
        grounded_loads, grasp_loads = np.zeros((count, 6)), np.zeros((count, 6))
        qm, vm = rooted.to_model(q), rooted.to_model(v)
        limits = dynamics.si_limits
        kp, kd = options.kp, options.kd
        # Computed torque: inverse dynamics of the reference acceleration corrected by the
        # PD terms, so the gains mean the same on a 0.003 kg m^2 wrist as on a boom. The
        # reference part of the desired acceleration, for every step at once:
        reference = a_refs + kp * q_refs + kd * v_refs
        # Where the reference stands still (the rests while SIs latch), a robot at rest on
        # it stays there exactly: those steps are copied, not integrated again.
        moving = np.any(np.diff(q_refs, axis=0) != 0, axis=1) | np.any(np.diff(v_refs, axis=0) != 0, axis=1)
        run_end = np.empty(count, dtype=int)
        last = count - 1
        for i in range(count - 1, -1, -1):
            if i < count - 1 and moving[i]:
                last = i
            run_end[i] = last
        skip_to = -1
        for step in range(count):
            if step <= skip_to:
                qs[step], vs[step], accelerations[step] = qs[step - 1], vs[step - 1], accelerations[step - 1]
                commands[step] = commands[step - 1]
                grounded_loads[step], grasp_loads[step] = grounded_loads[step - 1], grasp_loads[step - 1]
                continue
            desired = reference[step] - kp * qm - kd * vm
            command = dynamics.torques(qm, vm, desired)
            if (np.abs(command) <= effort).all():
                # Forward dynamics of the inverse dynamics' torque is the desired
                # acceleration itself (ABA(q, v, RNEA(q, v, a)) = a): no need to run it.
                acceleration = desired
            else:  # a drive saturates: the robot does what the limited torques give
                acceleration = pin.aba(model, data, qm, vm, np.clip(command, -effort, effort))
                dynamics.torques(qm, vm, acceleration)  # the SI load of what really happens
            wrench = dynamics.si_wrench()
            grounded_loads[step] = wrench.vector
            if state.grasp is not None:
                grasp_loads[step] = dynamics.grasp_wrench().vector
            qs[step], vs[step], accelerations[step], commands[step] = qm, vm, acceleration, command
            if profiles and step % 10 == 0:
                report.torque_times.append(float(times[step]))
                report.torques.append(rooted.to_physical(np.clip(command, -effort, effort)))
                report.positions.append(rooted.to_physical(qm))
                report.velocities.append(rooted.to_physical(vm))
                report.wrench_interface.append(state.grounded_end_effector)
                report.wrenches.append(pin.Force(wrench))
            if step % check_every == 0:
                _check_collisions(recorder, collision, qm, float(times[step]))
            if (run_end[step] > step and not v_refs[step].any() and not a_refs[step].any()
                    and np.abs(vm).max() < 1e-9 and np.abs(qm - q_refs[step]).max() < 1e-9):
                skip_to = run_end[step]  # at rest on a still reference: a fixed point
                if step % check_every:  # not checked above
                    _check_collisions(recorder, collision, qm, float(times[step]))
                continue
            vm = vm + acceleration * dt  # semi-implicit Euler (revolute joints: q + v dt)
            qm = qm + vm * dt
            if step % check_every == 0 and not np.abs(vm).max() <= 50.0:  # NaN fails too
                count = step + 1
                recorder.add(TRACKING_ERROR, float(times[step]), "robot", float("inf"),
                             options.tracking_tolerance,
                             "The simulated robot runs away from the plan (saturated drives "
                             "cannot hold it); the simulation stops here.")
                break
        _check_segment(robot, rooted, recorder, times[:count], qs[:count], vs[:count],
                       accelerations[:count], q_refs[:count], commands[:count], effort, options)
        loaded = [(state.grounded_end_effector, limits, grounded_loads[:count])]
        if state.grasp is not None:
            loaded.append((f"{state.grasp.end_effector}|{state.grasp.interface}",
                           dynamics.grasp_limits, grasp_loads[:count]))
        for subject, si_limits, loads in loaded:
            worst = _check_loads(recorder, times[:count], loads, si_limits, subject, options)
            report.max_wrench_ratio = max(report.max_wrench_ratio, worst)
        if count:
            report.max_torque_ratio = max(report.max_torque_ratio,
                                          float(np.max(np.abs(commands[:count]) / effort)))
        if count < len(times):
            report.violations = recorder.violations()
            report.simulated_duration = float(times[count - 1])
            return Outcome.success(report)
        q, v = rooted.to_physical(qm), rooted.to_physical(vm)
        segment_start = boundary
        report.simulated_duration = boundary
        while events and abs(events[0].time - boundary) < 1e-9:
            event = events.pop(0)
            state = _apply(scene, state, latched, pending, event, q, recorder, options)
    report.violations = recorder.violations()
    return Outcome.success(report)


def _check_collisions(recorder, collision, qm, time: float) -> None:
    if collision.in_collision(qm):
        for kind, a_name, b_name in collision.colliding_pairs(qm):
            a_link, b_link = a_name.split("#")[0], b_name.split("#")[0]
            recorder.add(SELF_COLLISION if kind == "self" else COLLISION, time,
                         f"{a_link}|{b_link}", 0.0, 0.0, f"{a_link} and {b_link} intersect.")


def _interpolate_all(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of ``values`` (samples at ``times``) at ``at``."""
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    s = np.clip((at - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)[:, None]
    return values[k] + (values[k + 1] - values[k]) * s


def _first(recorder, code, times, values, mask, subject, limit, message) -> None:
    """Record the first time ``mask`` holds and the worst value where it does."""
    if np.any(mask):
        first = int(np.argmax(mask))
        worst = float(values[mask][np.argmax(np.abs(values[mask]))])
        recorder.add(code, float(times[first]), subject, worst, float(limit), message(worst))


def _check_loads(recorder, times, loads, limits, subject, options) -> float:
    """The SI load components over a segment (wrenches as rows [f, m], SI frame) against
    the SI's limits; returns the largest ratio."""
    if not len(loads):
        return 0.0
    components = {
        "axial": np.abs(loads[:, 2]) / limits.axial,
        "shear": np.hypot(loads[:, 0], loads[:, 1]) / limits.shear,
        "bending": np.hypot(loads[:, 3], loads[:, 4]) / limits.bending,
        "torsion": np.abs(loads[:, 5]) / limits.torsion,
    }
    tol = 1 + options.limit_tolerance
    for component, ratio in components.items():
        limit = getattr(limits, component)
        _first(recorder, WRENCH_LIMIT, times, ratio * limit, ratio > tol,
               f"{subject} ({component})", limit,
               lambda x, c=component, s=subject, m=limit: f"The {c} load on {s} reaches "
                                                          f"{x:.1f}; its limit is {m:.1f}.")
    return float(max(r.max() for r in components.values()))


def _check_segment(robot, rooted, recorder, times, qm, vm, am, q_ref, command, effort,
                   options) -> None:
    """Every per-joint limit and the torques over one simulated segment."""
    tol = 1 + options.limit_tolerance
    q, v, a = (x[:, rooted.model_of_physical] for x in (qm, vm, am))
    error = np.abs(qm - q_ref)[:, rooted.model_of_physical]
    tau, effort_physical = command[:, rooted.model_of_physical], effort[rooted.model_of_physical]
    # The controller's transients briefly exceed the planned acceleration: allow a margin
    # as large as the PD loop's correction of one tracking tolerance.
    slack = options.kp * options.tracking_tolerance
    for j, name in enumerate(robot.joint_names):
        low, high = robot.lower[j], robot.upper[j]
        _first(recorder, POSITION_LIMIT, times, q[:, j],
               (q[:, j] < low - abs(low) * options.limit_tolerance)
               | (q[:, j] > high + abs(high) * options.limit_tolerance), name, high,
               lambda x, n=name: f"{n} leaves its range ({x:.4f} rad).")
        vmax, amax = robot.velocity_limit[j], robot.acceleration_limit[j]
        _first(recorder, VELOCITY_LIMIT, times, v[:, j], np.abs(v[:, j]) > vmax * tol, name, vmax,
               lambda x, n=name, m=vmax: f"{n} moves at {abs(x):.3f} rad/s; its limit is "
                                         f"{m:.3f} rad/s.")
        _first(recorder, ACCELERATION_LIMIT, times, a[:, j], np.abs(a[:, j]) > amax * tol + slack,
               name, amax, lambda x, n=name, m=amax: f"{n} accelerates at {abs(x):.3f} rad/s^2; "
                                                     f"its limit is {m:.3f} rad/s^2.")
        _first(recorder, TRACKING_ERROR, times, error[:, j], error[:, j] > options.tracking_tolerance,
               name, options.tracking_tolerance,
               lambda x, n=name: f"{n} lags its reference by {x:.4f} rad.")
        e = effort_physical[j]
        _first(recorder, TORQUE_LIMIT, times, tau[:, j], np.abs(tau[:, j]) > e * tol, name, e,
               lambda x, n=name, m=e: f"{n} needs {abs(x):.1f} N m; its drive gives {m:.1f} N m.")


def _si_world(scene: Scene, state: ContactState, q: np.ndarray, ee: str) -> pin.SE3:
    rooted = scene.robot.rooted(state.grounded_end_effector)
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
    link = scene.robot.end_effectors[ee].interface_link
    return state.base_pose(scene) * data.oMf[rooted.frame_id(link)]


def _apply(scene: Scene, state: ContactState, latched: dict, pending: dict,
           event: LatchCommand, q: np.ndarray, recorder: _Recorder,
           options: ValidationOptions) -> ContactState:
    """The contact state after one latch command, checking that its geometry matches. A
    grasped object becomes the robot's payload once it is unlatched from its support."""
    robot = scene.robot
    state = copy.copy(state)
    state.q = q.copy()
    state.object_latches = dict(state.object_latches)
    a, b, r = event.interface_a, event.interface_b, event.rotation_index
    subject = f"{a}|{b}"
    if event.latch:
        pose_a = _interface_world(scene, state, q, a)
        pose_b = _interface_world(scene, state, q, b)
        if pose_a is None or pose_b is None:
            recorder.add(LATCH_MISMATCH, event.time, subject, 0.0, 0.0,
                         f"{a} and {b} cannot latch in this state (an SI is unknown or held).")
            return state
        found, distance, _ = rotation_index_of(pose_b, pose_a)
        exact_angle = (float(np.linalg.norm(pin.log3(mating_frame(pose_b, r).rotation.T
                                                     @ pose_a.rotation)))
                       if r in (1, 2, 3, 4) else np.pi)
        if distance > options.latch_position_tolerance or exact_angle > options.latch_angle_tolerance:
            recorder.add(LATCH_MISMATCH, event.time, subject, max(distance, exact_angle),
                         options.latch_position_tolerance,
                         f"{a} is not latched-ready on {b} with rotation index {r} (it is "
                         f"{distance * 1000:.1f} mm away, nearest index {found}, "
                         f"{np.degrees(exact_angle):.1f} deg off).")
        if a in robot.end_effectors and b in scene.supports:
            latched[a] = (b, r)
        elif a in robot.end_effectors and b in scene.interface_owner:
            pending[scene.interface_owner[b]] = Grasp(scene.interface_owner[b], a, b, r)
        elif a in scene.interface_owner and b in scene.supports:
            state.object_latches[scene.interface_owner[a]] = Latch(a, b, r)
        return state
    # Unlatch.
    if a in robot.end_effectors and b in scene.supports:
        latched.pop(a, None)
        if a == state.grounded_end_effector:
            others = [(ee, s) for ee, s in latched.items()]
            if others:  # switching fixed base: the other end effector holds the robot now
                ee, (support, r_support) = others[0]
                state.grounded_end_effector, state.base_support = ee, support
                state.base_rotation_index = r_support
    elif a in scene.interface_owner and b in scene.supports:
        owner = scene.interface_owner[a]
        state.object_latches.pop(owner, None)
        if owner in pending:  # now carried by the end effector that grasped it
            state.grasp = pending.pop(owner)
    elif a in robot.end_effectors and b in scene.interface_owner:
        pending.pop(scene.interface_owner[b], None)
        if state.grasp is not None and state.grasp.interface == b:
            state.grasp = None
    return state


def _interface_world(scene: Scene, state: ContactState, q: np.ndarray, interface: str):
    robot = scene.robot
    if interface in robot.end_effectors:
        return _si_world(scene, state, q, interface)
    if interface in scene.supports:
        return scene.supports[interface].pose
    owner = scene.interface_owner.get(interface)
    if owner is None:
        return None
    if state.grasp is not None and state.grasp.object_id == owner and \
            owner not in state.object_latches:
        ee_pose = _si_world(scene, state, q, state.grasp.end_effector)
        return ee_pose * state.grasp.object_in_ee_si(scene) * scene.objects[owner].interfaces[interface].pose
    if owner in state.object_latches:
        return scene.object_pose(owner, state.object_latches[owner]) * \
            scene.objects[owner].interfaces[interface].pose
    return None
