"""Locomotion: best-first search over contact states (the paper's section 4.2.1).

A node is the robot latched by one end effector on a support (with a rotation index and a
joint configuration), the other end effector latched where it came from. A step moves the
free end effector to another support and latches it there; that end effector becomes the
fixed base (switching fixed-base), so walking alternates end effectors.

Node cost: cost_parent + w_v c_v + w_e c_e, with c_v = |b_i - b_target| / |b_parent - b_target|
and c_e the step's largest torque saturation, holding still before and after its motion
included (the robot does, while it unlatches and latches). Edges are evaluated lazily
(architecture idea 3), in two stages, each keyed by a lower bound of the cost: a candidate
step enters the queue after a reach test alone, with c_e bounded by the static torque of
holding still before it; when it comes out first, IK alone (``PathPlanner.rest_bound``)
drops it if no goal configuration exists, or raises the bound to the static torque at its
least loaded goal; when it comes out first again, its motion is planned (collision-free
path, torque and SI-load checks), and the resulting node goes back into the queue with its
true cost. Each key also holds a lower bound of the c_v still to pay after the step
(``remaining_c_v``: the cheapest c_v of a walk over the graph of the supports within a
step's reach of each other, which turns where the structure does), an A* heuristic,
consistent, so no node is expanded before its cheapest known cost; a state from which that
graph has no way to the target is not queued, and a start with none fails at once; ``search_weight`` > 1
weights the unknown part of a key (weighted A*, the carry walk's). Every key is a lower
bound of the cost of the plans under it (with a weight, the end test divides it out): once a walk to
the goal is known, the search ends as soon as nothing left can be cheaper (by more than
``optimality_gap``, 1 by default; with 0 that walk is the cheapest the graph holds). If time
or ``max_nodes`` runs out after a walk was found, the best one found is returned.

No fixed caps: the graph is finite (a state per end effector and support), so the search
ends when the goal comes out of the queue, when the queue is empty (then no sequence
exists within the constraints: NO_CONTACT_SEQUENCE), or when the goal's time budget runs
out (TIMED_OUT). ``max_nodes`` and ``max_branch_cost`` are optional limits (0 = none); a
search that stops on one says which (TIMED_OUT: no plan was found within the search budget
it was given; NO_CONTACT_SEQUENCE would claim that none exists).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
from dataclasses import dataclass, field

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.state import ContactState
from locoman_planner.contact.graph import FAILED, NO_IK, NOT_TRIED, PLANNED, SearchGraph
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.contact.walk_bounds import remaining_c_v
from locoman_planner.motion.ik import chain_reach
from locoman_planner.motion.path_planner import PathPlanner, PathRequest, PlannedPath


@dataclass
class LocomotionOptions:
    """Weights and limits of the locomotion search (the contact_planner node's parameters
    of the same names). The search is bounded by the goal's time budget and the scene's
    size; the two optional limits are off (0) by default."""
    w_vertex: float = 1.0
    w_edge: float = 1.0
    max_nodes: int = 0  # graph nodes (states reached) before stopping; 0 = no limit
    max_branch_cost: float = 0.0  # a branch whose cost passes this is not explored; 0 = none
    step_planning_time: float = 3.0  # s for one step's motion (at most what the goal has left)
    # Once a walk of cost C to the goal is known, the search ends when nothing left in the
    # queue can cost less than C / (1 + optimality_gap): 0 = the cheapest walk the graph
    # holds; the returned walk costs at most (1 + optimality_gap) times that. The default,
    # 1, as the loco-manipulation's: the IK bounds of c_e are well below the planned c_e,
    # so 0 plans many steps that cannot win (on L8..L10, at most 1.7 % more).
    optimality_gap: float = 1.0
    # The search's order: an entry's key is what is known of its cost plus search_weight times
    # the lower bound of the rest (weighted A*). 1 = best first by the lower bounds (the
    # paper's tasks); up to 1 + optimality_gap, deeper walks first: far fewer steps planned
    # where the bounds of c_e are loose, and the returned walk still costs at most
    # (1 + optimality_gap) times the cheapest (the search ends once nothing left can beat it
    # by that: key * (1 + optimality_gap) >= cost * search_weight).
    search_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.w_vertex < 0 or self.w_edge < 0 or self.w_vertex + self.w_edge == 0:
            raise ValueError("w_vertex and w_edge must be >= 0, not both 0")
        if self.max_nodes < 0 or self.max_branch_cost < 0:
            raise ValueError("max_nodes and max_branch_cost must be >= 0 (0 = no limit)")
        if self.step_planning_time <= 0:
            raise ValueError("step_planning_time must be > 0")
        if not self.optimality_gap >= 0:
            raise ValueError("optimality_gap must be >= 0")
        if not 1.0 <= self.search_weight <= 1.0 + self.optimality_gap:
            raise ValueError("search_weight must be in [1, 1 + optimality_gap]")


@dataclass
class WalkStep:
    """One walking step: ``moving`` leaves ``from_support`` ("" if it was free) and latches
    on ``to_support`` with ``rotation_index``; ``grounded`` stays on its support."""
    grounded: str
    moving: str
    from_support: str
    from_rotation_index: int
    to_support: str
    rotation_index: int
    path: PlannedPath
    cost: float


@dataclass(frozen=True)
class _Edge:
    """A step not planned yet: the free end effector of the entry's node onto ``support``
    with ``rotation_index`` (0 = the one needing least torque). ``c_v`` is its vertex cost,
    ``h`` the heuristic after it (w_vertex times the lower bound of the c_v still to pay
    from ``support``); ``bounded`` once IK has bounded its c_e (``PathPlanner.rest_bound``)."""
    support: str
    c_v: float
    rotation_index: int
    bounded: bool
    h: float


@dataclass(order=True)
class _Entry:
    """An entry of the search's queue, in the order of ``key``, then of ``tie`` (the order
    pushed): ``node`` with its cost known, to expand (``edge`` None), or a step from it
    (``edge``) not planned yet."""
    key: float  # the order: known cost + search_weight * the lower bound of the rest
    tie: int
    node: _Node = field(compare=False)
    edge: _Edge | None = field(compare=False, default=None)
    bound: float = field(compare=False, default=0.0)  # a lower bound of the cost under it


@dataclass
class _Node:
    state: ContactState  # grounded = the end effector that latched last
    other: str  # the other end effector, latched on ``other_support`` (or "" if free)
    other_support: str
    other_rotation_index: int
    cost: float
    parent: _Node | None = None
    step: WalkStep | None = None
    index: int = -1  # in the recorded SearchGraph, if any


@dataclass
class LocomotionResult:
    steps: list[WalkStep]
    end: ContactState
    cost: float
    graph_nodes: int


class LocomotionPlanner:
    """One search at a time. ``step_cache``, shared by the searches of one goal, keeps the
    outcome of every step planned with its full time budget: a step from the same state
    with the same seed plans the same, so later searches reuse it."""

    def __init__(self, paths: PathPlanner, options: LocomotionOptions,
                 step_cache: dict | None = None, carrying: str = "",
                 carry_posture: np.ndarray | None = None) -> None:
        self.paths = paths
        self.scene = paths.scene
        self.robot = paths.robot
        self.options = options
        self.step_cache = step_cache
        # The end effector that holds an object all along the walk ("" = none): it does not
        # walk and its arm keeps its posture; a carrying base (the MAR's torso) walks instead.
        self.carrying = carrying
        # Where the carrying arm holds the object while walking (PathRequest.held_posture):
        # the first step brings it there. None: where it is at the start.
        self.carry_posture = carry_posture

    def _walkers(self) -> list[str]:
        if not self.carrying:
            return [e.id for e in self.robot.end_effectors.values() if e.groundable]
        return [e.id for e in self.robot.end_effectors.values()
                if e.can_ground and e.id != self.carrying]

    def plan(self, start: ContactState, target: str, target_rotation_index: int,
             target_end_effector: str, seed: int, progress: Progress,
             other_support: str = "", other_rotation_index: int = 0,
             groundings: set[tuple[str, int]] | None = None,
             graph: SearchGraph | None = None) -> Outcome[LocomotionResult]:
        """Steps from ``start`` until ``target_end_effector`` ("" = any) is latched on
        ``target`` with ``target_rotation_index`` (0 = any), or, when ``groundings`` is
        given, with one of those (end effector, rotation index) pairs. ``other_support``:
        where the free end effector is latched at the start ("" = nowhere). ``graph``, when
        given, records the states reached and the steps tried (contact/graph.py)."""
        walkers = self._walkers()
        if len(walkers) < 2:
            carrying = (f" while {self.carrying} holds an object (it cannot walk, and no other "
                        "end effector can ground the robot in its place)") if self.carrying else ""
            return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                                   f"{self.robot.name} has fewer than two end effectors to walk "
                                   f"on{carrying}.")
        goal = _Target(target, target_rotation_index, target_end_effector, groundings)
        other = next(e for e in walkers if e != start.grounded_end_effector)
        root = _Node(start, other, other_support, other_rotation_index, 0.0)
        if graph is not None:
            root.index = graph.node(start.grounded_end_effector, start.base_support,
                                    start.base_rotation_index, 0.0, start=True)
        if goal.reached(root):
            return Outcome.success(LocomotionResult([], start, 0.0, 1))
        if groundings is not None and not groundings:
            return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE, f"No way to stand on {target}.")
        search = _Search(self, goal, (start.grounded_end_effector, other), seed, progress,
                         graph, start)
        if (start.grounded_end_effector, start.base_support) not in search.to_go:
            reach = ", ".join(f"{r:.2f} m standing on {ee}" for ee, r in search.reach.items())
            return Outcome.failure(
                ErrorCode.NO_CONTACT_SEQUENCE,
                f"No chain of free supports, each within a step's reach of the last ({reach}), "
                f"leads from {start.base_support} to {target}"
                + (f" with {target_end_effector}" if target_end_effector else "")
                + ": no walk exists, whatever the motions.")
        return search.run(root)

    def _request(self, parent: _Node, support_id: str, r: int, seed: int,
                 progress: Progress) -> PathRequest:
        """The motion of the step from ``parent`` onto ``support_id``, seeded by the step."""
        state = parent.state
        return PathRequest(
            state, goal_interface=support_id, goal_rotation_index=r,
            moving_end_effector=parent.other, cartesian_approach=True,
            max_planning_time=min(self.options.step_planning_time, progress.remaining()),
            seed=seed_for(seed, state.grounded_end_effector, state.base_support, support_id,
                          str(r)),
            hold_still=(self.carrying,) if self.carrying else (),
            held_posture=self.carry_posture)

    def _bound(self, parent: _Node, support_id: str, r: int, seed: int,
               progress: Progress) -> float | None:
        """A lower bound on the step's edge cost c_e (``PathPlanner.rest_bound``), or None
        if the step has no goal configuration."""
        outcome = self.paths.rest_bound(self._request(parent, support_id, r, seed, progress))
        return outcome.value if outcome.ok else None

    def _step(self, parent: _Node, support_id: str, c_v: float, r: int, seed: int,
              progress: Progress) -> _Node | None:
        state = parent.state
        moving = parent.other
        request = self._request(parent, support_id, r, seed, progress)
        key = (state.grounded_end_effector, state.base_support, state.base_rotation_index,
               state.q.tobytes(), state.grasps(), tuple(sorted(state.object_latches.items())),
               moving, support_id, r, request.seed)
        outcome = self.step_cache.get(key) if self.step_cache is not None else None
        if outcome is None:
            outcome = self.paths.plan(request, should_stop=progress.should_stop)
            full = (request.max_planning_time >= self.options.step_planning_time
                    and not progress.should_stop())
            if self.step_cache is not None and full:
                self.step_cache[key] = outcome
        if not outcome.ok:
            return None
        planned = outcome.value
        # The robot holds still before and after the motion (unlatching, latching): that is
        # part of the step's torque too, and what makes the IK bound a bound.
        edge = max(planned.max_torque_ratio, planned.start_rest.torque, planned.end_rest.torque)
        cost = parent.cost + self.options.w_vertex * c_v + self.options.w_edge * edge
        end = dataclasses.replace(state, grounded_end_effector=moving, base_support=support_id,
                                  base_rotation_index=planned.goal_rotation_index,
                                  q=planned.trajectory.q[-1].copy())
        step = WalkStep(state.grounded_end_effector, moving, parent.other_support,
                        parent.other_rotation_index, support_id, planned.goal_rotation_index,
                        planned, self.options.w_vertex * c_v + self.options.w_edge * edge)
        return _Node(end, state.grounded_end_effector, state.base_support,
                     state.base_rotation_index, cost, parent, step)


@dataclass(frozen=True)
class _Target:
    """Where a walk ends: ``end_effector`` ("" = any) latched on ``support`` with
    ``rotation_index`` (0 = any), or, when ``groundings`` is given, with one of those
    (end effector, rotation index) pairs."""
    support: str
    rotation_index: int
    end_effector: str
    groundings: set[tuple[str, int]] | None

    def acceptable(self, ee: str, r: int) -> bool:
        if self.groundings is not None:
            return (ee, r) in self.groundings
        return ((not self.end_effector or ee == self.end_effector)
                and (not self.rotation_index or r == self.rotation_index))

    def reached(self, node: _Node) -> bool:
        s = node.state
        return s.base_support == self.support and self.acceptable(s.grounded_end_effector,
                                                                   s.base_rotation_index)

    def final_indices(self, ee: str) -> list[int]:
        """The rotation indices worth trying on the target for ``ee`` (0 = any)."""
        if self.groundings is not None:
            return sorted(r for e, r in self.groundings if e == ee)
        if self.end_effector and ee != self.end_effector:
            return []
        return [self.rotation_index]


class _Search:
    """One best-first search of ``LocomotionPlanner.plan``: its queue, the states expanded
    (``closed``: (grounded end effector, support)) and the cheapest walk to the target found
    (``best``)."""

    def __init__(self, planner: LocomotionPlanner, target: _Target, pair: tuple[str, str],
                 seed: int, progress: Progress, graph: SearchGraph | None,
                 root_state: ContactState) -> None:
        self.planner, self.target, self.seed = planner, target, seed
        self.progress, self.graph = progress, graph
        self.scene, self.options = planner.scene, planner.options
        self.weight = planner.options.search_weight
        self.goal_position = self.scene.supports[target.support].pose.translation
        self.counter = itertools.count()
        self.queue: list[_Entry] = []
        self.closed: set[tuple[str, str]] = set()
        self.graph_nodes = 1
        robot = planner.robot
        self.reach = {ee: chain_reach(robot.rooted(ee), robot.end_effectors[o].interface_link)
                      for ee, o in (pair, pair[::-1])}
        occupied = {latch.support for latch in root_state.object_latches.values()}
        enders = [ee for ee in pair if target.final_indices(ee)]
        self.to_go = remaining_c_v(self.scene, target.support, enders, pair, self.reach,
                                   occupied)
        self.pruned = 0  # nodes not expanded because their cost passed max_branch_cost
        self.best: _Node | None = None  # the cheapest goal node reached so far

    def run(self, root: _Node) -> Outcome[LocomotionResult]:
        """The walk from ``root``: the best found once nothing left can beat it (by more
        than the optimality gap), or when time or ``max_nodes`` runs out; else why none."""
        progress, options = self.progress, self.options
        self.expand(root)
        while self.queue:
            if self.best is not None and progress.done_improving() \
                    and progress.stopped().code != ErrorCode.CANCELED:
                return self.done(Outcome.success(_walk_of(self.best, self.graph_nodes)))
            if progress.should_stop():
                return self.done(progress.stopped())
            entry = heapq.heappop(self.queue)
            if self.best is not None and entry.key * (1.0 + options.optimality_gap) \
                    >= self.best.cost * self.weight:
                return self.done(Outcome.success(_walk_of(self.best, self.graph_nodes)))
            if entry.edge is None:
                self.expand_known(entry.node)
            elif (entry.node.other, entry.edge.support) in self.closed:
                continue
            elif not entry.edge.bounded:
                self.bound(entry)
            elif self.plan_step(entry) and options.max_nodes \
                    and self.graph_nodes >= options.max_nodes and self.queue:
                return self.done(self.out_of_nodes())
        return self.done(self.no_walk())

    def done(self, outcome: Outcome) -> Outcome:
        """``outcome``, once the steps left in the queue are recorded as not tried."""
        if self.graph is not None:
            for entry in self.queue:
                if entry.edge is not None:
                    node, edge = entry.node, entry.edge
                    self.graph.edge(node.index, node.other, edge.support, edge.rotation_index,
                                    NOT_TRIED, entry.bound - node.cost - edge.h)
        return outcome

    def expand_known(self, node: _Node) -> None:
        """Expand a node whose cost is known, unless it is the target (kept in ``best``
        when it was reached), expanded already, or beyond ``max_branch_cost``."""
        if self.target.reached(node):
            return
        if (node.state.grounded_end_effector, node.state.base_support) in self.closed:
            return
        if self.options.max_branch_cost and node.cost > self.options.max_branch_cost:
            self.pruned += 1
            return
        self.expand(node)

    def expand(self, node: _Node) -> None:
        """Queue every step from ``node`` that passes the reach test, keyed by its lower
        bound: c_e bounded by holding still before it."""
        self.closed.add((node.state.grounded_end_effector, node.state.base_support))
        if self.graph is not None:
            self.graph.expanded(node.index)
        self.progress.nodes_expanded += 1
        scene, options = self.scene, self.options
        base = scene.supports[node.state.base_support].pose.translation
        base_distance = float(np.linalg.norm(base - self.goal_position))
        grounded = node.state.grounded_end_effector
        context = self.planner.paths.context(node.state)
        at_rest = context.static_loads(context.rooted.to_model(node.state.q)).torque
        for support in scene.supports.values():
            if support.id in (node.state.base_support, node.other_support):
                continue
            if node.state.occupant(support.id):
                continue
            if (node.other, support.id) in self.closed:
                continue
            distance = float(np.linalg.norm(support.pose.translation - base))
            if distance > self.reach[grounded] + 1e-9:
                continue
            to_go = self.to_go.get((node.other, support.id))
            if to_go is None:
                continue  # no walk to the target from there
            left = float(np.linalg.norm(support.pose.translation - self.goal_position))
            c_v = left / max(base_distance, 1e-9)
            h = options.w_vertex * to_go
            # The edge cost is not known yet; holding still before the step is a part of
            # it, the same for every step from this node.
            rest = options.w_vertex * c_v + options.w_edge * at_rest + h
            # Onto the target, only the groundings that end the walk; elsewhere, the
            # rotation index that needs the least torque (0).
            indices = self.target.final_indices(node.other) \
                if support.id == self.target.support else [0]
            for r in indices:
                heapq.heappush(self.queue, _Entry(node.cost + self.weight * rest,
                                                  next(self.counter), node,
                                                  _Edge(support.id, c_v, r, False, h),
                                                  node.cost + rest))

    def bound(self, entry: _Entry) -> None:
        """First a lower bound from IK alone: a step with no goal configuration is dropped,
        and one whose bound is worse waits for the better ones."""
        parent, edge = entry.node, entry.edge
        bound = self.planner._bound(parent, edge.support, edge.rotation_index, self.seed,
                                    self.progress)
        if bound is None:
            if self.graph is not None:
                self.graph.edge(parent.index, parent.other, edge.support, edge.rotation_index,
                                NO_IK, 0.0)
            return
        options = self.options
        rest = options.w_vertex * edge.c_v + options.w_edge * bound + edge.h
        heapq.heappush(self.queue, _Entry(parent.cost + self.weight * rest, next(self.counter),
                                          parent, dataclasses.replace(edge, bounded=True),
                                          parent.cost + rest))

    def plan_step(self, entry: _Entry) -> bool:
        """Plan the step's motion; its node, if it has one, goes into the queue with its
        true cost (True)."""
        parent, edge, graph, progress = entry.node, entry.edge, self.graph, self.progress
        child = self.planner._step(parent, edge.support, edge.c_v, edge.rotation_index,
                                   self.seed, progress)
        progress.candidates_evaluated += 1
        if child is None:
            if graph is not None:
                graph.edge(parent.index, parent.other, edge.support, edge.rotation_index, FAILED,
                           entry.bound - parent.cost - edge.h)
            return False
        self.graph_nodes += 1
        if graph is not None:
            s = child.state
            child.index = graph.node(s.grounded_end_effector, s.base_support,
                                     s.base_rotation_index, child.cost)
            graph.edge(parent.index, parent.other, edge.support, s.base_rotation_index,
                       PLANNED, child.cost - parent.cost, child.index)
        progress.best_cost = child.cost if not progress.best_cost \
            else min(progress.best_cost, child.cost)
        if self.target.reached(child) and (self.best is None or child.cost < self.best.cost):
            self.best = child
        heapq.heappush(self.queue, _Entry(child.cost + self.weight * edge.h, next(self.counter),
                                          child, bound=child.cost + edge.h))
        return True

    def out_of_nodes(self) -> Outcome[LocomotionResult]:
        """The best walk found once ``max_nodes`` states are reached, or TIMED_OUT."""
        if self.best is not None:
            return Outcome.success(_walk_of(self.best, self.graph_nodes))
        return Outcome.failure(
            ErrorCode.TIMED_OUT,
            f"The locomotion search stopped on its limit max_nodes ({self.options.max_nodes} "
            f"states reached) before reaching {self.target.support}: no plan was found within "
            "that budget. Raise max_nodes (0 = no limit).")

    def no_walk(self) -> Outcome[LocomotionResult]:
        """The answer once the queue is empty: the best walk found, or why there is none."""
        target = self.target
        if self.best is not None:
            return Outcome.success(_walk_of(self.best, self.graph_nodes))
        if self.pruned:
            return Outcome.failure(
                ErrorCode.TIMED_OUT,
                f"The locomotion search stopped on its limit max_branch_cost "
                f"({self.options.max_branch_cost:g}) before reaching {target.support}: "
                f"{self.pruned} states cost more and were not explored, so no plan was found "
                "within that budget. Raise max_branch_cost (0 = no limit).")
        return Outcome.failure(
            ErrorCode.NO_CONTACT_SEQUENCE,
            f"No sequence of steps reaches {target.support}"
            + (f" with {target.end_effector}" if target.end_effector else "")
            + (f" at rotation index {target.rotation_index}" if target.rotation_index else "")
            + f" within the torque, SI-load and collision constraints ({self.graph_nodes} "
            "states explored, every one reachable).")


def _walk_of(node: _Node, graph_nodes: int) -> LocomotionResult:
    """The walk that ends at ``node``, from the search's root."""
    steps, cursor = [], node
    while cursor.step is not None:
        steps.append(cursor.step)
        cursor = cursor.parent
    return LocomotionResult(list(reversed(steps)), node.state, node.cost, graph_nodes)
