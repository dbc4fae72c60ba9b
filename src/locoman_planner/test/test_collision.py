"""Known colliding and known free configurations are told apart."""


import numpy as np
import pytest

from locoman_planner.model.collision import CollisionModel
from locoman_planner.model.state import Grasp
from locoman_planner.model.spatial import mating_frame, pose
from locoman_planner.motion.ik import IkOptions, latched_ready_target, solve_ik


@pytest.fixture(scope="module")
def wm_start(wm_scene):
    rooted = wm_scene.robot.rooted("ee_a")
    base = mating_frame(wm_scene.supports["servicer/s1"].pose, 1)
    objects = {o: wm_scene.object_pose(o) for o in wm_scene.objects}
    return rooted, base, objects, CollisionModel(rooted, wm_scene)


def test_the_scenes_start_states_are_collision_free(any_scene):
    start = any_scene.initial
    rooted = any_scene.robot.rooted(start.grounded_end_effector)
    base = mating_frame(any_scene.supports[start.base_support].pose, start.base_rotation_index)
    context = CollisionModel(rooted, any_scene).context(
        base, {o: any_scene.object_pose(o) for o in any_scene.objects})
    # The grounded end effector touches its support: allowed contact, not a collision.
    assert context.colliding_pairs(rooted.to_model(start.q)) == []


def test_arm_swung_flat_hits_the_modules_in_its_way(wm_scene, wm_start):
    rooted, base, objects, model = wm_start
    q = np.zeros(7)
    q[2] = 1.5  # wm_j3: the arm swings down towards +x, 0.45 m above the servicer's top
    q[0] = 0.3  # ... turned a little towards +y, over both rows of modules
    found = model.context(base, objects).colliding_pairs(rooted.to_model(q))
    hit = {b for _, a, b in found}
    # module_4 (on s5, 0.8 m ahead) and module_3 (on s6, beside it) stand 0.55 m high.
    assert {"object:module_3", "object:module_4"} <= hit
    assert all(kind == "collision" for kind, _, _ in found)
    q[0], q[2] = 0.0, 0.6  # the arm raised: free
    assert not model.context(base, objects).in_collision(rooted.to_model(q))


def test_arm_folded_on_itself_is_a_self_collision(wm_scene, wm_start):
    rooted, _, _, model = wm_start
    q = np.array([0.0, 0.0, 0.0, 2.88, 1.5, 0.0, 0.0])  # elbow at 165 deg, wm_j5 folds back
    context = model.context(pose((0, 0, 3.0)), {})  # in free space, far from everything
    found = context.colliding_pairs(rooted.to_model(q))
    assert ("self", "ee_a#1", "ee_b#10") in found  # the two HOTDOCKs meet
    assert context.in_collision(rooted.to_model(q))
    assert not context.in_collision(rooted.to_model(np.zeros(7)))


def test_adjacent_links_are_never_checked(wm_start):
    rooted, _, _, model = wm_start
    names = [name for name, _ in model.robot_geometry]
    checked = {(names[i].split("#")[0], names[j].split("#")[0]) for i, j in model.self_pairs}
    assert ("wm_l3", "wm_l4") not in checked and ("ee_a", "wm_l1") not in checked
    assert ("ee_a", "ee_b") in checked


def test_end_effector_latched_ready_on_a_free_support_is_allowed_contact(wm_scene, wm_start):
    rooted, base, objects, model = wm_start
    context = model.context(base, objects)
    target = latched_ready_target(base, wm_scene.supports["servicer/s3"].pose, 1)
    outcome = solve_ik(rooted, "ee_b_si", target, rooted.to_model(wm_scene.initial.q),
                       IkOptions(), np.random.default_rng(0),
                       accept=lambda q: not context.in_collision(q))
    assert outcome.ok
    assert not context.in_collision(outcome.value)
    # 5 cm lower, the HOTDOCK would be inside the bench.
    sunk = latched_ready_target(base, wm_scene.supports["servicer/s3"].pose * pose((0, 0, -0.05)), 1)
    inside = solve_ik(rooted, "ee_b_si", sunk, outcome.value, IkOptions(starts=1),
                      np.random.default_rng(0))
    assert inside.ok
    assert ("collision", "ee_b#10", "body:servicer") in context.colliding_pairs(inside.value)


def test_a_held_module_collides_where_the_arm_alone_does_not(wm_scene, wm_start):
    rooted, base, objects, model = wm_start
    others = {k: v for k, v in objects.items() if k != "module_2"}
    grasp = Grasp("module_2", "ee_b", "module_2/top", 1)
    # ee_b 0.2 m above the free support s2, facing down: a 0.35 m module under it reaches
    # 0.15 m into the bench.
    hover = wm_scene.supports["servicer/s3"].pose * pose((0, 0, 0.2))
    free = model.context(base, others)
    holding = model.context(base, others, grasp)
    outcome = solve_ik(rooted, "ee_b_si", latched_ready_target(base, hover, 1),
                       rooted.to_model(wm_scene.initial.q), IkOptions(), np.random.default_rng(0),
                       accept=lambda q: not free.in_collision(q))
    assert outcome.ok
    assert not free.in_collision(outcome.value)
    found = holding.colliding_pairs(outcome.value)
    assert ("collision", "body:servicer", "object:module_2") in found, found
    # The held module never counts as colliding with the end effector that holds it.
    assert not any("ee_b#10" in (a, b) for _, a, b in found)
    # 0.4 m above s2, there is room for the module under the end effector.
    higher = solve_ik(rooted, "ee_b_si",
                      latched_ready_target(base, hover * pose((0, 0, 0.2)), 1), outcome.value,
                      IkOptions(), np.random.default_rng(0),
                      accept=lambda q: not holding.in_collision(q))
    assert higher.ok, higher.message
