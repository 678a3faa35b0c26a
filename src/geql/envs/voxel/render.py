"""First-person renderer of the voxel world: a numba ray caster, one ray per pixel.

The ray walk lives in ``raymarch.py`` (two-level column DDA; rays of a screen column walked
together when the camera pitch is 0). This module shades what the rays hit: textured faces with
per-face brightness, fading to the mean texture colour with distance, light from the time of
day, semi-transparent water, textured creature boxes, distance fog, sky, rain streaks and the
agent's arm. Rendering is a pure function of its inputs; a ``Renderer`` only caches ray
directions and reuses scratch buffers, so one instance should not be shared between threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from geql.envs.voxel.blocks import LIQUID, N_BLOCK_TYPES, OPAQUE, Block
from geql.envs.voxel.raymarch import (
    BIG,
    I_AXIS,
    I_BLOCK,
    I_HIT,
    I_SAXIS,
    KIND_AIR,
    KIND_CUTOUT,
    KIND_LIQUID,
    KIND_OPAQUE,
    N_I,
    N_S,
    S_IHL,
    S_M,
    S_SEND,
    S_T,
    S_TSURF,
    S_WFIRST,
    S_WLEN,
    TILE_SHIFT,
    heightmaps,
    march_group,
    texel,
)
from geql.envs.voxel.sky import (
    FASTMATH,
    P_HORIZON,
    P_LIGHT,
    P_MIP_FAR,
    P_MIP_NEAR,
    P_VIEW_DISTANCE,
    SkyState,
    fog_factor,
    hash2,
    make_cloud_mask,
    rain_streak,
    sky_color,
    sky_params,
)
from geql.envs.voxel.textures import make_atlas
from geql.errors import ConfigError

__all__ = ["Renderer", "SkyState", "camera_directions"]

# Brightness by face: top, east/west, north/south, bottom (Minecraft-like directional shading).
FACE_SHADE = (1.0, 0.82, 0.68, 0.5)
SKIN = (205.0, 152.0, 112.0)
S_TC = N_S  # extra per-ray slots used here: nearest creature distance, index, face axis
I_C, I_CAXIS = N_I, N_I + 1
_DIRECTION_CACHE_SIZE = 64
_CLEAR_SKY = SkyState()
_WATER = int(Block.WATER)
_N_IDS = 256  # every uint8 id gets a table entry, so unknown ids cannot index out of bounds


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _nearest_creature(creatures, ox, oy, oz, invx, invy, invz, t_max):
    """Index, distance and face axis of the nearest creature box the ray hits before t_max."""
    best, best_t, best_axis = -1, t_max, 0
    for c in range(creatures.shape[0]):
        t0x, t1x = (creatures[c, 0] - ox) * invx, (creatures[c, 3] - ox) * invx
        t0y, t1y = (creatures[c, 1] - oy) * invy, (creatures[c, 4] - oy) * invy
        t0z, t1z = (creatures[c, 2] - oz) * invz, (creatures[c, 5] - oz) * invz
        t0x, t1x = min(t0x, t1x), max(t0x, t1x)
        t0y, t1y = min(t0y, t1y), max(t0y, t1y)
        t0z, t1z = min(t0z, t1z), max(t0z, t1z)
        near = max(t0x, t0y, t0z)
        if near < min(t1x, t1y, t1z) and 0.0 < near < best_t:
            best, best_t = c, near
            best_axis = 0 if near == t0x else (1 if near == t0y else 2)
    return best, best_t, best_axis


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _creature_color(creatures, c, px, py, pz, axis, dz):
    """Procedural skin of a creature box: mottled spots, darker belly and a pair of eyes."""
    lo_x, lo_y, lo_z = creatures[c, 0], creatures[c, 1], creatures[c, 2]
    u_span = (creatures[c, 4] - lo_y) if axis == 0 else (creatures[c, 3] - lo_x)
    u = ((py - lo_y) if axis == 0 else (px - lo_x)) / max(u_span, 1e-6)
    if axis == 2:
        v = (py - lo_y) / max(creatures[c, 4] - lo_y, 1e-6)
    else:
        v = (pz - lo_z) / max(creatures[c, 5] - lo_z, 1e-6)
    cu, cv = int(u * 8.0), int(v * 8.0)
    shade = 0.9 + 0.2 * ((hash2(cu * 31 + cv, c * 7 + axis) % 64) / 64.0)
    if hash2(cu + 101 * axis, cv * 13 + c) % 5 == 0:
        shade *= 0.65  # spots
    if axis != 2:
        if v < 0.25:
            shade *= 0.8  # belly and legs
        elif 0.68 < v < 0.84 and (0.18 < u < 0.36 or 0.64 < u < 0.82):
            return 20.0, 20.0, 24.0  # eyes
    elif dz > 0.0:
        shade *= 0.6  # underside
    return creatures[c, 6] * shade, creatures[c, 7] * shade, creatures[c, 8] * shade


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _shade(i, j, st, ist, atlas, mean, dirs, eye, p, creatures, cloud_mask, arm, out):
    """Colour pixel (i, j) from its ray's walk record and write it to ``out``."""
    ox, oy, oz = eye[0], eye[1], eye[2]
    dx, dy, dz = dirs[j, i, 0], dirs[j, i, 1], dirs[j, i, 2]
    t = st[i, S_T]
    c = ist[i, I_C]
    solid = True
    if ist[i, I_HIT]:
        block, axis = ist[i, I_BLOCK], ist[i, I_AXIS]
        face = 1 if axis != 2 else (0 if dz < 0.0 else 2)
        u, v = texel(ox + t * dx, oy + t * dy, oz + t * dz, axis)
        shade = FACE_SHADE[0 if axis == 2 and dz < 0.0 else (3 if axis == 2 else axis + 1)]
        mip = min(max((t - p[P_MIP_NEAR]) / (p[P_MIP_FAR] - p[P_MIP_NEAR]), 0.0), 1.0)
        r = atlas[block, face, v, u, 0] + mip * (mean[block, face, 0] - atlas[block, face, v, u, 0])
        g = atlas[block, face, v, u, 1] + mip * (mean[block, face, 1] - atlas[block, face, v, u, 1])
        b = atlas[block, face, v, u, 2] + mip * (mean[block, face, 2] - atlas[block, face, v, u, 2])
        r, g, b = r * shade, g * shade, b * shade
    elif c >= 0:
        t, caxis = st[i, S_TC], ist[i, I_CAXIS]
        r, g, b = _creature_color(creatures, c, ox + t * dx, oy + t * dy, oz + t * dz, caxis, dz)
        shade = FACE_SHADE[0 if caxis == 2 and dz < 0.0 else (3 if caxis == 2 else caxis + 1)]
        r, g, b = r * shade, g * shade, b * shade
    else:
        solid = False
        r, g, b = sky_color(ox, oy, oz, dx, dy, dz, p, cloud_mask)
    if solid:
        r, g, b = r * p[P_LIGHT], g * p[P_LIGHT + 1], b * p[P_LIGHT + 2]
    w_first = st[i, S_WFIRST]
    if w_first >= 0.0:
        # Water: the surface texture over what lies beneath, thicker with the depth crossed.
        w_len, s_axis = st[i, S_WLEN], ist[i, I_SAXIS]
        if s_axis >= 0:
            t_surf = st[i, S_TSURF]
            u, v = texel(ox + t_surf * dx, oy + t_surf * dy, oz + t_surf * dz, s_axis)
            wf = 1 if s_axis != 2 else 0
            sr, sg, sb = (
                atlas[_WATER, wf, v, u, 0],
                atlas[_WATER, wf, v, u, 1],
                atlas[_WATER, wf, v, u, 2],
            )
            alpha = 0.5 + 0.4 * (1.0 - np.exp(-w_len * 0.35))
        else:  # seen from under water the surface is the dark body of the water
            dark = 0.6
            sr, sg, sb = (
                dark * mean[_WATER, 0, 0],
                dark * mean[_WATER, 0, 1],
                dark * mean[_WATER, 0, 2],
            )
            alpha = 0.35 + 0.6 * (1.0 - np.exp(-w_len * 0.12))
        sr, sg, sb = sr * p[P_LIGHT], sg * p[P_LIGHT + 1], sb * p[P_LIGHT + 2]
        r, g, b = r + alpha * (sr - r), g + alpha * (sg - g), b + alpha * (sb - b)
        if not solid:
            solid, t = True, w_first
    if solid:
        f = fog_factor(t, p)
        r = r + f * (p[P_HORIZON] - r)
        g = g + f * (p[P_HORIZON + 1] - g)
        b = b + f * (p[P_HORIZON + 2] - b)
    s = rain_streak(i, j, p)
    if s > 0.0:
        r, g, b = r + s * (200.0 - r), g + s * (205.0 - g), b + s * (220.0 - b)
    a = arm[j, i, 0]
    if a > 0.0:
        k = arm[j, i, 1]
        r = r + a * (SKIN[0] * k * p[P_LIGHT] - r)
        g = g + a * (SKIN[1] * k * p[P_LIGHT + 1] - g)
        b = b + a * (SKIN[2] * k * p[P_LIGHT + 2] - b)
    out[j, i, 0] = min(max(int(r + 0.5), 0), 255)
    out[j, i, 1] = min(max(int(g + 0.5), 0), 255)
    out[j, i, 2] = min(max(int(b + 0.5), 0), 255)


@njit(cache=True, fastmath=FASTMATH)
def _render_columns(
    j0,
    j1,
    coherent,
    blocks,
    hm,
    tile_hm,
    top,
    kind,
    holes,
    atlas,
    mean,
    dirs,
    eye,
    p,
    creatures,
    cloud_mask,
    arm,
    out,
):
    """Render screen columns [j0, j1): set up each ray, walk, shade."""
    height = out.shape[1]
    st = np.empty((height, N_S + 1), dtype=np.float64)
    ist = np.empty((height, N_I + 2), dtype=np.int64)
    rows = np.arange(height)
    ox, oy, oz = eye[0], eye[1], eye[2]
    vd = p[P_VIEW_DISTANCE]
    for j in range(j0, j1):
        for i in range(height):
            dx, dy, dz = dirs[j, i, 0], dirs[j, i, 1], dirs[j, i, 2]
            invx = 1.0 / dx if dx != 0.0 else BIG
            invy = 1.0 / dy if dy != 0.0 else BIG
            invz = 1.0 / dz if dz != 0.0 else BIG
            c, tc, caxis = _nearest_creature(creatures, ox, oy, oz, invx, invy, invz, vd)
            hl = max(np.sqrt(dx * dx + dy * dy), 1e-12)
            st[i, S_M], st[i, S_IHL], st[i, S_SEND], st[i, S_TC] = dz / hl, 1.0 / hl, tc * hl, tc
            ist[i, I_C], ist[i, I_CAXIS] = c, caxis
            if not coherent:
                march_group(
                    blocks,
                    hm,
                    tile_hm,
                    top,
                    kind,
                    holes,
                    ox,
                    oy,
                    oz,
                    dx / hl,
                    dy / hl,
                    rows[i : i + 1],
                    st,
                    ist,
                )
        if coherent:
            mid = height // 2
            dx, dy = dirs[j, mid, 0], dirs[j, mid, 1]
            hl = max(np.sqrt(dx * dx + dy * dy), 1e-12)
            march_group(
                blocks, hm, tile_hm, top, kind, holes, ox, oy, oz, dx / hl, dy / hl, rows, st, ist
            )
        for i in range(height):
            _shade(i, j, st, ist, atlas, mean, dirs, eye, p, creatures, cloud_mask, arm, out)


@njit(cache=True, fastmath=FASTMATH, parallel=True)
def _render_parallel(
    coherent,
    blocks,
    hm,
    tile_hm,
    top,
    kind,
    holes,
    atlas,
    mean,
    dirs,
    eye,
    p,
    creatures,
    cloud_mask,
    arm,
    out,
):
    width = out.shape[0]
    n_chunks = 16
    for k in prange(n_chunks):
        _render_columns(
            k * width // n_chunks,
            (k + 1) * width // n_chunks,
            coherent,
            blocks,
            hm,
            tile_hm,
            top,
            kind,
            holes,
            atlas,
            mean,
            dirs,
            eye,
            p,
            creatures,
            cloud_mask,
            arm,
            out,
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
        Render rows on all cores (numba ``prange``) instead of one thread.
    cloud_height : float
        Height of the cloud layer in blocks.
    column_walk : bool
        At pitch 0, walk the rays of each screen column together (same pixels, much faster);
        ``False`` walks every ray alone, the reference path.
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
        self._kind, self._holes, self._texels, self._mean = _block_tables(atlas)
        self._cloud_mask = make_cloud_mask()
        # Kernels walk the frame column by column, so their per-pixel arrays are stored
        # column-major (width, height, ...): row-major ones cost a cache miss per pixel.
        arm = (
            _arm_layer(self.width, self.height)
            if draw_arm
            else np.zeros((self.height, self.width, 2), dtype=np.float32)
        )
        self._arm = np.ascontiguousarray(arm.transpose(1, 0, 2))
        self._frame_t = np.empty((self.width, self.height, 3), dtype=np.uint8)
        # Textures fade to their mean colour once a texel shrinks below about a pixel.
        texel_pixels = self.width / (2.0 * math.tan(math.radians(self.fov_deg) / 2.0)) / 16.0
        self._mip = (1.1 * texel_pixels, 3.5 * texel_pixels)
        self._directions: dict[tuple[float, float], np.ndarray] = {}
        self._heights: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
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
        sky: SkyState = _CLEAR_SKY,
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
        if not isinstance(sky, SkyState):
            raise ConfigError(f"sky must be a SkyState, got {type(sky).__name__}")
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
        hm, tile_hm = self._height_buffers(blocks.shape)
        top = heightmaps(blocks, hm, tile_hm)
        p = sky_params(sky, self.view_distance, self.cloud_height)
        p[P_MIP_NEAR], p[P_MIP_FAR] = self._mip
        args = (
            blocks,
            hm,
            tile_hm,
            top,
            self._kind,
            self._holes,
            self._texels,
            self._mean,
            self.directions(yaw, pitch),
            eye,
            p,
            creatures,
            self._cloud_mask,
            self._arm,
            self._frame_t,
        )
        # At pitch 0 the rows of a screen column share one vertical plane: walk them together.
        coherent = self.column_walk and pitch == 0.0
        if self.parallel:
            _render_parallel(coherent, *args)
        else:
            _render_columns(0, self.width, coherent, *args)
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
