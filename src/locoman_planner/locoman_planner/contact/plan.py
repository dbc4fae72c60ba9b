"""Task plans: one trajectory of the physical joints, timed latch commands, and the contact
sequence, assembled motion by motion on one timeline."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from locoman_common.state import ContactState
from locoman_planner.contact.latches import moving_joints
from locoman_planner.motion.margin import Margins, kept_margins
from locoman_planner.motion.path_planner import PathPlanner, PlannedPath
from locoman_planner.motion.timing import Trajectory

LOCOMOTION, MANIPULATION, RECONFIGURATION = 1, 2, 3  # phases, as PlanStep.PHASE_*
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
    """One segment of the plan, on its timeline (s). ``max_torque_ratio`` and
    ``max_wrench_ratio`` are over this step's own samples: a motion segment's own part of
    the motion (with the rest it starts or ends at, for a motion's first and last), a
    latch or unlatch rest the static load of holding still in the contact state that
    carries the robot meanwhile (before a latch completes, after an unlatch)."""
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
    max_wrench_ratio: float = 0.0
    state: ContactState | None = None  # a motion's contact state (to re-evaluate it); None for a rest
    # Every end effector the step moves: () = just ``moving_end_effector``; a dual-arm
    # motion moves both arms (``moving_end_effector`` is then the first of them, and a
    # segment's from/to interfaces name both SIs joined by "+").
    moving_end_effectors: tuple[str, ...] = ()

    def movers(self) -> tuple[str, ...]:
        """The end effectors this step moves."""
        if self.moving_end_effectors:
            return self.moving_end_effectors
        return (self.moving_end_effector,) if self.moving_end_effector else ()


@dataclass
class TaskPlan:
    """A whole plan. ``trajectory`` is in the robot's physical joint order.

    ``cost`` is the objective the planner minimised, and exactly the sum of the steps'
    ``cost`` (each term sits on one step): LOCOMOTION, the sum over walking steps of
    w_vertex c_v + w_edge c_e (c_v the normalised distance to the target, c_e the step's
    largest torque ratio), each on the step's TRANSFER; MANIPULATION, w_manipulation c_m
    (c_m the largest torque ratio along the pick, carry and release motions), on the
    motion segment where that largest ratio occurs; LOCO_MANIPULATION, w_locomotion c_l(b)
    (the relocation cost of eq. 2) on the TRANSFER of the last walking step, plus
    w_manipulation c_m as for MANIPULATION. ``max_torque_ratio`` and ``max_wrench_ratio``
    are the max over the steps.
    """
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
    # Every pair of SIs latched at the start (ContactState.latched_pairs): what ``start``
    # implies, and the other end effectors latched to supports (a walk's trailing foot).
    start_latched: tuple[tuple[str, str, int], ...] = ()
    margin: float = 0.0  # the fraction of every limit it was planned to keep free

    def walking_steps(self) -> int:
        return len({s.contact_index for s in self.steps if s.phase == LOCOMOTION})

    def kept_margins(self, velocity_limit: np.ndarray, acceleration_limit: np.ndarray
                     ) -> Margins:
        """The margin it keeps on each kind of limit, given the robot's joint velocity
        (rad/s) and acceleration (rad/s^2) limits in physical order."""
        t = self.trajectory
        return kept_margins(t.v, t.a, velocity_limit, acceleration_limit,
                            self.max_torque_ratio, self.max_wrench_ratio)


class PlanBuilder:
    """Appends motions and latch rests to one timeline, starting from a contact state.

    Given the robot (``kinematics``), it keeps track of the end effectors latched to
    supports (``latched``: those at the start besides the grounded one) and refuses a
    motion that moves a joint between the grounded SI and another latched one: a plan
    never moves a closed chain."""

    def __init__(self, robot: str, scene: str, start: ContactState, period: float,
                 latch_duration: float, kinematics=None, latched=(),
                 supports: frozenset[str] = frozenset(), settle_time: float = 0.0) -> None:
        self.robot, self.scene = robot, scene
        self.kinematics, self.supports = kinematics, supports
        # end effector -> support, for every end effector latched to a support
        self.anchored: dict[str, str] = {start.grounded_end_effector: start.base_support}
        self.anchored.update({latch.end_effector: latch.support for latch in latched})
        self.start = copy.deepcopy(start)
        self.start_latched = start.latched_pairs(latched)
        self.period, self.latch_duration = period, latch_duration
        self.settle_time = settle_time  # s at rest before each latch command
        self.trajectory = Trajectory(np.array([0.0]), start.q[None, :].copy(),
                                     np.zeros((1, len(start.q))), np.zeros((1, len(start.q))))
        self.latches: list[LatchEvent] = []
        self.steps: list[Step] = []
        self._last_motion: PlannedPath | None = None
        self._waiting: list[Step] = []  # unlatch rests: held by the next motion's state

    @property
    def now(self) -> float:
        return self.trajectory.duration

    def motion(self, planned: PlannedPath, phase: int, contact_index: int, grounded: str,
               cost: float = 0.0, cost_segment: int | None = None,
               moving: tuple[str, ...] = ()) -> None:
        """Append a motion; ``cost`` goes on its segment number ``cost_segment`` (default:
        its transfer, else its first segment). ``moving``: every end effector it moves,
        when more than the path's one (a joint motion of both arms)."""
        self._check_open_chain(planned, grounded)
        if cost_segment is None:
            kinds = [segment.kind for segment in planned.segments]
            cost_segment = kinds.index("transfer") if "transfer" in kinds else 0
        offset = self.now
        self.trajectory = self.trajectory.then(planned.trajectory)
        last = len(planned.segments) - 1
        for k, segment in enumerate(planned.segments):
            # A motion starts and ends at rest: its first and last samples hold the robot
            # still there, so those segments carry the static load too.
            rests = [planned.start_rest] * (k == 0) + [planned.end_rest] * (k == last)
            self.steps.append(Step(segment.kind, phase, contact_index, offset + segment.start_time,
                                   offset + segment.end_time, grounded,
                                   planned.moving_end_effector, segment.from_interface,
                                   segment.to_interface,
                                   max([segment.max_torque_ratio] + [r.torque for r in rests]),
                                   cost if k == cost_segment else 0.0,
                                   max([segment.max_wrench_ratio] + [r.wrench for r in rests]),
                                   planned.state, tuple(moving)))
        for rest in self._waiting:
            rest.max_torque_ratio, rest.max_wrench_ratio = (planned.start_rest.torque,
                                                            planned.start_rest.wrench)
        self._waiting = []
        self._last_motion = planned

    def latch(self, interface_a: str, interface_b: str, rotation_index: int, latch: bool,
              phase: int, contact_index: int, grounded: str, moving: str = "",
              cost: float = 0.0, rest_load: tuple[float, float] | None = None) -> None:
        """A latch command now (a latch: after ``settle_time`` at rest, for the robot to come
        to rest within the latch's capture before it closes), then a rest while it
        executes; the step covers both. Until a latch completes the robot is carried as in
        the motion before it; after an unlatch, as in the next, or as ``rest_load`` says
        (its torque and SI load ratios: a plan's last unlatch, with no motion after it)."""
        begin = self.now
        if latch and self.settle_time > 0:
            self.trajectory = self.trajectory.then(
                Trajectory.rest(self.trajectory.q[-1], self.settle_time, self.period))
        if interface_b in self.supports and interface_a in self.anchored_candidates():
            if latch:
                self.anchored[interface_a] = interface_b
            elif self.anchored.get(interface_a) == interface_b:
                del self.anchored[interface_a]
        self.latches.append(LatchEvent(self.now, interface_a, interface_b, rotation_index, latch))
        rest = Trajectory.rest(self.trajectory.q[-1], self.latch_duration, self.period)
        self.trajectory = self.trajectory.then(rest)
        step = Step("latch" if latch else "unlatch", phase, contact_index, begin, self.now,
                    grounded, moving, interface_a, interface_b, cost=cost)
        if latch:
            if self._last_motion is None:
                raise ValueError("a latch rest needs a motion before it")
            step.max_torque_ratio = self._last_motion.end_rest.torque
            step.max_wrench_ratio = self._last_motion.end_rest.wrench
        elif rest_load is not None:
            step.max_torque_ratio, step.max_wrench_ratio = rest_load
        else:
            self._waiting.append(step)
        self.steps.append(step)

    def anchored_candidates(self) -> tuple[str, ...]:
        """The robot's end effectors (whose latches to supports are tracked)."""
        return tuple(self.kinematics.end_effectors) if self.kinematics is not None else ()

    def _check_open_chain(self, planned: PlannedPath, grounded: str) -> None:
        """ValueError if the motion moves a joint that moves a latched SI (other than the
        grounded one) relative to the grounded SI."""
        if self.kinematics is None:
            return
        q = planned.trajectory.q
        for ee, support in self.anchored.items():
            if ee == grounded:
                continue
            joints = moving_joints(self.kinematics, grounded, ee)
            if joints.size and np.ptp(q[:, joints], axis=0).max() > 1e-12:
                raise ValueError(f"a motion of {planned.moving_end_effector} moves a closed "
                                 f"chain: {ee} is still latched on {support}")

    def build(self, end: ContactState, cost: float, notes: dict) -> TaskPlan:
        """The plan. ``cost`` is what the planner computed; the plan's cost is the sum of
        the steps' (the same number up to rounding, or the attribution is wrong)."""
        if self._waiting:
            raise ValueError("an unlatch rest needs a motion after it")
        total = sum(step.cost for step in self.steps)
        if not math.isclose(total, cost, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"the steps' costs add up to {total}, not to the plan's {cost}")
        return TaskPlan(self.robot, self.scene, self.trajectory, list(self.latches),
                        list(self.steps), self.start, copy.deepcopy(end), total,
                        max((s.max_torque_ratio for s in self.steps), default=0.0),
                        max((s.max_wrench_ratio for s in self.steps), default=0.0), dict(notes),
                        self.start_latched)


def slowed(plan: TaskPlan, factor: float, paths: PathPlanner) -> TaskPlan:
    """The same plan, ``factor`` times slower: the same joint path and contact sequence,
    times stretched, velocities divided by ``factor`` and accelerations by its square.
    Each motion step's torque and SI load ratios are evaluated again along the slowed
    trajectory with ``paths``' dynamics (rests hold still, so theirs stay); the cost stays
    the one the planner minimised."""
    if factor < 1.0:
        raise ValueError("a plan can only be slowed down (factor >= 1)")
    t = plan.trajectory
    slow = copy.copy(plan)
    slow.trajectory = Trajectory(t.t * factor, t.q.copy(), t.v / factor, t.a / factor ** 2)
    slow.latches = [LatchEvent(e.time * factor, e.interface_a, e.interface_b, e.rotation_index,
                               e.latch) for e in plan.latches]
    slow.steps = []
    for s in plan.steps:
        step = dataclasses.replace(s, start_time=s.start_time * factor,
                                   end_time=s.end_time * factor)
        if s.state is not None:
            loads = paths.window_loads(s.state, slow.trajectory, step.start_time, step.end_time)
            step.max_torque_ratio, step.max_wrench_ratio = loads.torque, loads.wrench
        slow.steps.append(step)
    # An empty plan (a goal already met) has no steps, and no load.
    slow.max_torque_ratio = max((s.max_torque_ratio for s in slow.steps), default=0.0)
    slow.max_wrench_ratio = max((s.max_wrench_ratio for s in slow.steps), default=0.0)
    slow.notes = dict(plan.notes, slowed=factor)
    return slow


def concatenated(first: TaskPlan, then: TaskPlan) -> TaskPlan:
    """``first`` followed by ``then`` (which starts where ``first`` ends) on one timeline:
    ``then``'s times shifted by ``first``'s duration and its contact indices by
    ``first``'s count; costs added, so that the steps' costs still sum to the plan's."""
    offset = first.trajectory.duration
    shift = 1 + max((s.contact_index for s in first.steps), default=-1)
    steps = list(first.steps) + [
        dataclasses.replace(s, start_time=s.start_time + offset, end_time=s.end_time + offset,
                            contact_index=s.contact_index + shift) for s in then.steps]
    latches = list(first.latches) + [dataclasses.replace(e, time=e.time + offset)
                                     for e in then.latches]
    notes = dict(then.notes)
    notes.update({k: v for k, v in first.notes.items() if k not in ("steps", "empty")},
                 steps=first.notes.get("steps", 0) + then.notes.get("steps", 0))
    notes.pop("empty", None)
    return TaskPlan(first.robot, first.scene, first.trajectory.then(then.trajectory), latches,
                    steps, first.start, then.end, first.cost + then.cost,
                    max(first.max_torque_ratio, then.max_torque_ratio),
                    max(first.max_wrench_ratio, then.max_wrench_ratio), notes,
                    first.start_latched)
