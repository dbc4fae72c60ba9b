"""The world after latch commands that change a modular robot's assembly (issue 26).

A latch command between two SIs of the robot's modules (a mount and an arm's base, say)
makes or breaks a mate. Once such commands are done, the robot is the modules that the
mates hold together with the module it stands on: it must be an assembly of the robot file,
with exactly those mates. Every other module is parked: one of its SIs latched to a support
(where a detach left it, or where it already was), its joints locked where they are. The
world's scene is then the scene file read again with that assembly and those parked
modules (model.scene.rearranged_scene), and the robot's joint positions are its new
assembly's: those it had and those of the modules it took back, as they were parked.
ROS-free. Units: rad.
"""

from __future__ import annotations

from collections.abc import Callable

from locoman_common.modules import assembly_of
from locoman_common.scene import Latch, ParkedModule, Scene
from locoman_common.state import ContactState, ReplayError
from locoman_planner.model.scene import rearranged_scene


def mates_after(scene: Scene, events: list, time: float
                ) -> dict[frozenset, int] | None:
    """The robot's mates (pairs of module SIs, with their rotation index) once ``events``
    (latch commands: contact.plan.LatchEvent) up to ``time`` (s) are done; None when none
    of them makes or breaks a mate."""
    modular = scene.robot.config.modular
    if modular is None:
        return None
    mates = {frozenset((m.a, m.b)): m.rotation_index
             for m in modular.assemblies[scene.robot.assembly].mates}
    changed = False
    for event in events:
        pair = frozenset((event.interface_a, event.interface_b))
        if event.time > time + 1e-9 or not pair <= set(modular.interfaces):
            continue
        changed = True
        if event.latch:
            mates[pair] = event.rotation_index
        else:
            mates.pop(pair, None)
    return mates if changed else None


def assembly_changes(scene: Scene, events: list,
                     grounded_at: Callable[[float], str]) -> list[tuple[float, str]]:
    """Each time (s) one of ``events`` makes or breaks a mate, with the robot's assembly
    after it (as ``reassembled`` finds it; "" when the robot file allows none), the robot
    standing on ``grounded_at(time)``. Empty for a plan that keeps its assembly."""
    modular = scene.robot.config.modular
    changes = []
    for event in events:
        mates = mates_after(scene, [event], event.time)
        if mates is None:
            continue
        done = mates_after(scene, [e for e in events if e.time <= event.time], event.time)
        module = modular.interfaces[grounded_at(event.time)].module
        assembly = assembly_of(modular, module, done)
        changes.append((event.time, assembly.id if assembly else ""))
    return changes


def reassembled(scene: Scene, contact: ContactState, latched: tuple[tuple[str, str, int], ...],
                mates: dict[frozenset, int]) -> tuple[Scene, ContactState,
                                                      tuple[tuple[str, str, int], ...]]:
    """The scene, contact state and latched pairs of a world whose robot (``contact``, in
    ``scene``'s assembly, with the pairs ``latched``) now has the ``mates``; ReplayError
    when they make no assembly of the robot file or leave a module on no support."""
    robot = scene.robot
    modular = robot.config.modular
    grounded_module = modular.interfaces[contact.grounded_end_effector].module
    assembly = assembly_of(modular, grounded_module, mates)
    if assembly is None:
        raise ReplayError(f"the latch commands leave {robot.name}'s module {grounded_module} "
                          "mated as no assembly of its robot file allows")
    if assembly.id == robot.assembly:
        return scene, contact, latched
    positions = dict(zip(robot.joint_names, (float(v) for v in contact.q)))
    joints_of = {m: {j.name for j in robot.full_tree.revolute_joints()
                     if j.child in modular.modules[m].links} for m in modular.modules}
    parked = {m: p for m, p in scene.parked.items() if m not in assembly.modules}
    for module in modular.assemblies[robot.assembly].modules:
        if module not in assembly.modules:
            parked[module] = ParkedModule(module, _parking(scene, module, latched),
                                          {j: positions[j] for j in sorted(joints_of[module])})
    for module in parked:
        for joint in joints_of[module]:
            positions.pop(joint, None)
    for module in assembly.modules:
        if module in scene.parked:
            positions.update(scene.parked[module].positions)
    off = {i.id for i in modular.interfaces.values() if i.module in parked}
    kept = tuple(pair for pair in latched if not {pair[0], pair[1]} & off
                 and not {pair[0], pair[1]} <= set(modular.interfaces))
    grounding = (contact.grounded_end_effector, contact.base_support,
                 contact.base_rotation_index)
    after = rearranged_scene(scene, assembly.id, tuple(parked.values()), grounding, positions,
                             contact.object_latches)
    moved = ContactState(contact.grounded_end_effector, contact.base_support,
                         contact.base_rotation_index,
                         after.robot.physical_vector(positions), contact.grasp,
                         dict(contact.object_latches), contact.further_grasps)
    return after, moved, kept


def _parking(scene: Scene, module: str, latched: tuple[tuple[str, str, int], ...]) -> Latch:
    """Where a module that leaves the robot stays: its one SI latched to a support."""
    modular = scene.robot.config.modular
    found = [Latch(si, support, r) for a, b, r in latched
             for si, support in ((a, b), (b, a))
             if si in modular.interfaces and modular.interfaces[si].module == module
             and support in scene.supports]
    if len(found) != 1:
        raise ReplayError(f"module {module} leaves the robot latched to "
                          f"{len(found) or 'no'} support{'s' if len(found) > 1 else ''}; a "
                          "parked module hangs from exactly one")
    return found[0]
