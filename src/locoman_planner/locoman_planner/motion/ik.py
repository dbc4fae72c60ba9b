"""Inverse kinematics on a rooted model: damped least squares with joint limits, from
several seeded starts.

Joint vectors here are in the rooted model's order (``RootedModel.to_model``); poses are
in the model's universe, the grounded SI's frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.robot import SiLimits
from locoman_common.spatial import mating_frame
from locoman_planner.model.dynamics import GroundedDynamics, RestDerivatives
from locoman_planner.model.robot import RootedModel


@dataclass
class IkOptions:
    """Options of ``solve_ik``. Tolerances in m and rad."""
    max_iterations: int = 150
    position_tolerance: float = 1e-6
    rotation_tolerance: float = 1e-6
    damping: float = 1e-4  # Levenberg-Marquardt damping, m^2
    max_step: float = 0.5  # largest joint change per iteration, rad
    patience: int = 12  # iterations without a 5 % better error before a start is abandoned
    starts: int = 32  # the seed, then ``local_starts`` near it, then random within the limits
    local_starts: int = 8  # solutions near the seed keep the posture (and are often free)
    local_spread: float = 0.5  # rad, the half-width of those starts around the seed
    # rad: solutions keep this far inside the joint position limits. A robot tracks its
    # reference with some error, and one lagging into a limit the reference rests on passes
    # it (PRP1's arm_r_j1 by 0.1 mrad on a plant 5 % heavier). 0.02 rad is the validator's
    # tracking tolerance: a robot within it stays within its limits.
    position_margin: float = 0.02
    # The kinetostatic configuration (``least_loaded``): where the chain is redundant for
    # the pose (a null space), a solution moves within it towards the least static load.
    # False: IK solutions are used as found, with no null-space motion.
    kinetostatic: bool = True
    # Tuning of that motion: at most this many steps (0 = none), the first
    # ``null_space_step`` rad long at most.
    null_space_steps: int = 30
    null_space_step: float = 0.2

    def __post_init__(self) -> None:
        if not isinstance(self.kinetostatic, bool):
            raise ValueError("kinetostatic must be true or false")
        if self.max_iterations < 1 or self.starts < 1 or self.patience < 1:
            raise ValueError("max_iterations, starts and patience must be at least 1")
        if self.null_space_steps < 0 or self.null_space_step <= 0:
            raise ValueError("null_space_steps must be >= 0 and null_space_step > 0")
        if min(self.position_tolerance, self.rotation_tolerance, self.damping,
               self.max_step, self.local_spread) <= 0 or self.local_starts < 0:
            raise ValueError("tolerances, damping, max_step and local_spread must be > 0, "
                             "local_starts >= 0")
        if not 0 <= self.position_margin < math.inf:
            raise ValueError("position_margin must be a finite number of rad >= 0")


def chain_reach(rooted: RootedModel, link: str) -> float:
    """An upper bound on the distance from the root to ``link``'s frame (m): the sum of the
    distances between consecutive joints on the chain and from the last joint to the frame."""
    model = rooted.model
    reach = 0.0
    for j in rooted.chain_joints(link):
        reach += float(np.linalg.norm(model.jointPlacements[j].translation))
    reach += float(np.linalg.norm(model.frames[rooted.frame_id(link)].placement.translation))
    return reach


def pinned_ends(rooted: RootedModel, link: str) -> tuple[np.ndarray, pin.SE3, float] | None:
    """A sharper reach test than ``chain_reach``, for a chain of revolute joints: a joint's
    rotation does not move its own origin, so the first joint's origin is fixed in the
    universe, and the last joint's origin is fixed relative to ``link``'s frame. Returns
    (the first joint's origin, m, in the universe; the last joint's frame relative to
    ``link``'s frame; the sum of the distances between consecutive joint origins from the
    first to the last, m): no configuration puts ``link`` at a target whose last-joint
    origin (``target * to_last``) is farther than that sum from the first. None when the
    chain has a joint that is not revolute (a prismatic joint changes those distances)."""
    model = rooted.model
    joints = rooted.chain_joints(link)
    frame = model.frames[rooted.frame_id(link)]
    if not joints or frame.parentJoint != joints[-1] or not all(
            model.joints[j].shortname().startswith(("JointModelR", "JointModelRevolute"))
            for j in joints):
        return None
    inner = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in joints[1:])
    return model.jointPlacements[joints[0]].translation.copy(), frame.placement.inverse(), inner


def solve_ik(rooted: RootedModel, link: str, target: pin.SE3, q_seed: np.ndarray,
             options: IkOptions, rng: np.random.Generator,
             accept: Callable[[np.ndarray], bool] | None = None,
             movable: np.ndarray | None = None) -> Outcome[np.ndarray]:
    """Joint positions that put ``link``'s frame at ``target`` (in the universe).

    Only the joints between the root and ``link`` move (of those, only the model q indices
    ``movable`` when given); the others keep ``q_seed``'s values.
    ``accept`` (e.g. "collision-free") can reject a converged solution; the search then goes
    on from the next start. Returns NO_IK_SOLUTION when no start converges to an accepted
    solution within the limits.
    """
    model = rooted.model
    data = model.createData()
    frame = rooted.frame_id(link)
    chain = rooted.chain_q_indices(link)
    if movable is not None:
        chain = np.intersect1d(chain, movable)
    distance = float(np.linalg.norm(target.translation))
    reach = chain_reach(rooted, link)
    if distance > reach + options.position_tolerance:
        return Outcome.failure(
            ErrorCode.NO_IK_SOLUTION,
            f"The target is {distance:.3f} m from the grounded SI, beyond the {reach:.3f} m "
            f"that {link} can reach.")
    pinned = pinned_ends(rooted, link)
    if pinned is not None:
        first, to_last, inner = pinned
        joints = rooted.chain_joints(link)
        moving = [k for k, j in enumerate(joints) if model.joints[j].idx_q in chain]
        if moving and moving[0] > 0:
            # The joints before the first that moves keep q_seed's values: its origin is
            # fixed too, and only the links after it span the distance to the last joint.
            pin.forwardKinematics(model, data, q_seed)
            first = data.oMi[joints[moving[0]]].translation.copy()
            inner = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                        for j in joints[moving[0] + 1:])
        last = (target * to_last).translation
        slack = options.position_tolerance + options.rotation_tolerance * float(
            np.linalg.norm(to_last.translation)) + 1e-9
        span = float(np.linalg.norm(last - first))
        if span > inner + slack:
            return Outcome.failure(
                ErrorCode.NO_IK_SOLUTION,
                f"With {link} on the target, its last joint would be {span:.3f} m from the "
                f"chain's first joint, beyond the {inner:.3f} m the links between them span.")
    lower, upper = model.lowerPositionLimit[chain], model.upperPositionLimit[chain]
    inner_lower, inner_upper = inside_limits(lower, upper, options.position_margin)
    converged_but_rejected = 0
    for start in range(options.starts):
        q = np.array(q_seed, dtype=float)
        if 0 < start <= options.local_starts:
            q[chain] += rng.uniform(-options.local_spread, options.local_spread, len(chain))
        elif start > options.local_starts:
            q[chain] = rng.uniform(lower, upper)
        q[chain] = np.clip(q[chain], inner_lower, inner_upper)
        if _descend(model, data, frame, chain, target, q, inner_lower, inner_upper, options):
            if accept is None or accept(q):
                return Outcome.success(q)
            converged_but_rejected += 1
    if converged_but_rejected:
        return Outcome.failure(
            ErrorCode.NO_IK_SOLUTION,
            f"{link} reaches the target in {converged_but_rejected} of {options.starts} tries, "
            "but each of those configurations collides.")
    return Outcome.failure(
        ErrorCode.NO_IK_SOLUTION,
        f"No joint configuration within the limits puts {link} on the target "
        f"({options.starts} starts).")


def inside_limits(lower: np.ndarray, upper: np.ndarray,
                  margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits (rad) shrunk by ``margin`` rad on each side (a joint narrower than
    twice that: to its middle)."""
    margin = np.minimum(margin, 0.5 * (upper - lower))
    return lower + margin, upper - margin


def _descend(model, data, frame, chain, target, q, lower, upper, options) -> bool:
    """Damped least squares from q (updated in place); True when it converged.

    A start that has stopped improving (stuck against a joint limit, or the target out of
    reach) is abandoned early: unreachable targets are the common case in contact search.
    """
    best, since_best = math.inf, 0
    # A chain of consecutive q indices, in order (the usual case), indexes by a slice:
    # views, not copies. ``lower`` and ``upper`` are in the chain's order.
    if len(chain) and np.array_equal(chain, np.arange(chain[0], chain[0] + len(chain))):
        chain = slice(int(chain[0]), int(chain[0]) + len(chain))
    position_tolerance2 = options.position_tolerance ** 2
    rotation_tolerance2 = options.rotation_tolerance ** 2
    damped = options.damping * np.eye(6)
    for _ in range(options.max_iterations):
        pin.computeJointJacobians(model, data, q)  # and the forward kinematics
        current = pin.updateFramePlacement(model, data, frame)
        error = pin.log6(current.actInv(target)).vector  # in the frame, [linear, angular]
        # Plain floats: numpy's per-call cost is most of this loop's time.
        e0, e1, e2, e3, e4, e5 = error.tolist()
        linear2, angular2 = e0 * e0 + e1 * e1 + e2 * e2, e3 * e3 + e4 * e4 + e5 * e5
        if linear2 < position_tolerance2 and angular2 < rotation_tolerance2:
            return True
        size = math.sqrt(linear2 + angular2)
        if size < 0.95 * best:
            best, since_best = size, 0
        else:
            since_best += 1
            if since_best >= options.patience:
                return False
        jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL)[:, chain]
        # Jlog6 maps joint motion to the change of the log error; near convergence it is
        # the identity, and the plain Jacobian is good enough.
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damped, error)
        largest = max(float(step.max()), -float(step.min()))
        if largest > options.max_step:
            step *= options.max_step / largest
        q[chain] = np.minimum(np.maximum(q[chain] + step, lower), upper)
    return False


def least_loaded(rooted: RootedModel, link: str, target: pin.SE3, q: np.ndarray,
                 dynamics: GroundedDynamics, options: IkOptions,
                 valid: Callable[[np.ndarray], bool] | None = None,
                 movable: np.ndarray | None = None) -> np.ndarray:
    """The kinetostatic configuration: an IK solution ``q`` (model order, rad) moved within
    the null space of ``link``'s pose task (on ``target``, universe frame) towards the
    least ``kinetostatic_key`` of holding still there. Only the chain's joints move (of
    those, only the model q indices ``movable`` when given).

    Each step follows the gradient of a smooth stand-in for the largest load ratio (the sum
    of the ratios, each over the largest, to the 8th power) or, where that does not help,
    of the largest ratio that the posture changes, projected on the Jacobian's null space
    (from its SVD: the directions with no pose change, however many the chain has), and is
    brought back onto ``target`` by the IK's own descent; it is kept only if it passes
    ``valid`` (e.g. collision-free) and lowers the key. Deterministic: no random starts.
    ``q`` itself when nothing helps (no null space, already at a minimum) or when
    ``options.kinetostatic`` is off."""
    if not options.kinetostatic or options.null_space_steps == 0:
        return q
    model = rooted.model
    data = model.createData()
    frame = rooted.frame_id(link)
    chain = rooted.chain_q_indices(link)
    if movable is not None:
        chain = np.intersect1d(chain, movable)
    if len(chain) == 0:
        return q
    lower, upper = inside_limits(model.lowerPositionLimit[chain],
                                 model.upperPositionLimit[chain], options.position_margin)
    best, best_key = q, kinetostatic_key(dynamics, q)
    step = options.null_space_step
    for _ in range(options.null_space_steps):
        jacobian = pin.computeFrameJacobian(model, data, best, frame, pin.LOCAL)[:, chain]
        basis = null_space(jacobian)
        if basis.shape[1] == 0:
            break  # not redundant here: the pose fixes the posture
        moved = False
        for direction in _descent_directions(dynamics, best, chain, basis):
            trial = best.copy()
            trial[chain] = np.clip(best[chain] + direction * (step / np.max(np.abs(direction))),
                                   lower, upper)
            if not _descend(model, data, frame, chain, target, trial, lower, upper, options):
                continue
            key = kinetostatic_key(dynamics, trial)  # before ``valid``: a collision costs more
            if key < best_key and (valid is None or valid(trial)):
                gain = next(a - b for a, b in zip(best_key, key) if a != b)
                best, best_key, moved = trial, key, True
                break
        if moved and gain < MIN_NULL_SPACE_GAIN:
            break  # what is left to gain costs more search time than it saves load
        if not moved:
            step *= 0.5
            if step < MIN_NULL_SPACE_STEP:
                break
    return best


# The null-space descent stops once its step has been halved below this (rad), or once a
# step lowers the key's deciding ratio by less than this (a fraction of that limit).
MIN_NULL_SPACE_STEP = 1e-3
MIN_NULL_SPACE_GAIN = 1e-4
_POWER = 8  # of the load ratios summed: a smooth stand-in for the largest
# Ratios are compared to this many decimals: a weight-driven SI load is the same number at
# every posture, whatever the rounding of the centre of mass that gives it.
_KEY_DECIMALS = 9


def null_space(jacobian: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """An orthonormal basis (columns) of the joint motions that leave the pose unchanged:
    the right singular vectors of ``jacobian`` (6, n) past its numerical rank (singular
    values above ``tolerance`` times the largest, or than ``tolerance`` when that is below
    1). A planar arm's 6-D pose task has rank 3 at most: it is redundant from 4 joints."""
    _, singular, vt = np.linalg.svd(jacobian)
    rank = int(np.sum(singular > tolerance * max(1.0, float(singular[0]))))
    return vt[rank:].T


def rest_ratios(dynamics: GroundedDynamics, q: np.ndarray) -> np.ndarray:
    """Every load ratio of holding still at ``q`` (model order): |tau_i| / limit_i per joint,
    then the grounded SI's axial, shear, bending and torsion loads over their limits, then
    each grasp's."""
    tau = dynamics.torques(q)
    parts = [np.abs(tau) / dynamics.effort_limit,
             np.array(dynamics.si_limits.component_ratios(dynamics.si_wrench().vector))]
    parts += [np.array(limits.component_ratios(w.vector))
              for limits, w in zip(dynamics.all_grasp_limits, dynamics.grasp_wrenches())]
    return np.concatenate(parts)


def kinetostatic_key(dynamics: GroundedDynamics, q: np.ndarray) -> tuple[float, float]:
    """The kinetostatic objective of holding still at ``q`` (model order), smaller is
    better, compared as a tuple: (the largest of every ``rest_ratios`` ratio, the largest
    joint torque ratio). The first is the load; the second breaks its ties: where a load
    that no posture changes is the largest (an SI's axial or shear force, the weight), the
    torque ratio decides, as the plans' costs are torque ratios (the paper's c_l, c_m)."""
    ratios = rest_ratios(dynamics, q)
    torque = float(np.max(ratios[:dynamics.model.nv]))
    return (round(float(np.max(ratios)), _KEY_DECIMALS), round(torque, _KEY_DECIMALS))


def _component_slopes(limits: SiLimits, wrench: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """The derivatives (4, nv) of ``SiLimits.component_ratios`` by q, from the wrench's (6, nv)."""
    def norm_slope(a: int, b: int, limit: float) -> np.ndarray:
        size = float(np.hypot(wrench[a], wrench[b]))
        if size < 1e-12:
            return np.zeros(slopes.shape[1])  # a cone's tip: no direction lowers it
        return (wrench[a] * slopes[a] + wrench[b] * slopes[b]) / (size * limit)
    return np.array([np.sign(wrench[2]) * slopes[2] / limits.axial,
                     norm_slope(0, 1, limits.shear), norm_slope(3, 4, limits.bending),
                     np.sign(wrench[5]) * slopes[5] / limits.torsion])


def _ratio_slopes(dynamics: GroundedDynamics, rest: RestDerivatives
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``rest_ratios`` and their derivatives (K, nv) by q, in the same order."""
    limit = dynamics.effort_limit
    ratios = [np.abs(rest.torques) / limit,
              np.array(dynamics.si_limits.component_ratios(rest.si_wrench))]
    slopes = [(np.sign(rest.torques) / limit)[:, None] * rest.torque_slopes,
              _component_slopes(dynamics.si_limits, rest.si_wrench, rest.si_slopes)]
    for limits, wrench, slope in zip(dynamics.all_grasp_limits, rest.grasp_wrenches,
                                     rest.grasp_slopes):
        ratios.append(np.array(limits.component_ratios(wrench)))
        slopes.append(_component_slopes(limits, wrench, slope))
    return np.concatenate(ratios), np.vstack(slopes)


def _descent_directions(dynamics: GroundedDynamics, q: np.ndarray, chain: np.ndarray,
                        basis: np.ndarray) -> list[np.ndarray]:
    """Null-space joint motions (over ``chain``) that may lower ``kinetostatic_key`` at
    ``q``, best guess first. The ratios followed are all of them where the largest is one
    the null space changes, else (a weight is the largest) the torque ratios of the tie-
    break. Down a smooth stand-in for the largest of those, then down the largest itself
    (the stand-in's minimum is near, not at, the largest's where two ratios cross)."""
    ratios, slopes = _ratio_slopes(dynamics, dynamics.rest_derivatives(q))
    slopes = slopes[:, chain] @ basis  # in null-space coordinates
    order = np.argsort(-ratios, kind="stable")
    moving = np.linalg.norm(slopes, axis=1) > _FIXED_SLOPE
    if not moving[order[0]]:
        order = order[order < dynamics.model.nv]  # the tie-break's: the torque ratios
    followed = order[moving[order]]
    if len(followed) == 0 or ratios[followed[0]] <= 0.0:
        return []
    top = ratios[followed[0]]
    smooth = ((ratios[followed] / top) ** (_POWER - 1)) @ slopes[followed]
    directions = []
    for gradient in (smooth, slopes[followed[0]]):
        direction = -(basis @ gradient)
        if np.max(np.abs(direction)) > 1e-12:
            directions.append(direction)
    return directions


# Per rad: a ratio whose null-space slope is below this is one no posture changes.
_FIXED_SLOPE = 1e-9


def latched_ready_target(base_pose: pin.SE3, interface_pose: pin.SE3,
                         rotation_index: int) -> pin.SE3:
    """Where an end effector's SI must be, in the grounded SI's frame, to be latched-ready
    on the SI at ``interface_pose`` (world) with ``rotation_index``."""
    return base_pose.actInv(mating_frame(interface_pose, rotation_index))
