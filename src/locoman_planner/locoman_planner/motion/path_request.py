"""What the path-planning layer is asked: its options, one motion's request, and the joints
a request holds still. Joint vectors are in physical order."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from locoman_common.state import ContactState
from locoman_planner.model.robot import Robot
from locoman_planner.motion.certified import CertifyOptions
from locoman_planner.motion.ik import IkOptions
from locoman_planner.motion.joint_path import RrtOptions
from locoman_planner.motion.margin import DEFAULT_MARGIN, margin_error
from locoman_planner.motion.timing import TimingOptions


@dataclass
class PathOptions:
    """Options of the path-planning layer."""
    rrt: RrtOptions = field(default_factory=RrtOptions)
    ik: IkOptions = field(default_factory=IkOptions)
    timing: TimingOptions = field(default_factory=TimingOptions)
    certify: CertifyOptions = field(default_factory=CertifyOptions)
    approach_distance: float = 0.05  # m, Cartesian approach and retreat along the SI axis
    cartesian_step: float = 0.005  # m between IK solutions on a Cartesian line
    at_si_tolerance: float = 2e-3  # m (and 10x that in rad): an end effector this close to
    # an SI's mating pose is taken to be at that SI
    planning_clearance: float = 0.01  # m: a transfer is first planned keeping every moving
    # pair this far apart (less where its start or goal is closer), so that its certificate
    # is quick; a preference, not a limit: if that fails, the transfer is planned without
    # it. 0 = plan without it straight away.
    # Headroom, in [0, 0.5): every joint velocity, acceleration and torque and every SI load
    # component is planned to at most (1 - margin) of its limit (``motion.margin``). The
    # timing's own scales apply when they are lower.
    margin: float = DEFAULT_MARGIN

    def __post_init__(self) -> None:
        if margin_error(self.margin):
            raise ValueError(margin_error(self.margin))
        if self.approach_distance <= 0 or self.cartesian_step <= 0 or self.at_si_tolerance <= 0:
            raise ValueError("approach_distance, cartesian_step and at_si_tolerance must be > 0")
        if self.planning_clearance < 0:
            raise ValueError("planning_clearance must be >= 0")

    @property
    def ceiling(self) -> float:
        """The fraction of each limit that motions are planned to: 1 - margin."""
        return 1.0 - self.margin


@dataclass
class PathRequest:
    """One motion. The goal is ``goal_q`` (physical order, rad) or ``goal_interface``."""
    start: ContactState
    goal_q: np.ndarray | None = None
    goal_interface: str = ""
    goal_rotation_index: int = 0  # 1..4; 0 = the least static torque at the goal
    placed_interface: str = ""  # holding an object: its SI that goes onto goal_interface;
    # "" = its first SI other than the grasp
    moving_end_effector: str = ""  # "" = the first groundable end effector not grounded
    cartesian_approach: bool = True
    max_planning_time: float = 5.0  # s, the whole request
    seed: int = 0
    # End effectors whose posture is held (an arm carrying an object while the robot walks):
    # the joints that move them but not the moving end effector (``held_still_joints``) keep
    # their start values, or, with ``held_posture`` (physical order, rad; only those joints
    # are read), go there at the goal and stay there from then on.
    hold_still: tuple[str, ...] = ()
    held_posture: np.ndarray | None = None


def held_still_joints(robot: Robot, state: ContactState, moving: str,
                      hold_still: tuple[str, ...]) -> np.ndarray:
    """Physical indices of the joints that move an end effector of ``hold_still``
    relative to the grounded SI but do not move ``moving``'s SI."""
    grounded = state.grounded_end_effector
    rooted = robot.rooted(grounded)

    def joints(ee: str) -> np.ndarray:
        link = robot.end_effectors[ee].interface_link
        return rooted.physical_of_model[rooted.chain_q_indices(link)]

    held = [joints(ee) for ee in hold_still if ee != grounded]
    if not held:
        return np.zeros(0, dtype=int)
    return np.setdiff1d(np.concatenate(held), joints(moving))
