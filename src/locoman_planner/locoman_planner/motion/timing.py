"""Timing joint-space paths: lines and parabolas at the joint limits, or jerk-limited Ruckig.

Lines and parabolas (the paper's section 4.3): each segment between waypoints is a line in
joint space run at constant velocity, and a parabolic blend (constant acceleration, the
same duration for every joint so that the blend is a single curve in joint space) turns
from one line to the next around each waypoint. The trajectory starts and ends at rest on
the first and last waypoints; it passes near, not through, the waypoints in between (it
cuts the corners by at most |dv| t_b / 8), so a caller that needs the exact polyline asks
for ``stop_at_waypoints``. Segment durations are the least that keep every joint within
its velocity limit and every blend within the acceleration limits without overlapping, and
every blend (and every line there is) at least a sample period long: between two samples
the acceleration switches at most once, so the samples show every acceleration there is.

Ruckig times each segment rest to rest with jerk limits and phase synchronisation (a
straight line in joint space). Its intermediate waypoints are never used: in the pip
wheel they are computed by a remote server.

Units: rad, rad/s, rad/s^2, rad/s^3, s. Arrays are (samples, joints).
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass
from enum import Enum

import numpy as np


class TimingLaw(Enum):
    """How a joint path is timed."""
    LINES_AND_PARABOLAS = "lines_and_parabolas"  # blends through the waypoints (section 4.3)
    RUCKIG = "ruckig"  # jerk-limited, rest to rest on each straight piece


@dataclass
class TimingOptions:
    """Options of the timing layer."""
    sample_period: float = 0.01  # s between trajectory samples
    # Fractions of the joint velocity and acceleration limits used, (0, 1]. Below 1 by
    # default: a controller tracking a plan that runs exactly at a limit overshoots it by a
    # hair (3e-4 of the limit in the validator's simulation), and the validator compares
    # with no slack.
    velocity_scale: float = 0.99
    acceleration_scale: float = 0.99
    law: TimingLaw = TimingLaw.LINES_AND_PARABOLAS  # or its value, e.g. "ruckig"
    jerk_limit: float = 2.0  # rad/s^3, every joint, for Ruckig
    # The former bool, for its callers: True means law=RUCKIG, False LINES_AND_PARABOLAS,
    # None leaves ``law`` as given. Init-only (not stored, so copies made with
    # dataclasses.replace keep ``law``): read ``law``.
    jerk_limited: InitVar[bool | None] = None

    def __post_init__(self, jerk_limited: bool | None) -> None:
        if jerk_limited is not None:
            self.law = TimingLaw.RUCKIG if jerk_limited else TimingLaw.LINES_AND_PARABOLAS
        if not isinstance(self.law, TimingLaw):
            try:
                self.law = TimingLaw(self.law)
            except ValueError:
                raise ValueError(f"unknown timing law {self.law!r}; the laws are "
                                 f"{', '.join(law.value for law in TimingLaw)}") from None
        if not 0 < self.sample_period <= 1.0:
            raise ValueError("sample_period must be in (0, 1] s")
        for name in ("velocity_scale", "acceleration_scale"):
            if not 0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in (0, 1]")
        if self.jerk_limit <= 0:
            raise ValueError("jerk_limit must be > 0")


@dataclass
class Trajectory:
    """Samples of a timed joint trajectory: times (N,) strictly increasing from 0, and
    positions, velocities and accelerations (N, joints)."""
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @staticmethod
    def rest(q: np.ndarray, duration: float, period: float) -> Trajectory:
        """Standing still at q for ``duration`` s (rounded up to whole periods), e.g. while
        an SI latches."""
        t = _sample_times(duration, period)
        n = len(t)
        return Trajectory(t, np.tile(q, (n, 1)), np.zeros((n, len(q))), np.zeros((n, len(q))))

    def then(self, other: Trajectory) -> Trajectory:
        """This trajectory followed by ``other``, which must start where this one ends."""
        if not np.allclose(self.q[-1], other.q[0], atol=1e-9):
            raise ValueError("the next trajectory does not start where this one ends")
        return Trajectory(np.concatenate([self.t, other.t[1:] + self.t[-1]]),
                          np.concatenate([self.q, other.q[1:]]),
                          np.concatenate([self.v, other.v[1:]]),
                          np.concatenate([self.a, other.a[1:]]))


def _sample_times(duration: float, period: float) -> np.ndarray:
    """0, period, 2 period, ... up to the first multiple of the period at or after the end.

    A motion ends at rest, so it simply stays there until that sample: trajectories put one
    after the other then keep a single fixed period throughout.
    """
    count = max(1, int(np.ceil(duration / period - 1e-9)))
    return np.arange(count + 1) * period


_PHASE_ROUNDS = 50  # rounds of lengthening brief lines before giving up


class BriefPhases(RuntimeError):
    """Lines and parabolas that could not be given phases of at least the sample period."""


def _distinct(waypoints: np.ndarray) -> np.ndarray:
    keep = [0] + [k for k in range(1, len(waypoints))
                  if np.max(np.abs(waypoints[k] - waypoints[k - 1])) > 1e-12]
    return waypoints[keep]


class LinesAndParabolas:
    """The blended profile through ``waypoints`` (K, joints); see the module's docstring.

    With ``min_phase`` (s, the sample period), every blend lasts at least that long and
    every line either not at all or at least that long: between two samples the
    acceleration then switches at most once, so the samples show every acceleration the
    motion has (the loads checked at them see each one) and a consumer that joins them by
    their own accelerations recovers the motion exactly."""

    def __init__(self, waypoints: np.ndarray, max_velocity: np.ndarray,
                 max_acceleration: np.ndarray, min_phase: float = 0.0) -> None:
        self.waypoints = _distinct(np.asarray(waypoints, dtype=float))
        vmax, amax = np.asarray(max_velocity, float), np.asarray(max_acceleration, float)
        if np.any(vmax <= 0) or np.any(amax <= 0):
            raise ValueError("velocity and acceleration limits must be > 0")
        self.min_phase = min_phase
        steps = np.diff(self.waypoints, axis=0)  # (segments, joints)
        n = len(steps)
        durations = np.max(np.abs(steps) / vmax, axis=1) if n else np.zeros(0)
        for _ in range(_PHASE_ROUNDS):
            # Raise segment durations until neighbouring blends fit; the geometric-mean
            # update converges to the least feasible durations (one step for one segment).
            for _ in range(1000):
                blends = self._blend_durations(steps, durations, amax)
                need = (blends[:-1] + blends[1:]) / 2
                short = durations < need * (1 - 1e-12)
                if not np.any(short):
                    break
                durations[short] = np.sqrt(durations[short] * need[short])
            blends = self._blend_durations(steps, durations, amax)
            durations = np.maximum(durations, (blends[:-1] + blends[1:]) / 2)
            blends = self._blend_durations(steps, durations, amax)
            need = (blends[:-1] + blends[1:]) / 2
            # A line shorter than min_phase (but there) is lengthened to min_phase; the
            # slower segment changes its blends, hence the rounds.
            line = durations - need
            overlap = line < -1e-9 * np.maximum(need, 1.0)
            brief = (line > 1e-9 * np.maximum(need, 1.0)) & (line < min_phase)
            if not np.any(brief | overlap):
                break
            durations[brief] = need[brief] + min_phase
        else:
            raise BriefPhases(f"the lines and parabolas did not settle into phases of at "
                              f"least {min_phase} s")
        self.durations = durations
        self.velocities = steps / durations[:, None] if n else np.zeros((0, len(vmax)))
        self.blends = self._blend_durations(steps, durations, amax)
        self.via_times = self.blends[0] / 2 + np.concatenate([[0.0], np.cumsum(durations)])
        self.duration = float(self.via_times[-1] + self.blends[-1] / 2) if n else 0.0

    def _blend_durations(self, steps, durations, amax) -> np.ndarray:
        if len(steps) == 0:
            return np.zeros(1)
        v = steps / durations[:, None]
        zero = np.zeros((1, steps.shape[1]))
        dv = np.diff(np.concatenate([zero, v, zero]), axis=0)  # at each waypoint
        return np.maximum(np.max(np.abs(dv) / amax, axis=1), self.min_phase)

    def evaluate(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations at ``times`` (s)."""
        times = np.clip(np.asarray(times, dtype=float), 0.0, self.duration)
        joints = self.waypoints.shape[1]
        if len(self.durations) == 0:
            still = np.tile(self.waypoints[0], (len(times), 1))
            return still, np.zeros_like(still), np.zeros_like(still)
        zero = np.zeros((1, joints))
        before = np.concatenate([zero, self.velocities])  # velocity arriving at waypoint k
        after = np.concatenate([self.velocities, zero])  # velocity leaving waypoint k
        acc = (after - before) / np.maximum(self.blends, 1e-300)[:, None]
        starts = self.via_times - self.blends / 2
        # Blends and lines alternate: [blend 0][line 0][blend 1][line 1]...[blend K-1].
        bounds = np.ravel(np.column_stack([starts, self.via_times + self.blends / 2]))
        index = np.clip(np.searchsorted(bounds, times, side="right") - 1, 0, len(bounds) - 1)
        k = index // 2
        in_blend = (index % 2 == 0)[:, None]
        dt = (times - self.via_times[k])[:, None]
        s = (times - starts[k])[:, None]
        q_blend = self.waypoints[k] + before[k] * dt + 0.5 * acc[k] * s * s
        q_line = self.waypoints[k] + after[k] * dt
        q = np.where(in_blend, q_blend, q_line)
        v = np.where(in_blend, before[k] + acc[k] * s, after[k])
        a = np.where(in_blend, acc[k], 0.0)
        return q, v, a

    def sample(self, period: float) -> Trajectory:
        times = _sample_times(self.duration, period)
        q, v, a = self.evaluate(times)
        done = times >= self.duration
        q[done], v[done], a[done] = self.waypoints[-1], 0.0, 0.0  # at rest at the end
        q[0], v[0] = self.waypoints[0], 0.0
        return Trajectory(times, q, v, a)


def time_path(waypoints: np.ndarray, max_velocity: np.ndarray, max_acceleration: np.ndarray,
              options: TimingOptions, stop_at_waypoints: bool = False) -> Trajectory:
    """Time a joint-space polyline from rest to rest, sampled every ``options.sample_period``."""
    vmax = np.asarray(max_velocity, float) * options.velocity_scale
    amax = np.asarray(max_acceleration, float) * options.acceleration_scale
    waypoints = _distinct(np.asarray(waypoints, dtype=float))
    if options.law is TimingLaw.RUCKIG:
        return _ruckig_segments(waypoints, vmax, amax, options)
    period = options.sample_period
    if stop_at_waypoints and len(waypoints) > 2:
        trajectory = None
        for k in range(len(waypoints) - 1):
            piece = LinesAndParabolas(waypoints[k:k + 2], vmax, amax, period).sample(period)
            trajectory = piece if trajectory is None else trajectory.then(piece)
        return trajectory
    try:
        return LinesAndParabolas(waypoints, vmax, amax, period).sample(period)
    except BriefPhases:
        # Lengthening brief lines can cascade along dense waypoints without settling; at
        # rest at each waypoint, every segment settles on its own.
        return time_path(waypoints, max_velocity, max_acceleration, options,
                         stop_at_waypoints=True)


def _ruckig_segments(waypoints, vmax, amax, options) -> Trajectory:
    from ruckig import InputParameter, Result, Ruckig, Synchronization
    from ruckig import Trajectory as RuckigTrajectory

    dofs = waypoints.shape[1]
    trajectory = None
    for k in range(max(len(waypoints) - 1, 1)):
        start, goal = waypoints[k], waypoints[min(k + 1, len(waypoints) - 1)]
        request = InputParameter(dofs)
        request.current_position, request.target_position = start.tolist(), goal.tolist()
        request.current_velocity = request.current_acceleration = [0.0] * dofs
        request.target_velocity = request.target_acceleration = [0.0] * dofs
        request.max_velocity, request.max_acceleration = vmax.tolist(), amax.tolist()
        request.max_jerk = [options.jerk_limit] * dofs
        # Rest to rest, phase synchronisation keeps the motion on the straight line.
        request.synchronization = Synchronization.Phase
        profile = RuckigTrajectory(dofs)
        result = Ruckig(dofs).calculate(request, profile)
        if result not in (Result.Working, Result.Finished):
            raise RuntimeError(f"Ruckig could not time segment {k}: {result}")
        times = _sample_times(profile.duration, options.sample_period)
        states = [profile.at_time(float(min(t, profile.duration))) for t in times]
        q = np.array([s[0] for s in states])
        v = np.array([s[1] for s in states])
        a = np.array([s[2] for s in states])
        done = times >= profile.duration
        q[done], v[done], a[done] = goal, 0.0, 0.0
        q[0], v[0], a[0] = start, 0.0, 0.0
        piece = Trajectory(times, q, v, a)
        trajectory = piece if trajectory is None else trajectory.then(piece)
    return trajectory
