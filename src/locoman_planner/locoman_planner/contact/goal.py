"""A task as the contact-planning layer takes it (``TaskGoal``, its kind one of the numbers
below, as the PlanTask action's goal gives them), the layer's options (``TaskOptions``) and
what it answers (``TaskResult``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from locoman_common.state import ContactState
from locoman_planner.contact.graph import SearchGraph
from locoman_planner.contact.locomotion import LocomotionOptions
from locoman_planner.contact.plan import TaskPlan
from locoman_planner.motion.path_planner import PathOptions

LOCOMOTION_TASK, MANIPULATION_TASK, LOCO_MANIPULATION_TASK = 1, 2, 3
# Beyond the paper (issue 14): carry the object while walking; two arms, two objects.
PICK_RELOCATE_PLACE_TASK, DUAL_ARM_TASK, RECONFIGURE_TASK = 4, 5, 6
DETACH, ATTACH = 1, 2  # RECONFIGURE's reconfigurations, as the PlanTask action's constants


@dataclass
class TaskGoal:
    """A task, as the PlanTask action's goal gives it (weights: 0 = the default)."""
    task: int
    start: ContactState
    target_support: str = ""
    target_rotation_index: int = 0
    target_end_effector: str = ""
    object_id: str = ""
    grasp_interface: str = ""
    place_support: str = ""
    place_rotation_index: int = 0
    end_effector: str = ""
    # DUAL_ARM_MANIPULATION's second object, moved by the other arm at the same time.
    second_object_id: str = ""
    second_grasp_interface: str = ""
    second_place_support: str = ""
    second_place_rotation_index: int = 0
    w_vertex: float = 0.0
    w_edge: float = 0.0
    w_locomotion: float = 0.0
    w_manipulation: float = 0.0
    max_planning_time: float = 0.0
    seed: int = 0
    max_alternatives: int = 0
    include_graph: bool = False  # record the locomotion graph (TaskResult.graph)
    # The fraction of every limit to keep free, in [0, 0.5); None = the path options' margin.
    margin: float | None = None
    # RECONFIGURE: DETACH (1) or ATTACH (2), the module it concerns, and the assembly the
    # robot is to be after it ("" = any the robot file allows).
    reconfiguration: int = 0
    module_id: str = ""
    assembly: str = ""


@dataclass
class TaskOptions:
    """Defaults and fixed settings of the contact-planning layer."""
    path: PathOptions = field(default_factory=PathOptions)
    locomotion: LocomotionOptions = field(default_factory=LocomotionOptions)
    w_locomotion: float = 1.0
    w_manipulation: float = 1.0
    max_planning_time: float = 30.0  # s, for a goal that gives 0
    latch_duration: float = 2.0  # s the robot rests while an SI latches or unlatches
    # s the robot rests at latched-ready before a latch command: a robot whose model is not
    # exact lags its reference a little, and a latch closes only on an SI at rest (the
    # validator's rest_velocity_tolerance, 1e-3 rad/s). 0.5 s is about two time constants of
    # the validator controller's slowest pole (0.26 s); D4 with the plant 5 % heavier still
    # moved at 1.4e-3 rad/s after 0.25 s. 0 = latch as the motion ends.
    settle_time: float = 0.5
    # Loco-manipulation: once a plan of eq. 2 cost C is found, the search goes on only with
    # groundings whose lower bound is below C / (1 + optimality_gap): 0 = until nothing left
    # can beat the best plan at all; inf = the first plan found (the paper's loop). The
    # default, 1, goes on while a grounding could halve the cost: the static bound of c_m
    # is well below the planned c_m, so 0 tries many groundings that cannot win.
    optimality_gap: float = 1.0

    def __post_init__(self) -> None:
        if min(self.w_locomotion, self.w_manipulation) < 0 or self.max_planning_time <= 0 \
                or self.latch_duration <= 0:
            raise ValueError("weights must be >= 0, max_planning_time and latch_duration > 0")
        if not 0 <= self.settle_time <= 60:
            raise ValueError("settle_time must be in [0, 60] s")
        if not self.optimality_gap >= 0:
            raise ValueError("optimality_gap must be >= 0 (inf: the first plan found)")


@dataclass
class TaskResult:
    plan: TaskPlan
    alternatives: list[TaskPlan]
    graph_nodes: int
    candidates: int
    attempts: list[str] = field(default_factory=list)  # what validation tried, in order
    violations: list = field(default_factory=list)  # the last failed validation's
    validation_time: float = 0.0
    # One per alternative: True only where the validator passed that plan. Empty = none
    # of them was validated.
    alternatives_validated: list[bool] = field(default_factory=list)
    graph: SearchGraph | None = None  # when the goal's include_graph: the locomotion graph
    # When validation measured it: the plan's robustness (the largest model uncertainty it
    # stays valid under, a fraction) and the limit that binds first.
    robustness: tuple[float, str] | None = None

    def alternative_flags(self) -> list[bool]:
        """``alternatives_validated`` with one entry per alternative."""
        flags = list(self.alternatives_validated)
        return flags + [False] * (len(self.alternatives) - len(flags))
