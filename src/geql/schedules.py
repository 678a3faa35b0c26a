"""Decay schedules: the paper's ``v_t = v0 / (1 + c t)`` (section 4.1), with an optional floor."""

from __future__ import annotations

import math
from dataclasses import dataclass

from geql.errors import ConfigError


@dataclass(frozen=True)
class HarmonicSchedule:
    """``value(t) = max(minimum, initial / (1 + decay * t))`` for episode index ``t >= 0``.

    The paper uses ``epsilon_t = 0.4 / (1 + 0.04 t)`` and ``alpha_t = 0.15 / (1 + 0.04 t)`` with
    no floor; ``decay = 0`` is a constant.
    """

    initial: float
    decay: float = 0.04
    minimum: float = 0.0

    def __post_init__(self) -> None:
        for name in ("initial", "decay", "minimum"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"schedule {name} must be finite and >= 0, got {value}")
        if self.minimum > self.initial:
            raise ConfigError(
                f"schedule minimum {self.minimum} must not exceed its initial value {self.initial}"
            )

    def __call__(self, t: int) -> float:
        return max(self.minimum, self.initial / (1.0 + self.decay * t))
