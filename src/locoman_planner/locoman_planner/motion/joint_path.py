"""Collision-free joint-space paths with OMPL (ompl 2.x, nanobind bindings): RRTConnect by
default, or another of the wheel's geometric planners by name (``PLANNERS``).

A small adapter: the state space is a box of joint limits, validity is any Python callable
(and, optionally, the validity of a straight motion between two states, used as OMPL's
motion validator for every edge and shortcut; else OMPL checks edges every
``resolution`` rad), planning stops at a time limit or when the caller's ``should_stop``
says so, and the path is simplified and shortcut. OMPL's random generator is
process-wide, so queries are serialised by a lock and seeded each time: the same query
and seed give the same path, and distinct seeds start OMPL's generators at distinct points
(``ompl_seed``).
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from locoman_common.errors import ErrorCode, Outcome

ou.setLogLevel(ou.LOG_ERROR)
_OMPL_LOCK = threading.Lock()


def _silence_binding_leak_report() -> None:
    # The nanobind bindings report "leaked" objects on stderr as the interpreter exits,
    # after every user-visible line has been printed. Users must not see that: at exit,
    # once everything else is flushed, stderr goes to /dev/null.
    sys.stdout.flush()
    sys.stderr.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)


atexit.register(_silence_binding_leak_report)


# The ompl 2.0.1 wheel's geometric planners that work with this adapter (a Python motion
# validator answering checkMotion(s1, s2)). Left out: the KPIECE family, which asks for the
# last valid state of a motion, and PRM and PRMstar, which check motions from a thread of
# their own while solve() holds the interpreter (a deadlock). The asymptotically optimal
# ones (RRTstar, InformedRRTstar, SORRTstar, BITstar, AORRTC) improve their path until
# max_planning_time runs out; the others stop at the first path.
PLANNERS: dict[str, type] = {name: getattr(og, name) for name in (
    "RRTConnect", "RRT", "RRTstar", "InformedRRTstar", "SORRTstar", "BITstar", "FMT", "BFMT",
    "AORRTC")}


@dataclass
class RrtOptions:
    """Options of ``plan_joint_path``."""
    max_planning_time: float = 5.0  # s of wall clock for the planner
    range: float = 0.0  # rad, the planner's step where it has one (setRange); 0 = OMPL's
    # default (a fifth of the extent)
    planner: str = "RRTConnect"  # a name in PLANNERS
    resolution: float = 0.02  # rad between collision checks along an edge (norm of the step)
    simplify: bool = True  # shortcut and simplify the solution (deterministic)
    simplify_rounds: int = 5  # shortcutting rounds at most (a count, not a time: the same
    # seed gives the same path on any machine)
    simplify_tolerance: float = 1e-3  # stop once a round shortens the path by less (fraction)

    def __post_init__(self) -> None:
        if self.max_planning_time <= 0:
            raise ValueError("max_planning_time must be > 0")
        if self.range < 0 or self.resolution <= 0:
            raise ValueError("range must be >= 0 and resolution > 0")
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r}; the ones available are "
                             f"{', '.join(PLANNERS)}")
        if self.simplify_rounds < 1 or not 0 <= self.simplify_tolerance < 1:
            raise ValueError("simplify_rounds must be >= 1 and simplify_tolerance in [0, 1)")


def segment_is_valid(a: np.ndarray, b: np.ndarray, is_valid: Callable[[np.ndarray], bool],
                     resolution: float) -> bool:
    """Every configuration on the straight joint-space line a -> b, ``resolution`` apart
    (Euclidean norm, as OMPL's motion validator)."""
    steps = max(1, int(np.ceil(np.linalg.norm(b - a) / resolution)))
    return all(is_valid(a + (b - a) * (k / steps)) for k in range(1, steps + 1))


MotionCheck = Callable[[np.ndarray, np.ndarray], bool]


def plan_joint_path(lower: np.ndarray, upper: np.ndarray, start: np.ndarray, goal: np.ndarray,
                    is_valid: Callable[[np.ndarray], bool], options: RrtOptions, seed: int,
                    should_stop: Callable[[], bool] | None = None,
                    motion_is_valid: MotionCheck | None = None,
                    locked: np.ndarray | None = None) -> Outcome[np.ndarray]:
    """Waypoints (K, joints) of a collision-free path from ``start`` to ``goal``.

    ``locked`` (joint indices, optional): joints that keep ``start``'s values all along (the
    goal must have the same there); the planner then searches the other joints only.

    ``is_valid(q)`` says whether a configuration is allowed (collision-free);
    ``motion_is_valid(a, b)``, when given, whether the straight line from valid ``a`` to
    valid ``b`` is, and then every edge of the path has passed it. Start and goal must be
    valid. Fails with NO_PATH when none is found within the time limit, CANCELED when
    ``should_stop`` turned true first.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    if locked is not None and len(locked):
        return _plan_unlocked(lower, upper, start, goal, is_valid, options, seed, should_stop,
                              motion_is_valid, np.asarray(locked, dtype=int))
    straight = (motion_is_valid(start, goal) if motion_is_valid is not None
                else segment_is_valid(start, goal, is_valid, options.resolution))
    if straight:
        return Outcome.success(np.array([start, goal]))  # the straight line is free
    with _OMPL_LOCK:
        _seed(seed)  # before any OMPL object exists, so that all their generators follow it
        exact, waypoints = _solve(lower, upper, start, goal, is_valid, options,
                                  should_stop or (lambda: False), motion_is_valid)
    if should_stop is not None and should_stop():
        return Outcome.failure(ErrorCode.CANCELED, "Path planning was canceled.")
    if not exact:
        return Outcome.failure(
            ErrorCode.NO_PATH,
            f"No collision-free joint path found within {options.max_planning_time:.2f} s "
            f"({options.planner}); allow more time, or choose another goal configuration.")
    waypoints[0], waypoints[-1] = start, goal
    return Outcome.success(waypoints)


def _plan_unlocked(lower, upper, start, goal, is_valid, options, seed, should_stop,
                   motion_is_valid, locked: np.ndarray) -> Outcome[np.ndarray]:
    """``plan_joint_path`` in the joints not ``locked``, which keep ``start``'s values."""
    if not np.array_equal(start[locked], goal[locked]):
        raise ValueError("a locked joint must have the same value at the start and the goal")
    free = np.setdiff1d(np.arange(len(start)), locked)

    def full(x: np.ndarray) -> np.ndarray:
        q = start.copy()
        q[free] = x
        return q

    motion = None if motion_is_valid is None else (lambda a, b: motion_is_valid(full(a), full(b)))
    path = plan_joint_path(lower[free], upper[free], start[free], goal[free],
                           lambda x: is_valid(full(x)), options, seed, should_stop, motion)
    if not path.ok:
        return path
    return Outcome.success(np.array([full(x) for x in path.value]))


# OMPL's generators are seeded from one stream of seeds, which RNG.setSeed restarts. The
# ompl 2.0.1 wheel takes any 64-bit unsigned value there, but its stream (a ranlux24_base
# seeded by libstdc++'s linear congruential engine) keeps only the value modulo
# 2147483563, 0 counting as 1: 2147483562 distinct streams, fewer than the 2^32 seeds of a
# request (measured: setSeed(1), setSeed(2147483564) and setSeed(4294967127) give the
# same generators). Each generator made after setSeed takes the next seed of the stream,
# so skipping generators starts the planner's elsewhere on it.
OMPL_SEED_STREAMS = 2_147_483_562
MAX_SEED = 2 ** 40  # seeds above would skip more than 512 generators per query


def ompl_seed(seed: int) -> tuple[int, int]:
    """Where a seed starts OMPL's generators: (the value for RNG.setSeed, how many
    generator seeds to skip after it). One-to-one over 0 <= seed < MAX_SEED: the uint32
    seeds of requests and the retry seeds ``PathPlanner`` derives (seed + k 2^32)."""
    seed = int(seed)
    if not 0 <= seed < MAX_SEED:
        raise ValueError(f"a seed must be in [0, 2^40), not {seed}")
    skip, offset = divmod(seed, OMPL_SEED_STREAMS)
    return offset + 1, skip


def _seed(seed: int) -> None:
    # OMPL logs an error when the seed changes after its first use, although the generators
    # made afterwards do follow the new seed (which is all this adapter relies on).
    value, skip = ompl_seed(seed)
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(value)
    for _ in range(skip):
        ou.RNG()  # takes the stream's next seed
    ou.setLogLevel(level)


def _shorten(simplifier, path, options: RrtOptions, stop: Callable[[], bool]) -> None:
    """Shortcut ``path`` until a round shortens it by less than ``simplify_tolerance`` (a
    fraction of its length), for ``simplify_rounds`` at most. A round: subdividing every
    edge gives the shortcuts vertices to slide along, partial shortcuts straighten some
    joints at a time (what one whole-vector shortcut cannot), vertex reduction drops
    waypoints no longer needed. The first round starts with rope shortcutting, which pulls
    the path tight around obstacles: later rounds gain little from it for most of the
    sample checks (measured on bench/path_planning.py: a quarter fewer checks, and paths as
    short or shorter, without it after the first round). Deterministic: OMPL's generator is
    seeded per query."""
    length = path.length()
    for round_ in range(options.simplify_rounds):
        if stop():
            break
        path.subdivide()  # midpoints to slide: corners move towards the obstacles' edges
        if round_ == 0:
            simplifier.ropeShortcutPath(path)
        simplifier.partialShortcutPath(path)
        simplifier.reduceVertices(path)
        shorter = path.length()
        if shorter > length * (1.0 - options.simplify_tolerance):
            break
        length = shorter


class _MotionValidator(ob.MotionValidator):
    """OMPL's edge check, delegated to a Python callable on joint vectors."""

    def __init__(self, info, n: int, motion_is_valid: MotionCheck) -> None:
        super().__init__(info)
        self._n, self._check = n, motion_is_valid

    def checkMotion(self, s1, s2, *last_valid) -> bool:  # noqa: N802 (OMPL's name)
        if last_valid:
            raise NotImplementedError("this planner needs the last valid state of a motion")
        n = self._n
        return bool(self._check(np.array([s1[i] for i in range(n)]),
                                np.array([s2[i] for i in range(n)])))


def _solve(lower, upper, start, goal, is_valid, options, stop, motion_is_valid=None):
    n = len(start)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]) if upper[i] > lower[i] else float(lower[i]) + 1e-9)
    space.setBounds(bounds)
    info = ob.SpaceInformation(space)
    buffer = np.empty(n)
    indices = range(n)

    def checker(state) -> bool:
        buffer[:] = [state[i] for i in indices]
        return bool(is_valid(buffer))

    info.setStateValidityChecker(checker)
    # OMPL's resolution is a fraction of the space's largest extent.
    info.setStateValidityCheckingResolution(options.resolution / space.getMaximumExtent())
    if motion_is_valid is not None:
        validator = _MotionValidator(info, n, motion_is_valid)
        info.setMotionValidator(validator)
    info.setup()
    begin, end = space.allocState(), space.allocState()
    for i in range(n):
        begin[i], end[i] = float(start[i]), float(goal[i])
    problem = ob.ProblemDefinition(info)
    problem.setStartAndGoalStates(begin, end)
    planner = PLANNERS[options.planner](info)
    if options.range > 0 and hasattr(planner, "setRange"):
        planner.setRange(options.range)
    planner.setProblemDefinition(problem)
    planner.setup()
    condition = ob.plannerOrTerminationCondition(
        ob.timedPlannerTerminationCondition(options.max_planning_time),
        ob.PlannerTerminationCondition(lambda: bool(stop())))
    solved = planner.solve(condition)
    if not (bool(solved) and problem.hasExactSolution()):
        return False, None
    path = problem.getSolutionPath()
    if options.simplify:
        _shorten(og.PathSimplifier(info), path, options, stop)
    return True, np.array([[path.getState(k)[i] for i in range(n)]
                           for k in range(path.getStateCount())])
