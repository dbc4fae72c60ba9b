"""Pick-relocate-place (issue 14): grasp the object, walk while holding it, place it where
no single base reaches both its pick and its place.

The plan has five parts. Each part is planned by the layers the paper's modes use.
1. Walk (as LOCOMOTION, without the object) to a base from which a free end effector, the
   holder, reaches the object, leaving the least way to carry it: the robot walks faster
   and farther per step empty-handed (the MAR on its two arms) than carrying (on an arm
   and its torso). Stay on the start base when no other leaves less.
2. Pick: the holder approaches and latches on a grasp SI; the object unlatches from its
   support; the holder lifts it along the support's axis.
3. Carry walk: a locomotion search over grounding states with the object held. The holder
   does not walk. The other walkers do: for the MAR, an arm and the torso, a carrying base.
   The payload is in every step's collision, torque and SI-load checks. Its first step also
   brings the holder's arm into the carry posture, with the object above the carrying base
   and clear of the robot. After that step the arm holds still.
4. Place: the holder carries the object onto the place support (a joint path, then the
   approach along the support's axis), latches it, unlatches and retreats.
The search is best first at two levels. Pick bases come in order of the way left to
carry (ties: the distance from the start base). For each one, place bases come in order of
their distance from the pick base, and the carry walk to each is the locomotion planner's
best-first search (its step cache is shared). The first complete plan is returned.

Cost, in the paper's terms with the payload included: the search cost of every walking
step, w_v c_v + w_e c_e (c_e with the object held on the carry walk), plus w_m c_m, where
c_m is the largest torque ratio of the pick, lift and place motions.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch
from locoman_common.spatial import ROTATION_INDICES, mating_frame
from locoman_common.state import ContactState, Grasp
from locoman_planner.contact.goal import PICK_RELOCATE_PLACE_TASK, TaskGoal, TaskResult
from locoman_planner.contact.locomotion import LocomotionPlanner, LocomotionResult
from locoman_planner.contact.manipulation import Task
from locoman_planner.contact.plan import LOCOMOTION, MANIPULATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.contact.services import Services, TaskKind, add_releases, add_walk, cost_shares
from locoman_planner.model.collision import CollisionModel
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.motion.ik import chain_reach, latched_ready_target, least_loaded, solve_ik
from locoman_planner.motion.path_planner import PathRequest, PlannedPath

# Carry postures tried, in the carrying base's SI frame (its universe when it is grounded;
# up = -z there): the grasp SI at these heights (m) above the base SI, straight above it or
# offset by these radii (m) at six bearings, its axis up or down.
CARRY_HEIGHTS = (1.5, 1.3, 1.7)
CARRY_OFFSETS = (0.0, 0.3)
FAR = 1.0e4  # m: the robot placed this far from the scene to check it against itself only


@dataclass
class _Picked:
    """The robot at its pick base, the object lifted off its support."""
    start: ContactState  # at the pick base, before the pick (after any releases)
    walk: LocomotionResult | None
    pre_releases: list
    releases: list
    pick: PlannedPath
    lift: PlannedPath
    grasp: Grasp
    held: ContactState  # after the lift
    object_start: Latch


def plan_pick_relocate_place(services: Services, goal: TaskGoal, progress: Progress
                             ) -> Outcome[TaskResult]:
    """The PICK_RELOCATE_PLACE plan of a checked goal, or why there is none."""
    robot, scene = services.robot, services.scene
    task = Task(goal.object_id, goal.place_support, goal.grasp_interface,
                goal.place_rotation_index, goal.end_effector)
    checked = services.manipulation.check(goal.start, task)
    if not checked.ok:
        return checked
    holders = _holders(robot, goal)
    if not holders.ok:
        return holders
    obj = scene.objects[goal.object_id]
    latch = goal.start.object_latches[goal.object_id]
    grasps = [goal.grasp_interface] if goal.grasp_interface else \
        [i for i in obj.interfaces if i != latch.interface]
    step_cache: dict = {}
    failures: list[Outcome] = []
    for support, ground, holder in _pick_groundings(services, goal, holders.value):
        if progress.should_stop():
            return progress.stopped()
        progress.stage = "pick"
        picked = _pick(services, goal, support, ground, holder, grasps, step_cache, progress)
        if not picked.ok:
            if picked.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                return picked
            failures.append(picked)
            continue
        placed = _relocate_and_place(services, goal, picked.value, holder, step_cache, progress)
        if placed.ok:
            plan = _assemble(services, goal, picked.value, holder, *placed.value)
            nodes = (picked.value.walk.graph_nodes if picked.value.walk else 0) \
                + placed.value[0].graph_nodes
            return Outcome.success(TaskResult(plan, [], nodes, progress.candidates_evaluated))
        if placed.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
            return placed
        failures.append(placed)
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No support lets {robot.name} reach {goal.object_id} with a free "
                               "end effector.")
    return _most_telling(failures)


def _holders(robot, goal: TaskGoal) -> Outcome[list[str]]:
    """The end effectors that may hold the object, each with at least two others to walk
    on while it does; NO_CONTACT_SEQUENCE, naming the reason, when none has."""
    ees = robot.end_effectors
    named = [goal.end_effector] if goal.end_effector else \
        [e.id for e in ees.values() if not e.carrying_base] + \
        [e.id for e in ees.values() if e.carrying_base]
    holders = [h for h in named
               if sum(1 for e in ees.values() if e.can_ground and e.id != h) >= 2]
    if holders:
        return Outcome.success(holders)
    who = goal.end_effector or "an end effector"
    return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                           f"{robot.name} cannot relocate while {who} holds an object: it walks "
                           "by alternating two end effectors, and the holding one cannot walk, "
                           "so no other pair is left to walk on. Use LOCO_MANIPULATION (a base "
                           "that reaches both the object and the place) or a chain of "
                           "MANIPULATION tasks through intermediate supports.")


def _pick_groundings(services: Services, goal: TaskGoal, holders: list[str]):
    """(support, grounded end effector, holder) from which the holder can reach the object,
    in order of the way left to carry it (m): from the base to the place, less the farthest
    the holder reaches from any end effector that can ground the robot while it holds;
    ties by the distance from the start base (the start's own grounding, at 0, first).
    Reach is the chain's length bound (no IK)."""
    robot, scene, start = services.robot, services.scene, goal.start
    latch = start.object_latches[goal.object_id]
    pick = scene.object_pose(goal.object_id, latch).translation
    place = scene.supports[goal.place_support].pose.translation
    here = scene.supports[start.base_support].pose.translation
    walkers = [e.id for e in robot.end_effectors.values() if e.groundable]
    if start.grounded_end_effector not in walkers:
        # Standing on a carrying base (after a dual-arm task): the robot does not walk
        # empty-handed from there, so it picks from where it stands, or not at all.
        walkers = [start.grounded_end_effector]
    place_reach = {h: max(chain_reach(robot.rooted(e.id), robot.end_effectors[h].interface_link)
                          for e in robot.end_effectors.values() if e.can_ground and e.id != h)
                   for h in holders}
    candidates = []
    for support in scene.supports.values():
        if support.id in (goal.place_support, latch.support):
            continue
        if start.occupant(support.id) and support.id != start.base_support:
            continue
        if walkers == [start.grounded_end_effector] and support.id != start.base_support:
            continue
        position = support.pose.translation
        for ground in walkers:
            if support.id == start.base_support and ground != start.grounded_end_effector:
                continue
            for holder in holders:
                if holder == ground:
                    continue
                reach = chain_reach(robot.rooted(ground), robot.end_effectors[holder].interface_link)
                if np.linalg.norm(pick - position) > reach:
                    continue
                carry = max(0.0, float(np.linalg.norm(position - place)) - place_reach[holder])
                candidates.append((carry, float(np.linalg.norm(position - here)), support.id,
                                   ground, holder))
    candidates.sort()
    return [(c[2], c[3], c[4]) for c in candidates]


def _pick(services: Services, goal: TaskGoal, support: str, ground: str, holder: str,
          grasps: list[str], step_cache: dict, progress: Progress) -> Outcome[_Picked]:
    """Walk to ``support`` standing on ``ground`` (if the robot is not there), then pick the
    object with ``holder`` and lift it off its support."""
    paths, start = services.paths, goal.start
    walk, pre_releases = None, []
    if support != start.base_support:
        walked = services.walk(goal, start, support, ground, progress, step_cache)
        if not walked.ok:
            return walked
        walk, pre_releases = walked.value
        start = walk.end
    freed = services.freed(start, holder)  # a trailing foot the pick would drag
    if not freed.ok:
        return freed
    start, releases = freed.value
    latch = start.object_latches[goal.object_id]
    failures = []
    for grasp_interface in grasps:
        progress.stage = "pick"
        progress.candidates_evaluated += 1
        pick = paths.plan(PathRequest(
            start, goal_interface=grasp_interface, moving_end_effector=holder,
            cartesian_approach=True, max_planning_time=progress.remaining(),
            seed=seed_for(goal.seed, "pick", support, ground, holder, grasp_interface)),
            should_stop=progress.should_stop)
        if not pick.ok:
            failures.append(pick)
            continue
        grasp = Grasp(goal.object_id, holder, grasp_interface, pick.value.goal_rotation_index)
        held = copy.copy(start)
        held.q = pick.value.trajectory.q[-1].copy()
        held.grasp = grasp
        held.object_latches = {k: v for k, v in start.object_latches.items()
                               if k != goal.object_id}
        lift = paths.retreat(held, holder)
        if not lift.ok:
            failures.append(lift)
            continue
        lifted = copy.copy(held)
        lifted.q = lift.value.trajectory.q[-1].copy()
        return Outcome.success(_Picked(start, walk, pre_releases, releases, pick.value,
                                       lift.value, grasp, lifted, latch))
    return _most_telling(failures) if failures else Outcome.failure(
        ErrorCode.NO_IK_SOLUTION, f"{goal.object_id} has no SI for {holder} to grasp.")


def _relocate_and_place(services: Services, goal: TaskGoal, picked: _Picked, holder: str,
                        step_cache: dict, progress: Progress):
    """(carry walk, releases before the place, place motion, placed state, release retreat)
    from the lifted object, over the place bases in order."""
    paths, robot, scene = services.paths, services.robot, services.scene
    held = picked.held
    walkers = [e.id for e in robot.end_effectors.values() if e.can_ground and e.id != holder]
    posture = carry_posture(services, held, holder, walkers)
    if not posture.ok:
        return posture
    other = next(w for w in walkers if w != held.grounded_end_effector)
    interface, _, r = paths.leaving(held, other, held.q)
    other_support, other_r = (interface, r) if interface in scene.supports else ("", 0)
    # Weighted A* (LocomotionOptions.search_weight) at half the gap: the carry walk's steps
    # on the torso cover half an arm's span, so its walks are twice as deep as a plain
    # walk's, and the lower bounds of c_e (holding still) lie far below the planned c_e of
    # a step that swings the held object: best first by those bounds plans most steps of
    # every shallower walk before the first deep one. The walk returned keeps the gap's
    # guarantee (at most 1 + optimality_gap times the cheapest). Measured (PRP1 and a gallery
    # with a crate, an 18 kg tile, another start): the full gap (2) was faster still but
    # returned an 11 % dearer walk in the second; at 1.5 its walk was within 2 %.
    options = services.locomotion_options(goal)
    carry_options = dataclasses.replace(options,
                                        search_weight=1.0 + 0.5 * options.optimality_gap)
    walker_planner = LocomotionPlanner(paths, carry_options, step_cache, carrying=holder,
                                       carry_posture=posture.value)
    failures = []
    for base, groundings in _place_groundings(services, goal, held, holder, walkers):
        if progress.should_stop():
            return progress.stopped()
        progress.stage = "place candidates"
        groundings = {g for g in groundings
                      if _reaches_place(services, goal, held, holder, base, *g)}
        if not groundings:
            continue
        progress.stage = "carry walk"
        walked = walker_planner.plan(held, base, 0, "", seed_for(goal.seed, "carry"), progress,
                                     other_support, other_r, groundings=groundings)
        if not walked.ok:
            if walked.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                return walked
            failures.append(walked)
            continue
        progress.stage = "place"
        placed = _place(services, goal, walked.value.end, holder, progress)
        if placed.ok:
            return Outcome.success((walked.value, *placed.value))
        if placed.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
            return placed
        failures.append(placed)
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No support lets {robot.name} reach {goal.place_support} with "
                               f"{holder} while it holds {goal.object_id}.")
    return _most_telling(failures)


def _place_groundings(services: Services, goal: TaskGoal, held: ContactState, holder: str,
                      walkers: list[str]):
    """(support, {(walker, rotation index)}) from which ``holder`` can reach the place
    support, nearest the pick base first (the robot's own base, if it reaches, first)."""
    robot, scene = services.robot, services.scene
    place = scene.supports[goal.place_support].pose.translation
    here = scene.supports[held.base_support].pose.translation
    bases = []
    for support in scene.supports.values():
        if support.id == goal.place_support:
            continue
        if held.occupant(support.id) and support.id != held.base_support:
            continue
        position = support.pose.translation
        reachers = {w for w in walkers if np.linalg.norm(place - position) <= chain_reach(
            robot.rooted(w), robot.end_effectors[holder].interface_link)}
        if support.id == held.base_support:
            reachers &= {held.grounded_end_effector}
        if reachers:
            groundings = {(w, r) for w in reachers for r in ROTATION_INDICES}
            bases.append((float(np.linalg.norm(position - here)), support.id, groundings))
    bases.sort(key=lambda b: (b[0], b[1]))
    return [(support, groundings) for _, support, groundings in bases]


def _reaches_place(services: Services, goal: TaskGoal, held: ContactState, holder: str,
                   base: str, ground: str, rotation_index: int) -> bool:
    """Whether IK (no collision check: a bound) puts the held object latched-ready on the
    place support, by any of its free SIs and place rotation indices, standing on ``base``
    with ``ground`` at ``rotation_index``."""
    robot, scene, paths = services.robot, services.scene, services.paths
    rooted = robot.rooted(ground)
    link = robot.end_effectors[holder].interface_link
    grasp = held.grasp
    obj = scene.objects[grasp.object_id]
    base_pose = mating_frame(scene.supports[base].pose, rotation_index)
    place = scene.supports[goal.place_support].pose
    indices = [goal.place_rotation_index] if goal.place_rotation_index else ROTATION_INDICES
    rng = np.random.default_rng(seed_for(goal.seed, "place bound", base, ground))
    q0 = rooted.to_model(robot.home)
    for interface in obj.interfaces:
        if interface == grasp.interface:
            continue
        carried = obj.interfaces[interface].pose.inverse() * grasp.object_in_ee_si(scene).inverse()
        for r_p in indices:
            target = latched_ready_target(base_pose, place, r_p) * carried
            if solve_ik(rooted, link, target, q0, paths.options.ik, rng).ok:
                return True
    return False


def _place(services: Services, goal: TaskGoal, state: ContactState, holder: str,
           progress: Progress):
    """(releases, carry, placed state, retreat) from ``state`` (holding the object)."""
    paths, scene = services.paths, services.scene
    freed = services.freed(state, holder)  # the trailing foot the carry would drag
    if not freed.ok:
        return freed
    start, releases = freed.value
    grasp = start.grasp
    obj = scene.objects[grasp.object_id]
    placed_interfaces = [i for i in obj.interfaces if i != grasp.interface]
    failures = []
    for placed_interface in placed_interfaces:
        carry = paths.plan(PathRequest(
            start, goal_interface=goal.place_support,
            goal_rotation_index=goal.place_rotation_index, placed_interface=placed_interface,
            moving_end_effector=holder, cartesian_approach=True,
            max_planning_time=progress.remaining(),
            seed=seed_for(goal.seed, "place", start.base_support, placed_interface)),
            should_stop=progress.should_stop)
        if not carry.ok:
            failures.append(carry if carry.code not in (ErrorCode.TORQUE_LIMIT,
                                                         ErrorCode.WRENCH_LIMIT)
                            else Outcome.failure(ErrorCode.PAYLOAD_TOO_HEAVY, carry.message))
            continue
        placed = copy.copy(start)
        placed.q = carry.value.trajectory.q[-1].copy()
        placed.grasp = None
        placed.object_latches = dict(start.object_latches)
        placed.object_latches[grasp.object_id] = Latch(placed_interface, goal.place_support,
                                                       carry.value.goal_rotation_index)
        release = paths.retreat(placed, holder)
        if not release.ok:
            failures.append(release)
            continue
        end = copy.copy(placed)
        end.q = release.value.trajectory.q[-1].copy()
        return Outcome.success((releases, carry.value, placed, release.value, end))
    return _most_telling(failures)


def carry_posture(services: Services, held: ContactState, holder: str, walkers: list[str]
                  ) -> Outcome[np.ndarray]:
    """Joint positions (physical order; only the holder's own arm joints are meant) that
    hold the object above the carrying base, clear of the robot itself: the posture of the
    carry walk. Found by IK in the model rooted at the carrying base (or, without one, at
    the grounded end effector), the robot far from the scene, over CARRY_HEIGHTS,
    CARRY_OFFSETS, six bearings and both ways up of the grasp SI, in that order; the first
    found then moves its arm within the pose's null space to the least static load
    (``least_loaded``) of holding the object with the carrying base's SI face down (up =
    its -z, as the heights are measured), gravity as the scene's."""
    robot, scene, paths = services.robot, services.scene, services.paths
    base = next((w for w in walkers if robot.end_effectors[w].carrying_base),
                held.grounded_end_effector)
    rooted = robot.rooted(base)
    link = robot.end_effectors[holder].interface_link
    others = [rooted.chain_q_indices(robot.end_effectors[w].interface_link)
              for w in walkers if w != base]
    arm = np.setdiff1d(rooted.chain_q_indices(link),
                       np.concatenate(others) if others else np.zeros(0, dtype=int))
    far = pin.SE3(np.eye(3), np.array([0.0, 0.0, FAR]))
    collision = CollisionModel(rooted, scene).context(far, {}, held.grasp)
    upright = pin.SE3(pin.utils.rpyToMatrix(math.pi, 0.0, 0.0), far.translation)
    dynamics = GroundedDynamics(rooted, scene, upright, held.grasp)
    grasp_pose = scene.objects[held.grasp.object_id].interfaces[held.grasp.interface].pose
    in_si = held.grasp.object_in_ee_si(scene)
    q0 = rooted.to_model(held.q)
    rng = np.random.default_rng(seed_for(0, "carry posture", holder, held.grasp.interface))
    for height in CARRY_HEIGHTS:
        for offset in CARRY_OFFSETS:
            for bearing in range(6 if offset else 1):
                angle = bearing * math.pi / 3
                centre = np.array([offset * math.cos(angle), offset * math.sin(angle), -height])
                for up in (True, False):
                    # The grasp SI's axis along -z (up) or +z; its x along the bearing.
                    rotation = pin.utils.rpyToMatrix(math.pi if up else 0.0, 0.0, angle)
                    si = pin.SE3(rotation, centre)
                    obj = si * grasp_pose.inverse()
                    target = obj * in_si.inverse()
                    found = solve_ik(rooted, link, target, q0, paths.options.ik, rng,
                                     accept=lambda q: not collision.in_collision(q), movable=arm)
                    if found.ok:
                        settled = least_loaded(rooted, link, target, found.value, dynamics,
                                               paths.options.ik,
                                               lambda q: not collision.in_collision(q),
                                               movable=arm)
                        return Outcome.success(rooted.to_physical(settled))
    return Outcome.failure(ErrorCode.NO_IK_SOLUTION,
                           f"{holder} finds no posture that holds "
                           f"{held.grasp.object_id} above {base} clear of the robot, so the "
                           "robot cannot walk with it.")


def _most_telling(failures: list[Outcome]) -> Outcome:
    for code in (ErrorCode.PAYLOAD_TOO_HEAVY, ErrorCode.TARGET_IN_COLLISION, ErrorCode.NO_PATH,
                 ErrorCode.NO_CONTACT_SEQUENCE, ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT,
                 ErrorCode.NO_IK_SOLUTION):
        for failure in failures:
            if failure.code == code:
                return Outcome.failure(code, failure.message)
    return Outcome.failure(failures[0].code, failures[0].message)


def _assemble(services: Services, goal: TaskGoal, picked: _Picked, holder: str,
              carried: LocomotionResult, place_releases, place: PlannedPath,
              placed: ContactState, retreat: PlannedPath, end: ContactState):
    """The TaskPlan: walk, pick, lift, carry walk, place, on one timeline."""
    builder = services.builder(goal.start)
    index = 0
    walk_cost = 0.0
    if picked.walk is not None:
        add_releases(builder, picked.pre_releases, LOCOMOTION, 0,
                     goal.start.grounded_end_effector)
        index = add_walk(builder, picked.walk, 0)
        walk_cost += picked.walk.cost
    ground = picked.start.grounded_end_effector
    c_m = max(picked.pick.max_torque_ratio, picked.lift.max_torque_ratio, place.max_torque_ratio)
    manipulation_cost = goal.w_manipulation * c_m
    shares = cost_shares([picked.pick, picked.lift, place], c_m, manipulation_cost)

    add_releases(builder, picked.releases, MANIPULATION, index, ground)
    interface, _, r = services.paths.leaving(picked.start, holder, picked.start.q)
    if interface:
        builder.latch(holder, interface, r, False, MANIPULATION, index, ground, holder)
    grasp = picked.grasp
    builder.motion(picked.pick, MANIPULATION, index, ground, **shares[0])
    builder.latch(holder, grasp.interface, grasp.rotation_index, True, MANIPULATION, index,
                  ground, holder)
    latch = picked.object_start
    builder.latch(latch.interface, latch.support, latch.rotation_index, False, MANIPULATION,
                  index + 1, ground, holder)
    builder.motion(picked.lift, MANIPULATION, index + 1, ground, **shares[1])
    index = add_walk(builder, carried, index + 1)
    walk_cost += carried.cost
    ground = placed.grounded_end_effector
    add_releases(builder, place_releases, MANIPULATION, index, ground)
    builder.motion(place, MANIPULATION, index, ground, **shares[2])
    object_latch = placed.object_latches[grasp.object_id]
    builder.latch(object_latch.interface, object_latch.support, object_latch.rotation_index,
                  True, MANIPULATION, index, ground, holder)
    builder.latch(holder, grasp.interface, grasp.rotation_index, False, MANIPULATION, index,
                  ground, holder)
    builder.motion(retreat, MANIPULATION, index, ground)
    notes = {"grasp_interface": grasp.interface, "tip_rotation_index": grasp.rotation_index,
             "place_interface": object_latch.interface,
             "place_rotation_index": object_latch.rotation_index, "manipulation_cost": c_m,
             "holder": holder, "pick_base": picked.start.base_support,
             "steps": (len(picked.walk.steps) if picked.walk else 0) + len(carried.steps),
             "carry_steps": len(carried.steps)}
    return builder.build(end, walk_cost + manipulation_cost, notes)


KIND = TaskKind(PICK_RELOCATE_PLACE_TASK, "PICK_RELOCATE_PLACE", plan_pick_relocate_place)
