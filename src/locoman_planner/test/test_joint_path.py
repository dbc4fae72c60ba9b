"""The OMPL RRTConnect adapter on a problem a person can draw: a wall with a gap."""

import subprocess
import sys

import numpy as np
import pytest

import locoman_planner.motion.joint_path as joint_path
from locoman_common.errors import ErrorCode
from locoman_planner.motion.joint_path import (
    PLANNERS,
    RrtOptions,
    plan_joint_path,
)

LOWER, UPPER = np.array([-2.0, -2.0]), np.array([2.0, 2.0])


def wall_with_gap(q: np.ndarray) -> bool:
    """Free everywhere but the wall |x| < 0.2, which is open only for 1.2 < y < 1.6."""
    return not (abs(q[0]) < 0.2 and not (1.2 < q[1] < 1.6))


def wall_motion(a: np.ndarray, b: np.ndarray) -> bool:
    """Exactly: the straight line a -> b stays out of the wall (|x| < 0.2 outside the gap)."""
    if abs(b[0] - a[0]) < 1e-12:
        inside = [0.0, 1.0] if abs(a[0]) < 0.2 else []
    else:
        ends = sorted(((-0.2 - a[0]) / (b[0] - a[0]), (0.2 - a[0]) / (b[0] - a[0])))
        inside = [max(ends[0], 0.0), min(ends[1], 1.0)]
        inside = inside if inside[0] < inside[1] else []
    # y is linear along the line: within the wall it must stay inside the gap throughout.
    return all(1.2 < a[1] + t * (b[1] - a[1]) < 1.6 for t in inside)


def closed_wall(q: np.ndarray) -> bool:
    return abs(q[0]) >= 0.2


START, GOAL = np.array([-1.5, -1.0]), np.array([1.5, -1.0])


def test_the_path_goes_through_the_gap_and_every_edge_is_free():
    outcome = plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap, RrtOptions(), seed=3,
                              motion_is_valid=wall_motion)
    assert outcome.ok, outcome.message
    path = outcome.value
    assert np.array_equal(path[0], START) and np.array_equal(path[-1], GOAL)
    # Start and goal lie on either side of the wall: free edges can only cross at the gap.
    for a, b in zip(path[:-1], path[1:]):
        assert wall_motion(a, b)


def test_shortcutting_pulls_the_path_tight_through_the_gap():
    """The shortest way turns at the gap's corners (-0.2, 1.2) and (0.2, 1.2): 2 x
    sqrt(1.3^2 + 2.2^2) + 0.4 = 5.51 rad. Shortcut until no round helps, the path comes
    within 3 % of it (one round of rope shortcutting left it 15 % longer)."""
    outcome = plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap, RrtOptions(), seed=3,
                              motion_is_valid=wall_motion)
    length = np.sum(np.linalg.norm(np.diff(outcome.value, axis=0), axis=1))
    shortest = np.hypot(1.3, 2.2) * 2 + 0.4
    assert shortest - 1e-9 <= length < 1.03 * shortest


def test_with_only_sample_checks_a_shortcut_may_cut_the_walls_corner():
    """Why motions need their own check: without it, OMPL checks edges every
    ``resolution`` rad only, and an edge (a shortcut, or half of a subdivided one, never
    checked at its own samples) can clip the wall's corner. Every vertex is valid on every
    seed; on some seed, some edge crosses the wall outside the gap."""
    clipped = 0
    for seed in range(8):
        outcome = plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap, RrtOptions(),
                                  seed=seed)
        assert outcome.ok, outcome.message
        path = outcome.value
        assert all(wall_with_gap(q) for q in path)
        clipped += sum(not wall_motion(a, b) for a, b in zip(path[:-1], path[1:]))
    assert clipped > 0


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_planner_offered_goes_through_the_gap(name):
    outcome = plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap,
                              RrtOptions(planner=name, max_planning_time=0.3), seed=3,
                              motion_is_valid=wall_motion)
    assert outcome.ok, f"{name}: {outcome.message}"
    assert all(wall_motion(a, b) for a, b in zip(outcome.value[:-1], outcome.value[1:]))


def test_an_unknown_planner_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match="RRTConnect, RRT, RRTstar"):
        RrtOptions(planner="RRTsharp")
    assert RrtOptions().planner == "RRTConnect"


def test_same_seed_same_path_and_another_seed_may_differ():
    paths = [plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap, RrtOptions(), seed=s).value
             for s in (11, 11, 12)]
    assert np.array_equal(paths[0], paths[1])
    assert paths[0].shape != paths[2].shape or not np.array_equal(paths[0], paths[2])


def test_a_free_straight_line_needs_no_search():
    outcome = plan_joint_path(LOWER, UPPER, START, np.array([-1.0, 1.0]), wall_with_gap,
                              RrtOptions(), seed=0)
    assert outcome.ok and len(outcome.value) == 2


def test_no_path_through_a_closed_wall_within_the_time():
    outcome = plan_joint_path(LOWER, UPPER, START, GOAL, closed_wall,
                              RrtOptions(max_planning_time=0.2), seed=0)
    assert outcome.code == ErrorCode.NO_PATH and "0.20 s" in outcome.message


def test_cancellation_stops_the_search():
    outcome = plan_joint_path(LOWER, UPPER, START, GOAL, closed_wall,
                              RrtOptions(max_planning_time=30.0), seed=0, should_stop=lambda: True)
    assert outcome.code == ErrorCode.CANCELED


def test_users_never_see_the_bindings_leak_report():
    code = ("import numpy as np\n"
            "from locoman_planner.motion.joint_path import RrtOptions, plan_joint_path\n"
            "wall = lambda q: abs(q[0]) >= 0.2 or 1.2 < q[1] < 1.6\n"
            "r = plan_joint_path(np.array([-2., -2.]), np.array([2., 2.]), np.array([-1.5, -1.]),"
            " np.array([1.5, -1.]), wall, RrtOptions(), 1)\n"
            "print('solved', r.ok)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "solved True" in done.stdout
    assert "leak" not in done.stderr and done.stderr.strip() == ""


@pytest.mark.parametrize("bad", [{"max_planning_time": 0}, {"resolution": 0}, {"range": -1},
                                 {"simplify_rounds": 0}, {"simplify_tolerance": 1.0}])
def test_options_are_validated(bad):
    with pytest.raises(ValueError):
        RrtOptions(**bad)


# Request seeds at the edges of uint32 and of OMPL's seed streams (2147483562 of them).
EDGE_SEEDS = [0, 1, 2, 3, 2147483561, 2147483562, 2147483563, 2147483564, 2147483646,
              2147483647, 2147483648, 4294967124, 4294967125, 4294967126, 4294967127,
              4294967294, 4294967295]


def test_the_wheels_seed_streams_repeat_modulo_2147483563():
    """The premise of ``ompl_seed``, measured on the installed wheel: setSeed keeps its
    value modulo 2147483563, so the old map (seed % (2^31 - 1) + 1) and seed + 1 alike
    would give two request seeds one stream."""
    from ompl import util as ou

    def first_seeds(value: int) -> tuple[int, ...]:
        with joint_path._OMPL_LOCK:
            level = ou.getLogLevel()
            ou.setLogLevel(ou.LOG_NONE)
            ou.RNG.setSeed(value)
            ou.setLogLevel(level)
            return tuple(ou.RNG().getLocalSeed() for _ in range(3))

    assert first_seeds(5) == first_seeds(5 + 2147483563) == first_seeds(5 + 2 * 2147483563)
    assert first_seeds(1) == first_seeds(2147483563)  # 0 modulo the LCG counts as 1
    assert first_seeds(5) != first_seeds(6)


def test_every_seed_has_its_own_ompl_start():
    seeds = EDGE_SEEDS + [s + k * 2 ** 32 for s in EDGE_SEEDS for k in (1, 2)]  # retries
    starts = [joint_path.ompl_seed(s) for s in seeds]
    assert len(set(starts)) == len(seeds)
    assert all(1 <= value <= joint_path.OMPL_SEED_STREAMS for value, _ in starts)
    # What OMPL's generators receive: the seeds of the first ones made after seeding.
    from ompl import util as ou

    received = set()
    for s in seeds:
        with joint_path._OMPL_LOCK:
            joint_path._seed(s)
            received.add(tuple(ou.RNG().getLocalSeed() for _ in range(4)))
    assert len(received) == len(seeds)


def test_seeds_1_and_4294967295_plan_different_paths():
    """Issue 11: these two gave the same path (both became OMPL seed 2)."""
    paths = {s: plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap, RrtOptions(),
                                seed=s).value for s in (1, 4294967295, 0, 2147483562)}
    assert not np.array_equal(paths[1], paths[4294967295])
    assert not np.array_equal(paths[0], paths[2147483562])  # one stream, two starts on it
    again = plan_joint_path(LOWER, UPPER, START, GOAL, wall_with_gap, RrtOptions(),
                            seed=4294967295).value
    assert np.array_equal(again, paths[4294967295])


def test_a_seed_out_of_range_is_refused():
    for seed in (-1, 2 ** 40):
        with pytest.raises(ValueError, match="seed"):
            joint_path.ompl_seed(seed)
