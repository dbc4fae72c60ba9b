"""The scene as visualization_msgs/MarkerArray data: the structure's bodies, the supports (a
thin disc on each SI face, four marks at its rotation-index positions, a label) and the
objects (in their own tf frames, frame-locked, so they move with the hand). Plain dicts in
the message's field layout, for the bag's CDR encoder. Sizes in m; colours RGBA 0..1.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from locoman_common.spatial import mating_frame
from locoman_planner.report.bag_tf import object_frame
from locoman_planner.report.data import MARK_RADIUS
from locoman_planner.report.timeline import pose7

if TYPE_CHECKING:
    from locoman_common.scene import Scene, Support
    from locoman_common.urdf import Shape

CUBE, SPHERE, CYLINDER, TEXT_VIEW_FACING = 1, 2, 3, 9

BODY_COLOUR = (0.75, 0.75, 0.78, 0.5)
SUPPORT_COLOUR = (0.2, 0.7, 0.3, 0.9)
MARK_COLOURS = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.1, 0.1, 1.0), (0.1, 0.1, 0.1, 1.0),
                (0.1, 0.1, 0.1, 1.0))  # rotation index 1 in red
OBJECT_COLOUR = (0.95, 0.75, 0.1, 0.9)
TEXT_COLOUR = (1.0, 1.0, 1.0, 1.0)


def _pose(pose: np.ndarray) -> dict:
    x, y, z, qx, qy, qz, qw = (float(v) for v in pose)
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def _colour(rgba) -> dict:
    return dict(zip("rgba", (float(c) for c in rgba)))


def _shape_marker(shape: Shape) -> tuple[int, dict]:
    """Marker type and scale of a scene shape (boxes full sizes, cylinders along z)."""
    if shape.kind == "box":
        return CUBE, dict(zip("xyz", (float(d) for d in shape.dims)))
    if shape.kind == "cylinder":
        radius, length = shape.dims
        return CYLINDER, {"x": 2 * radius, "y": 2 * radius, "z": float(length)}
    return SPHERE, {"x": 2 * shape.dims[0], "y": 2 * shape.dims[0], "z": 2 * shape.dims[0]}


def _marker(stamp: dict, frame: str, ns: str, marker_id: int, kind: int, pose: np.ndarray,
            scale: dict, colour, text: str = "", frame_locked: bool = False) -> dict:
    return {"header": {"stamp": stamp, "frame_id": frame}, "ns": ns, "id": marker_id,
            "type": kind, "action": 0, "pose": _pose(pose), "scale": scale,
            "color": _colour(colour), "frame_locked": frame_locked, "text": text}


def _at(h: np.ndarray, offset) -> np.ndarray:
    """The pose of ``h`` moved by ``offset`` (m) along its own axes."""
    moved = h.copy()
    moved[:3, 3] = h[:3, :3] @ np.asarray(offset, float) + h[:3, 3]
    return pose7(moved)


def rotation_marks(support: Support) -> list[np.ndarray]:
    """The world positions (m) of a support's four rotation-index marks, where the HTML
    report draws them: mark r where an SI latched with rotation index r has its x axis,
    MARK_RADIUS from the centre."""
    return [mating_frame(support.pose, r).act(np.array([MARK_RADIUS, 0.0, 0.0]))
            for r in (1, 2, 3, 4)]


def scene_markers(scene: Scene, stamp: dict, disc_radius: float, disc_thickness: float) -> dict:
    """The MarkerArray of ``scene`` at ``stamp`` ({sec, nanosec})."""
    world = scene.frame_id
    markers = []
    for i, body in enumerate(scene.bodies.values()):
        kind, scale = _shape_marker(body.shape)
        markers.append(_marker(stamp, world, "bodies", i, kind,
                               pose7(np.asarray(body.pose.homogeneous)), scale, BODY_COLOUR))
    for i, support in enumerate(scene.supports.values()):
        h = np.asarray(support.pose.homogeneous)
        # the disc's top face is the SI's face (z = 0), so it never hides what latches there
        markers.append(_marker(stamp, world, "supports", i, CYLINDER,
                               _at(h, (0, 0, -disc_thickness / 2)),
                               {"x": 2 * disc_radius, "y": 2 * disc_radius, "z": disc_thickness},
                               SUPPORT_COLOUR))
        mark = 0.2 * disc_radius
        for r, point in enumerate(rotation_marks(support)):
            place = np.eye(4)
            place[:3, 3] = point
            markers.append(_marker(stamp, world, "rotation_marks", 4 * i + r, SPHERE,
                                   pose7(place), {"x": mark, "y": mark, "z": mark},
                                   MARK_COLOURS[r]))
        markers.append(_marker(stamp, world, "support_labels", i, TEXT_VIEW_FACING,
                               _at(h, (0, 0, 2 * disc_radius)), {"x": 0, "y": 0, "z": 0.04},
                               TEXT_COLOUR, text=support.id))
    for i, obj in enumerate(scene.objects.values()):
        kind, scale = _shape_marker(obj.shape)
        markers.append(_marker(stamp, object_frame(obj.id), "objects", i, kind,
                               np.array([0, 0, 0, 0, 0, 0, 1.0]), scale, OBJECT_COLOUR,
                               frame_locked=True))
        markers.append(_marker(stamp, object_frame(obj.id), "object_labels", i,
                               TEXT_VIEW_FACING, np.array([0, 0, 0, 0, 0, 0, 1.0]),
                               {"x": 0, "y": 0, "z": 0.04}, TEXT_COLOUR, text=obj.id,
                               frame_locked=True))
    return {"markers": markers}
