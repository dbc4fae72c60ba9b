"""The locomotion graph a search builds, recorded for a person to look at (the paper's
Fig 16): the contact states reached, the steps tried from them and how each ended, and the
walk the plan took. Recording is optional (a goal's ``include_graph``) and costs nothing
when off. The searches of one loco-manipulation share one graph: a state reached by two of
them is one node.
"""

from __future__ import annotations

from dataclasses import dataclass

# How a step (an edge) ended. The order is also the precedence when two searches tried
# the same step: what was learnt most about it wins.
PLANNED, FAILED, NO_IK, NOT_TRIED = 0, 1, 2, 3


@dataclass
class GraphNode:
    """A contact state: ``grounded_end_effector`` latched on ``base_support`` with
    ``base_rotation_index``; ``cost`` the cheapest cost-to-come found (dimensionless)."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    cost: float
    expanded: bool = False
    on_path: bool = False
    start: bool = False
    goal: bool = False


@dataclass
class GraphEdge:
    """A walking step from node ``parent``: ``moving_end_effector`` onto ``to_support`` with
    ``rotation_index`` (0 = the one needing least torque, not chosen yet). ``child`` is the
    node it reached (-1 unless PLANNED); ``cost`` its edge cost (PLANNED) or the lower
    bound it waited with."""
    parent: int
    child: int
    moving_end_effector: str
    to_support: str
    rotation_index: int
    status: int
    cost: float
    on_path: bool = False


class SearchGraph:
    def __init__(self) -> None:
        self.nodes: list[GraphNode] = []
        self.edges: list[GraphEdge] = []
        self._nodes: dict[tuple[str, str, int], int] = {}
        self._edges: dict[tuple[int, str, str, int], int] = {}

    def node(self, grounded: str, support: str, rotation_index: int, cost: float,
             start: bool = False) -> int:
        """The index of the node of that state, added if new; its cost is the least seen."""
        key = (grounded, support, rotation_index)
        index = self._nodes.get(key)
        if index is None:
            index = self._nodes[key] = len(self.nodes)
            self.nodes.append(GraphNode(grounded, support, rotation_index, cost, start=start))
        node = self.nodes[index]
        node.cost = min(node.cost, cost)
        node.start = node.start or start
        return index

    def expanded(self, index: int) -> None:
        self.nodes[index].expanded = True

    def edge(self, parent: int, moving: str, to_support: str, rotation_index: int,
             status: int, cost: float, child: int = -1) -> None:
        key = (parent, moving, to_support, rotation_index if status != PLANNED else 0)
        index = self._edges.get(key)
        edge = GraphEdge(parent, child, moving, to_support, rotation_index, status, cost)
        if index is None:
            self._edges[key] = len(self.edges)
            self.edges.append(edge)
        elif status < self.edges[index].status:
            self.edges[index] = edge

    def mark_walk(self, start: tuple[str, str, int], steps: list) -> None:
        """Mark the walk a plan took: from the state ``start`` (grounded end effector,
        support, rotation index) through ``steps`` (locomotion.WalkStep), the last node
        being the goal."""
        key = start
        index = self._nodes.get(key)
        if index is None:
            return
        self.nodes[index].on_path = True
        for step in steps:
            reached = self._nodes.get((step.moving, step.to_support, step.rotation_index))
            if reached is None:
                return
            for edge in self.edges:
                if edge.parent == index and edge.child == reached:
                    edge.on_path = True
            self.nodes[reached].on_path = True
            index = reached
        self.nodes[index].goal = True
