"""Known colliding and known free configurations are told apart."""


import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from project_paths import ROOT

from locoman_common.scene import Body
from locoman_common.spatial import mating_frame, pose
from locoman_common.state import Grasp
from locoman_common.urdf import Shape
from locoman_planner.model.collision import (
    CollisionModel,
    coal_shape,
    excluded_self_pairs,
    path_joints,
)
from locoman_planner.model.scene import load_scene
from locoman_planner.motion.ik import IkOptions, latched_ready_target, solve_ik

SCENES = ROOT / "config" / "scenes"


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
    """By hand: from s1 (x -1.0, y -0.2), wm_j3 = 1.5 lays the arm out towards +x about
    0.45 m above the servicer's top (the modules' tops are at 0.55 m). Turned by wm_j1 = phi,
    the B half runs 0.10 m (the elbow offset) to the +y side of the A half's line, so over
    x its axis is at y = -0.2 + 0.10 / cos(phi) + dx tan(phi), dx from s1. With phi = 0.15,
    over module_4 and module_3 (s5, s6: dx from 0.625 to 0.975) y goes from -0.005 to 0.048
    m, so wm_l4's boom (r 0.04 m, dx about 0.61 to 1.02) reaches into both rows (module_4:
    y <= -0.025, module_3: y >= 0.025)."""
    rooted, base, objects, model = wm_start
    q = np.zeros(7)
    q[2] = 1.5  # wm_j3: the arm swings down towards +x, 0.45 m above the servicer's top
    q[0] = 0.15  # ... turned a little towards +y: the B half lies over both rows of modules
    found = model.context(base, objects).colliding_pairs(rooted.to_model(q))
    hit = {b for _, a, b in found}
    # module_4 (on s5, 0.8 m ahead) and module_3 (on s6, beside it) stand 0.55 m high.
    assert {"object:module_3", "object:module_4"} <= hit
    assert all(kind == "collision" for kind, _, _ in found)
    q[0], q[2] = 0.0, 0.6  # the arm raised: free
    assert not model.context(base, objects).in_collision(rooted.to_model(q))


def test_arm_folded_on_itself_is_a_self_collision(wm_scene, wm_start):
    """By hand, in the x-z plane of wm_l3 at wm_j3 = 0 (origin on wm_j3, u(a) = (sin a,
    cos a)): the elbow is at (0, 0.55), 0.10 m to the side (+y). Folded to wm_j4 = 2.88 rad,
    wm_j5 is at (0.55 sin 2.88, 0.55 + 0.55 cos 2.88) = (0.142, 0.019); ee_b's HOTDOCK
    centre is 0.22 m further along u(2.88 + q5). With q5 = 0.4625, 0.22 u(3.3425) =
    (-0.044, -0.216), so the centre is at (0.098, -0.197) from wm_j3: 0.220 m, at angle
    atan2(0.098, -0.197) = 2.678 rad. wm_j3 = pi - 2.678 = 0.464 turns it straight down,
    onto ee_a's HOTDOCK centre (0, -0.22): ee_a_si is 0.25 m below wm_j3, the HOTDOCK 0.06 high.
    The two HOTDOCKs (r 0.06 m, axes across y) are then 0.10 m apart sideways: they overlap.
    """
    rooted, _, _, model = wm_start
    q = np.array([0.0, 0.0, 0.464, 2.88, 0.4625, 0.0, 0.0])
    context = model.context(pose((0, 0, 3.0)), {})  # in free space, far from everything
    found = context.colliding_pairs(rooted.to_model(q))
    assert ("self", "ee_a#0", "ee_b#11") in found  # the two HOTDOCKs meet
    assert context.in_collision(rooted.to_model(q))
    assert not context.in_collision(rooted.to_model(np.zeros(7)))


def test_wrist_folded_onto_wm_l5_is_a_self_collision(wm_start):
    """Two joints apart, yet checked (it was not, with a three-joint rule). wm_l5's sphere
    (r 0.05) is centred 0.05 m below wm_j6's axis; ee_b's first cylinder (r 0.05) starts
    0.05 m beyond it. Folded by wm_j6 = 2.5 rad, ee_b's origin is 0.05 (0, -sin 2.5, cos 2.5)
    = (0, -0.030, -0.040) from the axis: 0.032 m from the sphere's centre, deep inside."""
    rooted, _, _, model = wm_start
    names = [name for name, _ in model.robot_geometry]
    pair = (names.index("wm_l5#8"), names.index("ee_b#10"))
    assert pair in model.self_pairs
    context = model.context(pose((0, 0, 3.0)), {})  # in free space
    q = np.zeros(7)
    q[5] = 2.5  # wm_j6
    assert ("self", "wm_l5#8", "ee_b#10") in context.colliding_pairs(rooted.to_model(q))
    assert context.in_collision(rooted.to_model(q))
    q[5] = 0.0  # straight: 0.1 m between the centre and the cylinder's base, apart
    assert not context.in_collision(rooted.to_model(q))


def test_elbow_folds_to_its_limit_without_the_booms_meeting(wm_scene, wm_start):
    """The elbow is offset 0.10 m along its axis, so the booms' cylinders (r 0.04) turn in
    parallel planes 0.10 m apart and clear by 0.02 m at every elbow angle; in line (no
    offset) they met from about 131 deg. The elbow housing on wm_l4 (r 0.055, on the axis)
    and the B wrist housings (r 0.05, 0.10 m aside) clear wm_l3's boom whatever the elbow,
    as wm_l3's half of the housing (r 0.05, at the end of its boom) clears wm_l4's boom by
    0.01 m. So the elbow folds over its whole range, both ways, with nothing else moved,
    and the pairs across the elbow are still checked, but for the housing's two halves
    (0.10 m apart, radii 0.05 + 0.055: they always overlap)."""
    rooted, _, _, model = wm_start
    names = [name for name, _ in model.robot_geometry]
    assert names[4:8] == ["wm_l3#4", "wm_l3#5", "wm_l4#6", "wm_l4#7"]
    for a, b in (("wm_l3#4", "wm_l4#7"), ("wm_l3#4", "wm_l4#6"), ("wm_l3#5", "wm_l4#7"),
                 ("wm_l3#5", "wm_l5#8")):
        assert (names.index(a), names.index(b)) in model.self_pairs, (a, b)
    assert (names.index("wm_l3#5"), names.index("wm_l4#6")) not in model.self_pairs
    context = model.context(pose((0, 0, 3.0)), {})  # in free space
    j4 = wm_scene.robot.joint_index("wm_j4")
    limit = wm_scene.robot.upper[j4]
    assert limit == pytest.approx(np.radians(165))
    for elbow in np.linspace(-limit, limit, 67):  # every 5 deg, both limits included
        q = np.zeros(7)
        q[j4] = elbow
        assert context.colliding_pairs(rooted.to_model(q)) == [], f"elbow {elbow:.3f} rad"


def test_a_step_of_0_4_m_on_one_plane_folds_the_elbow_without_collision(wm_scene, wm_start):
    """The paper's D3 step: from servicer/s1 onto servicer/s3, 0.4 m ahead on the same plane
    (free). Both SIs face down, so wm_j3 and wm_j5 sit 0.25 m above them, 0.4 m apart; that
    span is 0.55 (z3 + z4) + 0.10 y3 with both booms across the elbow axis y3, so
    |z3 + z4|^2 = (0.4^2 - 0.1^2) / 0.55^2 = 2 (1 + cos q4): |q4| = acos(-0.75207) =
    2.4214 rad (138.7 deg), past the ~131 deg where in-line booms met, and free."""
    rooted, base, objects, model = wm_start
    context = model.context(base, objects)
    target = latched_ready_target(base, wm_scene.supports["servicer/s3"].pose, 1)
    outcome = solve_ik(rooted, "ee_b_si", target, rooted.to_model(wm_scene.initial.q),
                       IkOptions(), np.random.default_rng(0),
                       accept=lambda q: not context.in_collision(q))
    assert outcome.ok, outcome.message
    assert context.colliding_pairs(outcome.value) == []
    elbow = rooted.to_physical(outcome.value)[wm_scene.robot.joint_index("wm_j4")]
    assert abs(elbow) == pytest.approx(np.arccos((0.4 ** 2 - 0.1 ** 2) / (2 * 0.55 ** 2) - 1),
                                       abs=1e-3)
    assert abs(elbow) == pytest.approx(2.4214, abs=1e-3)


def test_only_pairs_touching_in_every_configuration_are_excluded(wm_scene, wm_start):
    """wm_l1's sphere (r 0.05) is centred on wm_j2's axis and wm_l2's (r 0.05) 0.05 m from
    it: 0.05 m of overlap whatever wm_j2 does, so the pair is excluded. Two primitives of
    one body (ee_a's two cylinders, stacked) are excluded. Everything else is checked."""
    rooted, _, _, model = wm_start
    names = [name for name, _ in model.robot_geometry]
    index = {name: k for k, name in enumerate(names)}
    excluded = excluded_self_pairs(wm_scene.robot)
    assert (index["wm_l1#2"], index["wm_l2#3"]) in excluded
    assert (index["ee_a#0"], index["ee_a#1"]) in excluded
    # Adjacent links whose shapes merely touch (ee_a's top face and wm_l1's sphere) or that
    # never meet (the booms, side by side) are checked.
    assert (index["ee_a#1"], index["wm_l1#2"]) not in excluded
    assert (index["wm_l3#4"], index["wm_l4#7"]) not in excluded
    n = len(names)
    assert set(model.self_pairs) == {(i, j) for i in range(n) for j in range(i + 1, n)} - excluded
    # Each excluded pair across a joint does collide at the home pose and at other random
    # joint positions. (Two primitives of one body are excluded whether they touch or not:
    # their distance never changes, so checking them could only ever fail every plan.)
    between = path_joints(wm_scene.robot.tree)
    across = [(i, j) for i, j in excluded
              if between[(rooted.geometry[i].link, rooted.geometry[j].link)]]
    assert across
    rng = np.random.default_rng(7)
    data = rooted.model.createData()
    geometry = pin.GeometryModel()
    for k, g in enumerate(rooted.geometry):
        geometry.addGeometryObject(pin.GeometryObject(names[k], g.joint_id, g.frame_id,
                                                      g.placement, coal_shape(g.shape)))
    for i, j in across:
        geometry.addCollisionPair(pin.CollisionPair(i, j))
    geometry_data = pin.GeometryData(geometry)
    for request in geometry_data.collisionRequests:
        request.security_margin = -model.allowed_penetration
    robot = wm_scene.robot
    for q in [robot.home] + [rng.uniform(robot.lower, robot.upper) for _ in range(20)]:
        pin.computeCollisions(rooted.model, data, geometry, geometry_data, rooted.to_model(q),
                              False)
        assert all(r.isCollision() for r in geometry_data.collisionResults)


def test_the_excluded_pairs_do_not_depend_on_the_root(any_scene):
    robot = any_scene.robot
    checked = []
    for ee in robot.end_effectors:
        model = CollisionModel(robot.rooted(ee), any_scene)
        names = [name for name, _ in model.robot_geometry]
        checked.append({(names[i], names[j]) for i, j in model.self_pairs})
    assert all(c == checked[0] for c in checked)


@pytest.mark.parametrize("scene_file", sorted(SCENES.glob("*.yaml")), ids=lambda p: p.stem)
def test_initial_states_and_home_poses_are_free_of_self_collision(scene_file):
    scene = load_scene(scene_file)
    robot = scene.robot
    start = scene.initial
    for ee in robot.end_effectors:
        rooted = robot.rooted(ee)
        context = CollisionModel(rooted, scene).context(pose((0, 0, 10.0)), {})
        for what, q in (("home", robot.home), ("initial state", start.q)):
            found = [p for p in context.colliding_pairs(rooted.to_model(q)) if p[0] == "self"]
            assert found == [], f"{scene_file.name}, root {ee}, {what}: {found}"


def test_end_effector_latched_ready_on_a_free_support_is_allowed_contact(wm_scene, wm_start):
    rooted, base, objects, model = wm_start
    # servicer/s5, 0.8 m ahead, with its module taken away.
    context = model.context(base, {k: v for k, v in objects.items() if k != "module_4"})
    target = latched_ready_target(base, wm_scene.supports["servicer/s5"].pose, 1)
    outcome = solve_ik(rooted, "ee_b_si", target, rooted.to_model(wm_scene.initial.q),
                       IkOptions(), np.random.default_rng(0),
                       accept=lambda q: not context.in_collision(q))
    assert outcome.ok
    assert not context.in_collision(outcome.value)
    # 5 cm lower, the HOTDOCK would be inside the bench.
    sunk = latched_ready_target(base, wm_scene.supports["servicer/s5"].pose * pose((0, 0, -0.05)), 1)
    inside = solve_ik(rooted, "ee_b_si", sunk, outcome.value, IkOptions(starts=1),
                      np.random.default_rng(0))
    assert inside.ok
    assert ("collision", "ee_b#11", "body:servicer") in context.colliding_pairs(inside.value)


def test_a_held_module_collides_where_the_arm_alone_does_not(wm_scene, wm_start):
    rooted, base, objects, model = wm_start
    others = {k: v for k, v in objects.items() if k not in ("module_2", "module_4")}
    grasp = Grasp("module_2", "ee_b", "module_2/top", 1)
    # ee_b 0.2 m above servicer/s5 (module_4 taken away), facing down: a 0.35 m module
    # under it reaches 0.15 m into the bench.
    hover = wm_scene.supports["servicer/s5"].pose * pose((0, 0, 0.2))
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
    assert not any("ee_b#11" in (a, b) for _, a, b in found)
    # 0.4 m above s5, there is room for the module under the end effector.
    higher = solve_ik(rooted, "ee_b_si",
                      latched_ready_target(base, hover * pose((0, 0, 0.2)), 1), outcome.value,
                      IkOptions(), np.random.default_rng(0),
                      accept=lambda q: not holding.in_collision(q))
    assert higher.ok, higher.message


@pytest.mark.parametrize("overlap", [0.0005, 0.0015])
def test_only_bodies_with_an_si_may_overlap(wm_scene, overlap):
    """By hand: a probe sphere (r 0.03 m) set ``overlap`` into ee_b's HOTDOCK (a cylinder
    r 0.06 m, 0.06 m long), on its axis 0.03 + 0.03 - overlap m beyond its centre, touches
    its face: allowed up to 1 mm, since SIs mate face to face. The same probe set overlap
    into wm_l5's sphere (r 0.05 m), its centre 0.05 + 0.03 - overlap m away across the arm's
    plane (-y), is a collision however little: wm_l5 carries no SI."""
    rooted, base = wm_scene.robot.rooted("ee_a"), pose((0, 0, 3.0))  # in free space
    q = rooted.to_model(np.array([0.0, 0.0, 0.6, 1.2, 0.6, 0.0, 0.0]))
    free = CollisionModel(rooted, wm_scene).context(base, {})
    placed = pin.GeometryData(free.geometry)
    pin.updateGeometryPlacements(rooted.model, rooted.model.createData(), free.geometry,
                                 placed, q)

    def found_with_probe(name, offset):
        where = base * placed.oMg[free.names.index(name)] * pose(offset)
        probe = Body("probe", pin.SE3(np.eye(3), where.translation), Shape("sphere", (0.03,)))
        scene = dataclasses.replace(wm_scene, bodies={**wm_scene.bodies, "probe": probe})
        return CollisionModel(rooted, scene).context(base, {}).colliding_pairs(q)

    on_face = found_with_probe("ee_b#11", (0.0, 0.0, 0.06 - overlap))
    assert on_face == ([] if overlap < 1e-3 else [("collision", "ee_b#11", "body:probe")])
    sphere = placed.oMg[free.names.index("wm_l5#8")]  # base's axes are the world's
    across = sphere.rotation.T @ np.array([0.0, -(0.08 - overlap), 0.0])
    assert found_with_probe("wm_l5#8", tuple(across)) == [("collision", "wm_l5#8", "body:probe")]
