"""Executing a plan on simulated physics: the plan with its trajectory replaced by the motion
a simulation of it produced (the validator's forward dynamics under its joint controller),
and the tracking error of what is played against the plan's reference. ROS-free.

What is simulated ahead and what is played: the whole plan is simulated first, from its
start (the validator's plant, joint controller and latch replay); the player then plays the
simulated positions and velocities (cubic Hermite between the simulation's samples) at its
rate, the latch commands at the plan's times, and a stop slows down along the simulated
path. Units: s (plan time), rad, rad/s, rad/s^2.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_planner.contact.plan import TaskPlan
from locoman_planner.execution.stop import position_at
from locoman_planner.motion.timing import Trajectory

# The validator samples its profiles every 10 ms: its last sample can be up to one period
# before the plan's end, where the simulated robot is held (plans end at rest).
END_GAP = 0.02  # s


def simulated_plan(plan: TaskPlan, t: np.ndarray, q: np.ndarray, v: np.ndarray
                   ) -> Outcome[TaskPlan]:
    """``plan`` with the simulated motion (times ``t`` in s of plan time, positions ``q``
    and velocities ``v`` (N, nq), physical order) as its trajectory, and its end state at
    the simulation's last position. Accelerations are the velocities' finite differences.
    VALIDATION_FAILED when the simulation does not cover the plan (it stopped early)."""
    t, q, v = (np.asarray(x, dtype=float) for x in (t, q, v))
    nq = plan.trajectory.q.shape[1]
    if len(t) < 2 or q.shape != (len(t), nq) or v.shape != (len(t), nq):
        return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                               f"The simulated motion has {len(t)} samples of "
                               f"{q.shape[1] if q.ndim == 2 else 0} joints; {nq} joints and at "
                               "least 2 samples were expected.")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.diff(t) > 0)):
        return Outcome.failure(ErrorCode.VALIDATION_FAILED,
                               "The simulated motion has a NaN or infinite value, or its times "
                               "do not increase: the simulation diverged.")
    end = float(plan.trajectory.t[-1])
    if abs(t[0] - plan.trajectory.t[0]) > 1e-9 or t[-1] < end - END_GAP:
        return Outcome.failure(ErrorCode.VALIDATION_FAILED,
                               f"The simulation covers {t[0]:.2f} to {t[-1]:.2f} s of the "
                               f"plan's {plan.trajectory.t[0]:.2f} to {end:.2f} s: it stopped "
                               "early; validate the plan to see why.")
    if t[-1] < end:  # held at the last sample to the plan's end
        t, q, v = np.append(t, end), np.vstack([q, q[-1]]), np.vstack([v, np.zeros(nq)])
    a = np.gradient(v, t, axis=0)
    final = copy.deepcopy(plan.end)
    final.q = q[-1].copy()
    return Outcome.success(dataclasses.replace(plan, trajectory=Trajectory(t, q, v, a),
                                               end=final))


class Tracking:
    """The largest |played - reference| position over the joints and the samples given."""

    def __init__(self, reference: Trajectory, joint_names: list[str]) -> None:
        self.reference, self.joint_names = reference, joint_names
        self.error, self.joint = 0.0, ""

    def add(self, tau: float, q: np.ndarray) -> None:
        """One played sample: joint positions ``q`` at plan time ``tau``."""
        ref = self.reference
        gap = np.abs(np.asarray(q, dtype=float)
                     - position_at(ref.t, ref.q, ref.v, min(max(tau, ref.t[0]), ref.t[-1])))
        i = int(np.argmax(gap))
        if gap[i] > self.error:
            self.error, self.joint = float(gap[i]), self.joint_names[i]
