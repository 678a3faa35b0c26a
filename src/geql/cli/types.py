"""argparse types that refuse bad numbers with argparse's one-line error (exit 2).

Every count has an upper bound far beyond any real use, so a typo such as ``-n 1000000000000``
fails at once instead of allocating terabytes or running forever.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable

MAX_EPISODES = 100_000_000
MAX_STEPS = 10_000_000_000
MAX_SEED = 2**63 - 1


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """An argparse type for whole numbers in ``[low, high]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        if value > high:
            raise argparse.ArgumentTypeError(f"must be at most {high:,}, got {value:,}")
        return value

    parse.__name__ = "whole number"
    return parse


def bounded_float(low: float, high: float) -> Callable[[str], float]:
    """An argparse type for finite numbers in ``[low, high]``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be a number from {low:g} to {high:g}, got {text}"
            )
        return value

    parse.__name__ = "number"
    return parse


def json_object(text: str) -> dict:
    """An argparse type for a JSON object (keyword arguments such as an agent's settings)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"expected a JSON object: {error}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


json_object.__name__ = "JSON object"

positive_int = bounded_int(1, MAX_EPISODES)
non_negative_int = bounded_int(0, MAX_EPISODES)
seed_int = bounded_int(0, MAX_SEED)
step_count = bounded_int(1, MAX_STEPS)
