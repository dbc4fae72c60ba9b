"""Seeds map one-to-one onto the planner's random generators: a request's uint32 seed, the
retry seeds derived from it, OMPL's generators and IK's numpy generator."""

import numpy as np
import pytest

from locoman_common.errors import ErrorCode
from locoman_common.state import ContactState
from locoman_planner.motion import joint_path
from locoman_planner.motion.path_planner import (
    REQUEST_SEEDS,
    PathOptions,
    PathPlanner,
    PathRequest,
    _seeds,
)

EDGE_SEEDS = [0, 1, 2, 2147483561, 2147483562, 2147483563, 2147483646, 2147483647,
              2147483648, 4294967126, 4294967127, 4294967294, 4294967295]


@pytest.fixture(scope="module")
def wm(wm_scene):
    return PathPlanner(wm_scene, PathOptions())


def test_retry_seeds_are_distinct_and_never_a_request_seed():
    tries = {s: list(_seeds(s)) for s in EDGE_SEEDS}
    assert all(t[0] == s for s, t in tries.items())  # the request's own seed first
    retries = [seed for t in tries.values() for seed in t[1:]]
    assert len(set(retries)) == len(retries) and min(retries) >= REQUEST_SEEDS
    every = [seed for t in tries.values() for seed in t]
    assert len({joint_path.ompl_seed(seed) for seed in every}) == len(every)


def test_numpy_generators_of_distinct_seeds_differ():
    # IK's random starts: default_rng takes the whole integer as its entropy.
    draws = {tuple(np.random.default_rng(s).integers(0, 2 ** 63, 2)) for s in EDGE_SEEDS}
    assert len(draws) == len(EDGE_SEEDS)


def test_seeds_1_and_4294967295_plan_different_motions(wm, wm_scene):
    """Issue 11: plan_path gave these two seeds the same plan. This motion's transfer
    needs a search (its straight line is blocked), so the seed shows in it."""
    state = ContactState.initial(wm_scene)
    planned = {s: wm.plan(PathRequest(state, goal_interface="servicer/s3", seed=s))
               for s in (1, 4294967295)}
    assert all(p.ok for p in planned.values()), [p.message for p in planned.values()]
    first, last = (planned[s].value.trajectory.q for s in (1, 4294967295))
    assert first.shape != last.shape or not np.array_equal(first, last)


@pytest.mark.parametrize("seed", [-1, REQUEST_SEEDS])
def test_a_seed_outside_uint32_is_an_invalid_goal(wm, wm_scene, seed):
    outcome = wm.plan(PathRequest(ContactState.initial(wm_scene), goal_interface="servicer/s3",
                                  seed=seed))
    assert outcome.code == ErrorCode.INVALID_GOAL and "seed" in outcome.message
