"""Certified motion between samples: the sweep bound it rests on, a thin plate that a
0.02 rad resolution misses, and the planner going around it."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.scene import Body
from locoman_common.state import ContactState
from locoman_common.urdf import Shape
from locoman_planner.model.collision import DISTANCE_TOLERANCE
from locoman_planner.motion.certified import CertifyOptions, certify_polyline
from locoman_planner.motion.joint_path import segment_is_valid
from locoman_planner.motion.path_planner import PathOptions, PathPlanner, PathRequest

OLD_RESOLUTION = 0.02  # rad: what joint paths were checked at before certification
FINE = 1e-4  # rad: a resolution fine enough to see the plate


@pytest.mark.parametrize("scene_name", ["wm_scene", "mar_scene"])
def test_no_pair_distance_changes_faster_than_its_sweep_bound(scene_name, request):
    """The claim certification rests on: |d(q + dq) - d(q)| <= pair_radii @ |dq| for every
    pair that can move, from random valid configurations."""
    scene = request.getfixturevalue(scene_name)
    context = PathPlanner(scene, PathOptions()).context(ContactState.initial(scene))
    collision, model = context.collision, context.rooted.model
    rng = np.random.default_rng(7)
    worst, tried = 0.0, 0
    while tried < 60:
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        if not context.is_valid(q):
            continue
        tried += 1
        dq = rng.normal(size=model.nq) * rng.choice([1e-3, 0.02, 0.1])
        change = np.abs(collision.clearances(q + dq) - collision.clearances(q))
        bound = collision.pair_radii @ np.abs(dq)
        # coal's distances are good to DISTANCE_TOLERANCE, which clearances() allow for.
        assert np.all(change <= bound + DISTANCE_TOLERANCE), "a pair moved faster than its bound"
        worst = max(worst, float(np.max(change / np.maximum(bound, 1e-12))))
    assert worst > 0.3  # the bound is not vacuous: some pair comes near it


def _plate_across(scene, eps=0.0006):
    """ee_b's free-flying start state on s1, the straight joint move ``(a, b)`` that
    sweeps wm_l5's sphere (r 0.05 m) fastest, and a scene with a 5 mm plate across its
    path between two 0.02 rad samples: the plate's edge reaches ``eps`` into the sphere's
    path, so the sphere enters it (wm_l5 is no end effector: it may not touch the
    structure at all) only between samples."""
    state = ContactState.initial(scene)
    context = PathPlanner(scene, PathOptions()).context(state)
    collision, rooted = context.collision, context.rooted
    model, data = rooted.model, rooted.model.createData()
    k = collision.names.index("wm_l5#8")
    sphere = collision.geometry.geometryObjects[k]
    placed = pin.GeometryData(collision.geometry)

    def where(q):
        pin.updateGeometryPlacements(model, data, collision.geometry, placed, q)
        return placed.oMg[k].translation.copy()

    a = rooted.to_model(state.q)
    pin.computeJointJacobians(model, data, a)
    jacobian = pin.getJointJacobian(model, data, sphere.parentJoint, pin.LOCAL_WORLD_ALIGNED)
    arm = where(a) - data.oMi[sphere.parentJoint].translation
    point = jacobian[:3] + np.cross(jacobian[3:].T, arm).T
    b = a + 0.6 * np.linalg.svd(point)[2][0]
    n = int(np.ceil(np.linalg.norm(b - a) / OLD_RESOLUTION))
    before, after = a + (b - a) * (n // 2) / n, a + (b - a) * (n // 2 + 1) / n
    middle = where((before + after) / 2)
    along = where(after) - where(before)
    along /= np.linalg.norm(along)
    side = np.cross(along, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    # The plate: 5 mm thick across the motion, 0.2 m on each other side, its edge eps
    # inside the sphere's path.
    centre = middle + side * (sphere.geometry.radius - eps + 0.1)
    frame = pin.SE3(np.column_stack([along, side, np.cross(along, side)]), centre)
    plate = Body("plate", context.base_pose * frame, Shape("box", (0.005, 0.2, 0.2)))
    plated = dataclasses.replace(scene, bodies={**scene.bodies, "plate": plate})
    return state, a, b, plated


@pytest.fixture(scope="module")
def plate(wm_scene):
    state, a, b, plated = _plate_across(wm_scene)
    planner = PathPlanner(plated, PathOptions())
    return state, a, b, planner, planner.context(state)


def test_a_thin_plate_slips_between_fixed_resolution_samples_but_not_the_certificate(plate):
    _, a, b, _, context = plate
    assert context.is_valid(a) and context.is_valid(b)
    # The old check sees nothing; a fine one sees the sphere sink into the plate.
    assert segment_is_valid(a, b, context.is_valid, OLD_RESOLUTION)
    assert not segment_is_valid(a, b, context.is_valid, FINE)
    certificate = certify_polyline(context.collision, np.array([a, b]), CertifyOptions())
    assert not certificate.free
    assert not context.motion_is_valid(a, b)


def test_without_the_plate_the_same_move_is_certified(wm_scene, plate):
    _, a, b, _, _ = plate
    context = PathPlanner(wm_scene, PathOptions()).context(ContactState.initial(wm_scene))
    assert context.motion_is_valid(a, b)


def test_the_planner_goes_around_the_plate(plate):
    state, a, b, planner, context = plate
    rooted = context.rooted
    outcome = planner.plan(PathRequest(state, goal_q=rooted.to_physical(b), seed=0))
    assert outcome.ok, outcome.message
    q = rooted.to_model(outcome.value.trajectory.q.T).T
    assert np.allclose(q[-1], b)
    # Not the straight line the old check accepted: it leaves the line a -> b.
    along = (q - a) @ (b - a) / ((b - a) @ (b - a))
    off_line = np.linalg.norm(q - a - np.outer(along, b - a), axis=1)
    assert off_line.max() > 0.01
    # Densely between samples, nothing sinks into the plate by more than the 1 mm allowed.
    for x, y in zip(q[:-1], q[1:]):
        assert segment_is_valid(x, y, context.is_valid, 2e-3)


def test_a_moving_pair_touching_closer_than_the_floor_fails(plate):
    """Touching within 0.1 mm of the collision threshold: nothing can be certified."""
    _, a, b, _, context = plate
    options = CertifyOptions(min_clearance=0.5)  # m: more than any pair has here
    assert not certify_polyline(context.collision, np.array([a, b]), options).free


@pytest.mark.parametrize("bad", [{"precheck_resolution": -1}, {"refresh_fraction": 1.0},
                                 {"min_clearance": 0}, {"max_evaluations": 0}])
def test_options_are_validated(bad):
    with pytest.raises(ValueError):
        CertifyOptions(**bad)


def test_a_sphere_turned_by_its_own_joint_is_bounded_by_its_centre(wm_scene):
    """By hand: wm_l2's sphere (r 0.05) is centred 0.05 m along wm_l2's z, and wm_j2 turns
    it about x, so its centre is 0.05 m from the axis. A sphere's surface moves as its
    centre (``motion_radius`` 0), so its pairs move at 0.05 m/rad per radian of wm_j2: the
    bounding radius is not added on. The real change over dq is at most the centre's
    chord, 2 * 0.05 * sin(dq / 2)."""
    context = PathPlanner(wm_scene, PathOptions()).context(ContactState.initial(wm_scene))
    collision, model = context.collision, context.rooted.model
    j2 = model.joints[model.getJointId("wm_j2")].idx_q
    pairs = [k for k, p in enumerate(collision.moving_pairs)
             if collision.names[collision.pairs[p][0]] == "wm_l2#3"
             and collision.kinds[collision.pairs[p][1]] in ("body", "object")]
    assert pairs
    assert np.allclose(collision.pair_radii[pairs, j2], 0.05, rtol=1e-12)
    q = np.array([0.3, -0.2, 0.6, 1.2, 0.6, 0.1, 0.0])
    for dq in (1e-3, 0.1, 0.7):
        b = q.copy()
        b[j2] += dq
        change = np.abs(collision.clearances(b) - collision.clearances(q))[pairs]
        assert np.all(change <= 2 * 0.05 * np.sin(dq / 2) + DISTANCE_TOLERANCE)
        assert change.max() > 0.5 * 2 * 0.05 * np.sin(dq / 2)  # some pair nearly gets it


@pytest.mark.parametrize("scene_name", ["wm_scene", "mar_scene"])
def test_what_is_certified_free_is_free_when_sampled_densely(scene_name, request):
    """Random polylines between valid configurations, long enough that some pass through
    obstacles between their vertices, certified without the sample precheck: wherever
    certify_polyline says free, samples 2 mrad apart (per joint) all pass the sample
    check; and some such polylines are not free (caught by the certificate alone)."""
    scene = request.getfixturevalue(scene_name)
    context = PathPlanner(scene, PathOptions()).context(ContactState.initial(scene))
    model = context.rooted.model
    options = CertifyOptions(precheck_resolution=0.0)
    rng = np.random.default_rng(3)
    verdicts = []
    while len(verdicts) < 40:
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        points = np.vstack([q, q + np.cumsum(rng.normal(size=(2, model.nq)) * 0.3, axis=0)])
        if not all(context.is_valid(x) for x in points):
            continue
        free = certify_polyline(context.collision, points, options).free
        dense = all(context.is_valid(a + (b - a) * t) for a, b in zip(points[:-1], points[1:])
                    for t in np.linspace(0, 1, int(np.ceil(np.abs(b - a).max() / 2e-3)) + 1))
        assert dense or not free, "certified a polyline that collides between samples"
        verdicts.append((free, dense))
    assert any(free for free, _ in verdicts)
    assert any(not dense for _, dense in verdicts)  # the case the certificate is for


def test_blocked_products_equal_the_plain_ones():
    """_product splits a product into row blocks small enough for one BLAS thread; the
    result is the same product."""
    from locoman_planner.motion.certified import _product, _times
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(1700, 15)), rng.normal(size=(15, 624))  # well over the threshold
    assert np.allclose(_product(a, b), a @ b, rtol=1e-12, atol=1e-12)
    assert np.allclose(_product(a[:3], b), a[:3] @ b)
    assert np.allclose(_times(b.T, a[0]), b.T @ a[0])
