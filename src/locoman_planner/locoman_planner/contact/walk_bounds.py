"""Lower bounds of what a walk still has to pay, from the supports alone (no IK, no
motion): the locomotion search's A* heuristic (contact/locomotion.py)."""

from __future__ import annotations

import heapq

import numpy as np

from locoman_common.scene import Scene


def remaining_c_v(scene: Scene, target: str, enders: list[str], pair: tuple[str, str],
                  reach: dict[str, float], occupied: set[str]) -> dict[tuple[str, str], float]:
    """The least c_v still to pay from each (grounded end effector, support) of a walk that
    ends with one of ``enders`` latched on the support ``target``: Dijkstra, back from it,
    over the graph of the supports (not ``occupied``) in which a step goes from a support to
    any other within the grounded end effector's ``reach`` (m), the two end effectors of
    ``pair`` taking turns, each step costing its c_v. Every walk's steps are steps of that
    graph, at those costs, and c_e >= 0, so this is a lower bound of the c_v left, and
    consistent (A*'s heuristic: no node is expanded before its cheapest known cost). A
    state missing from the result has no walk to the target at all."""
    ids = [sid for sid in scene.supports if sid not in occupied or sid == target]
    points = np.array([scene.supports[sid].pose.translation for sid in ids])
    goal = ids.index(target)
    left = np.linalg.norm(points - points[goal], axis=1)
    apart = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    other = {pair[0]: pair[1], pair[1]: pair[0]}
    best: dict[tuple[str, int], float] = {}
    queue = [(0.0, ee, goal) for ee in pair if ee in enders]
    heapq.heapify(queue)
    while queue:
        cost, ee, j = heapq.heappop(queue)
        if (ee, j) in best:
            continue
        best[ee, j] = cost
        # The step onto j moved ``ee``: it came from a support within reach of the other.
        before = other[ee]
        steps = np.flatnonzero(apart[:, j] <= reach[before] + 1e-9)
        for i in steps[steps != j]:
            if (before, i) not in best:
                heapq.heappush(queue, (cost + left[j] / max(left[i], 1e-9), before, int(i)))
    return {(ee, ids[j]): cost for (ee, j), cost in best.items()}
