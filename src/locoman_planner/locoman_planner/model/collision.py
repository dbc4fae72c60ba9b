"""Collision checking with coal, through Pinocchio's geometry model (the loop runs in C++).

A ``CollisionContext`` is built for one contact state: the robot rooted at its grounded end
effector, the base's world pose, where the objects are, and which one is held. It checks
robot self-collision, the robot against the structure and the objects, and the held object
against everything but the end effector holding it. Contact is allowed: SIs mate face to
face, so bodies may touch and may overlap by up to ``allowed_penetration`` (1 mm) without
counting as a collision.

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

from locoman_planner.model.robot import Robot, RootedModel
from locoman_planner.model.scene import Scene
from locoman_planner.model.state import Grasp
from locoman_planner.model.urdf import RobotTree, Shape


def coal_shape(shape: Shape):
    if shape.kind == "box":
        return coal.Box(*shape.dims)
    if shape.kind == "cylinder":
        return coal.Cylinder(*shape.dims)
    if shape.kind == "sphere":
        return coal.Sphere(shape.dims[0])
    raise ValueError(f"unsupported shape {shape.kind}")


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
        self._body_shapes = {b.id: coal_shape(b.shape) for b in scene.bodies.values()}
        self._object_shapes = {o.id: coal_shape(o.shape) for o in scene.objects.values()}
        excluded = excluded_self_pairs(scene.robot, allowed_penetration)
        n = len(self.robot_geometry)
        self.self_pairs = [(i, j) for i in range(n) for j in range(i + 1, n)
                           if (i, j) not in excluded]

    def context(self, base_pose: pin.SE3, object_poses: dict[str, pin.SE3],
                grasp: Grasp | None = None) -> CollisionContext:
        """Geometry for one contact state. ``base_pose``: world pose of the grounded SI;
        ``object_poses``: world poses of the objects not held."""
        return CollisionContext(self, base_pose, object_poses, grasp)


class CollisionContext:
    """Per contact state: geometry placed in the grounded SI's frame, and its scratch data."""

    def __init__(self, owner: CollisionModel, base_pose: pin.SE3,
                 object_poses: dict[str, pin.SE3], grasp: Grasp | None) -> None:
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
        held_index = None
        for obj in scene.objects.values():
            if grasp is not None and obj.id == grasp.object_id:
                ee = scene.robot.end_effectors[grasp.end_effector]
                frame = rooted.model.frames[rooted.frame_id(ee.interface_link)]
                held_index = len(self.names)
                add(f"object:{obj.id}", "held", frame.parentJoint, rooted.frame_id(ee.interface_link),
                    frame.placement * grasp.object_in_ee_si(scene), owner._object_shapes[obj.id])
            elif obj.id in object_poses:
                add(f"object:{obj.id}", "object", 0, 0, to_base * object_poses[obj.id],
                    owner._object_shapes[obj.id])
        robot_count = len(owner.robot_geometry)
        pairs = list(owner.self_pairs)
        statics = [k for k, kind in enumerate(self.kinds) if kind in ("body", "object")]
        pairs += [(i, k) for i in range(robot_count) for k in statics]
        if held_index is not None:
            holder = scene.robot.end_effectors[grasp.end_effector].link
            pairs += [(i, held_index) for i in range(robot_count)
                      if owner.robot_geometry[i][1].link != holder]
            pairs += [(k, held_index) for k in statics]
        for i, j in pairs:
            geometry.addCollisionPair(pin.CollisionPair(i, j))
        self.pairs = pairs
        self.geometry = geometry
        self.data = rooted.model.createData()
        self.geometry_data = pin.GeometryData(geometry)
        for request in self.geometry_data.collisionRequests:
            request.security_margin = -owner.allowed_penetration
            request.enable_contact = False
        # A broad phase skips the pairs whose bounding boxes are apart. Of coal's managers,
        # the naive one (every box against every box, then narrow phase where they meet) was
        # the fastest here: 2x on the demonstrator, 6x on the telescope, the same answers.
        self._broad_phase_data = pin.GeometryData(geometry)
        for request in self._broad_phase_data.collisionRequests:
            request.security_margin = -owner.allowed_penetration
            request.enable_contact = False
        self._broad_phase = pin.BroadPhaseManager_NaiveCollisionManager(
            rooted.model, geometry, self._broad_phase_data)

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
    shape = coal_shape(scene.objects[object_id].shape)
    request = coal.CollisionRequest()
    request.security_margin = -allowed_penetration
    placed = coal.Transform3s(pose.rotation, pose.translation)
    obstacles = [(coal_shape(b.shape), b.pose) for b in scene.bodies.values()]
    obstacles += [(coal_shape(scene.objects[k].shape), v) for k, v in others.items()
                  if k != object_id]
    for obstacle, where in obstacles:
        result = coal.CollisionResult()
        if coal.collide(shape, placed, obstacle, coal.Transform3s(where.rotation, where.translation),
                        request, result):
            return True
    return False
