"""Headroom on every limit: the margin a motion is planned to, what it keeps, and the
static floor that decides when no motion can keep it.

A margin m in [0, 0.5) asks for every joint velocity, acceleration and torque and every SI
load component at most (1 - m) of its limit. Timing can lower a motion's velocities,
accelerations and their dynamic loads, but not the load of holding still: where that
static floor is above 1 - m, no timing keeps the margin, and the planner names that floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.robot import SiLimits
from locoman_planner.model.dynamics import GroundedDynamics

# The default margin: the largest round fraction with which every shipped task still plans.
# D3 holds module_4 at rest on a grounded SI whose axial load (the robot's and the module's
# weight) is 0.981 of its limit whatever the posture, so a margin above 0.019 refuses it.
DEFAULT_MARGIN = 0.01
MAX_MARGIN = 0.5  # excluded: a plan at half its limits is the most a margin may ask


def margin_error(margin: float) -> str:
    """Why ``margin`` is not a margin ("" when it is one)."""
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) \
            or not math.isfinite(margin) or not 0.0 <= margin < MAX_MARGIN:
        return f"margin must be a fraction in [0, {MAX_MARGIN:g}), not {margin!r}."
    return ""


@dataclass(frozen=True)
class Margins:
    """The margin a motion or plan keeps on each kind of limit: 1 minus its largest ratio of
    that kind (dimensionless; 1 = unloaded, 0 = at a limit)."""
    velocity: float
    acceleration: float
    torque: float
    wrench: float

    def smallest(self) -> float:
        return min(self.velocity, self.acceleration, self.torque, self.wrench)


def kept_margins(v: np.ndarray, a: np.ndarray, velocity_limit: np.ndarray,
                 acceleration_limit: np.ndarray, torque_ratio: float,
                 wrench_ratio: float) -> Margins:
    """The margins of a trajectory's velocities v (rad/s) and accelerations a (rad/s^2),
    (samples, joints) in the limits' joint order, and of its largest torque and SI load
    ratios."""
    velocity = float(np.max(np.abs(v) / velocity_limit, initial=0.0))
    acceleration = float(np.max(np.abs(a) / acceleration_limit, initial=0.0))
    return Margins(1.0 - velocity, 1.0 - acceleration, 1.0 - torque_ratio, 1.0 - wrench_ratio)


@dataclass(frozen=True, order=True)
class Floor:
    """The largest load ratio of holding still at one configuration, and the constraint it
    is on: no timing of a motion through that configuration lowers it."""
    ratio: float
    code: ErrorCode = field(compare=False)  # TORQUE_LIMIT or WRENCH_LIMIT
    what: str = field(compare=False)  # e.g. "the grounded SI's axial load at rest holding m1"

    def refusal(self, margin: float) -> str:
        return f"{self.what} is {self.ratio:.3f} of its limit; no plan keeps a {margin:g} margin"


def rest_floor(dynamics: GroundedDynamics, q: np.ndarray, joint_names: list[str],
               held: tuple[str, ...] = ()) -> Floor:
    """The static floor at ``q`` (model order, rad): the largest of the joint torque ratios
    (``joint_names`` in model order), the grounded SI's load components and each grasp's,
    holding the objects ``held`` (ids, in the dynamics' grasp order)."""
    torques = np.abs(dynamics.torques(q)) / dynamics.effort_limit
    holding = f" holding {' and '.join(held)}" if held else ""
    j = int(np.argmax(torques))
    best = Floor(float(torques[j]), ErrorCode.TORQUE_LIMIT,
                 f"{joint_names[j]}'s torque at rest{holding}")
    loads = [("the grounded SI's", dynamics.si_limits, dynamics.si_wrench().vector)]
    loads += [(f"the SI holding {name}'s", limits, wrench.vector)
              for name, limits, wrench in zip(held, dynamics.all_grasp_limits,
                                              dynamics.grasp_wrenches())]
    for owner, limits, wrench in loads:
        ratios = limits.component_ratios(wrench)
        k = int(np.argmax(ratios))
        if ratios[k] > best.ratio:
            best = Floor(float(ratios[k]), ErrorCode.WRENCH_LIMIT,
                         f"{owner} {SiLimits.COMPONENTS[k]} load at rest{holding}")
    return best


# Failures that a margin can cause (a candidate dropped at the load check); the others
# (a bad goal, the budget, a cancel) are answered as they are.
_REFUSABLE = frozenset({ErrorCode.NO_IK_SOLUTION, ErrorCode.NO_PATH, ErrorCode.TORQUE_LIMIT,
                        ErrorCode.WRENCH_LIMIT, ErrorCode.PAYLOAD_TOO_HEAVY,
                        ErrorCode.NO_CONTACT_SEQUENCE, ErrorCode.TARGET_IN_COLLISION})


def refused_for_margin(outcome: Outcome, margin: float, floor: Floor | None) -> Outcome:
    """``outcome``, or, when it failed and candidates were dropped only for the margin
    (``floor``: the least of their static floors, above 1 - margin but within the limit),
    the refusal naming that floor: the binding constraint, with the code of its kind."""
    if outcome.ok or outcome.code not in _REFUSABLE or floor is None \
            or not 1.0 - margin < floor.ratio <= 1.0:
        return outcome
    sentence = floor.refusal(margin)
    return Outcome.failure(floor.code, f"{sentence[0].upper()}{sentence[1:]} (the least static "
                           "load of the candidates it ruled out).")
