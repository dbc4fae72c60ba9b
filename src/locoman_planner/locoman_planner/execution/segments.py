"""A plan as a robot controller takes it: motion segments between latch commands.

A trajectory controller (ros2_control's joint_trajectory_controller) takes one
FollowJointTrajectory goal at a time, and an SI driver one latch command at a time, with the
robot at rest. So the plan's trajectory is cut at the time of every latch command: each
piece between two commands is one controller goal, and each command is sent once the
motion before it has ended. Latch commands happen at rest on a point of the trajectory (the
planner's timing puts them there), so a cut never falls inside a motion.
ROS-free. Units: s of plan time, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoman_planner.contact.plan import LatchEvent

TIME_TOLERANCE = 1e-6  # s: a latch command sits on a trajectory point within this


@dataclass(frozen=True)
class MotionSegment:
    """Points ``first``..``last`` (inclusive) of the plan's trajectory, from plan time
    ``start`` to ``end``; the controller goal's times are counted from ``start``."""
    first: int
    last: int
    start: float
    end: float


@dataclass(frozen=True)
class ControllerStep:
    """One thing to send: a motion segment, or a latch command (exactly one is set)."""
    motion: MotionSegment | None = None
    latch: LatchEvent | None = None


def controller_steps(t: np.ndarray, latches: list[LatchEvent]) -> list[ControllerStep]:
    """The plan of trajectory times ``t`` (s, increasing) and ``latches`` as the controller
    and the SI driver take it, in order. A segment has at least two points; commands at the
    same time follow one another with no motion between. Raises ValueError when a command
    is not on a trajectory point (the plan was not timed for a controller)."""
    t = np.asarray(t, dtype=float)
    steps: list[ControllerStep] = []
    first = 0
    for event in sorted(latches, key=lambda e: e.time):
        k = int(np.argmin(np.abs(t - event.time)))
        if abs(t[k] - event.time) > TIME_TOLERANCE:
            raise ValueError(f"the {'latch' if event.latch else 'unlatch'} of "
                             f"{event.interface_a} and {event.interface_b} at "
                             f"{event.time:.6f} s is on no trajectory point (nearest "
                             f"{t[k]:.6f} s)")
        if k > first:
            steps.append(ControllerStep(motion=MotionSegment(first, k, float(t[first]),
                                                             float(t[k]))))
            first = k
        steps.append(ControllerStep(latch=event))
    if len(t) - 1 > first:
        steps.append(ControllerStep(motion=MotionSegment(first, len(t) - 1, float(t[first]),
                                                         float(t[-1]))))
    return steps
