"""LOCOMOTION (the paper's first task): walk until an end effector stands on the target
support, by the locomotion search (contact/locomotion.py) from the start, once what the
first step would drag is released.

The plan's cost is the walk's: the sum over its steps of w_v c_v + w_e c_e.
"""

from __future__ import annotations

from locoman_common.errors import Outcome
from locoman_planner.contact.goal import LOCOMOTION_TASK, TaskGoal, TaskResult
from locoman_planner.contact.graph import SearchGraph
from locoman_planner.contact.plan import LOCOMOTION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import (
    Services,
    TaskKind,
    add_releases,
    add_walk,
    grounding_of,
)


def plan_locomotion(services: Services, goal: TaskGoal, progress: Progress
                    ) -> Outcome[TaskResult]:
    """The LOCOMOTION plan of a checked goal, or why there is none."""
    progress.stage = "locomotion search"
    freed = services.freed_for_walking(goal.start)
    if not freed.ok:
        return freed
    start, releases = freed.value
    graph = SearchGraph() if goal.include_graph else None
    walked = services.walk_from(goal, start, goal.target_support, goal.seed, progress,
                                goal.target_rotation_index, goal.target_end_effector,
                                graph=graph)
    if not walked.ok:
        return walked
    if graph is not None:
        graph.mark_walk(grounding_of(start), walked.value.steps)
    builder = services.builder(goal.start)
    add_releases(builder, releases, LOCOMOTION, 0, goal.start.grounded_end_effector)
    add_walk(builder, walked.value, 0)
    plan = builder.build(walked.value.end, walked.value.cost,
                         {"steps": len(walked.value.steps)})
    return Outcome.success(TaskResult(plan, [], walked.value.graph_nodes,
                                      progress.candidates_evaluated, graph=graph))


KIND = TaskKind(LOCOMOTION_TASK, "LOCOMOTION", plan_locomotion, steps_off_carrying_base=True)
