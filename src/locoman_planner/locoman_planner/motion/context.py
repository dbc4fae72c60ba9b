"""What planning needs for one contact state (the rooted model, collisions, dynamics and
limits), and what such a context depends on. Joint vectors are in model order."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from locoman_common.state import ContactState
from locoman_planner.model.collision import CollisionContext
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import RootedModel
from locoman_planner.motion.certified import CertifyOptions, certify_polyline, trajectory_reserve
from locoman_planner.motion.loads import Loads, load_ratios

# Samples (of 10 ms: 0.1 s) between the sample checks before a trajectory's certificate.
FAST_FAIL_STRIDE = 10


@dataclass
class StateContext:
    """Everything planning needs for one contact state, built once and cached."""
    rooted: RootedModel
    base_pose: pin.SE3
    collision: CollisionContext
    dynamics: GroundedDynamics
    max_velocity: np.ndarray  # model order
    max_acceleration: np.ndarray
    certify: CertifyOptions = field(default_factory=CertifyOptions)

    def is_valid(self, q: np.ndarray) -> bool:
        """The sample check at ``q`` (model order, rad)."""
        return not self.collision.in_collision(q)

    def motion_is_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The straight joint-space line from ``a`` to ``b`` (model order, both passed
        ``is_valid``) is certified free at every point (``motion.certified``)."""
        return certify_polyline(self.collision, np.array([a, b]), self.certify).free

    def path_is_free(self, waypoints: np.ndarray) -> bool:
        """The joint-space polyline through ``waypoints`` (model order) is certified free."""
        return certify_polyline(self.collision, waypoints, self.certify).free

    def trajectory_is_free(self, q: np.ndarray, period: float) -> bool:
        """Every sample of a timed trajectory (samples, joints; model order) ``period`` s
        apart, and the motion between them, is certified free. The first sample passes the
        sample check (the pairs no motion changes keep its verdict), and the certificate
        covers the others; every ``FAST_FAIL_STRIDE``-th sample is checked first, only so
        that a trajectory through an obstacle fails fast."""
        if not all(self.is_valid(x) for x in q[::FAST_FAIL_STRIDE]):
            return False
        reserve = trajectory_reserve(self.collision, self.max_acceleration, period)
        return certify_polyline(self.collision, q, self.certify, reserve).free

    def static_loads(self, q: np.ndarray) -> Loads:
        """Loads of holding still at ``q`` (model order, rad) in this contact state."""
        ratios = load_ratios(self.dynamics, q[None, :], np.zeros((1, len(q))), np.zeros((1, len(q))))
        return Loads(float(ratios[0][0]), float(ratios[1][0]))

    def collides_keeping(self, clearance: float, *ends: np.ndarray
                         ) -> Callable[[np.ndarray], bool]:
        """The sample check (``CollisionContext.keeping``: True in collision) that keeps
        every moving pair ``clearance`` (m) apart, or half the pair's clearance at the
        closest of ``ends`` (model order) where that is less."""
        clearances = np.min([self.collision.clearances(q) for q in ends], axis=0)
        return self.collision.keeping(np.minimum(clearance, 0.5 * np.maximum(clearances, 0.0)))


def state_key(state: ContactState) -> tuple:
    """What a contact state's planning context depends on (not its joint positions)."""
    return (state.grounded_end_effector, state.base_support, state.base_rotation_index,
            state.grasps(), tuple(sorted(state.object_latches.items())))
