"""A plan's contact states along its timeline, from its start and its latch commands.

A latch command at time T holds from the first time at or after T (to 1e-9 s). The
grounded end effector at a time is the one of the plan step that covers it; its support and
rotation index are what it is latched to then. Every latched pair is kept, so that a state
also says what else is latched (a trailing foot after a walk, a grasp not yet released
from its support, a mate between a modular robot's modules that a reconfiguration made).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoman_common.scene import Latch, Scene
from locoman_common.state import Grasp, ReplayError
from locoman_planner.contact.plan import LatchEvent


@dataclass(frozen=True)
class SampleState:
    """The contact state at one trajectory point."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    grasp: Grasp | None
    object_latches: tuple[tuple[str, Latch], ...]  # objects on supports: (object id, latch)
    latched: tuple[tuple[str, str, int], ...] = ()  # every latched pair (a, b, r), sorted
    further_grasps: tuple[Grasp, ...] = ()  # a second held object (dual-arm), as ContactState

    def grasps(self) -> tuple[Grasp, ...]:
        return () if self.grasp is None else (self.grasp, *self.further_grasps)


def replay_states(scene: Scene, start, events: list[LatchEvent],
                  steps: list[tuple[float, str]], t: np.ndarray,
                  latched: tuple[tuple[str, str, int], ...] = ()) -> list[SampleState]:
    """The contact state at every time of ``t`` (s), from ``start`` (a ContactState, with
    the pairs ``latched`` besides those it implies), the latch ``events`` (time order) and
    the plan steps' (start time, grounded end effector). Raises ReplayError when an event
    names an unknown SI or a grounding has no support."""
    ees = scene.robot.end_effectors
    owner = scene.interface_owner
    pairs: dict[frozenset, tuple[str, str, int]] = {}  # latched pairs, as (a, b, r)

    def add(a: str, b: str, r: int) -> None:
        pairs[frozenset((a, b))] = (a, b, r)

    add(start.grounded_end_effector, start.base_support, start.base_rotation_index)
    for latch in start.object_latches.values():
        add(latch.interface, latch.support, latch.rotation_index)
    for grasp in start.grasps():
        add(grasp.end_effector, grasp.interface, grasp.rotation_index)
    for a, b, r in latched:
        add(a, b, r)
    modules = scene.robot.config.modular.interfaces if scene.robot.config.modular else {}
    for event in events:
        for name in (event.interface_a, event.interface_b):
            if name not in ees and name not in owner and name not in scene.supports \
                    and name not in modules:
                raise ReplayError(f"the latch command at {event.time:.3f} s names {name!r}, "
                                 f"which is no SI of {scene.name} or of the robot")
    grounded = start.grounded_end_effector
    states: list[SampleState] = []
    next_event, next_step, memo = 0, 0, None
    for k, time in enumerate(t):
        changed = memo is None
        while next_event < len(events) and events[next_event].time <= time + 1e-9:
            e = events[next_event]
            if e.latch:
                add(e.interface_a, e.interface_b, e.rotation_index)
            else:
                pairs.pop(frozenset((e.interface_a, e.interface_b)), None)
            next_event += 1
            changed = True
        while next_step < len(steps) and steps[next_step][0] <= time + 1e-9:
            if steps[next_step][1] != grounded:
                grounded, changed = steps[next_step][1], True
            next_step += 1
        if changed:
            memo = _state(scene, grounded, pairs.values(), time)
        states.append(memo)
    return states


def _state(scene: Scene, grounded: str, pairs, time: float) -> SampleState:
    ees = scene.robot.end_effectors
    if grounded not in ees:
        raise ReplayError(f"at {time:.3f} s the plan grounds {grounded!r}, which is not an end "
                         f"effector of {scene.robot.name}")
    base = None
    on_support: dict[str, Latch] = {}
    held: dict[str, Grasp] = {}
    for a, b, r in pairs:
        ee, other = (a, b) if a in ees else (b, a) if b in ees else (None, None)
        if ee is not None:
            if other in scene.supports:
                if ee == grounded:
                    base = (other, r)
            else:
                obj = scene.interface_owner[other]
                held[obj] = Grasp(obj, ee, other, r)
            continue
        interface, support = (a, b) if b in scene.supports else (b, a)
        if support in scene.supports and interface in scene.interface_owner:
            on_support[scene.interface_owner[interface]] = Latch(interface, support, r)
    if base is None:
        raise ReplayError(f"at {time:.3f} s the grounded end effector {grounded} is latched to "
                         "no support")
    # An object latched to a support too is not carried yet (or any more).
    grasps = [g for obj, g in held.items() if obj not in on_support]
    return SampleState(grounded, base[0], base[1], grasps[0] if grasps else None,
                       tuple(sorted(on_support.items())), tuple(sorted(pairs)),
                       tuple(grasps[1:]))
