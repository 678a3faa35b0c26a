"""Decay schedules: the paper's ``v_t = v0 / (1 + c t)`` (section 4.1), with an optional floor."""

from __future__ import annotations

import math
from dataclasses import dataclass

from geql.config import Interval, hyper
from geql.errors import ConfigError

NON_NEGATIVE = Interval(0, None)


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


def _check_schedule(where: str, prefix: str, initial: float, minimum: float) -> None:
    if minimum > initial:
        raise ConfigError(
            f"{where}: {prefix}_min ({minimum:g}) must not exceed {prefix}0 ({initial:g})"
        )


@dataclass(frozen=True)
class StepSizeParams:
    """The step size ``alpha_t`` of an approximator that adds ``alpha_t`` times each update."""

    alpha0: float = hyper(
        0.15,
        "initial step size alpha_0",
        interval=Interval(0, 1, "right"),
        search=(0.02, 0.5),
        log=True,
    )
    alpha_decay: float = hyper(0.04, "harmonic decay of alpha per episode", interval=NON_NEGATIVE)
    alpha_min: float = hyper(0.0, "floor of alpha_t", interval=Interval(0, 1))

    def check(self, where: str) -> None:
        """Cross-field rule: the floor is not above the start."""
        _check_schedule(where, "alpha", self.alpha0, self.alpha_min)

    def alpha(self) -> HarmonicSchedule:
        """``alpha_t = max(alpha_min, alpha0 / (1 + alpha_decay t))``."""
        return HarmonicSchedule(self.alpha0, self.alpha_decay, self.alpha_min)


@dataclass(frozen=True)
class EpsilonParams:
    """The exploration rate ``epsilon_t`` of an epsilon-greedy explorer."""

    epsilon0: float = hyper(
        0.4, "initial exploration rate", interval=Interval(0, 1), search=(0.05, 1.0)
    )
    epsilon_decay: float = hyper(
        0.04,
        "harmonic decay of epsilon per episode",
        interval=NON_NEGATIVE,
        search=(0.001, 1.0),
        log=True,
    )
    epsilon_min: float = hyper(
        0.0, "floor of epsilon_t", interval=Interval(0, 1), search=(0.0, 0.05)
    )

    def check(self, where: str) -> None:
        """Cross-field rule: the floor is not above the start."""
        _check_schedule(where, "epsilon", self.epsilon0, self.epsilon_min)

    def epsilon(self) -> HarmonicSchedule:
        """``epsilon_t = max(epsilon_min, epsilon0 / (1 + epsilon_decay t))``."""
        return HarmonicSchedule(self.epsilon0, self.epsilon_decay, self.epsilon_min)
