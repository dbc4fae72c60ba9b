"""bench/fuzz.py: its strategies make well-typed, seeded requests, and 200 of them against the
nodes get an answer each: no crash, no hang, no traceback, no INTERNAL_ERROR."""

from __future__ import annotations

import importlib.util
import itertools
import sys
from collections import Counter

import pytest
from hypothesis import HealthCheck, given, settings
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan
from rclpy.serialization import deserialize_message, serialize_message
from ros_harness import ROOT

from locoman_planner.ros.conversions import fill_scene_response, plan_msg


def _load_fuzz():
    spec = importlib.util.spec_from_file_location("locoman_bench_fuzz", ROOT / "bench" / "fuzz.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


fuzz = _load_fuzz()


@pytest.fixture(scope="module")
def goods(scene, d1):
    """The good requests as the bench makes them at start-up, without nodes."""
    import yaml

    from locoman_planner.ros.fields import set_fields

    response = fill_scene_response(scene, GetScene.Response())
    goal = PlanTask.Goal()
    set_fields(goal, yaml.safe_load((ROOT / "config" / "tasks" / "D1.yaml").read_text()))
    request = PlanPath.Request(goal_interface="servicer/s3", cartesian_approach=True, seed=1,
                               max_planning_time=fuzz.MAX_BUDGET)
    return fuzz.Goods(goal, request, plan_msg(scene, d1), fuzz.scene_ids(response))


@pytest.mark.parametrize("cls", [PlanPath.Request, PlanTask.Goal, ValidatePlan.Request])
def test_random_messages_have_the_types_of_their_fields(cls, goods):
    """Whatever a random message holds, it serializes as its type and reads back the same
    (a value out of its field's range would not serialize). Compared by repr, which shows
    NaN as nan: CDR's padding bytes are not zeroed, so the bytes may differ."""
    strategies = fuzz.Strategies(goods.ids)

    @settings(max_examples=60, derandomize=True, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(strategies.message(cls))
    def check(message):
        back = deserialize_message(serialize_message(message), cls)
        assert repr(back) == repr(message)

    check()


def test_the_request_sequence_is_seeded_and_mixed(goods):
    strategies = fuzz.Strategies(goods.ids)
    first = [(r.endpoint, r.family, r.recipe) for r in fuzz.requests(strategies, goods, 120, 3)]
    again = [(r.endpoint, r.family, r.recipe) for r in fuzz.requests(strategies, goods, 120, 3)]
    other = [(r.endpoint, r.family, r.recipe) for r in fuzz.requests(strategies, goods, 120, 4)]
    assert len(first) == 120 and first == again and first != other
    assert {(e, f) for e, f, _ in first} >= set(itertools.product(
        ("plan_path", "plan_task", "validate_plan"), ("random", "mutated")))
    # 4 in 13 for each planning endpoint on average, 1 in 13 for get_scene. Hypothesis's
    # draws lean to small integers, so a seed's mix is uneven (it moves with the messages'
    # fields): each planning endpoint gets at least 1 in 10 of them.
    counts = Counter(e for e, _, _ in first)
    assert set(counts) == set(fuzz.ENDPOINTS), counts
    assert min(counts[e] for e in ("plan_path", "plan_task", "validate_plan")) >= 12, counts
    assert counts["get_scene"] == 120 // 13, counts


@pytest.mark.slow
def test_mutated_requests_build_and_serialize(goods):
    """Every mutation applies to its good request and gives a message that can be sent."""
    strategies = fuzz.Strategies(goods.ids)
    kinds = {"plan_path": PlanPath.Request, "plan_task": PlanTask.Goal,
             "validate_plan": ValidatePlan.Request, "get_scene": GetScene.Request}
    built = 0
    for request in fuzz.requests(strategies, goods, 150, 5):
        if request.family != "mutated":
            continue
        message = request.build()
        assert isinstance(message, kinds[request.endpoint]), request.recipe
        serialize_message(message)
        assert request.bound(message) >= 20.0
        built += 1
    # Half the strategies are mutations: not a vacuous loop (the seeded mix moves whenever a
    # message grows fields; 40 of 150 since ValidatePlan's dispersion fields).
    assert built >= 30


def test_a_planning_request_is_bounded_by_its_own_budget():
    request = fuzz.Request(0, "plan_path", "mutated", "", lambda: None)
    assert request.bound(PlanPath.Request(max_planning_time=1.0)) == pytest.approx(23.0)
    # 0 is the node's default budget; NaN and negative budgets must be refused at once.
    assert request.bound(PlanPath.Request(max_planning_time=0.0)) == pytest.approx(35.0)
    assert request.bound(PlanPath.Request(max_planning_time=float("nan"))) == 20.0


def test_tracebacks_are_found_in_the_nodes_output():
    text = ("[INFO] ready\nTraceback (most recent call last):\n  File \"x.py\", line 1\n"
            "ValueError: boom\n[ERROR] [1.0] [locoman.validator]: internal error: Traceback "
            "(most recent call last):\n  File ...\n")
    found = fuzz.tracebacks_in(text)
    assert len(found) == 2 and "ValueError: boom" in found[0]
    assert fuzz.tracebacks_in("[INFO] ready\n[WARN] goal rejected\n") == []


@pytest.mark.slow
@pytest.mark.ros
def test_200_fuzz_requests_get_answers_and_no_failure(tmp_path):
    tally = fuzz.run(200, seed=11, workdir=tmp_path, progress=lambda _: None)
    report = fuzz.table(tally) + "".join(
        f"\n[{e.kind}] {e.request}\n  {e.answer}\n  {e.log}" for e in tally.events[:10])
    answered = sum(sum(c.values()) for c in tally.outcomes.values())
    assert tally.sent == answered == 200, report
    assert all(tally.outcomes[e]["answer"] > 0 for e in fuzz.ENDPOINTS), report
    assert tally.crashes == 0, report
    assert tally.hangs == 0, report
    assert tally.tracebacks == 0, report
    assert tally.internal_errors == 0, report


def test_warnings_in_the_nodes_output_are_counted_by_place():
    text = ("/x/reference.py:31: RuntimeWarning: invalid value encountered in add\n"
            "  position += (q[k + 1] - end) * (s / h)\n"
            "/x/reference.py:31: RuntimeWarning: invalid value encountered in add\n"
            "[INFO] ready\n")
    found = fuzz.warnings_in(text)
    assert found == {"RuntimeWarning at reference.py:31: invalid value encountered in add": 2}
