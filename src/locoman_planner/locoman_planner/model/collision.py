"""Collision checking with coal, through Pinocchio's geometry model (the loop runs in C++).

A ``CollisionContext`` is built for one contact state: the robot rooted at its grounded end
effector, the base's world pose, where the objects are, and which are held (one, or two in
a dual-arm state). It checks robot self-collision, the robot against the structure and the
objects, and each held object against everything but the end effector holding it (the other
held object included). Contact is allowed: SIs mate face to
face, so bodies may touch and may overlap by up to ``allowed_penetration`` (1 mm) without
counting as a collision. Only bodies that carry SIs mate, so the overlap is allowed only
between them: an end effector's link, a structure body, an object (held or not), and robot
links among themselves (``excluded_self_pairs`` decides those). A robot link that is not an
end effector's must keep out of the structure and the objects (distance at least 0): a link
resting on a module by a fraction of a millimetre sinks into it on a robot a little heavier
than its model.

Which robot self-collision pairs are checked is decided from the geometry, not from how many
joints lie between two links (``excluded_self_pairs``): every pair of robot collision
primitives is checked except a pair that is in contact in every configuration, since such a
pair can never tell a good configuration from a bad one. Two primitives on the same rigid
body (no revolute joint between their links) keep one relative pose, so they are excluded.
For any other pair, the relative pose depends only on the revolute joints on the tree path
between the two links; those joints are sampled over their position ranges (a grid of 33
values for one joint, 64 seeded random samples for several, and the robot's home in both
cases, the other joints at home) and the pair is excluded iff it collides, with the same
allowed penetration, at every sample. The answer depends on the robot alone (not on the
root: re-rooting keeps relative poses), so it is computed once per robot.
"""

from __future__ import annotations

import weakref
import zlib

import coal
import numpy as np
import pinocchio as pin

from locoman_common.scene import Scene
from locoman_common.spatial import mating_frame
from locoman_common.state import Grasp, grasps_of
from locoman_common.urdf import RobotTree, Shape
from locoman_planner.model.robot import Robot, RootedModel


def coal_shape(shape: Shape):
    if shape.kind == "box":
        return coal.Box(*shape.dims)
    if shape.kind == "cylinder":
        return coal.Cylinder(*shape.dims)
    if shape.kind == "sphere":
        return coal.Sphere(shape.dims[0])
    raise ValueError(f"unsupported shape {shape.kind}")


def bounding_radius_of(geometry) -> float:
    """``bounding_radius`` of a coal primitive (Box, Cylinder or Sphere)."""
    if isinstance(geometry, coal.Box):
        return float(np.linalg.norm(geometry.halfSide))
    if isinstance(geometry, coal.Cylinder):
        return float(np.hypot(geometry.radius, geometry.halfLength))
    if isinstance(geometry, coal.Sphere):
        return float(geometry.radius)
    raise ValueError(f"unsupported geometry {type(geometry).__name__}")


def _axis_distance(point: np.ndarray, axis: np.ndarray) -> float:
    """Distance (m) of ``point`` from the line through the origin along the unit ``axis``."""
    return float(np.linalg.norm(point - (point @ axis) * axis))


def symmetric_about(geometry, placement: pin.SE3, point: np.ndarray, axis: np.ndarray) -> bool:
    """True if the coal primitive at ``placement`` occupies the same space when turned about
    the line through ``point`` along the unit ``axis`` (all in one frame): a sphere centred
    on the line, or a cylinder whose axis is the line."""
    offset = np.asarray(placement.translation) - point
    on_line = _axis_distance(offset, axis) < 1e-9
    if isinstance(geometry, coal.Sphere):
        return on_line
    if isinstance(geometry, coal.Cylinder):
        return on_line and float(np.linalg.norm(np.cross(placement.rotation[:, 2], axis))) < 1e-9
    return False


def joint_axis(model: pin.Model, joint_id: int) -> np.ndarray:
    """Unit axis of a revolute model joint, in its own frame."""
    joint = model.joints[joint_id]
    data = joint.createData()
    joint.calc(data, np.zeros(model.nq))
    axis = np.asarray(data.S).reshape(6, -1)[3:, 0]
    return axis / np.linalg.norm(axis)


def motion_radius(geometry) -> float:
    """How far (m) a point of the coal primitive can be from its centre, for bounding how
    far its points move: the bounding radius of a box or cylinder, 0 for a sphere. A sphere
    is placed by its centre alone (turned about its centre it fills the same space), so its
    surface moves exactly as its centre does, and its distance to anything changes no
    faster than its centre moves."""
    return 0.0 if isinstance(geometry, coal.Sphere) else bounding_radius_of(geometry)


def sweep_radii(model: pin.Model, joint_id: int, placement: pin.SE3, geometry) -> np.ndarray:
    """A bound (m/rad), per model q index, on how fast any point of a primitive moves per
    radian of each joint: the largest distance from that joint's axis that a point of
    ``geometry`` at ``placement`` (in the frame of model joint ``joint_id``) can reach, in
    any configuration, a sphere's centre standing for the sphere (``motion_radius``). 0 for
    the joints that do not move it, and for the joint it rides on when it is symmetric
    about that joint's axis (turning it there moves no surface). Every joint is revolute
    (1 dof).

    Along the chain j = k0 -> k1 -> ... -> km = ``joint_id``, a point p is at most
    dist(o_k1, axis_j) + |o_k2 - o_k1| + ... + |p - o_km| from axis j: each term is the
    length of a rigid link, so the bound holds in every configuration."""
    radii = np.zeros(model.nq)
    radius = motion_radius(geometry)
    chain = [j for j in model.supports[joint_id].tolist() if j != 0]
    centre = np.asarray(placement.translation, dtype=float)
    for position, j in enumerate(chain):
        axis = joint_axis(model, j)
        after = chain[position + 1:]
        if not after:
            symmetric = symmetric_about(geometry, placement, np.zeros(3), axis)
            reach = 0.0 if symmetric else _axis_distance(centre, axis) + radius
        else:
            reach = _axis_distance(np.asarray(model.jointPlacements[after[0]].translation), axis)
            reach += sum(float(np.linalg.norm(model.jointPlacements[k].translation))
                         for k in after[1:])
            reach += float(np.linalg.norm(centre)) + radius
        radii[model.joints[j].idx_q] = reach
    return radii


# m: what coal's distances may be off by (GJK's tolerance; seen up to 1e-6 m at 0.7 m), taken
# off every clearance so that a certificate never rests on rounding.
DISTANCE_TOLERANCE = 1e-5
SINGLE_JOINT_SAMPLES = 33  # grid over the range of a pair's only path joint
MULTI_JOINT_SAMPLES = 64  # seeded random samples when several joints are on the path

_excluded_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def path_joints(tree: RobotTree) -> dict[tuple[str, str], frozenset[str]]:
    """Revolute joints on the tree path between each pair of links (empty: one rigid body)."""
    parent_joint = {j.child: j for j in tree.joints}
    above: dict[str, frozenset[str]] = {}

    def ancestors(link: str) -> frozenset[str]:
        if link not in above:
            joint = parent_joint.get(link)
            if joint is None:
                above[link] = frozenset()
            else:
                mine = {joint.name} if joint.kind != "fixed" else set()
                above[link] = ancestors(joint.parent) | mine
        return above[link]

    # In a tree, the joints above both links cancel: what is left is the path between them.
    return {(a, b): ancestors(a) ^ ancestors(b) for a in tree.links for b in tree.links}


def _joint_samples(robot: Robot, joints: frozenset[str]) -> np.ndarray:
    """Physical joint vectors that vary ``joints`` over their ranges, the others at home;
    home first (most pairs are apart there, which settles them at once)."""
    indices = sorted(robot.joint_index(name) for name in joints)
    lower, upper = robot.lower[indices], robot.upper[indices]
    if len(indices) == 1:
        values = np.linspace(lower, upper, SINGLE_JOINT_SAMPLES)
    else:
        # Seeded by the joint names, so the samples do not depend on the order pairs come in.
        seed = zlib.crc32(",".join(sorted(joints)).encode())
        values = np.random.default_rng(seed).uniform(lower, upper,
                                                     (MULTI_JOINT_SAMPLES, len(indices)))
    samples = np.tile(robot.home, (len(values) + 1, 1))
    samples[1:, indices] = values
    return samples


def excluded_self_pairs(robot: Robot, allowed_penetration: float = 1e-3) -> frozenset[tuple[int, int]]:
    """Pairs (i, j), i < j, of robot collision primitives (indices into
    ``RootedModel.geometry``, the same list for every root) that self-collision checks
    skip: those in contact in every configuration (the rule in the module docstring).
    Computed once per robot and allowed penetration (m)."""
    per_robot = _excluded_cache.setdefault(robot, {})
    if allowed_penetration not in per_robot:
        per_robot[allowed_penetration] = _compute_excluded(robot, allowed_penetration)
    return per_robot[allowed_penetration]


def _compute_excluded(robot: Robot, allowed_penetration: float) -> frozenset[tuple[int, int]]:
    rooted = robot.rooted(next(iter(robot.end_effectors)))  # any root: relative poses agree
    geometry = rooted.geometry
    between = path_joints(robot.tree)
    excluded: set[tuple[int, int]] = set()
    groups: dict[frozenset[str], list[tuple[int, int]]] = {}
    for i in range(len(geometry)):
        for j in range(i + 1, len(geometry)):
            joints = between[(geometry[i].link, geometry[j].link)]
            if joints:
                groups.setdefault(joints, []).append((i, j))
            else:
                excluded.add((i, j))  # one rigid body: touching now means touching always
    model = rooted.model
    data = model.createData()
    for joints, pairs in sorted(groups.items(), key=lambda item: sorted(item[0])):
        placed = pin.GeometryModel()
        for k, g in enumerate(geometry):
            placed.addGeometryObject(pin.GeometryObject(f"{g.link}#{k}", g.joint_id, g.frame_id,
                                                        g.placement, coal_shape(g.shape)))
        for i, j in pairs:
            placed.addCollisionPair(pin.CollisionPair(i, j))
        placed_data = pin.GeometryData(placed)
        for request in placed_data.collisionRequests:
            request.security_margin = -allowed_penetration
            request.enable_contact = False
        touching = np.ones(len(pairs), dtype=bool)
        for q in _joint_samples(robot, joints):
            pin.computeCollisions(model, data, placed, placed_data, rooted.to_model(q), False)
            touching &= [placed_data.collisionResults[k].isCollision() for k in range(len(pairs))]
            if not touching.any():
                break
        excluded.update(pair for pair, always in zip(pairs, touching) if always)
    return frozenset(excluded)


class CollisionModel:
    """The collision geometry of one rooted robot model in one scene."""

    def __init__(self, rooted: RootedModel, scene: Scene, allowed_penetration: float = 1e-3):
        self.rooted = rooted
        self.scene = scene
        self.allowed_penetration = allowed_penetration
        self.robot_geometry = [(f"{g.link}#{i}", g) for i, g in enumerate(rooted.geometry)]
        self._robot_shapes = [coal_shape(g.shape) for _, g in self.robot_geometry]
        # The robot's primitives come first in every context, and their sweep radii do not
        # depend on the contact state: computed once here.
        self.robot_radii = [sweep_radii(rooted.model, g.joint_id, g.placement, shape)
                            for (_, g), shape in zip(self.robot_geometry, self._robot_shapes)]
        self._body_shapes = {b.id: coal_shape(b.shape) for b in scene.bodies.values()}
        self._object_shapes = {o.id: coal_shape(o.shape) for o in scene.objects.values()}
        excluded = excluded_self_pairs(scene.robot, allowed_penetration)
        n = len(self.robot_geometry)
        self.self_pairs = [(i, j) for i in range(n) for j in range(i + 1, n)
                           if (i, j) not in excluded]

    def context(self, base_pose: pin.SE3, object_poses: dict[str, pin.SE3],
                grasp: Grasp | tuple[Grasp, ...] | None = None) -> CollisionContext:
        """Geometry for one contact state. ``base_pose``: world pose of the grounded SI;
        ``object_poses``: world poses of the objects not held; ``grasp``: the held object,
        or every held object."""
        return CollisionContext(self, base_pose, object_poses, grasp)


class CollisionContext:
    """Per contact state: geometry placed in the grounded SI's frame, and its scratch data."""

    def __init__(self, owner: CollisionModel, base_pose: pin.SE3,
                 object_poses: dict[str, pin.SE3],
                 grasp: Grasp | tuple[Grasp, ...] | None) -> None:
        self.owner = owner
        rooted, scene = owner.rooted, owner.scene
        to_base = base_pose.inverse()
        geometry = pin.GeometryModel()
        self.names: list[str] = []
        self.kinds: list[str] = []  # "robot", "body", "object", "held"

        def add(name, kind, joint, frame, placement, shape):
            geometry.addGeometryObject(pin.GeometryObject(name, joint, frame, placement, shape))
            self.names.append(name)
            self.kinds.append(kind)

        for (name, g), shape in zip(owner.robot_geometry, owner._robot_shapes):
            add(name, "robot", g.joint_id, g.frame_id, g.placement, shape)
        for body in scene.bodies.values():
            add(f"body:{body.id}", "body", 0, 0, to_base * body.pose, owner._body_shapes[body.id])
        grasps = grasps_of(grasp)
        holders = {g.object_id: g for g in grasps}
        held: list[tuple[int, str]] = []  # (geometry index, the holder's link)
        for obj in scene.objects.values():
            if obj.id in holders:
                g = holders[obj.id]
                ee = scene.robot.end_effectors[g.end_effector]
                frame = rooted.model.frames[rooted.frame_id(ee.interface_link)]
                held.append((len(self.names), ee.link))
                add(f"object:{obj.id}", "held", frame.parentJoint, rooted.frame_id(ee.interface_link),
                    frame.placement * g.object_in_ee_si(scene), owner._object_shapes[obj.id])
            elif obj.id in object_poses:
                add(f"object:{obj.id}", "object", 0, 0, to_base * object_poses[obj.id],
                    owner._object_shapes[obj.id])
        robot_count = len(owner.robot_geometry)
        pairs = list(owner.self_pairs)
        statics = [k for k, kind in enumerate(self.kinds) if kind in ("body", "object")]
        pairs += [(i, k) for i in range(robot_count) for k in statics]
        for n, (held_index, holder) in enumerate(held):
            # A held object touches its holder's SI face to face: that pair is not checked;
            # everything else is, the other arm and the other held object included.
            pairs += [(i, held_index) for i in range(robot_count)
                      if owner.robot_geometry[i][1].link != holder]
            pairs += [(k, held_index) for k in statics]
            pairs += [(other, held_index) for other, _ in held[:n]]
        for i, j in pairs:
            geometry.addCollisionPair(pin.CollisionPair(i, j))
        self.pairs = pairs
        ee_links = {ee.link for ee in scene.robot.end_effectors.values()}
        mates = [kind != "robot" or owner.robot_geometry[k][1].link in ee_links
                 for k, kind in enumerate(self.kinds)]
        # m per pair: the overlap that does not count as a collision (see the module's doc)
        self.allowance = np.array(
            [owner.allowed_penetration if (self.kinds[i] == self.kinds[j] == "robot"
                                           or (mates[i] and mates[j])) else 0.0
             for i, j in pairs])
        self.geometry = geometry
        self.data = rooted.model.createData()
        self.geometry_data = pin.GeometryData(geometry)
        # A broad phase skips the pairs whose bounding boxes are apart. Of coal's managers,
        # the naive one (every box against every box, then narrow phase where they meet) was
        # the fastest here: 2x on the demonstrator, 6x on the telescope, the same answers.
        self._broad_phase_data = pin.GeometryData(geometry)
        for data in (self.geometry_data, self._broad_phase_data):
            for request, allowance in zip(data.collisionRequests, self.allowance):
                request.security_margin = -float(allowance)
                request.enable_contact = False
        self._broad_phase = pin.BroadPhaseManager_NaiveCollisionManager(
            rooted.model, geometry, self._broad_phase_data)
        self._build_clearance(geometry)
        self._margin_data = self._margin_manager = None  # built by the first ``keeping``

    # --- clearance, for certifying motions between configurations (motion/certified.py) --

    def _build_clearance(self, geometry: pin.GeometryModel) -> None:
        """The pairs a motion can change (at least one side rides on a joint; a pair fixed
        on both sides keeps the verdict of any sample), and for each a bound (m per rad of
        each joint, model q order) on how fast the distance between its two sides can
        change: the sweep radii of both sides over the joints between them."""
        model = self.owner.rooted.model
        objects = geometry.geometryObjects
        radii = [self.owner.robot_radii[k] if k < len(self.owner.robot_radii)
                 else sweep_radii(model, g.parentJoint, g.placement, g.geometry)
                 for k, g in enumerate(objects)]
        # Per primitive, the joints (q indices) it rides on; per pair, the joints between its
        # two sides: joints above both move the pair rigidly.
        above = np.zeros((len(objects), model.nq), dtype=bool)
        for k, g in enumerate(objects):
            above[k, [model.joints[jid].idx_q for jid in model.supports[g.parentJoint] if jid]] = True
        first, second = np.array(self.pairs, dtype=int).reshape(-1, 2).T
        between = above[first] ^ above[second]
        count = between.sum(axis=1)
        joint_of = {model.joints[jid].idx_q: jid for jid in range(1, model.njoints)}
        moving = [k for k in np.flatnonzero(count).tolist()
                  if count[k] > 1 or not self._turns_in_place(
                      objects, int(first[k]), int(second[k]),
                      frozenset([joint_of[int(np.flatnonzero(between[k])[0])]]))]
        radii = np.array(radii).reshape(len(objects), model.nq)
        self.moving_pairs = moving
        self.pair_radii = np.where(between[moving], radii[first[moving]] + radii[second[moving]],
                                   0.0).reshape(len(moving), model.nq)  # (pairs, nq), m/rad
        clearance = pin.GeometryModel()
        for g in objects:
            clearance.addGeometryObject(g)
        for k in moving:
            clearance.addCollisionPair(pin.CollisionPair(*self.pairs[k]))
        self._clearance_geometry = clearance
        self._distance_data = pin.GeometryData(clearance)
        self._clearance_offset = self.allowance[moving] - DISTANCE_TOLERANCE

    def _turns_in_place(self, objects, i: int, j: int, between: frozenset[int]) -> bool:
        """True if one joint alone lies between primitives i and j and one of them is
        symmetric about its axis: the pair then only turns about that axis, and its
        distance never changes (e.g. a link's collar against the next link's collar)."""
        if len(between) != 1:
            return False
        model = self.owner.rooted.model
        (joint,) = between
        child, parent = (i, j) if objects[i].parentJoint == joint else (j, i)
        axis = joint_axis(model, joint)
        if symmetric_about(objects[child].geometry, objects[child].placement, np.zeros(3), axis):
            return True
        above = model.jointPlacements[joint]  # the joint's frame in its parent's
        return symmetric_about(objects[parent].geometry, objects[parent].placement,
                               np.asarray(above.translation), above.rotation @ axis)

    def clearances(self, q_model: np.ndarray) -> np.ndarray:
        """Per pair of ``moving_pairs``: how far (m) it is from counting as a collision at
        ``q_model``: its signed distance (coal's GJK/EPA on the primitives) plus its
        allowance, less ``DISTANCE_TOLERANCE`` for GJK's accuracy. Negative: in collision."""
        pin.computeDistances(self.owner.rooted.model, self.data, self._clearance_geometry,
                             self._distance_data, q_model)
        distances = [result.min_distance for result in self._distance_data.distanceResults]
        return np.array(distances) + self._clearance_offset

    def place(self, q_model: np.ndarray) -> None:
        """Put the geometry at ``q_model`` for ``pair_clearances``."""
        pin.updateGeometryPlacements(self.owner.rooted.model, self.data,
                                     self._clearance_geometry, self._distance_data, q_model)

    def pair_clearances(self, indices: np.ndarray) -> np.ndarray:
        """``clearances`` of the pairs ``indices`` (into ``moving_pairs``) where ``place``
        last put the geometry: one coal query per pair, for when only a few are needed."""
        geometry, data = self._clearance_geometry, self._distance_data
        indices = np.asarray(indices)
        return np.array([pin.computeDistance(geometry, data, k).min_distance
                         for k in indices.tolist()]) + self._clearance_offset[indices]

    def keeping(self, margins: np.ndarray):
        """A sample check that also fails where a pair of ``moving_pairs`` comes closer
        than its margin (m, one per moving pair; 0 = the plain check): ``check(q_model)`` is
        True if in collision with the margins. Planning with it keeps paths off obstacles
        so that their certificates (motion/certified.py) take few steps; it guarantees
        nothing itself. The margins hold until the next call."""
        if self._margin_manager is None:
            self._margin_data = pin.GeometryData(self.geometry)
            for request in self._margin_data.collisionRequests:
                request.enable_contact = False
            self._margin_manager = pin.BroadPhaseManager_NaiveCollisionManager(
                self.owner.rooted.model, self.geometry, self._margin_data)
        requests = self._margin_data.collisionRequests
        for request, allowance in zip(requests, self.allowance):
            request.security_margin = -float(allowance)
        for k, margin in zip(self.moving_pairs, np.asarray(margins, float)):
            requests[k].security_margin = max(float(margin), 0.0) - float(self.allowance[k])
        model, data, manager = self.owner.rooted.model, self.data, self._margin_manager
        return lambda q_model: bool(pin.computeCollisions(model, data, manager, q_model, True))

    def in_collision(self, q_model: np.ndarray) -> bool:
        """True if any checked pair collides at ``q_model`` (model joint order)."""
        return bool(pin.computeCollisions(self.owner.rooted.model, self.data, self._broad_phase,
                                          q_model, True))

    def colliding_pairs(self, q_model: np.ndarray) -> list[tuple[str, str, str]]:
        """Every colliding pair at ``q_model``: (kind, name_a, name_b), kind "self" for
        robot self-collision, else "collision"."""
        pin.computeCollisions(self.owner.rooted.model, self.data, self.geometry,
                              self.geometry_data, q_model, False)
        found = []
        for k, (i, j) in enumerate(self.pairs):
            if self.geometry_data.collisionResults[k].isCollision():
                kind = "self" if self.kinds[i] == self.kinds[j] == "robot" else "collision"
                found.append((kind, self.names[i], self.names[j]))
        return found


def object_collides(scene: Scene, object_id: str, pose: pin.SE3,
                    others: dict[str, pin.SE3], allowed_penetration: float = 1e-3) -> bool:
    """Would ``object_id`` at ``pose`` (world) collide with the structure or with the other
    objects at ``others`` (world poses)? Touching is allowed, as for the robot."""
    return bool(_object_hits(scene, object_id, pose, others, allowed_penetration))


def _object_hits(scene: Scene, object_id: str, pose: pin.SE3, others: dict[str, pin.SE3],
                 allowed_penetration: float) -> list[str]:
    """What ``object_collides`` finds it in collision with: "body:id" or "object:id"."""
    shape = coal_shape(scene.objects[object_id].shape)
    request = coal.CollisionRequest()
    request.security_margin = -allowed_penetration
    placed = coal.Transform3s(pose.rotation, pose.translation)
    obstacles = [(f"body:{b.id}", coal_shape(b.shape), b.pose) for b in scene.bodies.values()]
    obstacles += [(f"object:{k}", coal_shape(scene.objects[k].shape), v)
                  for k, v in others.items() if k != object_id]
    hits = []
    for name, obstacle, where in obstacles:
        result = coal.CollisionResult()
        if coal.collide(shape, placed, obstacle, coal.Transform3s(where.rotation, where.translation),
                        request, result):
            hits.append(name)
    return hits


def start_collisions(scene: Scene, allowed_penetration: float = 1e-3) -> list[tuple[str, str]]:
    """The pairs in collision in the scene's initial state, by the rules planning uses:
    the robot (self-collision, and against the structure and the objects) as a
    ``CollisionContext`` checks every goal's start, then each object against the
    structure and the objects after it (``object_collides``). Contact is allowed, so the
    grounded end effector on its support and objects latched to theirs are not collisions.
    Names as in a context ("wm_l5", "body:servicer", "object:module_1"). One collision
    query for the robot; the self-pair exclusions are computed once per robot."""
    start = scene.initial
    rooted = scene.robot.rooted(start.grounded_end_effector)
    base = mating_frame(scene.supports[start.base_support].pose, start.base_rotation_index)
    poses = {object_id: scene.object_pose(object_id) for object_id in scene.objects}
    context = CollisionModel(rooted, scene, allowed_penetration).context(base, poses)
    found = [(a.split("#")[0], b.split("#")[0])
             for _, a, b in context.colliding_pairs(rooted.to_model(start.q))]
    ids = list(scene.objects)
    for k, object_id in enumerate(ids):
        later = {other: poses[other] for other in ids[k + 1:]}
        found += [(f"object:{object_id}", hit) for hit in
                  _object_hits(scene, object_id, poses[object_id], later, allowed_penetration)]
    return found
