"""How much model error a plan survives: the largest ``model_uncertainty`` (the plant's
masses and inertias heavier than the controller's model by that fraction) under which the
validator still finds the plan valid, and the limit that binds first beyond it.

Found by bisection on a grid of ``STEP`` (0.5 %) in [0, ``LARGEST``]: the plan is valid at
the returned uncertainty and invalid one step above it (unless it is valid at ``LARGEST``:
then "at least" that). The bisection takes validity to be monotone in the uncertainty
(heavier plants load every drive and SI more); where it is not, the answer is one boundary
between a valid and an invalid uncertainty, still bracketed to one step. Deterministic (the
simulation is), cancellable between and within validations.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

from locoman_common.errors import ErrorCode, Outcome
from locoman_validator.checks import (
    ACCELERATION_LIMIT,
    POSITION_LIMIT,
    TORQUE_LIMIT,
    TRACKING_ERROR,
    VELOCITY_LIMIT,
    WRENCH_LIMIT,
    Violation,
)
from locoman_validator.inputs import PlanInput
from locoman_validator.plant import RobotPlant

STEP = 0.005  # the bisection's resolution: 0.5 % of the model's masses
LARGEST = 0.5  # the largest uncertainty measured: 50 % heavier

# What a violation's value is, for the sentence (codes whose value is not a ratio of a
# limit are told by their own message).
_QUANTITY = {TORQUE_LIMIT: "torque", VELOCITY_LIMIT: "velocity",
             ACCELERATION_LIMIT: "acceleration", WRENCH_LIMIT: "load",
             TRACKING_ERROR: "tracking error"}


@dataclass
class Robustness:
    """The largest uncertainty found valid (fraction), and the first violation at the
    smallest uncertainty found invalid (``failing``), None when valid at ``LARGEST``."""
    robustness: float
    binding: Violation | None
    failing: float | None
    evaluations: int  # validations run

    @property
    def at_least(self) -> bool:
        return self.binding is None

    def sentence(self) -> str:
        """The binding limit, as the ValidatePlan response's robustness_binding."""
        if self.binding is None:
            return (f"valid with the plant at least {100 * self.robustness:.1f} % heavier "
                    "than the model; no limit binds up to there.")
        return describe(self.binding, self.failing)


def describe(violation: Violation, uncertainty: float) -> str:
    """E.g. "arm_l_j7's torque at 1.0030x its limit with the plant 5.5 % heavier (at 6.65 s)"."""
    heavier = (f"with the plant {100 * uncertainty:.1f} % heavier" if uncertainty > 0
               else "on the nominal model")
    quantity = _QUANTITY.get(violation.code)
    if quantity is not None and violation.limit > 0:
        ratio = abs(violation.value) / violation.limit
        digits = 4 if ratio >= 1.00005 else 6  # never "1.0000x" for a limit broken
        return (f"{violation.subject}'s {quantity} at {ratio:.{digits}f}x its limit {heavier} "
                f"(at {violation.time:.2f} s)")
    if violation.code == POSITION_LIMIT:
        return (f"{violation.subject}'s position at {violation.value:.4f} rad past its limit "
                f"{violation.limit:.4f} rad {heavier} (at {violation.time:.2f} s)")
    return f"{violation.message.rstrip('.')} {heavier} (at {violation.time:.2f} s)"


def with_uncertainty(validator, uncertainty: float):
    """A copy of ``validator`` whose plant is ``uncertainty`` heavier than its model (the
    collision model, limits and the nominal plant are shared: they do not change)."""
    other = copy.copy(validator)
    other.options = replace(validator.options, model_uncertainty=uncertainty)
    nominal = validator.nominal
    other.actual = nominal if uncertainty == 0 else RobotPlant(
        nominal.urdf, nominal.joint_names, nominal.interface_links, nominal.gravity,
        1.0 + uncertainty, text=nominal.source_text)
    return other


def robustness(validator, plan: PlanInput, should_stop=None) -> Outcome[Robustness]:
    """The largest model uncertainty in [0, LARGEST] under which ``plan`` stays valid, to
    STEP, and the limit that binds first: 0 with the nominal model's first violation when
    the plan is invalid as it is; LARGEST ("at least") when valid there. INVALID_GOAL when
    the plan cannot be simulated; CANCELED when ``should_stop()`` turns true."""
    runs = 0
    cache: dict[int, Outcome] = {}

    def check(k: int) -> Outcome:
        nonlocal runs
        if k not in cache:
            if should_stop is not None and should_stop():
                return Outcome.failure(ErrorCode.CANCELED, "Validation was canceled.")
            runs += 1
            cache[k] = with_uncertainty(validator, k * STEP).validate(plan,
                                                                      should_stop=should_stop)
        return cache[k]

    top = int(round(LARGEST / STEP))
    nominal = check(0)
    if not nominal.ok:
        return nominal
    if not nominal.value.valid:
        return Outcome.success(Robustness(0.0, nominal.value.violations[0], 0.0, runs))
    largest = check(top)
    if not largest.ok:
        return largest
    if largest.value.valid:
        return Outcome.success(Robustness(LARGEST, None, None, runs))
    low, high = 0, top  # valid at low, invalid at high
    while high - low > 1:
        middle = (low + high) // 2
        outcome = check(middle)
        if not outcome.ok:
            return outcome
        if outcome.value.valid:
            low = middle
        else:
            high = middle
    return Outcome.success(Robustness(low * STEP, cache[high].value.violations[0], high * STEP,
                                      runs))
