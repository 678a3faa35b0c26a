"""Sky light: the sun, sky colour, clouds, fog and rain as the renderer draws them.

``SkyLight`` is the renderer's input; ``sky_params`` turns it into the flat float64 vector the
numba kernel reads (indices ``P_*``), so the kernel takes one array instead of twenty scalars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from geql.errors import ConfigError

# Layout of the parameter vector passed to the kernel.
P_LIGHT = 0  # 3: colour multiplier of lit surfaces
P_ZENITH = 3  # 3: sky colour straight up
P_HORIZON = 6  # 3: sky colour at the horizon, also the fog colour
P_SUN_DIR = 9  # 3: unit vector to the sun
P_SUN_COLOR = 12  # 3
P_MOON_COLOR = 15  # 3 (the moon sits opposite the sun)
P_CLOUD_COLOR = 18  # 3
P_FOG = 21  # extra fog density (weather)
P_RAIN = 22
P_CLOUDS = 23  # 1.0 draws the cloud layer
P_CLOUD_OFFSET = 24
P_VIEW_DISTANCE = 25
P_MIP_NEAR = 26  # distance where textures start fading to their mean colour
P_MIP_FAR = 27  # distance where only the mean colour is left
P_CLOUD_HEIGHT = 28
P_STARS = 29  # star brightness, 0 by day
N_PARAMS = 30

CLOUD_CELL = 12.0  # blocks per cloud-mask cell
CLOUD_MASK_SIZE = 64
# fastmath without nnan/ninf: the kernels use large finite sentinels, never inf or nan.
FASTMATH = {"nsz", "arcp", "contract", "afn"}

_DAY_ZENITH = np.array([92.0, 146.0, 240.0])
_DAY_HORIZON = np.array([178.0, 208.0, 250.0])
_NIGHT_ZENITH = np.array([4.0, 6.0, 18.0])
_NIGHT_HORIZON = np.array([18.0, 24.0, 52.0])
_DUSK_HORIZON = np.array([250.0, 150.0, 84.0])
_DAY_LIGHT = np.array([1.0, 1.0, 1.0])
# Night is moonlit, dim but readable as in Minecraft: the ambient light keeps about half the
# day's, bluish, so a midnight frame keeps at least a third of the key points the detector finds
# at noon (tested); darker nights left SIFT with almost nothing (4 of 200 key points).
_NIGHT_LIGHT = np.array([0.46, 0.50, 0.60])
_DUSK_LIGHT = np.array([1.0, 0.72, 0.5])
_RAIN_GREY = np.array([128.0, 132.0, 140.0])


@dataclass(frozen=True)
class SkyLight:
    """Time of day and weather as the renderer sees them.

    time_of_day : float in [0, 1): 0.0 sunrise, 0.25 noon, 0.5 sunset, 0.75 midnight.
    fog : float >= 0; 0 is clear air, larger values thicken the distance fog.
    rain : float in [0, 1]; darkens the scene, greys the sky and draws streaks.
    clouds : bool; draw the 2-D cloud layer.
    cloud_offset : float; eastward drift of the clouds (and the phase of the rain streaks).
    """

    time_of_day: float = 0.25
    fog: float = 0.0
    rain: float = 0.0
    clouds: bool = True
    cloud_offset: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_of_day) and 0.0 <= self.time_of_day < 1.0):
            raise ConfigError(f"time_of_day must be in [0, 1), got {self.time_of_day!r}")
        if not (math.isfinite(self.fog) and self.fog >= 0.0):
            raise ConfigError(f"fog must be a finite number >= 0, got {self.fog!r}")
        if not (math.isfinite(self.rain) and 0.0 <= self.rain <= 1.0):
            raise ConfigError(f"rain must be in [0, 1], got {self.rain!r}")
        if not math.isfinite(self.cloud_offset):
            raise ConfigError(f"cloud_offset must be finite, got {self.cloud_offset!r}")


def _smoothstep(a: float, b: float, x: float) -> float:
    f = min(max((x - a) / (b - a), 0.0), 1.0)
    return f * f * (3.0 - 2.0 * f)


def sun_direction(time_of_day: float) -> np.ndarray:
    """Unit vector towards the sun: rises in the east (+x), noon high in the south, sets west."""
    angle = 2.0 * math.pi * time_of_day
    v = np.array([math.cos(angle), -0.35 * math.sin(angle), math.sin(angle)])
    return v / np.linalg.norm(v)


def sky_params(sky: SkyLight, view_distance: float, cloud_height: float) -> np.ndarray:
    """The kernel's parameter vector for one frame (see the ``P_*`` indices)."""
    elevation = math.sin(2.0 * math.pi * sky.time_of_day)
    day = _smoothstep(-0.25, 0.3, elevation)
    dusk = math.exp(-((elevation / 0.22) ** 2))  # warm light when the sun is near the horizon

    light = _NIGHT_LIGHT + (_DAY_LIGHT - _NIGHT_LIGHT) * day
    light = light * (1.0 - 0.6 * dusk) + _DUSK_LIGHT * light * 0.6 * dusk
    zenith = _NIGHT_ZENITH + (_DAY_ZENITH - _NIGHT_ZENITH) * day
    horizon = _NIGHT_HORIZON + (_DAY_HORIZON - _NIGHT_HORIZON) * day
    horizon = horizon * (1.0 - 0.75 * dusk) + _DUSK_HORIZON * 0.75 * dusk
    cloud = np.array([250.0, 250.0, 250.0]) * (0.15 + 0.85 * day)
    cloud = cloud * (1.0 - 0.4 * dusk) + np.array([255.0, 180.0, 140.0]) * 0.4 * dusk

    # Rain greys the sky and dims everything under its clouds.
    wet = sky.rain
    zenith = zenith * (1.0 - 0.7 * wet) + _RAIN_GREY * (0.3 + 0.7 * day) * 0.7 * wet
    horizon = horizon * (1.0 - 0.7 * wet) + _RAIN_GREY * (0.3 + 0.7 * day) * 0.7 * wet
    cloud = cloud * (1.0 - 0.45 * wet)
    light = light * (1.0 - 0.4 * wet)

    p = np.zeros(N_PARAMS, dtype=np.float64)
    p[P_LIGHT : P_LIGHT + 3] = light
    p[P_ZENITH : P_ZENITH + 3] = zenith
    p[P_HORIZON : P_HORIZON + 3] = horizon
    p[P_SUN_DIR : P_SUN_DIR + 3] = sun_direction(sky.time_of_day)
    p[P_SUN_COLOR : P_SUN_COLOR + 3] = np.array([255.0, 244.0, 200.0]) * (1.0 - 0.8 * wet)
    p[P_MOON_COLOR : P_MOON_COLOR + 3] = np.array([215.0, 220.0, 235.0]) * (1.0 - 0.8 * wet)
    p[P_CLOUD_COLOR : P_CLOUD_COLOR + 3] = cloud
    p[P_FOG] = sky.fog
    p[P_RAIN] = wet
    p[P_CLOUDS] = 1.0 if sky.clouds else 0.0
    p[P_CLOUD_OFFSET] = sky.cloud_offset
    p[P_VIEW_DISTANCE] = view_distance
    p[P_MIP_NEAR] = 18.0
    p[P_MIP_FAR] = 56.0
    p[P_CLOUD_HEIGHT] = cloud_height
    p[P_STARS] = 1.0 - day
    return p


def make_cloud_mask(seed: int = 7) -> np.ndarray:
    """A tiling (64, 64) float32 mask of blocky clouds (1 = cloud), about a third covered."""
    rng = np.random.default_rng(seed)
    n = CLOUD_MASK_SIZE
    field = np.zeros((n, n))
    for cell, weight in ((16, 1.0), (8, 0.5), (4, 0.25)):
        coarse = rng.uniform(-1, 1, size=(n // cell, n // cell))
        field += weight * np.kron(coarse, np.ones((cell, cell)))
    # A small box blur rounds the blocky octaves into lumpy cloud outlines.
    blurred = sum(np.roll(np.roll(field, a, 0), b, 1) for a in (-2, 0, 2) for b in (-2, 0, 2))
    threshold = np.quantile(blurred, 0.67)
    return (blurred > threshold).astype(np.float32)


class Sky(NamedTuple):
    """The sky as the kernels read it (a numba record argument).

    Attributes
    ----------
    p : np.ndarray
        float64 (N_PARAMS,): the parameter vector of ``sky_params`` (indices ``P_*``).
    cloud_mask : np.ndarray
        float32 (CLOUD_MASK_SIZE, CLOUD_MASK_SIZE): cloud cover per cell, from
        ``make_cloud_mask``.
    """

    p: np.ndarray
    cloud_mask: np.ndarray


@njit(cache=True, fastmath=FASTMATH, inline="always")
def hash2(a: int, b: int) -> int:
    """A 32-bit integer hash of two ints (deterministic pattern source, no RNG state)."""
    h = (a * 374761393 + b * 668265263) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    return h ^ (h >> 16)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def sky_color(ox, oy, oz, dx, dy, dz, p, cloud_mask):
    """Colour of the sky seen along unit direction d from o: gradient, sun, moon, stars, clouds."""
    up = min(max(dz, 0.0), 1.0)
    w = np.sqrt(up)
    r = p[P_HORIZON] + (p[P_ZENITH] - p[P_HORIZON]) * w
    g = p[P_HORIZON + 1] + (p[P_ZENITH + 1] - p[P_HORIZON + 1]) * w
    b = p[P_HORIZON + 2] + (p[P_ZENITH + 2] - p[P_HORIZON + 2]) * w
    if dz > -0.02:
        c = dx * p[P_SUN_DIR] + dy * p[P_SUN_DIR + 1] + dz * p[P_SUN_DIR + 2]
        if c > 0.0 and p[P_SUN_DIR + 2] > -0.08:
            c2 = c * c
            c8 = c2 * c2 * c2 * c2
            glow = 0.35 * c8 * c8 * c8 * c8 * (1.0 - p[P_RAIN])
            r += glow * (p[P_SUN_COLOR] - r)
            g += glow * (p[P_SUN_COLOR + 1] - g)
            b += glow * (p[P_SUN_COLOR + 2] - b)
            if c > 0.9993:
                r, g, b = p[P_SUN_COLOR], p[P_SUN_COLOR + 1], p[P_SUN_COLOR + 2]
        elif c < -0.9995 and p[P_SUN_DIR + 2] < 0.08:
            r, g, b = p[P_MOON_COLOR], p[P_MOON_COLOR + 1], p[P_MOON_COLOR + 2]
        elif p[P_STARS] > 0.05 and dz > 0.05:
            if (
                hash2(
                    int(np.floor(dx * 400.0)) * 7919 + int(np.floor(dy * 400.0)),
                    int(np.floor(dz * 400.0)),
                )
                % 1000
                < 2
            ):
                s = 220.0 * p[P_STARS] * (1.0 - p[P_RAIN])
                r, g, b = max(r, s), max(g, s), max(b, s)
    if p[P_CLOUDS] > 0.5 and dz > 0.01 and oz < p[P_CLOUD_HEIGHT]:
        t = (p[P_CLOUD_HEIGHT] - oz) / dz
        cx = int(np.floor((ox + t * dx + p[P_CLOUD_OFFSET]) / CLOUD_CELL)) % CLOUD_MASK_SIZE
        cy = int(np.floor((oy + t * dy) / CLOUD_CELL)) % CLOUD_MASK_SIZE
        a = cloud_mask[cx, cy] * 0.9 * max(0.0, 1.0 - t / 900.0)
        r += a * (p[P_CLOUD_COLOR] - r)
        g += a * (p[P_CLOUD_COLOR + 1] - g)
        b += a * (p[P_CLOUD_COLOR + 2] - b)
    return r, g, b


@njit(cache=True, fastmath=FASTMATH, inline="always")
def fog_factor(t, p):
    """How much of the fog colour covers a surface at distance t (0 clear .. 1 hidden)."""
    vd = p[P_VIEW_DISTANCE]
    # Linear fog over the last third of the view hides the hard edge where rays stop.
    f = min(max((t - 0.66 * vd) / (0.34 * vd), 0.0), 1.0)
    density = p[P_FOG] + 0.3 * p[P_RAIN]
    if density > 0.0:
        f = 1.0 - (1.0 - f) * np.exp(-density * t / 24.0)
    return f


@njit(cache=True, fastmath=FASTMATH, inline="always")
def rain_streak(i, j, p):
    """Opacity of a rain streak over pixel (row i, column j): a fixed slanted dash pattern."""
    rain = p[P_RAIN]
    if rain <= 0.0:
        return 0.0
    lane = j + (i >> 2)  # slanted lanes: rain falls a little sideways
    h = hash2(lane, 17)
    if (h % 1000) >= int(rain * 220.0):
        return 0.0
    phase = (h >> 10) % 97 + int(np.floor(p[P_CLOUD_OFFSET] * 40.0))
    if (i + phase) % 37 < 7:
        return 0.35 * rain
    return 0.0
