"""The configuration-local bound certification advances by: it holds against the real
change of every pair's clearance, over steps and over several polyline segments, on both
robots; it is exact on hand-computable cases; and the positions it advances to are where
the bound meets the clearance."""

import numpy as np
import pytest

from locoman_planner.model.collision import DISTANCE_TOLERANCE
from locoman_planner.model.state import ContactState
from locoman_planner.motion.certified import (CertifyOptions, _Polyline, certify_polyline,
                                              motion_bound)
from locoman_planner.motion.path_planner import PathOptions, PathPlanner

SUBDIVISIONS = 6  # points per polyline segment at which the real change is measured


def _context(scene):
    return PathPlanner(scene, PathOptions()).context(ContactState.initial(scene))


def _valid_configurations(context, rng, count):
    model = context.rooted.model
    found = []
    while len(found) < count:
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        if context.is_valid(q):
            found.append(q)
    return found


def _subdivided(points):
    """The polyline through ``points`` with SUBDIVISIONS points on each segment: the same
    path, whose vertices are where the real change is measured."""
    parts = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        t = np.arange(1, SUBDIVISIONS + 1)[:, None] / SUBDIVISIONS
        parts.append(a + t * (b - a))
    return np.vstack(parts)


@pytest.mark.parametrize("scene_name", ["wm_scene", "mar_scene"])
def test_no_pair_clearance_changes_by_more_than_the_local_bound(scene_name, request):
    """From random valid configurations, along random polylines of one to four segments
    (steps from 1 mrad to 0.3 rad per joint, turning at every vertex): at every measured
    point, |clearance - clearance at the start| <= the bound there, and the clearance is at
    least the clearance along the start's normal less the bound along it, for every pair."""
    context = _context(request.getfixturevalue(scene_name))
    collision, nq = context.collision, context.rooted.model.nq
    rng = np.random.default_rng(11)
    worst, tighter = 0.0, []
    for q in _valid_configurations(context, rng, 25):
        segments = int(rng.integers(1, 5))
        scale = rng.choice([1e-3, 0.02, 0.1, 0.3])
        points = np.vstack([q, q + np.cumsum(rng.normal(size=(segments, nq)) * scale, axis=0)])
        path = _subdivided(points)
        start = collision.clearances(path[0])
        bound = motion_bound(collision, path)  # (pairs, vertices)
        change = np.abs(np.array([collision.clearances(x) for x in path]).T - start[:, None])
        # coal's distances are good to DISTANCE_TOLERANCE, which clearances() allow for.
        assert np.all(change <= bound + DISTANCE_TOLERANCE), "a pair moved more than its bound"
        # Along the normals of the start's distance queries: the clearance along n less
        # the bound on the motion along n never exceeds the real clearance.
        along, bound_n = motion_bound(collision, path, along_normals=True)
        assert np.all(along <= start + 1e-9)
        real = np.array([collision.clearances(x) for x in path]).T
        assert np.all(real >= along[:, None] - bound_n - DISTANCE_TOLERANCE)
        travel = np.cumsum(np.abs(np.diff(path, axis=0)), axis=0)
        glob = collision.pair_radii @ np.vstack([np.zeros(nq), travel]).T
        assert np.all(bound <= glob + 1e-12)  # never looser than the global bound
        moving = glob[:, -1] > 1e-9
        if scale <= 0.02:  # the local bound's gain is first order; at large steps the
            # second order term takes it back, and the global bound is kept
            tighter.append(np.median(bound[moving, -1] / glob[moving, -1]))
        worst = max(worst, float(np.max(change[:, 1:] / np.maximum(bound[:, 1:], 1e-12))))
    assert worst > 0.3  # the bound is not vacuous: some pair comes near it
    assert np.median(tighter) < 0.75  # and over small steps it is tighter than the global one


@pytest.fixture(scope="module")
def wm_context(wm_scene):
    return _context(wm_scene)


def _pairs_of(collision, name):
    """The moving pairs of the primitive ``name`` against the structure and objects."""
    return [k for k, p in enumerate(collision.moving_pairs)
            if collision.names[collision.pairs[p][0]] == name
            and collision.kinds[collision.pairs[p][1]] in ("body", "object")]


def test_a_sphere_turned_by_its_own_joint_moves_its_radius_times_the_angle(wm_context):
    """By hand: wm_l2's sphere (r 0.05) is centred 0.05 m along wm_l2's z, wm_j2 turns it
    about x: its centre is 0.05 m from the axis and moves 0.05 |dq| at most (a chord of
    2 * 0.05 sin(dq / 2)). A sphere's surface moves as its centre, and nothing second
    order is left: the bound is exactly 0.05 |dq|, for any other joint angles."""
    collision, model = wm_context.collision, wm_context.rooted.model
    pairs = _pairs_of(collision, "wm_l2#3")
    assert pairs
    j2 = model.joints[model.getJointId("wm_j2")].idx_q
    q = np.array([0.3, -0.2, 0.6, 1.2, 0.6, 0.1, 0.0])
    for dq in (1e-3, 0.1, 0.7):
        b = q.copy()
        b[j2] += dq
        bound = motion_bound(collision, np.array([q, b]))[pairs, -1]
        assert np.allclose(bound, 0.05 * dq, rtol=1e-9, atol=0.0)
        change = np.abs(collision.clearances(b) - collision.clearances(q))[pairs]
        assert np.all(change <= 2 * 0.05 * np.sin(dq / 2) + DISTANCE_TOLERANCE)


def test_a_sphere_on_the_first_joints_axis_moves_only_second_order(wm_context):
    """By hand: with wm_j2 = wm_j3 = 0 the arm up to wm_j4 stands on wm_j1's (vertical)
    axis, and so does wm_l3's top sphere (0.55 m above wm_j3): turning wm_j1 alone does
    not move it. Its global radius about wm_j1 is 0.05 + 0.55 = 0.6 m (wm_j2 is on the
    axis 0.05 m above wm_j1, wm_j3 0.05 m above wm_j2), so the global bound is 0.6 |dq|;
    the local one is first order 0 plus 1/2 (sqrt(0.6) |dq|)^2 = 0.3 dq^2."""
    collision, model = wm_context.collision, wm_context.rooted.model
    pairs = _pairs_of(collision, "wm_l3#5")
    assert pairs
    j1 = model.joints[model.getJointId("wm_j1")].idx_q
    q = np.array([0.4, 0.0, 0.0, 1.0, -0.5, 0.2, 0.3])
    for dq in (1e-3, 0.1, 1.0, 3.0):
        b = q.copy()
        b[j1] += dq
        bound = motion_bound(collision, np.array([q, b]))[pairs, -1]
        assert np.allclose(bound, min(0.6 * dq, 0.3 * dq * dq), rtol=1e-9, atol=1e-15)
        change = np.abs(collision.clearances(b) - collision.clearances(q))[pairs]
        assert np.all(change <= 2 * DISTANCE_TOLERANCE)  # it does not move


def _path_to(points, steps, i, f, j, g):
    """The polyline from segment i, fraction f to segment j, fraction g (j >= i)."""
    start = points[i] + f * steps[i]
    return np.vstack([start, points[i + 1:j + 1], points[j] + g * steps[j]])


@pytest.mark.parametrize("scene_name", ["wm_scene", "mar_scene"])
def test_certification_advances_to_where_a_bound_meets_its_clearance(scene_name, request):
    """The positions certify_polyline advances to (``_Polyline.reach``, local bounds, and
    ``reach_global``) are where a bound from the measurement reaches the pair's clearance:
    there, measured by ``motion_bound`` on the polyline from the measurement, the bound
    that holds longer (isotropic against the clearance, or along the normal against the
    clearance along it) is at its clearance; the global one, at the clearance."""
    context = _context(request.getfixturevalue(scene_name))
    collision, nq = context.collision, context.rooted.model.nq
    options = CertifyOptions()
    rng = np.random.default_rng(5)
    checked = 0
    for q in _valid_configurations(context, rng, 10):
        points = np.vstack([q, q + np.cumsum(rng.normal(size=(5, nq)) * 0.2, axis=0)])
        steps = np.diff(points, axis=0)
        travel = np.vstack([np.zeros(nq), np.cumsum(np.abs(steps), axis=0)])
        polyline = _Polyline(steps, travel, collision)
        i, f = int(rng.integers(0, 5)), float(rng.uniform(0, 1))
        start = points[i] + f * steps[i]
        clearance = collision.clearances(start)
        pairs = np.flatnonzero(clearance > options.min_clearance)[:40]
        normals = collision.pair_normals(pairs)
        separation = collision.pair_separations(pairs, normals)
        full, stale_at = polyline.reach(pairs, i, f, clearance[pairs], separation, normals,
                                        options)
        assert np.all(stale_at <= full)
        accumulated = travel @ collision.pair_radii[pairs].T
        global_full, _ = polyline.reach_global(accumulated, np.arange(len(pairs)), i, f,
                                               np.stack([clearance[pairs]] * 2))
        assert np.all(global_full <= full + 1e-12)  # the local bounds reach further
        for k in range(len(pairs)):
            for position, local in ((full[k], True), (global_full[k], False)):
                if not np.isfinite(position):
                    continue
                path = _path_to(points, steps, i, f, *polyline.split(position))
                if local:
                    isotropic = motion_bound(collision, path)[pairs[k], -1]
                    every = np.tile([1.0, 0.0, 0.0], (len(collision.moving_pairs), 1))
                    every[pairs] = normals  # the normals reach was given
                    along, bound_n = motion_bound(collision, path, True, every)
                    gap = min(isotropic - clearance[pairs[k]],
                              bound_n[pairs[k], -1] - along[pairs[k]])
                else:
                    travelled = np.abs(np.diff(path, axis=0)).sum(axis=0)
                    gap = collision.pair_radii[pairs[k]] @ travelled - clearance[pairs[k]]
                assert abs(gap) <= 1e-6 * clearance[pairs[k]] + 1e-9
                checked += 1
    assert checked > 20


@pytest.mark.parametrize("scene_name", ["wm_scene", "mar_scene"])
def test_what_is_certified_free_is_free_when_sampled_densely(scene_name, request):
    """Random polylines from valid configurations: wherever certify_polyline says free,
    samples 2 mrad apart all pass the sample check."""
    context = _context(request.getfixturevalue(scene_name))
    nq = context.rooted.model.nq
    rng = np.random.default_rng(3)
    free = 0
    for q in _valid_configurations(context, rng, 30):
        points = np.vstack([q, q + np.cumsum(rng.normal(size=(3, nq)) * 0.08, axis=0)])
        if not all(context.is_valid(x) for x in points):
            continue
        if not certify_polyline(context.collision, points, CertifyOptions()).free:
            continue
        free += 1
        for a, b in zip(points[:-1], points[1:]):
            count = int(np.ceil(np.abs(b - a).max() / 2e-3))
            assert all(context.is_valid(a + (b - a) * t) for t in np.linspace(0, 1, count + 1))
    assert free >= 5
