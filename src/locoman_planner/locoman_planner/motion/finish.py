"""The finishing of a motion: its pieces (retreat, transfer, approach) timed one after the
other and certified collision-free between their samples, slowed down while a torque or SI
load passes its ceiling at full speed, and costed per segment. Joint vectors are in model
order inside this module; a ``PlannedPath``'s trajectory is in physical order."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.state import ContactState
from locoman_planner.motion.context import StateContext
from locoman_planner.motion.loads import SLOWDOWNS, Loads, loads_and_scale
from locoman_planner.motion.path_request import PathOptions
from locoman_planner.motion.timing import TimingOptions, Trajectory, time_path


@dataclass
class Segment:
    """One piece of a motion, on the motion's own timeline (s), with the largest torque and
    SI load ratios over its own samples (start and end included)."""
    kind: str  # "retreat", "transfer" or "approach"
    start_time: float
    end_time: float
    from_interface: str = ""
    to_interface: str = ""
    max_torque_ratio: float = 0.0  # max over time and joints of |tau_i| / tau_limit_i
    max_wrench_ratio: float = 0.0  # max over the latched SIs and load components


@dataclass
class PlannedPath:
    trajectory: Trajectory  # physical joint order
    segments: list[Segment]
    moving_end_effector: str
    goal_rotation_index: int  # 0 for a joint goal
    max_torque_ratio: float  # over the whole motion (the max over its segments)
    max_wrench_ratio: float
    margin: float = 0.0  # the margin it was planned to keep (PathOptions.margin)
    planning_time: float = 0.0
    state: ContactState | None = None  # the contact state the motion runs in (q: its start)
    start_rest: Loads = Loads(0.0, 0.0)  # static loads holding still at its first sample
    end_rest: Loads = Loads(0.0, 0.0)  # ... and at its last


@dataclass
class TimedMotion:
    """A motion timed and certified (model order), with its loads at each sample."""
    trajectory: Trajectory
    segments: list[Segment]
    torques: np.ndarray  # per sample: the largest torque ratio over the joints
    wrenches: np.ndarray  # per sample: the largest SI load ratio
    joints: np.ndarray  # per sample: the model joint of that torque ratio
    scale: float  # ``loads_and_scale``'s: <= 0 when holding still on it is over the ceiling


def time_within_limits(context: StateContext, steps: list, options: PathOptions,
                       transfer_certified: bool = False) -> Outcome[TimedMotion]:
    """The pieces ``steps`` ((kind, waypoints, from SI, to SI)) timed and certified. A motion
    whose torques or SI loads pass the ceiling at full speed is slowed down (the same path,
    its velocity limits scaled by s and its accelerations by s^2) until none does, if
    holding still along it is within the ceiling, at most ``SLOWDOWNS`` times.
    ``transfer_certified``: the transfer's polyline is certified free already."""
    ceiling = options.ceiling
    timing = options.timing
    timing = replace(timing, velocity_scale=min(timing.velocity_scale, ceiling),
                     acceleration_scale=min(timing.acceleration_scale, ceiling))
    timed = time_pieces(context, steps, timing, transfer_certified)
    for attempt in range(SLOWDOWNS + 1):
        if not timed.ok:
            return timed
        trajectory, segments, transfer_certified = timed.value
        torques, wrenches, joints, scale = loads_and_scale(context.dynamics, trajectory,
                                                           ceiling)
        if scale >= 1.0 or scale <= 0.0 or attempt == SLOWDOWNS:
            break  # within the limits, over them even at rest, or given up
        # The torques and loads are affine in 1/s^2 (RNEA's velocity terms are quadratic
        # in v): at ``scale`` every sample is within the limits. The samples of the
        # slower motion fall elsewhere on the path: a little slower still, and checked.
        scale *= 0.99
        timing = replace(timing, velocity_scale=timing.velocity_scale * np.sqrt(scale),
                         acceleration_scale=timing.acceleration_scale * scale,
                         jerk_limit=timing.jerk_limit * scale ** 1.5)
        timed = time_pieces(context, steps, timing, transfer_certified)
    return Outcome.success(TimedMotion(trajectory, segments, torques, wrenches, joints, scale))


def time_pieces(context: StateContext, steps: list, timing: TimingOptions,
                transfer_certified: bool) -> Outcome[tuple[Trajectory, list[Segment], bool]]:
    """The pieces timed by ``timing`` one after the other, each certified free between
    its samples; with the segments, and whether the transfer's polyline is certified."""
    period = timing.sample_period
    trajectory, segments = None, []
    for kind, waypoints, source, target in steps:
        piece = time_path(waypoints, context.max_velocity, context.max_acceleration, timing)
        free = context.trajectory_is_free(piece.q, period)
        if not free and kind == "transfer" and (transfer_certified
                                                or context.path_is_free(waypoints)):
            # The blends cut a corner into an obstacle: keep to the certified polyline,
            # at rest at each waypoint. That motion runs straight along each segment,
            # and so do the chords between its samples (every waypoint is a sample):
            # the polyline's certificate covers it.
            transfer_certified = True
            piece = time_path(waypoints, context.max_velocity, context.max_acceleration,
                              timing, stop_at_waypoints=True)
            free = True
        if not free:
            # Never return a motion that is not certified free.
            return Outcome.failure(ErrorCode.NO_PATH,
                                   f"The timed {kind} could not be certified collision-free "
                                   "between its samples; plan it again with another seed.")
        begin = 0.0 if trajectory is None else trajectory.duration
        trajectory = piece if trajectory is None else trajectory.then(piece)
        segments.append(Segment(kind, begin, trajectory.duration, source, target))
    return Outcome.success((trajectory, segments, transfer_certified))


def planned_path(context: StateContext, state: ContactState, motion: TimedMotion, moving: str,
                 r: int, options: PathOptions) -> Outcome[PlannedPath]:
    """The timed ``motion`` costed (loads per segment, over the segment's own samples) as
    a path of ``moving`` to rotation index ``r`` in ``state``, or why its torques or SI
    loads are over the ceiling."""
    ceiling, torques, wrenches = options.ceiling, motion.torques, motion.wrenches
    trajectory, segments = motion.trajectory, motion.segments
    for segment in segments:
        window = sample_window(trajectory.t, segment.start_time, segment.end_time)
        segment.max_torque_ratio = float(torques[window].max())
        segment.max_wrench_ratio = float(wrenches[window].max())
    torque, wrench = float(torques.max()), float(wrenches.max())
    kept = f" (a {options.margin:g} margin keeps it to {ceiling:g})" if options.margin else ""
    if torque > ceiling:
        worst = context.rooted.model.names[int(motion.joints[int(np.argmax(torques))]) + 1]
        return Outcome.failure(ErrorCode.TORQUE_LIMIT,
                               f"The motion needs {torque:.3f} times the torque limit of "
                               f"{worst}{kept}; move less load or choose another goal.")
    if wrench > ceiling:
        return Outcome.failure(ErrorCode.WRENCH_LIMIT,
                               f"The motion loads a latched SI to {wrench:.3f} times its "
                               f"limit{kept}; choose another goal or base.")
    rooted = context.rooted
    physical = Trajectory(trajectory.t, rooted.to_physical(trajectory.q.T).T,
                          rooted.to_physical(trajectory.v.T).T,
                          rooted.to_physical(trajectory.a.T).T)
    return Outcome.success(PlannedPath(
        physical, segments, moving, r, torque, wrench, options.margin, state=state,
        start_rest=context.static_loads(trajectory.q[0]),
        end_rest=context.static_loads(trajectory.q[-1])))


def sample_window(t: np.ndarray, start_time: float, end_time: float) -> np.ndarray:
    """Indices of the samples from ``start_time`` to ``end_time`` (s), both included; the
    tolerance absorbs the rounding of times summed along a plan."""
    tolerance = 1e-9 * max(1.0, abs(end_time))
    window = np.flatnonzero((t >= start_time - tolerance) & (t <= end_time + tolerance))
    if len(window) == 0:
        raise ValueError(f"no trajectory sample between {start_time} s and {end_time} s")
    return window
