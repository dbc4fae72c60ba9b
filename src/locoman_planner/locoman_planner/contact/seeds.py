"""Seeds of the sub-problems of a goal: every search, path and IK draw of a plan gets a seed
of its own, derived from the goal's seed and what it plans, so that the same goal plans the
same in every run."""

from __future__ import annotations

import zlib


def seed_for(seed: int, *parts: str) -> int:
    """A seed of its own for each sub-problem, the same in every run (not Python's hash)."""
    return zlib.crc32(":".join([str(seed), *parts]).encode()) & 0x7FFFFFFF
