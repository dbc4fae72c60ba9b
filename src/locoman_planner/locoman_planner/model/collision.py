"""Collision checking with coal, through Pinocchio's geometry model (the loop runs in C++).

A ``CollisionContext`` is built for one contact state: the robot rooted at its grounded end
effector, the base's world pose, where the objects are, and which one is held. It checks
robot self-collision (bodies more than two joints apart), the robot against the structure
and the objects, and the held object against everything but the end effector holding it.
Contact is allowed: SIs mate face to face, so bodies may touch and may overlap by up to
``allowed_penetration`` (1 mm) without counting as a collision.
"""

from __future__ import annotations

from collections import deque

import coal
import numpy as np
import pinocchio as pin

from locoman_planner.model.robot import RootedModel
from locoman_planner.model.scene import Scene
from locoman_planner.model.state import Grasp
from locoman_planner.model.urdf import Shape


def coal_shape(shape: Shape):
    if shape.kind == "box":
        return coal.Box(*shape.dims)
    if shape.kind == "cylinder":
        return coal.Cylinder(*shape.dims)
    if shape.kind == "sphere":
        return coal.Sphere(shape.dims[0])
    raise ValueError(f"unsupported shape {shape.kind}")


def robot_link_distances(tree) -> dict[tuple[str, str], int]:
    """Number of revolute joints between each pair of links (links joined by fixed joints
    count as one body)."""
    neighbours: dict[str, list[tuple[str, int]]] = {name: [] for name in tree.links}
    for joint in tree.joints:
        weight = 0 if joint.kind == "fixed" else 1
        neighbours[joint.parent].append((joint.child, weight))
        neighbours[joint.child].append((joint.parent, weight))
    distances = {}
    for start in tree.links:
        best = {start: 0}
        queue = deque([start])
        while queue:  # 0-1 breadth-first search
            link = queue.popleft()
            for other, weight in neighbours[link]:
                d = best[link] + weight
                if other not in best or d < best[other]:
                    best[other] = d
                    (queue.appendleft if weight == 0 else queue.append)(other)
        for other, d in best.items():
            distances[(start, other)] = d
    return distances


class CollisionModel:
    """The collision geometry of one rooted robot model in one scene."""

    # Bodies two joints apart or fewer are not checked against each other: the compact
    # wrists keep them apart within the joint limits, and their primitives overlap at rest.
    MIN_SELF_JOINTS = 3

    def __init__(self, rooted: RootedModel, scene: Scene, allowed_penetration: float = 1e-3):
        self.rooted = rooted
        self.scene = scene
        self.allowed_penetration = allowed_penetration
        self.robot_geometry = [(f"{g.link}#{i}", g) for i, g in enumerate(rooted.geometry)]
        self._robot_shapes = [coal_shape(g.shape) for _, g in self.robot_geometry]
        self._body_shapes = {b.id: coal_shape(b.shape) for b in scene.bodies.values()}
        self._object_shapes = {o.id: coal_shape(o.shape) for o in scene.objects.values()}
        distances = robot_link_distances(scene.robot.tree)
        n = len(self.robot_geometry)
        self.self_pairs = [
            (i, j) for i in range(n) for j in range(i + 1, n)
            if distances[(self.robot_geometry[i][1].link, self.robot_geometry[j][1].link)]
            >= self.MIN_SELF_JOINTS]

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
