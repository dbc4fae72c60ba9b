"""Violations, and the limit checks over a stretch of simulated motion (vectorised).

Every hard limit is compared as it is, times (1 + its named tolerance) for the relative
ones (position: plus an absolute tolerance in rad); the tolerances are 0 by default. The
only other allowance is ``PRECISION``, the arithmetic's: a value within 1e-9 of its limit
(relative) is at the limit, not over it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Violation codes, as locoman_msgs/Violation.
COLLISION, SELF_COLLISION, POSITION_LIMIT, VELOCITY_LIMIT, ACCELERATION_LIMIT = 1, 2, 3, 4, 5
TORQUE_LIMIT, WRENCH_LIMIT, TRACKING_ERROR, DISCONTINUITY, LATCH_MISMATCH = 6, 7, 8, 9, 10
GROUNDING_LOST, LATCH_STATE, OBJECT_UNSUPPORTED, CLOSED_CHAIN_MOTION = 11, 12, 13, 14
NOT_AT_REST, START_MISMATCH = 15, 16

COMPONENTS = ("axial", "shear", "bending", "torsion")
PRECISION = 1e-9


@dataclass
class Violation:
    code: int
    time: float  # s of plan time, the first time it happens
    subject: str
    value: float  # the worst value reached
    limit: float
    message: str


class Recorder:
    """Keeps the first time and the worst value of each (code, subject)."""

    def __init__(self) -> None:
        self.found: dict[tuple[int, str], Violation] = {}

    def add(self, code: int, time: float, subject: str, value: float, limit: float,
            message: str) -> None:
        key = (code, subject)
        if key not in self.found:
            self.found[key] = Violation(code, time, subject, value, limit, message)
        elif abs(value) > abs(self.found[key].value):
            first = self.found[key]
            self.found[key] = Violation(code, first.time, subject, value, limit, first.message)

    def first(self, code: int, times: np.ndarray, values: np.ndarray, mask: np.ndarray,
              subject: str, limit: float, message) -> None:
        """Record the first time ``mask`` holds, with the worst value where it does;
        ``message`` makes the sentence from that value."""
        if np.any(mask):
            k = int(np.argmax(mask))
            worst = float(values[mask][np.argmax(np.abs(values[mask]))])
            self.add(code, float(times[k]), subject, worst, float(limit), message(worst))

    def violations(self) -> list[Violation]:
        return sorted(self.found.values(), key=lambda v: (v.time, v.code, v.subject))


def load_components(wrenches: np.ndarray) -> dict[str, np.ndarray]:
    """The load components (N, N m) of SI wrenches given as rows [f, m] in the SI frame."""
    return {"axial": np.abs(wrenches[:, 2]), "shear": np.hypot(wrenches[:, 0], wrenches[:, 1]),
            "bending": np.hypot(wrenches[:, 3], wrenches[:, 4]), "torsion": np.abs(wrenches[:, 5])}


def check_loads(recorder: Recorder, times: np.ndarray, wrenches: np.ndarray, limits,
                subject: str, tolerance: float) -> float:
    """An SI's loads over a stretch against its limits; returns the largest ratio."""
    worst = 0.0
    for component, load in load_components(wrenches).items():
        limit = getattr(limits, component)
        ratio = load / limit
        recorder.first(WRENCH_LIMIT, times, load, ratio > (1.0 + tolerance) * (1 + PRECISION),
                       f"{subject} ({component})", limit,
                       lambda x, c=component, m=limit: f"The {c} load on {subject} reaches "
                                                       f"{x:.1f}; its limit is {m:.1f}.")
        worst = max(worst, float(ratio.max()))
    return worst


@dataclass
class JointLimits:
    names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray


def check_joints(recorder: Recorder, limits: JointLimits, times: np.ndarray, q: np.ndarray,
                 v: np.ndarray, a: np.ndarray, options, commanded: bool) -> tuple[float, float]:
    """Joint position, velocity and acceleration limits over a stretch (rows = samples,
    physical joint order). ``commanded``: these are the plan's own values, not the
    simulated robot's. Returns the largest velocity and acceleration ratios."""
    whose = "the plan commands" if commanded else "the simulated robot reaches"
    low = limits.lower - options.position_tolerance - PRECISION
    high = limits.upper + options.position_tolerance + PRECISION
    vmax = limits.velocity * (1 + options.velocity_tolerance) * (1 + PRECISION)
    amax = limits.acceleration * (1 + options.acceleration_tolerance) * (1 + PRECISION)
    for j, name in enumerate(limits.names):
        recorder.first(POSITION_LIMIT, times, q[:, j], (q[:, j] < low[j]) | (q[:, j] > high[j]),
                       name, limits.upper[j] if q[:, j].max() > high[j] else limits.lower[j],
                       lambda x, n=name: f"{n} leaves its range: {whose} {x:.4f} rad "
                                         f"({limits.lower[j]:.4f} to {limits.upper[j]:.4f}).")
        recorder.first(VELOCITY_LIMIT, times, v[:, j], np.abs(v[:, j]) > vmax[j], name,
                       limits.velocity[j],
                       lambda x, n=name, m=limits.velocity[j]: f"{n}: {whose} {abs(x):.4f} "
                                                               f"rad/s; its limit is {m:.4f}.")
        recorder.first(ACCELERATION_LIMIT, times, a[:, j], np.abs(a[:, j]) > amax[j], name,
                       limits.acceleration[j],
                       lambda x, n=name, m=limits.acceleration[j]: f"{n}: {whose} {abs(x):.4f} "
                                                                   f"rad/s^2; its limit is {m:.4f}.")
    return (float(np.max(np.abs(v) / limits.velocity)) if len(v) else 0.0,
            float(np.max(np.abs(a) / limits.acceleration)) if len(a) else 0.0)


def check_torques(recorder: Recorder, limits: JointLimits, times: np.ndarray,
                  torques: np.ndarray, options) -> float:
    """The torques the controller asks for against the drives' limits; returns the largest
    ratio."""
    if not len(torques):
        return 0.0
    emax = limits.effort * (1 + options.torque_tolerance) * (1 + PRECISION)
    for j, name in enumerate(limits.names):
        recorder.first(TORQUE_LIMIT, times, torques[:, j], np.abs(torques[:, j]) > emax[j], name,
                       limits.effort[j],
                       lambda x, n=name, m=limits.effort[j]: f"{n} needs {abs(x):.2f} N m; its "
                                                             f"drive gives {m:.2f} N m.")
    return float(np.max(np.abs(torques) / limits.effort))


def check_tracking(recorder: Recorder, names: list[str], times: np.ndarray, q: np.ndarray,
                   q_ref: np.ndarray, tolerance: float) -> float:
    """Tracking errors past ``tolerance`` (rad); the largest error over the tolerance."""
    error = q - q_ref
    for j, name in enumerate(names):
        recorder.first(TRACKING_ERROR, times, error[:, j], np.abs(error[:, j]) > tolerance, name,
                       tolerance, lambda x, n=name: f"{n} departs from its reference by "
                                                    f"{abs(x):.4f} rad.")
    return float(np.max(np.abs(error)) / tolerance) if error.size and tolerance > 0 else 0.0


def check_trajectory(recorder: Recorder, names: list[str], t: np.ndarray, q: np.ndarray,
                     v: np.ndarray | None, a: np.ndarray | None, velocity: np.ndarray) -> bool:
    """The trajectory's own consistency; False when it cannot be simulated."""
    for name, array in (("velocities", v), ("accelerations", a)):
        if array is None or np.shape(array) != q.shape:
            recorder.add(DISCONTINUITY, 0.0, name, 0.0, 0.0,
                         f"Every trajectory point needs {name} for every joint.")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        recorder.add(DISCONTINUITY, float(t[k + 1]), "time_from_start", float(steps[k]), 0.0,
                     f"Times must increase strictly; point {k + 1} is not after point {k}.")
        return False
    # A step larger than the velocity limit allows over its interval is a jump.
    allowed = velocity[None, :] * steps[:, None]
    jumps = np.abs(np.diff(q, axis=0)) > allowed * (1 + PRECISION)
    for k, j in zip(*np.nonzero(jumps)):
        recorder.add(DISCONTINUITY, float(t[k + 1]), names[j], float(abs(q[k + 1, j] - q[k, j])),
                     float(allowed[k, j]), f"{names[j]} jumps between points {k} and {k + 1}.")
    return True
