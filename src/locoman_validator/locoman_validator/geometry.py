"""The validator's own collision model: the URDF's collision primitives (read by
Pinocchio's parser onto the free-floating plant), the structure's bodies and the objects,
all placed in the world frame, checked with coal.

Self-collision is checked for every pair of robot primitives except those in contact in
every configuration, decided from the geometry: primitives that ride on one rigid body keep
their relative pose (they can never start or stop touching), and a pair whose relative pose
depends on joints is excluded only if it collides at every sample of those joints over
their ranges (a grid of 33 for one joint; 64 seeded samples and the home pose for more).
Touching is allowed up to ``penetration`` (SIs mate face to face).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from locoman_common.scene import Scene
from locoman_validator.plant import RobotPlant

GRID = 33
SAMPLES = 64


def _coal_shape(kind: str, dims: tuple[float, ...]):
    if kind == "box":
        return coal.Box(*dims)
    if kind == "cylinder":
        return coal.Cylinder(*dims)
    if kind == "sphere":
        return coal.Sphere(dims[0])
    raise ValueError(f"unsupported shape {kind}")


def _path_joints(model: pin.Model, a: int, b: int) -> tuple[int, ...]:
    """The joints (ids) whose motion changes the relative pose of joints a and b, the
    free-flyer excluded."""
    on_a, on_b = set(model.supports[a].tolist()), set(model.supports[b].tolist())
    return tuple(sorted(j for j in on_a ^ on_b if j > 1))


class RobotGeometry:
    """The robot's collision primitives and which of their pairs are checked."""

    def __init__(self, plant: RobotPlant, home: np.ndarray, penetration: float) -> None:
        self.plant = plant
        self.penetration = penetration
        self.model = pin.buildGeomFromUrdfString(plant.model, plant.source_text,
                                                 pin.GeometryType.COLLISION)
        frames = plant.model.frames
        self.links = [frames[g.parentFrame].name for g in self.model.geometryObjects]
        self.self_pairs = self._checked_pairs(home)

    def _checked_pairs(self, home: np.ndarray) -> list[tuple[int, int]]:
        model, objects = self.plant.model, self.model.geometryObjects
        n = len(objects)
        groups: dict[tuple[int, ...], list[tuple[int, int]]] = {}
        for i in range(n):
            for j in range(i + 1, n):
                joints = _path_joints(model, objects[i].parentJoint, objects[j].parentJoint)
                if joints:  # else one rigid body: never checked
                    groups.setdefault(joints, []).append((i, j))
        all_pairs = [pair for pairs in groups.values() for pair in pairs]
        geometry = pin.GeometryModel()
        for g in objects:
            geometry.addGeometryObject(g.copy())
        for i, j in all_pairs:
            geometry.addCollisionPair(pin.CollisionPair(i, j))
        geometry_data = pin.GeometryData(geometry)
        for request in geometry_data.collisionRequests:
            request.security_margin = -self.penetration
        data = model.createData()
        index = {pair: k for k, pair in enumerate(all_pairs)}
        rng = np.random.default_rng(0)
        home_q = self.plant.state(home, pin.SE3.Identity())
        checked = []
        for joints, pairs in groups.items():
            rows = [model.joints[j].idx_q for j in joints]
            low, high = model.lowerPositionLimit[rows], model.upperPositionLimit[rows]
            if len(joints) == 1:
                samples = np.linspace(low, high, GRID)
            else:
                samples = low + (high - low) * rng.random((SAMPLES, len(joints)))
                samples = np.vstack([samples, home_q[rows]])
            always = {pair: True for pair in pairs}
            for sample in samples:
                q = home_q.copy()
                q[rows] = sample
                pin.computeCollisions(model, data, geometry, geometry_data, q, False)
                for pair in pairs:
                    if always[pair] and not geometry_data.collisionResults[index[pair]].isCollision():
                        always[pair] = False
                if not any(always.values()):
                    break
            checked += [pair for pair in pairs if not always[pair]]
        return sorted(checked)


class GeometryContext:
    """The scene's collision geometry for one latch state: objects either fixed in the world
    or carried by an end effector."""

    def __init__(self, robot: RobotGeometry, scene: Scene, fixed: dict[str, pin.SE3],
                 carried: dict[str, tuple[str, pin.SE3]]) -> None:
        """``fixed``: world poses of the objects that do not move; ``carried``: object ->
        (holding end effector, object pose in its SI frame)."""
        plant = robot.plant
        geometry = pin.GeometryModel()
        self.names: list[str] = []
        self.kinds: list[str] = []
        for g, link in zip(robot.model.geometryObjects, robot.links):
            geometry.addGeometryObject(g.copy())
            self.names.append(link)
            self.kinds.append("robot")
        count = len(self.names)

        def add(name: str, kind: str, joint: int, frame: int, placement: pin.SE3, shape):
            geometry.addGeometryObject(pin.GeometryObject(name, joint, frame, placement, shape))
            self.names.append(name)
            self.kinds.append(kind)

        for body in scene.bodies.values():
            add(f"body:{body.id}", "static", 0, 0, body.pose,
                _coal_shape(body.shape.kind, body.shape.dims))
        holders = {}
        for object_id, obj in scene.objects.items():
            shape = _coal_shape(obj.shape.kind, obj.shape.dims)
            if object_id in carried:
                ee, in_si = carried[object_id]
                frame = plant.model.frames[plant.si_frame[ee]]
                holders[len(self.names)] = frame.parentJoint
                add(f"object:{object_id}", "carried", frame.parentJoint,
                    plant.si_frame[ee], frame.placement * in_si, shape)
            elif object_id in fixed:
                add(f"object:{object_id}", "static", 0, 0, fixed[object_id], shape)
        statics = [k for k, kind in enumerate(self.kinds) if kind == "static"]
        carried_ids = [k for k, kind in enumerate(self.kinds) if kind == "carried"]
        pairs = list(robot.self_pairs)
        pairs += [(i, k) for i in range(count) for k in statics]
        for k in carried_ids:
            # Not against the body that holds it: they mate.
            pairs += [(i, k) for i in range(count)
                      if robot.model.geometryObjects[i].parentJoint != holders[k]]
            pairs += [(s, k) for s in statics]
            pairs += [(c, k) for c in carried_ids if c < k]
        for i, j in pairs:
            geometry.addCollisionPair(pin.CollisionPair(i, j))
        self.pairs = pairs
        end_effector_links = {ee.link for ee in scene.robot.end_effectors.values()}
        arm = {k for k, name in enumerate(self.names)
               if self.kinds[k] == "robot" and name not in end_effector_links}
        self._clearance_pairs = [k for k, (i, j) in enumerate(pairs)
                                 if (i in arm and self.kinds[j] == "static")
                                 or (j in arm and self.kinds[i] == "static")]
        self.geometry = geometry
        self.model = plant.model
        self.data = plant.model.createData()
        self.geometry_data = pin.GeometryData(geometry)
        broad_data = pin.GeometryData(geometry)
        for data in (self.geometry_data, broad_data):
            for request in data.collisionRequests:
                request.security_margin = -robot.penetration
        # The broad phase skips the pairs whose bounding boxes are apart.
        self._broad_phase = pin.BroadPhaseManager_NaiveCollisionManager(plant.model, geometry,
                                                                        broad_data)

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str, bool]]:
        """Every pair that intersects at ``q``: (name, name, self-collision?)."""
        if not pin.computeCollisions(self.model, self.data, self._broad_phase, q, True):
            return []
        pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data, q, False)
        found = []
        for k, (i, j) in enumerate(self.pairs):
            if self.geometry_data.collisionResults[k].isCollision():
                found.append((self.names[i], self.names[j],
                              self.kinds[i] == self.kinds[j] == "robot"))
        return found

    def clearance(self, q: np.ndarray) -> tuple[float, str]:
        """The arm's clearance at ``q``: the smallest distance (m) between the robot's links
        other than its end effectors (which touch what they latch to) and the structure or
        the objects that are not carried; and the pair."""
        if not self._clearance_pairs:
            return float("inf"), ""
        pin.computeDistances(self.model, self.data, self.geometry, self.geometry_data, q)
        results = self.geometry_data.distanceResults
        k = min(self._clearance_pairs, key=lambda k: results[k].min_distance)
        i, j = self.pairs[k]
        return float(results[k].min_distance), f"{self.names[i]}|{self.names[j]}"
