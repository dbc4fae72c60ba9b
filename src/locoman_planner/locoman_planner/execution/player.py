"""Playing a plan on a robot, in real time or scaled: the executor's work loop, ROS-free.

The robot is reached through one small interface (``Robot``): joint references out, latch
commands out, the joint positions it rests at in. The simulated robot of the executor node
is one implementation; a flight or ground controller is another (e.g. a
JointTrajectoryController fed the references, and
the latch commands sent to the SIs' driver). The player sends the plan's reference at its
``rate``, each latch command at its time, and looks for a stop request at every period:
then it slows the robot down along the plan's path within its acceleration limits
(execution.stop) and holds. It returns the world state where the robot ended: the plan's
end state, or where it stopped, with a latch or unlatch that was executing when it stopped
reported as such (its outcome is the SI's to tell, not the player's to guess).
Units: s (plan time unless said), rad, rad/s, rad/s^2.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_planner.contact.plan import LatchEvent, TaskPlan
from locoman_planner.execution.stop import StopOptions, at_time, position_at, stop_along_path
from locoman_planner.execution.world import WorldState


class Robot(Protocol):
    """Where the player's output goes."""

    def send_reference(self, time: float, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """Joint reference (physical order) for ``time`` s of wall time since the play
        started: the plan time over the time scale (during a stop, the stop's own time
        after the plan time it was asked at)."""

    def send_latch(self, command: LatchEvent) -> None:
        """A latch or unlatch command, at the time the plan gives it."""

    def joint_positions(self) -> np.ndarray | None:
        """The measured joint positions (physical order, rad), read once the robot rests at
        the end or after a stop; None: it rests at its last reference (a robot that follows
        its reference exactly)."""


@dataclass
class PlayOptions:
    """``rate``: references per second of wall time (Hz); ``time_scale``: plan seconds per
    wall second (0.5 = half speed); ``max_time_scale``: the fastest allowed, 1 = as planned
    (faster breaks the plan's velocity and acceleration limits on a real robot; only a
    simulated one may replay faster); ``stop``: how a stop is computed."""
    rate: float = 100.0
    time_scale: float = 1.0
    max_time_scale: float = 1.0
    stop: StopOptions = field(default_factory=StopOptions)

    def __post_init__(self) -> None:
        if not 1.0 <= self.rate <= 10000.0:
            raise ValueError("rate must be in [1, 10000] Hz")
        if not 1.0 <= self.max_time_scale <= 1000.0:
            raise ValueError("max_time_scale must be in [1, 1000]")
        if not 0.0 < self.time_scale <= self.max_time_scale:
            raise ValueError(f"time_scale must be in (0, {self.max_time_scale:g}]"
                             + (": faster than planned breaks the plan's velocity and "
                                "acceleration limits" if self.max_time_scale == 1.0 else ""))


@dataclass
class PlayResult:
    completed: bool  # the whole plan ran; False: stopped at ``plan_time``
    plan_time: float  # s of plan time where the robot rests now
    world: WorldState  # the world where the robot rests now
    latch_in_progress: str  # "" or a sentence: a latch executing when the robot stopped
    references: int  # joint references sent
    stop_duration: float = 0.0  # wall s the stop took
    stop_acceleration_ratio: float = 0.0  # largest |a| / limit along the stop


def play(scene: Scene, world: WorldState, plan: TaskPlan, robot: Robot, options: PlayOptions,
         clock: Callable[[], float], sleep: Callable[[float], None],
         should_stop: Callable[[], bool],
         on_progress: Callable[[float], None] | None = None) -> Outcome[PlayResult]:
    """Play ``plan`` from ``world`` on ``robot``: INVALID_GOAL (naming the difference) when
    the plan does not start where the world is; otherwise the PlayResult."""
    difference = world.difference(plan.start, latched=plan.start_latched)
    if difference:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"The plan does not start where the robot is: {difference}")
    traj, scale = plan.trajectory, options.time_scale
    steps = [(s.start_time, s.grounded_end_effector) for s in plan.steps]
    latches = sorted(plan.latches, key=lambda e: e.time)
    period, began, sent, references, ticks = 1.0 / options.rate, clock(), 0, 0, 0
    end = float(traj.t[-1])
    while True:
        tau = min(end, (clock() - began) * scale)
        while sent < len(latches) and latches[sent].time <= tau + 1e-9:
            robot.send_latch(latches[sent])
            sent += 1
        if should_stop() and tau < end:
            return Outcome.success(_stop(scene, world, plan, robot, options, clock, sleep,
                                         tau, latches[:sent], steps, references))
        robot.send_reference(tau / scale, position_at(traj.t, traj.q, traj.v, tau),
                             at_time(traj.t, traj.v, tau) * scale,
                             at_time(traj.t, traj.a, tau) * scale * scale)
        references += 1
        if on_progress is not None:
            on_progress(tau)
        if tau >= end:
            break
        ticks += 1  # on a schedule: the work of a period does not slow the rate down
        sleep(max(0.0, began + ticks * period - clock()))
    measured = robot.joint_positions()
    rests = plan.end if measured is None else dataclasses.replace(
        plan.end, q=np.array(measured, dtype=float))
    after = world.after(scene, latches, steps, end, rests)
    return Outcome.success(PlayResult(True, end, after, "", references))


def _stop(scene, world, plan, robot, options, clock, sleep, tau, sent, steps,
          references) -> PlayResult:
    """Slow down from plan time ``tau`` along the path and hold; the world where it rests."""
    traj, scale = plan.trajectory, options.time_scale
    # The scaled plan (t / s, v s, a s^2) is the one the robot follows.
    stop = stop_along_path(traj.t / scale, traj.q, traj.v * scale, traj.a * scale * scale,
                           tau / scale, scene.robot.acceleration_limit, options.stop)
    began, period, asked = clock(), 1.0 / options.rate, tau / scale
    samples = list(range(0, len(stop.t), max(1, int(round(period / options.stop.period)))))
    if samples[-1] != len(stop.t) - 1:
        samples.append(len(stop.t) - 1)  # the rest itself
    for k in samples:
        sleep(max(0.0, began + stop.t[k] - clock()))
        robot.send_reference(asked + stop.t[k], stop.q[k], stop.v[k], stop.a[k])
        references += 1
    rest = float(stop.tau[-1]) * scale
    measured = robot.joint_positions()
    after = world.at(scene, sent, steps, rest, stop.q[-1] if measured is None else measured)
    return PlayResult(False, rest, after, _executing(plan, sent, rest), references,
                      stop.duration, stop.max_acceleration_ratio)


def _executing(plan: TaskPlan, sent: list[LatchEvent], rest: float) -> str:
    """A sentence when the robot stopped inside the rest of a latch or unlatch it had
    commanded (the SI may or may not have finished), else ""."""
    for step in plan.steps:
        if step.kind in ("latch", "unlatch") and step.start_time <= rest < step.end_time:
            command = next((e for e in reversed(sent) if e.time <= rest
                            and e.time >= step.start_time - 1e-9), None)
            if command is None:
                continue
            word = "latch" if command.latch else "unlatch"
            return (f"The {word} of {command.interface_a} and {command.interface_b} was "
                    f"commanded at {command.time:.2f} s and was executing when the robot "
                    f"stopped at {rest:.2f} s (its rest lasts until {step.end_time:.2f} s): "
                    "whether it completed is for the SI to report; the world state counts it "
                    "as commanded.")
    return ""
