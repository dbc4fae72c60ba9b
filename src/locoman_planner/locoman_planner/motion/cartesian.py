"""Straight Cartesian moves of an end effector's SI: the approach onto an SI before latching
and the retreat from it after unlatching, along the SI's axis.

Poses are in the rooted model's universe (the grounded SI's frame); joint vectors in model
order.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_planner.model.robot import RootedModel
from locoman_planner.motion.ik import IkOptions, solve_ik


def cartesian_line(rooted: RootedModel, link: str, q_start: np.ndarray, goal: pin.SE3,
                   is_valid: Callable[[np.ndarray], bool], step: float = 0.005,
                   max_joint_step: float = 0.15,
                   movable: np.ndarray | None = None) -> Outcome[np.ndarray]:
    """Joint waypoints (K, joints) that move ``link``'s frame on a straight line (and a
    uniform turn) from where it is at ``q_start`` to ``goal``, every ``step`` m.

    ``movable``: model q indices allowed to move (as ``solve_ik``'s; default the chain), so
    that two arms sharing a joint can each keep it still.

    Fails with NO_IK_SOLUTION when a pose on the line is out of reach or needs a joint to
    jump more than ``max_joint_step`` rad between steps (a singularity or a flip), and
    with TARGET_IN_COLLISION when a pose on the line collides.
    """
    model, data = rooted.model, rooted.model.createData()
    frame = rooted.frame_id(link)
    pin.framesForwardKinematics(model, data, q_start)
    start = data.oMf[frame].copy()
    motion = pin.log6(start.actInv(goal))
    length = float(np.linalg.norm(motion.linear))
    count = max(1, int(np.ceil(length / step)))
    options = IkOptions(starts=1, max_step=0.1)
    rng = np.random.default_rng(0)  # unused: one start only, from the previous step
    waypoints = [np.array(q_start, dtype=float)]
    for k in range(1, count + 1):
        target = start * pin.exp6(motion * (k / count))
        outcome = solve_ik(rooted, link, target, waypoints[-1], options, rng, movable=movable)
        if not outcome.ok:
            return Outcome.failure(ErrorCode.NO_IK_SOLUTION,
                                   f"{link} cannot follow the straight line to the SI "
                                   f"({k * length / count:.3f} of {length:.3f} m): {outcome.message}")
        q = outcome.value
        if np.max(np.abs(q - waypoints[-1])) > max_joint_step:
            return Outcome.failure(ErrorCode.NO_IK_SOLUTION,
                                   f"{link}'s straight line to the SI passes near a singularity "
                                   f"({k * length / count:.3f} of {length:.3f} m).")
        if not is_valid(q):
            return Outcome.failure(ErrorCode.TARGET_IN_COLLISION,
                                   f"{link}'s straight line to the SI collides "
                                   f"{k * length / count:.3f} m along its {length:.3f} m.")
        waypoints.append(q)
    return Outcome.success(np.array(waypoints))
