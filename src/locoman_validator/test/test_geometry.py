"""The validator's collision model: which self-collision pairs it checks (decided from the
geometry), and a folded wrist seen as a self-collision."""

import coal
import numpy as np
import pinocchio as pin

from locoman_validator.geometry import GeometryContext
from locoman_validator.plant import Anchor


def names(geometry, pairs):
    return {tuple(sorted((geometry.links[i], geometry.links[j]))) for i, j in pairs}


def test_only_pairs_in_contact_in_every_configuration_are_left_out(validator):
    geometry = validator.geometry
    n = len(geometry.links)
    left_out = sorted({(i, j) for i in range(n) for j in range(i + 1, n)} - set(geometry.self_pairs))
    # Two primitives of one body never move apart: they are left out...
    same_body = [(i, j) for i, j in left_out if geometry.links[i] == geometry.links[j]]
    assert same_body
    # ...and a pair across joints only if it collides wherever the joints are.
    context = GeometryContext(geometry, validator.scene, {}, {})
    plant, rng = validator.nominal, np.random.default_rng(5)
    across = [(i, j) for i, j in left_out if geometry.links[i] != geometry.links[j]]
    probe = pin.GeometryData(geometry.model)
    for _ in range(10):
        q = plant.state(rng.uniform(plant.lower, plant.upper), pin.SE3.Identity())
        pin.updateGeometryPlacements(plant.model, context.data, geometry.model, probe, q)
        for i, j in across:
            request = coal.CollisionRequest()
            request.security_margin = -geometry.penetration
            result = coal.CollisionResult()
            assert coal.collide(geometry.model.geometryObjects[i].geometry,
                                coal.Transform3s(probe.oMg[i].rotation, probe.oMg[i].translation),
                                geometry.model.geometryObjects[j].geometry,
                                coal.Transform3s(probe.oMg[j].rotation, probe.oMg[j].translation),
                                request, result), (geometry.links[i], geometry.links[j])
    # The pairs a joint count used to hide are checked: the booms at the elbow, and the
    # end effector against the link two joints away.
    checked = names(geometry, geometry.self_pairs)
    assert ("wm_l3", "wm_l4") in checked and ("ee_b", "wm_l5") in checked


def test_a_folded_wrist_is_a_self_collision(scene, validator):
    q = scene.initial.q.copy()
    q[scene.robot.joint_index("wm_j6")] = 2.5  # ee_b folded back onto wm_l5
    state, _ = validator.nominal.held_state(q, np.zeros(len(q)),
                                            Anchor(scene.initial.grounded_end_effector,
                                                   pin.SE3.Identity()))
    found = GeometryContext(validator.geometry, scene, {}, {}).colliding_pairs(state)
    assert ("wm_l5", "ee_b", True) in found
