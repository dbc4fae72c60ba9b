"""The argparse types of `locoman`'s numeric options: each refuses, in one line naming it,
a value that is not a finite number within its range."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def number(kind: type, low: float, high: float, what: str) -> Callable[[str], float]:
    """An argparse type: a finite number of ``kind`` within [low, high]."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"{text} is not {what}")
        return value
    parse.__name__ = what
    return parse


UINT32_MAX = (1 << 32) - 1
SEED = number(int, 0, UINT32_MAX, f"an integer 0..{UINT32_MAX}")
COUNT = number(int, 0, UINT32_MAX, "an integer >= 0")
BUDGET = number(float, 0.0, math.inf, "a finite number of seconds >= 0")
WAIT = number(float, 1e-3, math.inf, "a finite number of seconds > 0")
MARGIN = number(float, 0.0, 0.4999999, "a fraction in [0, 0.5)")
