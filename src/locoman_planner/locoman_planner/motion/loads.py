"""Joint torques and SI loads along timed motions, and how much slower a motion must go to
keep them within their limits. Joint vectors in the rooted model's order."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.motion.timing import Trajectory


@dataclass(frozen=True)
class Loads:
    """Largest joint torque ratio and SI load ratio (dimensionless, 1.0 = at a limit)."""
    torque: float
    wrench: float


SLOWDOWNS = 3  # times a motion over a load limit is slowed down before it is given up


def loads_and_scale(dynamics: GroundedDynamics, trajectory: Trajectory, ceiling: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``load_ratios`` of a model-order trajectory, and the time scale x = 1/s^2 (velocity
    limits times sqrt(x), accelerations times x) that brings every sample within
    ``ceiling`` times the torque and SI-load limits (1 - the margin): 1 when they are within
    already, 0 when even holding still at some sample is not. Exact at these samples: per
    sample, each torque and wrench is its static value plus x times its dynamic part."""
    full = _loads(dynamics, trajectory.q, trajectory.v, trajectory.a)
    torques, wrenches, joints = _ratios(dynamics, full)
    if max(torques.max(), wrenches.max()) <= ceiling:
        return torques, wrenches, joints, 1.0
    still = _loads(dynamics, trajectory.q, np.zeros_like(trajectory.v), np.zeros_like(trajectory.a))

    def worst(x: float) -> float:
        torque, wrench, _ = _ratios(dynamics, [s + x * (f - s) for f, s in zip(full, still)])
        return max(torque.max(), wrench.max())

    if worst(0.0) > ceiling:
        return torques, wrenches, joints, 0.0
    low, high = 0.0, 1.0  # worst(low) <= ceiling < worst(high); worst is convex in x
    for _ in range(40):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if worst(middle) <= ceiling else (low, middle)
    return torques, wrenches, joints, low


def load_ratios(dynamics: GroundedDynamics, q: np.ndarray, v: np.ndarray,
                a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample of a model-order trajectory (samples, joints): the largest torque ratio
    max_i |tau_i| / tau_limit_i, the largest SI load ratio over the latched SIs (the
    grounded one, and each grasp when objects are held), and the joint (model index) with
    the largest torque ratio."""
    return _ratios(dynamics, _loads(dynamics, q, v, a))


def _loads(dynamics: GroundedDynamics, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> list:
    """Per sample (model order): joint torques (N m), the grounded SI's wrench and each
    grasp's (N, N m, each in its SI frame; (samples, grasps, 6), no grasp when nothing is
    held)."""
    tau = np.empty(q.shape)
    si, grasp = np.zeros((len(q), 6)), np.zeros((len(q), dynamics.grasp_count, 6))
    for k in range(len(q)):
        tau[k] = dynamics.torques(q[k], v[k], a[k])
        si[k] = dynamics.si_wrench().vector
        for i, held in enumerate(dynamics.grasp_wrenches()):
            grasp[k, i] = held.vector
    return [tau, si, grasp]


def _ratios(dynamics: GroundedDynamics, loads: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample of ``_loads``' arrays: the largest torque ratio, the largest SI load
    ratio, and the joint with the largest torque ratio."""
    tau, si, grasp = loads
    ratios = np.abs(tau) / dynamics.effort_limit
    joints = np.argmax(ratios, axis=1)
    wrenches = dynamics.si_limits.ratios(si)
    for i, limits in enumerate(dynamics.all_grasp_limits):  # each grasp within its own limits
        wrenches = np.maximum(wrenches, limits.ratios(grasp[:, i]))
    return ratios[np.arange(len(tau)), joints], wrenches, joints


