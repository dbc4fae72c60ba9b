"""Scene files read for planning: the scene (``locoman_common.scene``) with the planner's
robot, whose models are rooted at each end effector, and its start checked free of
collisions.
"""

from __future__ import annotations

from pathlib import Path

from locoman_common.config import ConfigError
from locoman_common.scene import Latch, ParkedModule, Scene, read_scene, rearranged
from locoman_planner.model.collision import start_collisions
from locoman_planner.model.robot import Robot


def load_scene(path: Path | str, check_start: bool = True) -> Scene:
    """Read and check a scene file, and the robot configuration it names. The initial
    state must be within the joint limits and, unless ``check_start`` is False (to draw a
    broken scene, say), free of collisions."""
    scene = read_scene(path, Robot)
    # The check every goal's start gets, made once at load: a scene that cannot start
    # would fail every goal.
    problem = start_problem(scene) if check_start else ""
    if problem:
        raise ConfigError(f"{scene.file}: {problem}")
    return scene


def rearranged_scene(scene: Scene, assembly: str, parked_modules: tuple[ParkedModule, ...],
                     grounding: tuple[str, str, int], positions: dict[str, float],
                     object_latches: dict[str, Latch]) -> Scene:
    """``scene`` as a reconfiguration left it (``locoman_common.scene.rearranged``), with
    the planner's robot."""
    return rearranged(scene, assembly, parked_modules, grounding, positions, object_latches,
                      Robot)


def start_problem(scene: Scene) -> str:
    """What is wrong with the initial state, naming the first colliding pair; "" if it is
    free."""
    hits = start_collisions(scene)
    if not hits:
        return ""
    (a, b), more = hits[0], len(hits) - 1
    kind = "self-collision" if ":" not in a and ":" not in b else "collision"
    return (f"initial_state: the start is in {kind}: {a} with {b}"
            + (f" (and {more} more pair{'s' if more > 1 else ''})" if more else "")
            + "; change initial_state.joint_positions, the base, or the objects' latches")
