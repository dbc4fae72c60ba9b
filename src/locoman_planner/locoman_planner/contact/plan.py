"""Task plans: one trajectory of the physical joints, timed latch commands, and the contact
sequence, assembled motion by motion on one timeline."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from locoman_planner.model.state import ContactState
from locoman_planner.motion.path_planner import PlannedPath
from locoman_planner.motion.timing import Trajectory

LOCOMOTION, MANIPULATION = 1, 2  # phases, as PlanStep.PHASE_*
KINDS = {"transfer": 1, "approach": 2, "retreat": 3, "latch": 4, "unlatch": 5}  # as PlanStep


@dataclass
class LatchEvent:
    time: float  # s from the plan's start
    interface_a: str
    interface_b: str
    rotation_index: int
    latch: bool


@dataclass
class Step:
    kind: str  # a key of KINDS
    phase: int
    contact_index: int
    start_time: float
    end_time: float
    grounded_end_effector: str
    moving_end_effector: str = ""
    from_interface: str = ""
    to_interface: str = ""
    max_torque_ratio: float = 0.0
    cost: float = 0.0


@dataclass
class TaskPlan:
    """A whole plan. ``trajectory`` is in the robot's physical joint order."""
    robot: str
    scene: str
    trajectory: Trajectory
    latches: list[LatchEvent]
    steps: list[Step]
    start: ContactState
    end: ContactState
    cost: float = 0.0
    max_torque_ratio: float = 0.0
    max_wrench_ratio: float = 0.0
    notes: dict = field(default_factory=dict)  # what the planner chose (rotation indices...)

    def walking_steps(self) -> int:
        return len({s.contact_index for s in self.steps if s.phase == LOCOMOTION})


class PlanBuilder:
    """Appends motions and latch rests to one timeline, starting from a contact state."""

    def __init__(self, robot: str, scene: str, start: ContactState, period: float,
                 latch_duration: float) -> None:
        self.robot, self.scene = robot, scene
        self.start = copy.deepcopy(start)
        self.period, self.latch_duration = period, latch_duration
        self.trajectory = Trajectory(np.array([0.0]), start.q[None, :].copy(),
                                     np.zeros((1, len(start.q))), np.zeros((1, len(start.q))))
        self.latches: list[LatchEvent] = []
        self.steps: list[Step] = []
        self.max_torque_ratio = 0.0
        self.max_wrench_ratio = 0.0

    @property
    def now(self) -> float:
        return self.trajectory.duration

    def motion(self, planned: PlannedPath, phase: int, contact_index: int, grounded: str,
               cost: float = 0.0) -> None:
        offset = self.now
        self.trajectory = self.trajectory.then(planned.trajectory)
        for segment in planned.segments:
            self.steps.append(Step(segment.kind, phase, contact_index, offset + segment.start_time,
                                   offset + segment.end_time, grounded,
                                   planned.moving_end_effector, segment.from_interface,
                                   segment.to_interface, planned.max_torque_ratio,
                                   cost if segment.kind == "transfer" else 0.0))
        self.max_torque_ratio = max(self.max_torque_ratio, planned.max_torque_ratio)
        self.max_wrench_ratio = max(self.max_wrench_ratio, planned.max_wrench_ratio)

    def latch(self, interface_a: str, interface_b: str, rotation_index: int, latch: bool,
              phase: int, contact_index: int, grounded: str, moving: str = "") -> None:
        """A latch command now, then a rest while it executes."""
        begin = self.now
        self.latches.append(LatchEvent(begin, interface_a, interface_b, rotation_index, latch))
        rest = Trajectory.rest(self.trajectory.q[-1], self.latch_duration, self.period)
        self.trajectory = self.trajectory.then(rest)
        self.steps.append(Step("latch" if latch else "unlatch", phase, contact_index, begin,
                               self.now, grounded, moving, interface_a, interface_b))

    def build(self, end: ContactState, cost: float, notes: dict) -> TaskPlan:
        return TaskPlan(self.robot, self.scene, self.trajectory, list(self.latches),
                        list(self.steps), self.start, copy.deepcopy(end), cost,
                        self.max_torque_ratio, self.max_wrench_ratio, dict(notes))


def slowed(plan: TaskPlan, factor: float) -> TaskPlan:
    """The same plan, ``factor`` times slower: the same joint path and contact sequence,
    times stretched, velocities divided by ``factor`` and accelerations by its square."""
    if factor < 1.0:
        raise ValueError("a plan can only be slowed down (factor >= 1)")
    t = plan.trajectory
    slow = copy.copy(plan)
    slow.trajectory = Trajectory(t.t * factor, t.q.copy(), t.v / factor, t.a / factor ** 2)
    slow.latches = [LatchEvent(e.time * factor, e.interface_a, e.interface_b, e.rotation_index,
                               e.latch) for e in plan.latches]
    slow.steps = [Step(s.kind, s.phase, s.contact_index, s.start_time * factor,
                       s.end_time * factor, s.grounded_end_effector, s.moving_end_effector,
                       s.from_interface, s.to_interface, s.max_torque_ratio, s.cost)
                  for s in plan.steps]
    slow.notes = dict(plan.notes, slowed=factor)
    return slow
