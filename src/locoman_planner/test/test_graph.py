"""The recorded locomotion graph (the paper's Fig 16): what the search reached and tried,
consistent with the plan it returned."""

import pytest

from locoman_common.state import ContactState
from locoman_planner.contact.graph import NOT_TRIED, PLANNED, SearchGraph
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner


@pytest.fixture(scope="module")
def walked(wm_scene):
    """A walk to servicer/v1, the vertical face behind the start, with its graph."""
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/v1", seed=1,
                    include_graph=True)
    result = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    return result.value


def test_the_path_in_the_graph_is_the_plans_walk_and_costs_what_it_costs(walked):
    graph = walked.graph
    start = [n for n in graph.nodes if n.start]
    assert len(start) == 1 and start[0].base_support == "servicer/s1" and start[0].on_path
    path = [e for e in graph.edges if e.on_path]
    transfers = [s for s in walked.plan.steps if s.kind == "transfer"]
    assert len(path) == len(transfers) >= 1
    # The path's edges chain from the start to the goal, onto the plan's supports.
    node = graph.nodes.index(start[0])
    for edge, step in zip(path, transfers):
        assert edge.parent == node and edge.status == PLANNED
        assert graph.nodes[edge.child].base_support == step.to_interface
        node = edge.child
    assert graph.nodes[node].goal and graph.nodes[node].base_support == "servicer/v1"
    # A locomotion plan costs the sum of its steps' costs, and so does the path.
    assert sum(e.cost for e in path) == pytest.approx(walked.plan.cost, rel=1e-9)
    assert graph.nodes[node].cost == pytest.approx(walked.plan.cost, rel=1e-9)


def test_every_planned_edge_adds_its_cost_to_its_parents(walked):
    graph = walked.graph
    planned = [e for e in graph.edges if e.status == PLANNED]
    assert planned
    for edge in planned:
        child, parent = graph.nodes[edge.child], graph.nodes[edge.parent]
        assert child.cost <= parent.cost + edge.cost + 1e-12
    assert all(e.child == -1 for e in graph.edges if e.status != PLANNED)
    assert all(graph.nodes[e.parent].expanded for e in graph.edges)


def test_no_graph_unless_asked(wm_scene):
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    result = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok and result.value.graph is None


def test_a_step_seen_twice_keeps_what_was_learnt_most():
    """Two searches of a loco-manipulation share the graph: a step one left untried and the
    other planned is planned; a state reached twice is one node with the lower cost."""
    graph = SearchGraph()
    a = graph.node("ee_a", "s1", 1, 0.0, start=True)
    graph.edge(a, "ee_b", "s3", 0, NOT_TRIED, 0.4)
    b = graph.node("ee_b", "s3", 2, 0.9)
    graph.edge(a, "ee_b", "s3", 2, PLANNED, 0.9, b)
    graph.edge(a, "ee_b", "s3", 0, NOT_TRIED, 0.4)
    assert graph.node("ee_b", "s3", 2, 0.7) == b and graph.nodes[b].cost == 0.7
    assert [(e.status, e.child) for e in graph.edges] == [(PLANNED, b)]
