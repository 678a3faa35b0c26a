"""Day/night cycle, drifting clouds and seeded weather changes of the voxel world.

Time of day lives in [0, 1): 0.0 sunrise, 0.25 noon, 0.5 sunset, 0.75 midnight, and advances by
``1 / day_length`` per step (Minecraft's 20-minute day at the paper's 2 actions per second is
2400 steps). The weather is a small Markov chain over ``clear``, ``rain`` and ``fog``: after each
step it changes with probability ``change_prob`` (drawn from the sky's own generator, so it is
reproducible), and the rain and fog intensities then ease towards the new targets over a few
dozen steps instead of jumping.
"""

from __future__ import annotations

import numpy as np

from geql.errors import ConfigError

WEATHER_TARGETS: dict[str, tuple[float, float]] = {
    # condition: (rain, fog) the intensities ease towards
    "clear": (0.0, 0.0),
    "rain": (1.0, 0.35),
    "fog": (0.0, 0.8),
}


class Weather:
    """Clock, clouds and weather (the camera turns them into the renderer's ``SkyLight``).

    Parameters
    ----------
    time_of_day : start time in [0, 1).
    day_length : steps per full day; must be positive.
    day_night : if False the clock stands still.
    weather : if False the sky stays clear.
    change_prob : per-step probability of a weather change, in [0, 1].
    cloud_speed : cloud drift in blocks per step.
    rng : the generator of weather changes (default: seeded with 0).
    """

    def __init__(
        self,
        time_of_day: float = 0.25,
        day_length: int = 2400,
        day_night: bool = True,
        weather: bool = True,
        change_prob: float = 1.0 / 400.0,
        cloud_speed: float = 0.05,
        rng: np.random.Generator | None = None,
    ) -> None:
        if int(day_length) <= 0:
            raise ConfigError(f"day_length must be a positive number of steps, got {day_length}")
        if not 0.0 <= change_prob <= 1.0:
            raise ConfigError(f"change_prob must be in [0, 1], got {change_prob}")
        self.time_of_day = float(time_of_day) % 1.0
        self.day_length = int(day_length)
        self.day_night = bool(day_night)
        self.weather = bool(weather)
        self.change_prob = float(change_prob)
        self.cloud_speed = float(cloud_speed)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.condition = "clear"
        self.rain = 0.0
        self.fog = 0.0
        self.cloud_offset = 0.0

    def step(self) -> None:
        """Advance one step: the clock, the clouds and possibly the weather."""
        if self.day_night:
            self.time_of_day = (self.time_of_day + 1.0 / self.day_length) % 1.0
        self.cloud_offset += self.cloud_speed
        if not self.weather:
            return
        if self.rng.random() < self.change_prob:
            others = [name for name in WEATHER_TARGETS if name != self.condition]
            self.condition = others[int(self.rng.integers(len(others)))]
        rain_target, fog_target = WEATHER_TARGETS[self.condition]
        self.rain = _ease(self.rain, rain_target)
        self.fog = _ease(self.fog, fog_target)

    def is_daytime(self) -> bool:
        """Whether the sun is up (between sunrise and sunset)."""
        return self.time_of_day < 0.5


def _ease(value: float, target: float, rate: float = 0.05) -> float:
    # A fixed step per tick makes a change take about twenty steps, like a shower rolling in.
    if abs(target - value) <= rate:
        return target
    return value + rate if target > value else value - rate
