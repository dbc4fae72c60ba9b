"""The world state: the scene as it is now, which plans executed one after another change.

It holds the robot's grounding and joint positions, every latched pair of SIs (the
grounded foot, a trailing foot still latched after a walk, a grasp) and where each object
is latched. It starts from the scene file's initial state and changes only when a plan is
executed (to the plan's state where it ended or stopped) or an operator sets it; each change
counts one revision. ROS-free: the executor node owns one and publishes it.
Units: rad; times in s from a plan's start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoman_common.scene import Scene
from locoman_common.state import ContactState
from locoman_planner.contact.plan import LatchEvent
from locoman_planner.contact.replay import replay_states
from locoman_planner.model.reassembly import mates_after, reassembled

JOINT_TOLERANCE = 1e-6  # rad: a plan's start matches the world within this (its own rounding)


@dataclass(frozen=True)
class WorldState:
    """``contact``: the robot's grounding, joints, grasp and the objects' latches;
    ``latched``: every latched pair (a, b, rotation index), sorted; ``revision``: how many
    times the world has changed since the scene file; ``rearranged``: the scene as a
    reconfiguration left it (a modular robot's assembly and parked modules;
    model.reassembly), None while it is the scene file's."""
    contact: ContactState
    latched: tuple[tuple[str, str, int], ...]
    revision: int = 0
    rearranged: Scene | None = None

    @staticmethod
    def initial(scene: Scene) -> WorldState:
        contact = ContactState.initial(scene)
        return WorldState(contact, contact.latched_pairs())

    def scene(self, file_scene: Scene) -> Scene:
        """The scene the robot is in now: the scene file's (``file_scene``), or the one a
        reconfiguration left."""
        return self.rearranged or file_scene

    def at(self, scene: Scene, events: list[LatchEvent], steps: list[tuple[float, str]],
           time: float, q: np.ndarray) -> WorldState:
        """The world once a plan that starts here (in ``scene``, this world's) has run to
        ``time`` (s) with the robot at joint positions ``q`` (physical order): its latch
        ``events`` up to ``time`` done, grounded as its ``steps`` ((start time, grounded end
        effector)) say, in the assembly its latch commands leave. Raises
        contact.replay.ReplayError when the plan does not fit the scene."""
        # A parked module's latch is the scene's, not the world's; it is replayed too, for
        # an attach to keep it (the module's SI stays latched: a foot of the robot then).
        parked = tuple((p.latch.interface, p.latch.support, p.latch.rotation_index)
                       for p in scene.parked.values())
        state = replay_states(scene, self.contact, events, steps, np.array([time]),
                              self.latched + parked)[0]
        contact = ContactState(state.grounded_end_effector, state.base_support,
                               state.base_rotation_index, np.array(q, dtype=float),
                               state.grasp, dict(state.object_latches), state.further_grasps)
        mates = mates_after(scene, events, time)
        if mates is None:
            return WorldState(contact, tuple(x for x in state.latched if x not in parked),
                              self.revision + 1, self.rearranged)
        after, contact, latched = reassembled(scene, contact, state.latched, mates)
        return WorldState(contact, latched, self.revision + 1,
                          self.rearranged if after is scene else after)

    def after(self, scene: Scene, events: list[LatchEvent], steps: list[tuple[float, str]],
              duration: float, end: ContactState) -> WorldState:
        """The world once a plan that starts here has run to its end (``duration`` s), with
        the robot in the plan's ``end`` state: grounded as ``end`` says (after a walk both
        feet are latched, and the planner counts the one that latched last as grounded),
        with every latched pair its latch commands leave."""
        return self.at(scene, events, list(steps) + [(duration, end.grounded_end_effector)],
                       duration, end.q)

    def difference(self, start: ContactState, tolerance: float = JOINT_TOLERANCE,
                   latched: tuple[tuple[str, str, int], ...] = ()) -> str:
        """How ``start`` (a plan's or a goal's start) differs from this world, as a sentence
        naming the first difference; "" when it matches (joints within ``tolerance`` rad).
        ``latched``: the start's latched pairs, when it records them (TaskPlan.start_latched),
        compared with the world's too (a foot the plan takes as latched, or as free)."""
        now = self.contact
        if (start.grounded_end_effector, start.base_support, start.base_rotation_index) != \
                (now.grounded_end_effector, now.base_support, now.base_rotation_index):
            return (f"The start stands {start.grounded_end_effector} on {start.base_support} "
                    f"(r = {start.base_rotation_index}), but the robot stands "
                    f"{now.grounded_end_effector} on {now.base_support} "
                    f"(r = {now.base_rotation_index}).")
        if start.grasps() != now.grasps():
            return f"The start has {_held(start.grasps())}, the robot has {_held(now.grasps())}."
        for object_id in sorted(set(start.object_latches) | set(now.object_latches)):
            a, b = start.object_latches.get(object_id), now.object_latches.get(object_id)
            if a != b:
                return f"The start has {object_id} {_where(a)}, but it is {_where(b)} now."
        if latched and tuple(sorted(latched)) != self.latched:
            extra = sorted(set(latched) - set(self.latched))
            missing = sorted(set(self.latched) - set(latched))
            return ("The start has " + (f"{_pair(extra[0])} latched, which the robot has not"
                                        if extra else f"{_pair(missing[0])} unlatched, but "
                                        "the robot has it latched") + ".")
        if len(start.q) != len(now.q):
            return (f"The start has {len(start.q)} joints, the robot {len(now.q)}: it is for "
                    "another assembly.")
        gap = np.abs(np.asarray(start.q, dtype=float) - now.q)
        if gap.size and gap.max() > tolerance:
            i = int(np.argmax(gap))
            return (f"The start's joint {i} is at {start.q[i]:.6f} rad, the robot's at "
                    f"{now.q[i]:.6f} rad ({gap[i]:.2g} rad apart, more than {tolerance:g}).")
        return ""


def _pair(pair: tuple[str, str, int]) -> str:
    return f"{pair[0]} on {pair[1]} (r = {pair[2]})"


def _held(grasps) -> str:
    return " and ".join(f"{g.end_effector} holding {g.object_id}" for g in grasps) \
        or "nothing held"


def _where(latch) -> str:
    return f"on {latch.support} (r = {latch.rotation_index})" if latch else "held"
