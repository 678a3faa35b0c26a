"""Decay schedules of the paper (section 4.1): ``v_t = v0 / (1 + c t)``."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HarmonicSchedule:
    """``value(t) = initial / (1 + decay * t)`` for episode index ``t >= 0``.

    The paper uses ``epsilon_t = 0.4 / (1 + 0.04 t)`` and ``alpha_t = 0.15 / (1 + 0.04 t)``.
    """

    initial: float
    decay: float = 0.04

    def __post_init__(self) -> None:
        if self.initial < 0:
            raise ValueError(f"schedule initial value must be >= 0, got {self.initial}")
        if self.decay < 0:
            raise ValueError(f"schedule decay must be >= 0, got {self.decay}")

    def __call__(self, t: int) -> float:
        return self.initial / (1.0 + self.decay * t)
