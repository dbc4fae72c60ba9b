"""The latch graph: which SI is latched to which, robot-structure, robot-object and
object-structure, and what follows from it.

Each SI belongs to an owner: the robot (its end effectors), an object, or the structure
(its supports). An object is fixed when a chain of latches that does not pass through the
robot ties it to the structure; it is carried when it is tied to the robot and not fixed;
otherwise it is unsupported (in gravity it falls, in microgravity it drifts). The robot is
grounded when it is tied to the structure.
"""

from __future__ import annotations

from locoman_common.scene import Scene

ROBOT, STRUCTURE = "#robot", "#structure"


class LatchGraph:
    def __init__(self, scene: Scene) -> None:
        self.owner: dict[str, str] = {ee: ROBOT for ee in scene.robot.end_effectors}
        self.owner.update({s: STRUCTURE for s in scene.supports})
        self.owner.update(scene.interface_owner)
        self.objects = list(scene.objects)
        self.mate: dict[str, tuple[str, int]] = {}  # SI -> (the SI latched to it, index)

    def latch(self, a: str, b: str, rotation_index: int) -> str | None:
        """Latch a to b; a sentence when that does not match the graph (nothing changes)."""
        for interface in (a, b):
            if interface in self.mate:
                return f"{interface} is already latched to {self.mate[interface][0]}."
        if self.owner[a] == self.owner[b]:
            what = {ROBOT: "the robot", STRUCTURE: "the structure"}.get(self.owner[a], self.owner[a])
            return f"{a} and {b} both belong to {what} and cannot latch to each other."
        self.mate[a] = (b, rotation_index)
        self.mate[b] = (a, rotation_index)
        return None

    def unlatch(self, a: str, b: str, rotation_index: int) -> str | None:
        """Unlatch a from b; a sentence when they are not latched so (nothing changes)."""
        if self.mate.get(a, ("",))[0] != b:
            held = self.mate.get(a)
            return (f"{a} is not latched to {b}" + (f" (it is latched to {held[0]})." if held
                                                     else " (it is not latched)."))
        if self.mate[a][1] != rotation_index:
            return (f"{a} is latched to {b} with rotation index {self.mate[a][1]}, not "
                    f"{rotation_index}.")
        del self.mate[a], self.mate[b]
        return None

    def _neighbours(self, owner: str) -> set[str]:
        return {self.owner[mate] for si, (mate, _) in self.mate.items() if self.owner[si] == owner}

    def _reach(self, start: str, through_robot: bool) -> set[str]:
        seen, frontier = {start}, [start]
        while frontier:
            owner = frontier.pop()
            if owner == ROBOT and not through_robot and owner != start:
                continue
            for other in self._neighbours(owner):
                if other not in seen:
                    seen.add(other)
                    frontier.append(other)
        return seen

    def fixed_objects(self) -> set[str]:
        """Objects tied to the structure by latches that do not pass through the robot."""
        return {o for o in self._reach(STRUCTURE, through_robot=False) if o in self.objects}

    def grounded(self) -> bool:
        return STRUCTURE in self._reach(ROBOT, through_robot=True)

    def carried(self) -> set[str]:
        fixed = self.fixed_objects()
        return {o for o in self._reach(ROBOT, through_robot=True)
                if o in self.objects and o not in fixed}

    def unsupported(self) -> list[str]:
        tied = self.fixed_objects() | self.carried()
        return [o for o in self.objects if o not in tied]

    def anchored_end_effectors(self) -> list[str]:
        """Robot SIs latched to a support or to a fixed object, in latch order."""
        fixed = self.fixed_objects() | {STRUCTURE}
        return [si for si, (mate, _) in self.mate.items()
                if self.owner[si] == ROBOT and self.owner[mate] in fixed]

    def robot_latches(self, object_id: str) -> list[str]:
        """The robot SIs latched directly to one of ``object_id``'s SIs, in latch order."""
        return [mate for si, (mate, _) in self.mate.items()
                if self.owner[si] == object_id and self.owner[mate] == ROBOT]

    def holder(self, object_id: str) -> str:
        """The robot SI through which a carried object hangs on the robot."""
        seen, frontier = {object_id}, [object_id]
        while frontier:
            owner = frontier.pop()
            for si, (mate, _) in self.mate.items():
                if self.owner[si] != owner:
                    continue
                if self.owner[mate] == ROBOT:
                    return mate
                if self.owner[mate] not in seen and self.owner[mate] != STRUCTURE:
                    seen.add(self.owner[mate])
                    frontier.append(self.owner[mate])
        raise KeyError(f"{object_id} is not carried")
