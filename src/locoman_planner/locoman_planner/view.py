"""Looking at a scene: a text summary, and a picture of the robot standing in it (PNG).

Matplotlib draws offscreen (Agg), so no display is needed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_common.scene import Scene
from locoman_common.spatial import mating_frame
from locoman_common.urdf import Shape


@dataclass
class RobotPose:
    """Where the robot stands: grounded end effector, its support and rotation index, and
    the joint positions (physical order, rad)."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    q: np.ndarray

    @staticmethod
    def initial(scene: Scene) -> RobotPose:
        start = scene.initial
        return RobotPose(start.grounded_end_effector, start.base_support,
                         start.base_rotation_index, start.q.copy())


def describe_scene(scene: Scene, pose: RobotPose | None = None, drawn: bool = False) -> str:
    """Supports, objects, and what is latched to what in the initial state; with ``pose``,
    also that pose, labelled as the one drawn when ``drawn``."""
    robot = scene.robot
    lines = [f"scene {scene.name} ({scene.file.name}); robot {robot.name}; "
             f"gravity {np.round(scene.gravity, 4).tolist()} m/s^2",
             f"robot: {robot.nq} joints, {robot.total_mass:.2f} kg, end effectors "
             + ", ".join(f"{e.id} ({e.si_type}{'' if e.groundable else ', not groundable'})"
                         for e in robot.end_effectors.values())]
    lines.append(f"bodies ({len(scene.bodies)}):")
    for body in scene.bodies.values():
        lines.append(f"  {body.id:14} {body.shape.kind} {list(body.shape.dims)} at "
                     f"{np.round(body.pose.translation, 3).tolist()}")
    lines.append(f"supports ({len(scene.supports)}):")
    for support in scene.supports.values():
        normal = np.round(support.pose.rotation[:, 2], 3).tolist()
        occupant = scene.occupant(support.id) or "free"
        lines.append(f"  {support.id:14} on {support.body:10} at "
                     f"{np.round(support.pose.translation, 3).tolist()} normal {normal}: "
                     f"{occupant}")
    lines.append(f"objects ({len(scene.objects)}):")
    for obj in scene.objects.values():
        latch = scene.object_latches[obj.id]
        lines.append(f"  {obj.id:14} {obj.mass:.1f} kg, SIs {', '.join(obj.interfaces)}; "
                     f"{latch.interface} latched to {latch.support} (r = {latch.rotation_index})")
    lines.append("robot start: " + _pose_line(scene, RobotPose.initial(scene)))
    if pose is not None:
        label = "robot drawn" if drawn else "robot posed (not drawn)"
        lines.append(f"{label}: " + _pose_line(scene, pose))
    return "\n".join(lines)


def _pose_line(scene: Scene, pose: RobotPose) -> str:
    return (f"{pose.grounded_end_effector} latched to {pose.base_support} "
            f"(r = {pose.base_rotation_index}); q = "
            + ", ".join(f"{n}={v:.3f}" for n, v in zip(scene.robot.joint_names, pose.q)))


def _box_faces(size, placement: pin.SE3):
    half = np.asarray(size) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    world = (placement.rotation @ corners.T).T + placement.translation
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [world[f] for f in faces]


def _surface(shape: Shape, placement: pin.SE3, resolution: int = 14):
    """Grid points (x, y, z arrays) of a cylinder's side or a sphere, in world."""
    if shape.kind == "cylinder":
        r, h = shape.dims
        theta, z = np.meshgrid(np.linspace(0, 2 * np.pi, resolution), [-h / 2, h / 2])
        points = np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=-1)
    else:
        r = shape.dims[0]
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, resolution), np.linspace(0, np.pi, 8))
        points = np.stack([r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v),
                           r * np.cos(v)], axis=-1)
    world = points @ placement.rotation.T + placement.translation
    return world[..., 0], world[..., 1], world[..., 2]


def _draw_shape(axes, shape: Shape, placement: pin.SE3, color, alpha):
    # matplotlib is imported where it draws (here and in render_png): it takes seconds to
    # load, and only `locoman scene --png` draws.
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if shape.kind == "box":
        axes.add_collection3d(Poly3DCollection(_box_faces(shape.dims, placement), facecolor=color,
                                               edgecolor="k", linewidths=0.3, alpha=alpha))
    else:
        axes.plot_surface(*_surface(shape, placement), color=color, alpha=alpha, linewidth=0)


def render_png(scene: Scene, pose: RobotPose, path: Path, title: str = "") -> Path:
    """Draw the structure, supports, objects (at their initial latches) and the robot standing
    as ``pose`` says, from two viewpoints, into a PNG file."""
    # Heavy (seconds to load), and only this drawing needs it: imported here.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot = scene.robot
    rooted = robot.rooted(pose.grounded_end_effector)
    base = mating_frame(scene.supports[pose.base_support].pose, pose.base_rotation_index)
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(pose.q))
    ee_links = {e.link for e in robot.end_effectors.values()}
    robot_shapes = [(g.shape, base * data.oMi[g.joint_id] * g.placement,
                     "darkorange" if g.link in ee_links else "royalblue") for g in rooted.geometry]
    joints = [base.translation] + [(base * data.oMi[j]).translation
                                   for j in range(1, rooted.model.njoints)]
    points = np.array([s.pose.translation for s in scene.supports.values()]
                      + [placement.translation for _, placement, _ in robot_shapes])
    centre = (points.max(axis=0) + points.min(axis=0)) / 2
    radius = max(float((points.max(axis=0) - points.min(axis=0)).max()) / 2, 0.5) + 0.2
    figure = plt.figure(figsize=(14, 7))
    for view, (elevation, azimuth) in enumerate(((25, -60), (0, -90))):
        axes = figure.add_subplot(1, 2, view + 1, projection="3d")
        for body in scene.bodies.values():
            _draw_shape(axes, body.shape, body.pose, "lightgrey", 0.35)
        for support in scene.supports.values():
            p, n = support.pose.translation, support.pose.rotation[:, 2]
            colour = "red" if support.id == pose.base_support else "green"
            axes.quiver(*p, *(0.08 * n), color=colour, linewidth=1)
            axes.scatter(*p, color=colour, s=12)
            if view == 0 and len(scene.supports) <= 30:  # beyond that, labels hide the scene
                axes.text(*(p + 0.03 * n), support.id.split("/")[-1], fontsize=6)
        for obj in scene.objects.values():
            placement = scene.object_pose(obj.id)
            _draw_shape(axes, obj.shape, placement, "gold", 0.45)
            if view == 0:
                axes.text(*placement.translation, obj.id, fontsize=6)
        for shape, placement, colour in robot_shapes:
            _draw_shape(axes, shape, placement, colour, 0.9)
        for j in range(1, rooted.model.njoints):
            segment = np.array([joints[rooted.model.parents[j]], joints[j]])
            axes.plot(*segment.T, color="navy", linewidth=1.5)
        axes.set_xlim(centre[0] - radius, centre[0] + radius)
        axes.set_ylim(centre[1] - radius, centre[1] + radius)
        axes.set_zlim(centre[2] - radius, centre[2] + radius)
        axes.set_box_aspect((1, 1, 1))
        axes.view_init(elevation, azimuth)
        axes.set_xlabel("x [m]")
        axes.set_ylabel("y [m]")
        axes.set_zlabel("z [m]")
    figure.suptitle(title or f"{robot.name} in {scene.name}: {pose.grounded_end_effector} on "
                    f"{pose.base_support} (r = {pose.base_rotation_index})")
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path
