"""What the validator reads: a plan, the options of the check, and the plan's well-formedness.

A plan that cannot be simulated at all (another robot or scene, NaN or infinite values or
values beyond MAX_MAGNITUDE, a latch command with an unknown SI, a rotation index outside
1..4, a latch time outside the trajectory, more points or seconds than configured) is
refused as INVALID_GOAL with a
sentence; a plan that can be simulated but breaks a rule is reported by violations.
Units: s, rad, rad/s, rad/s^2, m. Joint vectors are in the plan's own joint order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch, Scene
from locoman_common.state import ContactState
from locoman_validator.mating import ROTATION_INDICES

# Largest magnitude of a trajectory value (s, rad, rad/s, rad/s^2) taken for simulation:
# far beyond any robot's limits (so a plan within it breaks them as violations), and far
# enough below float overflow that the dynamics stay finite.
MAX_MAGNITUDE = 1e6


@dataclass
class ValidationOptions:
    """How a plan is simulated and checked.

    Hard limits (joint position, velocity, acceleration, torque, SI load) are compared with
    no slack unless a tolerance below is set. Each tolerance models a named effect, is
    reported with the result, and is 0 by default.
    """
    rate: float = 1000.0  # Hz of the simulation (the robots' joint control runs at 1 kHz)
    kp: float = 400.0  # 1/s^2: the controller's PD gains, on top of its inverse dynamics
    kd: float = 40.0  # 1/s
    # 1/s^3: the controller's integral gain on the joint position error (its integral,
    # rad s, enters the inverse dynamics' acceleration like the PD terms), so that a plant
    # heavier than the model does not sag into its supports. With the exact model the
    # error dynamics are s^3 + kd s^2 + kp s + ki: 1000 keeps their poles real (no
    # overshoot; real up to about 1185 with kp 400, kd 40) at -26.2, -10 and -3.8 rad/s,
    # the slowest settling in about 1 s. Anti-windup: a joint's integral stops growing
    # while its drive saturates in the direction the error pushes, and the whole integral
    # holds while two SIs or more hold the robot (a closed chain's joint errors are its
    # geometry, not a missed load). 0 = PD only.
    ki: float = 1000.0
    # s: bumpless transfer. When the controller moves its fixed base from one latched SI
    # to another (while both hold the robot), its inverse-dynamics feed-forward goes from
    # the old rooted model's torques to the new one's over this time (a smoothstep
    # blend), so the load moves between the SIs gradually, not in one control period.
    # 0.5 s: several times the controller's slowest time constant (0.26 s), a quarter of
    # the 2 s the plans rest in double support. With it, a release is bumpless too: when an
    # SI lets go of the structure, the integral takes over the load it carried (as a
    # controller measuring the SI's load does; needs ki > 0). 0 = an instant switch and
    # no hand-over (the old behaviour's transient).
    transfer_time: float = 0.5
    collision_period: float = 0.01  # s of plan time between collision checks
    clearance_period: float = 0.1  # s between measurements of the smallest clearance
    # Tolerances of hard limits (0 = exact): position in rad, the others as fractions of
    # the limit. Set one only to model a known effect (a sensor's resolution, a drive's
    # calibrated peak torque) and say which.
    position_tolerance: float = 0.0
    velocity_tolerance: float = 0.0
    acceleration_tolerance: float = 0.0
    torque_tolerance: float = 0.0
    wrench_tolerance: float = 0.0
    # Controller and hardware effects, not limits of the robot:
    tracking_tolerance: float = 0.02  # rad between simulated and reference joint positions
    contact_penetration: float = 1e-3  # m: SIs mate face to face, so touching bodies may
    # overlap this much (the primitives' modelling error) without counting as a collision
    latch_position_tolerance: float = 2e-3  # m: the latch's capture range
    latch_angle_tolerance: float = 0.02  # rad
    rest_velocity_tolerance: float = 1e-3  # rad/s: a joint slower than this is at rest
    # when an SI latches or unlatches
    model_uncertainty: float = 0.0  # relative: the plant's masses and inertias are this
    # much larger than the controller's (and the planner's) model; 0.1 = 10 % heavier
    # Bounds on what one request may ask for (memory and time).
    max_plan_duration: float = 3600.0  # s
    max_points: int = 1_000_000

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, not {value!r}")
        positive = ("rate", "collision_period", "clearance_period", "tracking_tolerance",
                    "latch_position_tolerance", "latch_angle_tolerance",
                    "rest_velocity_tolerance", "max_plan_duration", "max_points")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, not {getattr(self, name)!r}")
        for f in fields(self):
            if f.name not in positive and getattr(self, f.name) < 0:
                raise ValueError(f"{f.name} must be >= 0, not {getattr(self, f.name)!r}")

    def tolerances(self) -> dict[str, float]:
        """The named tolerances in force, as the result reports them."""
        names = ("position_tolerance", "velocity_tolerance", "acceleration_tolerance",
                 "torque_tolerance", "wrench_tolerance", "tracking_tolerance",
                 "contact_penetration", "latch_position_tolerance", "latch_angle_tolerance",
                 "rest_velocity_tolerance", "model_uncertainty")
        return {name: float(getattr(self, name)) for name in names}


@dataclass
class LatchCommand:
    time: float  # s from the plan's start
    interface_a: str
    interface_b: str
    rotation_index: int
    latch: bool


@dataclass
class PlanInput:
    """A plan as the validator reads it. ``robot`` and ``scene`` name what the plan is
    for ("" = not stated). ``start.object_latches`` is the world the plan records it starts
    in; ``world`` is the object placement it is checked against (object id -> latch, the
    held object left out): where the objects are now (the latest world state, or the scene
    file's initial placement). A start that places an object otherwise is START_MISMATCH.
    ``world`` None (offline validation, a core plan checked directly: no world state to
    compare with) checks the plan in the world it records. ``feet``: the end effectors
    latched to supports at the start besides the grounded one and the grasp (a walk's
    trailing foot), as (end effector, support, rotation index)."""
    joint_names: list[str]
    t: np.ndarray  # (N,)
    q: np.ndarray  # (N, joints)
    v: np.ndarray | None
    a: np.ndarray | None
    latches: list[LatchCommand]
    start: ContactState
    robot: str = ""
    scene: str = ""
    world: dict[str, Latch] | None = None
    feet: tuple[tuple[str, str, int], ...] = ()


def check_plan(scene: Scene, plan: PlanInput, options: ValidationOptions) -> Outcome[None]:
    """INVALID_GOAL, with a sentence, for a plan that cannot be simulated at all."""
    def invalid(message: str) -> Outcome[None]:
        return Outcome.failure(ErrorCode.INVALID_GOAL, message)

    robot = scene.robot
    if plan.robot and plan.robot != robot.name:
        return invalid(f"The plan is for the robot {plan.robot}; this validator checks "
                       f"{robot.name} plans.")
    if plan.scene and plan.scene != scene.name:
        return invalid(f"The plan was made in the scene {plan.scene}; this validator checks "
                       f"plans in {scene.name}.")
    if len(set(plan.joint_names)) != len(plan.joint_names) \
            or sorted(plan.joint_names) != sorted(robot.joint_names):
        return invalid(f"The trajectory's joints ({', '.join(plan.joint_names) or 'none'}) "
                       f"are not {robot.name}'s ({', '.join(robot.joint_names)}).")
    n = len(plan.t)
    if n < 1 or np.shape(plan.q) != (n, robot.nq):
        return invalid("The trajectory needs at least one point, each with every joint's "
                       "position.")
    if n > options.max_points:
        return invalid(f"The trajectory has {n} points; this validator takes at most "
                       f"{options.max_points} (max_points).")
    for name, values in (("time_from_start", plan.t), ("positions", plan.q),
                         ("velocities", plan.v), ("accelerations", plan.a)):
        if values is None or len(values) != n:
            continue  # missing fields are reported as violations
        rows = np.asarray(values, dtype=float).reshape(n, -1)
        bad = ~np.isfinite(rows).all(axis=1)
        if bad.any():
            return invalid(f"Trajectory point {int(np.argmax(bad))} has a NaN or infinite "
                           f"{name} value.")
        huge = (np.abs(rows) > MAX_MAGNITUDE).any(axis=1)
        if huge.any():
            return invalid(f"Trajectory point {int(np.argmax(huge))} has a {name} value "
                           f"beyond {MAX_MAGNITUDE:g} (s, rad, rad/s or rad/s^2): no robot "
                           "moves so, and its simulation would overflow.")
    duration = float(plan.t[-1] - plan.t[0])
    if plan.t[0] != 0.0:
        return invalid(f"The trajectory must start at time 0, not {plan.t[0]:g} s.")
    if duration > options.max_plan_duration:
        return invalid(f"The plan lasts {duration:g} s; this validator takes at most "
                       f"{options.max_plan_duration:g} s (max_plan_duration).")
    if not np.all(np.isfinite(plan.start.q)) or len(plan.start.q) != robot.nq:
        return invalid("The plan's start state needs a finite position for every joint.")
    interfaces = set(robot.end_effectors) | set(scene.supports) | set(scene.interface_owner)
    for k, command in enumerate(plan.latches):
        what = f"Latch command {k} ({command.interface_a} with {command.interface_b})"
        for interface in (command.interface_a, command.interface_b):
            if interface not in interfaces:
                return invalid(f"{what} names {interface!r}, which is neither an end effector "
                               f"of {robot.name} nor a support or object SI of {scene.name}.")
        if command.interface_a == command.interface_b:
            return invalid(f"{what} latches an SI to itself.")
        if command.rotation_index not in ROTATION_INDICES:
            return invalid(f"{what} has rotation index {command.rotation_index}; it must be "
                           "1..4.")
        if not math.isfinite(command.time) or not 0.0 <= command.time <= plan.t[-1]:
            return invalid(f"{what} is at {command.time:g} s, outside the trajectory "
                           f"(0 to {plan.t[-1]:g} s).")
    return Outcome.success(None)
