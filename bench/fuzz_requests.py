"""The seeded sequence of fuzz requests, for bench/fuzz.py: random messages and mutations of
good requests, for every endpoint, drawn one by one by Hypothesis; a seed gives the same
sequence.
"""

from __future__ import annotations

import math
import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Callable

from fuzz_mutations import Goods, mutated_plan_requests, mutated_requests
from fuzz_strategies import Strategies, short
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan

# Default budgets of the nodes (config/*.yaml) for a request whose max_planning_time is 0.
DEFAULT_BUDGET = {"plan_path": 5.0, "plan_task": 30.0}


@dataclass
class Request:
    """One fuzz request: the endpoint, how it was made (for the report), and the message."""

    index: int
    endpoint: str
    family: str  # "random" or "mutated"
    recipe: str
    build: Callable[[], Any]  # makes the message when it is sent (long ones stay unbuilt)

    def bound(self, message) -> float:
        """Seconds after which no answer is a hang: the request's own budget (or the node's
        default for 0) with a margin of 3x plus 20 s; for a validation 60 s plus 0.1 s per
        second of plan (the validator simulates it at 1 kHz, about 50x faster than real time),
        for the nominal plant and for each dispersion asked."""
        if self.endpoint == "get_scene":
            return 20.0
        if self.endpoint == "validate_plan":
            last = 0.0
            points = message.plan.trajectory.points
            if len(points):
                t = points[-1].time_from_start
                last = t.sec + t.nanosec * 1e-9
            return 60.0 + 0.1 * min(max(last, 0.0), 3600.0) * (1 + min(message.dispersions,
                                                                       10_000))
        budget = message.max_planning_time
        if budget == 0.0:
            budget = DEFAULT_BUDGET[self.endpoint]
        if not math.isfinite(budget) or budget < 0:
            budget = 0.0  # must be refused at once
        return 3.0 * min(budget, 60.0) + 20.0


def random_requests(strategies: Strategies, endpoint: str, cls) -> st.SearchStrategy[tuple]:
    """Strategy: (endpoint, "random", recipe, build) of a message of ``cls``, every field random."""
    def wrap(message):
        return (endpoint, "random", f"random {short(message, 300)}", lambda: message)
    return strategies.message(cls).map(wrap)


def request_strategies(strategies: Strategies, goods: Goods) -> list[st.SearchStrategy]:
    """Strategies of (endpoint, family, recipe, build), one request each, to be picked from
    uniformly (``requests`` picks by a seeded generator)."""
    # Each planning endpoint a random and a mutated request, equally often. (get_scene's
    # request has no fields: requests() adds one every 13th, since Hypothesis, which never
    # draws the same choices twice, runs dry on it: a one_of with it gave it 2 in 10,000.)
    return [random_requests(strategies, "plan_path", PlanPath.Request),
            mutated_requests(strategies, "plan_path", goods.path_request, True),
            random_requests(strategies, "plan_task", PlanTask.Goal),
            mutated_requests(strategies, "plan_task", goods.goal, False),
            random_requests(strategies, "validate_plan", ValidatePlan.Request),
            mutated_plan_requests(strategies, goods.plan)]


def requests(strategies: Strategies, goods: Goods, n: int, seed: int) -> Iterator[Request]:
    """The n requests of a seed, in order (a generator; Hypothesis draws them one by one)."""
    out: queue.Queue = queue.Queue(maxsize=64)
    done = object()
    cycle = request_strategies(strategies, goods)
    count = [0]

    def produce():
        try:
            attempt = 0
            while count[0] < n:
                @hypothesis_seed(seed * 1000 + attempt)
                @settings(max_examples=n - count[0], database=None, deadline=None,
                          phases=[Phase.generate], suppress_health_check=list(HealthCheck),
                          derandomize=False)
                @given(st.data())
                def one(data):
                    # sampled_from draws its index uniformly; a wide integer mod the count
                    # leaned to the first strategies, more or less as the messages' fields
                    # moved Hypothesis's draws.
                    slot = data.draw(st.sampled_from(range(len(cycle))), label="strategy")
                    endpoint, family, recipe, build = data.draw(cycle[slot], label="request")
                    if count[0] >= n:
                        return  # drawn all the same: Hypothesis checks that draws repeat
                    out.put(Request(count[0], endpoint, family, recipe, build))
                    count[0] += 1
                    if count[0] % 13 == 12 and count[0] < n:
                        out.put(Request(count[0], "get_scene", "random", "get_scene",
                                        GetScene.Request))
                        count[0] += 1
                one()
                attempt += 1
        except BaseException as error:  # noqa: BLE001 - handed to the consumer, raised there
            out.put(error)
        finally:
            out.put(done)

    threading.Thread(target=produce, daemon=True).start()
    while True:
        item = out.get()
        if item is done:
            return
        if isinstance(item, BaseException):
            raise item
        yield item
