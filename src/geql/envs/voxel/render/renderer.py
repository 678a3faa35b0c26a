"""First-person renderer of the voxel world.

Two methods draw the same picture. ``"columns"`` (the default, ``columns.py``) walks one 2-D DDA
per screen column, which is exact for a level camera; a pitched camera is drawn by rendering a
level view that covers the pitched frustum and resampling it through the rotation's homography
(nearest pixel), so each output pixel is the level ray within half a pixel of its own ray. Very
steep pitches (where that level view would be huge) fall back to ``"raycast"`` (``raycast.py``):
one ray per pixel, the original reference path, correct for any pitch but several times slower.
``views.py`` holds the screen layouts, ``layers.py`` what is drawn after the terrain walk.

Rendering is a pure function of the inputs; a ``Renderer`` only caches tables derived from its
arguments (per screen, per sky state, per block array shape) and reuses scratch buffers, so one
instance should not be shared between threads.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from geql.envs.voxel.render import columns, layers
from geql.envs.voxel.render.columns import ColumnRays, ColumnWorld, LitTables
from geql.envs.voxel.render.raycast import (
    FACE_SHADE,
    SKIN,
    Rays,
    Surfaces,
    raycast_columns,
    raycast_parallel,
)
from geql.envs.voxel.render.raymarch import (
    KIND_AIR,
    KIND_CUTOUT,
    KIND_LIQUID,
    KIND_OPAQUE,
    TILE_SHIFT,
    World,
)
from geql.envs.voxel.render.raymarch import heightmaps as tile_heightmaps
from geql.envs.voxel.render.skylight import (
    P_CLOUD_OFFSET,
    P_LIGHT,
    P_MIP_FAR,
    P_MIP_NEAR,
    P_RAIN,
    Sky,
    SkyLight,
    make_cloud_mask,
    sky_params,
)
from geql.envs.voxel.render.textures import make_atlas
from geql.envs.voxel.render.views import Screen, level_screen, pitched_screen
from geql.envs.voxel.sim.blocks import LIQUID, N_BLOCK_TYPES, OPAQUE, Block
from geql.errors import ConfigError

__all__ = ["Renderer", "SkyLight", "camera_directions"]

METHODS = ("columns", "raycast")
_DIRECTION_CACHE_SIZE = 64
_SCREEN_CACHE_SIZE = 16
_CLEAR_SKY = SkyLight()
_WATER = int(Block.WATER)
_N_IDS = 256  # every uint8 id gets a table entry, so unknown ids cannot index out of bounds


class _FrameTables:
    """Everything one sky state fixes: the parameter vector, lit texels, fog, rain lanes.

    ``sky`` and ``lit`` hold them as the column kernels' ``Sky`` and ``LitTables`` records.
    """

    def __init__(
        self, renderer: Renderer, sky: SkyLight, previous: _FrameTables | None = None
    ) -> None:
        vd = renderer.view_distance
        p = sky_params(sky, vd, renderer.cloud_height)
        p[P_MIP_NEAR], p[P_MIP_FAR] = renderer._mip
        self.p = p
        # The clock moves every step, but the light is constant most of the day and night, and
        # fog and rain change rarely: reuse what the previous frame's tables already hold.
        self.light = p[P_LIGHT : P_LIGHT + 3].astype(np.float32)
        if previous is not None and np.array_equal(previous.light, self.light):
            self.texl, self.meanl = previous.texl, previous.meanl
            self.wtex, self.wdark, self.skin = previous.wtex, previous.wdark, previous.skin
        else:
            light = self.light
            self.texl = renderer._tex_shaded * light
            self.meanl = renderer._mean_shaded * light
            self.wtex = renderer._water_tex * light
            self.wdark = 0.6 * renderer._mean[_WATER, 0].astype(np.float64) * light
            self.skin = np.array(SKIN) * p[P_LIGHT : P_LIGHT + 3]
        self.weather = (sky.fog, sky.rain, sky.cloud_offset if sky.rain > 0.0 else 0.0)
        if previous is not None and previous.weather == self.weather:
            self.fog, self.lane_on, self.lane_phase = (
                previous.fog,
                previous.lane_on,
                previous.lane_phase,
            )
        else:
            t = (np.arange(columns.N_FOG) + 0.5) * (vd / columns.N_FOG)
            fog = np.clip((t - 0.66 * vd) / (0.34 * vd), 0.0, 1.0)
            density = sky.fog + 0.3 * sky.rain
            if density > 0.0:
                fog = 1.0 - (1.0 - fog) * np.exp(-density * t / 24.0)
            self.fog = fog
            n_lanes = renderer.width + (renderer.height >> 2) + 1
            self.lane_on = np.zeros(n_lanes, dtype=np.uint8)
            self.lane_phase = np.zeros(n_lanes, dtype=np.int64)
            if p[P_RAIN] > 0.0:
                layers.rain_lanes(p[P_RAIN], p[P_CLOUD_OFFSET], self.lane_on, self.lane_phase)
        # The records the column kernels take.
        self.sky = Sky(p, renderer._cloud_mask)
        self.lit = LitTables(
            self.texl,
            self.meanl,
            self.wtex,
            self.wdark,
            renderer._mip_lut,
            self.fog,
            renderer._walpha,
        )


def _block_tables(atlas: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-id lookup tables of size 256: kind, hole mask, float texels, mean colour per face."""
    kind = np.full(_N_IDS, KIND_OPAQUE, dtype=np.uint8)
    kind[0] = KIND_AIR
    for block in range(1, N_BLOCK_TYPES):
        if LIQUID[block]:
            kind[block] = KIND_LIQUID
        elif not OPAQUE[block]:
            kind[block] = KIND_CUTOUT
    # Ids the atlas does not know are drawn as a loud magenta checker, so bugs show.
    rows, cols = np.mgrid[0:16, 0:16]
    checker = np.where(((rows // 4 + cols // 4) % 2)[..., None] == 0, [255, 0, 255], [40, 0, 40])
    texels = np.broadcast_to(checker.astype(np.float32), (_N_IDS, 3, 16, 16, 3)).copy()
    texels[: atlas.shape[0]] = atlas
    holes = np.zeros((_N_IDS, 3, 16, 16), dtype=np.bool_)
    holes[: atlas.shape[0]] = (
        np.all(atlas == 0, axis=-1) & (kind[: atlas.shape[0]] == KIND_CUTOUT)[:, None, None, None]
    )
    mean = np.empty((_N_IDS, 3, 3), dtype=np.float32)
    for block in range(_N_IDS):
        for face in range(3):
            keep = ~holes[block, face]
            mean[block, face] = texels[block, face][keep].mean(axis=0) if keep.any() else 0.0
    return kind, holes, texels, mean


def _arm_layer(width: int, height: int) -> np.ndarray:
    """(height, width, 2) float32: coverage and brightness of the agent's arm, lower right."""
    layer = np.zeros((height, width, 2), dtype=np.float32)
    ys, xs = np.mgrid[0:height, 0:width]
    u, v = xs / width, ys / height
    # A slanted bar rising from the bottom edge towards the centre of the view.
    along = (u - 0.78) * 0.55 + (v - 1.0) * 0.85
    across = (u - 0.78) * 0.85 - (v - 1.0) * 0.55
    inside = (np.abs(across) < 0.075) & (along > -0.3) & (along < 0.0)
    layer[..., 0] = inside
    layer[..., 1] = np.where(inside, 0.75 + 0.25 * (across + 0.075) / 0.15 - 0.3 * along, 0.0)
    return layer


def camera_directions(
    width: int, height: int, fov_deg: float, yaw: float, pitch: float
) -> np.ndarray:
    """Unit ray direction per pixel, (height, width, 3) float64; ``fov_deg`` is horizontal."""
    forward = np.array(
        [math.sin(yaw) * math.cos(pitch), math.cos(yaw) * math.cos(pitch), math.sin(pitch)]
    )
    right = np.array([math.cos(yaw), -math.sin(yaw), 0.0])
    up = np.cross(right, forward)
    half = math.tan(math.radians(fov_deg) / 2.0)
    sx = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * half
    sy = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * half * height / width
    d = forward + sx[None, :, None] * right + sy[:, None, None] * up
    return np.ascontiguousarray(d / np.linalg.norm(d, axis=-1, keepdims=True))


class Renderer:
    """Headless first-person renderer of a voxel world.

    Parameters
    ----------
    width, height : int
        Frame size in pixels.
    fov_deg : float
        Horizontal field of view in degrees (0, 170).
    view_distance : float
        Rays stop here; fog reaches the sky colour at this distance.
    atlas : np.ndarray or None
        uint8 (n_types, 3, 16, 16, 3) textures as made by ``make_atlas``; ``None`` uses
        ``make_atlas(0)``.
    draw_arm : bool
        Draw the agent's arm in the lower right corner.
    parallel : bool
        Render on all cores (numba ``prange`` over chunks of columns) instead of one thread.
    cloud_height : float
        Height of the cloud layer in blocks.
    column_walk : bool
        Only for ``method="raycast"``: at pitch 0, walk the rays of each screen column together
        (same pixels, faster); ``False`` walks every ray alone.
    method : {"columns", "raycast"}
        ``"columns"``: one 2-D walk per screen column (pitched views resampled from a level one;
        pitches steeper than about 60 degrees use the ray caster). ``"raycast"``: one ray per
        pixel, the slower reference.
    """

    def __init__(
        self,
        width: int = 320,
        height: int = 240,
        fov_deg: float = 70.0,
        view_distance: float = 96.0,
        atlas: np.ndarray | None = None,
        draw_arm: bool = False,
        parallel: bool = False,
        cloud_height: float = 110.0,
        column_walk: bool = True,
        method: str = "columns",
    ):
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, (int, np.integer)) or not 1 <= value <= 8192:
                raise ConfigError(f"{name} must be an int in [1, 8192], got {value!r}")
        if not (isinstance(fov_deg, (int, float)) and 0.0 < fov_deg < 170.0):
            raise ConfigError(f"fov_deg must be in (0, 170), got {fov_deg!r}")
        if not (isinstance(view_distance, (int, float)) and 1.0 <= view_distance <= 4096.0):
            raise ConfigError(f"view_distance must be in [1, 4096], got {view_distance!r}")
        if not (isinstance(cloud_height, (int, float)) and math.isfinite(cloud_height)):
            raise ConfigError(f"cloud_height must be a finite number, got {cloud_height!r}")
        if method not in METHODS:
            raise ConfigError(f"method must be one of {METHODS}, got {method!r}")
        if atlas is None:
            atlas = make_atlas(0)
        atlas = np.asarray(atlas)
        if (
            atlas.dtype != np.uint8
            or atlas.ndim != 5
            or atlas.shape[1:] != (3, 16, 16, 3)
            or not (N_BLOCK_TYPES <= atlas.shape[0] <= _N_IDS)
        ):
            raise ConfigError(
                f"atlas must be uint8 of shape (n_types >= {N_BLOCK_TYPES}, 3, 16, 16, 3), "
                f"got {atlas.dtype} {atlas.shape}"
            )
        self.width, self.height = int(width), int(height)
        self.fov_deg, self.view_distance = float(fov_deg), float(view_distance)
        self.draw_arm, self.parallel = bool(draw_arm), bool(parallel)
        self.cloud_height = float(cloud_height)
        self.column_walk = bool(column_walk)
        self.method = method
        self._kind, self._holes, self._texels, self._mean = _block_tables(atlas)
        # The column renderer's tables stop at the first unknown id (a magenta checker).
        n_known = atlas.shape[0]
        self._tex_id = np.minimum(np.arange(_N_IDS), min(n_known, _N_IDS - 1)).astype(np.uint8)
        n_tab = min(n_known + 1, _N_IDS)
        shade = np.array(FACE_SHADE, dtype=np.float32)[None, :, None, None, None]
        faces = list(columns.TEXTURE_FACE)
        self._tex_shaded = np.ascontiguousarray(self._texels[:n_tab][:, faces] * shade)
        self._mean_shaded = np.ascontiguousarray(self._mean[:n_tab][:, faces] * shade[..., 0, 0])
        self._holes_c = np.ascontiguousarray(self._holes[:n_tab])
        self._water_tex = np.ascontiguousarray(self._texels[_WATER, :2])
        self._cloud_mask = make_cloud_mask()
        arm = (
            _arm_layer(self.width, self.height)
            if draw_arm
            else np.zeros((self.height, self.width, 2), dtype=np.float32)
        )
        # The ray caster walks the frame column by column, so its per-pixel arrays are stored
        # column-major (width, height, ...): row-major ones cost a cache miss per pixel.
        self._arm = np.ascontiguousarray(arm.transpose(1, 0, 2))
        self._arm_pix = np.argwhere(arm[..., 0] > 0.0).astype(np.int64)
        self._arm_val = arm[arm[..., 0] > 0.0].astype(np.float64).reshape(-1, 2)
        self._frame_t = np.empty((self.width, self.height, 3), dtype=np.uint8)
        # Textures fade to their mean colour once a texel shrinks below about a pixel.
        texel_pixels = self.width / (2.0 * math.tan(math.radians(self.fov_deg) / 2.0)) / 16.0
        self._mip = (1.1 * texel_pixels, 3.5 * texel_pixels)
        t = (np.arange(columns.N_FOG) + 0.5) * (self.view_distance / columns.N_FOG)
        self._mip_lut = np.clip((t - self._mip[0]) / (self._mip[1] - self._mip[0]), 0.0, 1.0)
        length = (np.arange(columns.N_WATER) + 0.5) * (self.view_distance / columns.N_WATER)
        self._walpha = np.stack(
            [
                0.5 + 0.4 * (1.0 - np.exp(-length * 0.35)),
                0.35 + 0.6 * (1.0 - np.exp(-length * 0.12)),
            ]
        )
        self._directions: dict[tuple[float, float], np.ndarray] = {}
        self._screens: dict[float, Screen | None] = {}
        self._frame_tables: tuple[SkyLight, _FrameTables] | None = None
        self._heights: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._column_maps: tuple[np.ndarray, np.ndarray] | None = None
        self._no_creatures = np.zeros((0, 9), dtype=np.float64)

    def directions(self, yaw: float, pitch: float) -> np.ndarray:
        """Cached ray directions for one camera orientation, column-major (width, height, 3)."""
        key = (float(yaw), float(pitch))
        d = self._directions.get(key)
        if d is None:
            if len(self._directions) >= _DIRECTION_CACHE_SIZE:
                self._directions.clear()
            d = camera_directions(self.width, self.height, self.fov_deg, *key)
            d = np.ascontiguousarray(d.transpose(1, 0, 2))
            self._directions[key] = d
        return d

    def render(
        self,
        blocks: np.ndarray,
        eye: np.ndarray,
        yaw: float,
        pitch: float = 0.0,
        sky: SkyLight = _CLEAR_SKY,
        creatures: np.ndarray | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Render one frame: uint8 (height, width, 3), written into ``out`` when given.

        ``blocks`` is the uint8 world ``blocks[x, y, z]``; ``eye`` the camera position; ``yaw``
        0 looks north (+y) and pi/2 east (+x); ``pitch`` > 0 looks up. ``creatures`` is an
        (n, 9) array of boxes: min corner, max corner, RGB colour.
        """
        if not (isinstance(blocks, np.ndarray) and blocks.dtype == np.uint8 and blocks.ndim == 3):
            raise ConfigError("blocks must be a 3-D uint8 array blocks[x, y, z]")
        blocks = np.ascontiguousarray(blocks)
        eye = np.asarray(eye, dtype=np.float64)
        if eye.shape != (3,) or not np.all(np.isfinite(eye)):
            raise ConfigError(f"eye must be 3 finite numbers, got {eye!r}")
        if not (math.isfinite(yaw) and math.isfinite(pitch) and abs(pitch) <= math.pi / 2):
            raise ConfigError(f"yaw must be finite and |pitch| <= pi/2, got {yaw!r}, {pitch!r}")
        if not isinstance(sky, SkyLight):
            raise ConfigError(f"sky must be a SkyLight, got {type(sky).__name__}")
        if creatures is None:
            creatures = self._no_creatures
        else:
            creatures = np.ascontiguousarray(creatures, dtype=np.float64)
            if creatures.ndim != 2 or creatures.shape[1] != 9:
                raise ConfigError(f"creatures must have shape (n, 9), got {creatures.shape}")
        shape = (self.height, self.width, 3)
        if out is None:
            out = np.empty(shape, dtype=np.uint8)
        elif not (
            isinstance(out, np.ndarray)
            and out.shape == shape
            and out.dtype == np.uint8
            and out.flags.c_contiguous
        ):
            raise ConfigError(f"out must be a C-contiguous uint8 array of shape {shape}")
        screen = self._screen(float(pitch)) if self.method == "columns" else None
        if screen is None:
            return self._raycast(blocks, eye, yaw, pitch, sky, creatures, out)
        tables = self._tables(sky)
        hm, hsolid, top = self._column_heights(blocks)
        c, s = math.cos(yaw), math.sin(yaw)
        yaw4 = np.array([s, c, c, -s])
        x, y, z = (int(math.floor(e)) for e in eye)
        inside = all(0 <= a < n for a, n in zip((x, y, z), blocks.shape, strict=True))
        eye_wet = 1 if inside and self._kind[blocks[x, y, z]] == KIND_LIQUID else 0
        world = ColumnWorld(blocks, hm, hsolid, top, self._kind, self._tex_id, self._holes_c)
        rays = ColumnRays(
            eye, yaw4, eye_wet, screen.ucol, screen.srow, screen.inv_s, screen.nrm, screen.skyw
        )
        frame = screen.buffers
        if self.parallel:
            columns.render_columns_parallel(world, tables.lit, tables.sky, rays, frame)
        else:
            n_cols, rowbuf = len(screen.ucol), screen.row_buffers
            columns.render_columns(0, n_cols, world, tables.lit, tables.sky, rays, frame, rowbuf)
        if len(creatures):
            layers.draw_creatures(creatures, rays, tables.sky, tables.lit, frame)
        target = screen.frame
        if screen.rows is None:
            layers.transpose_into(target, out)
        else:
            layers.gather(target, screen.rows, screen.cols, out)
        layers.overlay(
            out, tables.lane_on, tables.lane_phase, tables.p[P_RAIN], self._arm_pix,
            self._arm_val, tables.skin,
        )  # fmt: skip
        return out

    def _screen(self, pitch: float) -> Screen | None:
        """The column renderer's screen for this pitch, None if it must use the ray caster."""
        if pitch not in self._screens:
            if len(self._screens) >= _SCREEN_CACHE_SIZE:
                self._screens = {0.0: self._screens.get(0.0)} if 0.0 in self._screens else {}
            half = math.tan(math.radians(self.fov_deg) / 2.0)
            self._screens[pitch] = (
                level_screen(self.width, self.height, half)
                if pitch == 0.0
                else pitched_screen(self.width, self.height, half, pitch)
            )
        return self._screens[pitch]

    def _tables(self, sky: SkyLight) -> _FrameTables:
        if self._frame_tables is None or self._frame_tables[0] != sky:
            previous = None if self._frame_tables is None else self._frame_tables[1]
            self._frame_tables = (sky, _FrameTables(self, sky, previous))
        return self._frame_tables[1]

    def _column_heights(self, blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Per-column top heights, recomputed every frame (about 0.1 ms for 128 x 128 x 64)."""
        shape = blocks.shape
        if self._column_maps is None or self._column_maps[0].shape != shape[:2]:
            self._column_maps = (
                np.zeros(shape[:2], dtype=np.int32),
                np.zeros(shape[:2], dtype=np.int32),
            )
        hm, hsolid = self._column_maps
        if shape[2] % 8 == 0 and sys.byteorder == "little":
            words = blocks.view(np.uint64)
        else:
            words = np.zeros((shape[0], shape[1], 0), dtype=np.uint64)
        top = columns.column_heights(blocks, words, self._kind, hm, hsolid)
        return hm, hsolid, int(top)

    def _raycast(self, blocks, eye, yaw, pitch, sky, creatures, out) -> np.ndarray:
        """The reference path: one ray per pixel (``raycast.py``)."""
        hm, tile_hm = self._height_buffers(blocks.shape)
        top = tile_heightmaps(blocks, hm, tile_hm)
        p = sky_params(sky, self.view_distance, self.cloud_height)
        p[P_MIP_NEAR], p[P_MIP_FAR] = self._mip
        world = World(blocks, hm, tile_hm, top, self._kind, self._holes)
        rays = Rays(eye, self.directions(yaw, pitch))
        surfaces = Surfaces(self._texels, self._mean, creatures, self._arm)
        sky_record = Sky(p, self._cloud_mask)
        # At pitch 0 the rows of a screen column share one vertical plane: walk them together.
        coherent = self.column_walk and pitch == 0.0
        if self.parallel:
            raycast_parallel(coherent, world, rays, surfaces, sky_record, self._frame_t)
        else:
            raycast_columns(
                0, self.width, coherent, world, rays, surfaces, sky_record, self._frame_t
            )
        out[...] = self._frame_t.transpose(1, 0, 2)
        return out

    def _height_buffers(self, shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
        key = (shape[0], shape[1])
        buffers = self._heights.get(key)
        if buffers is None:
            tiles = ((shape[0] + 7) >> TILE_SHIFT, (shape[1] + 7) >> TILE_SHIFT)
            buffers = (np.zeros(key, dtype=np.int32), np.zeros(tiles, dtype=np.int32))
            self._heights = {key: buffers}
        return buffers
