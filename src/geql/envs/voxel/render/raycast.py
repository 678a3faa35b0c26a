"""The reference renderer: one ray per pixel, shaded from the ray's walk record.

This is the original, per-pixel path (``Renderer(method="raycast")``): correct for any pitch and
kept as the baseline the faster column renderer (``columns.py``) is measured against. The ray
walk itself lives in ``raymarch.py``; here each pixel is shaded: textured faces with per-face
brightness, fading to the mean texture colour with distance, light from the time of day,
semi-transparent water, textured creature boxes, distance fog, sky, rain streaks and the arm.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from geql.envs.voxel.render.raymarch import (
    BIG,
    I_AXIS,
    I_BLOCK,
    I_HIT,
    I_SAXIS,
    N_I,
    N_S,
    S_IHL,
    S_M,
    S_SEND,
    S_T,
    S_TSURF,
    S_WFIRST,
    S_WLEN,
    Plane,
    march_group,
    texel,
)
from geql.envs.voxel.render.skylight import (
    FASTMATH,
    P_HORIZON,
    P_LIGHT,
    P_MIP_FAR,
    P_MIP_NEAR,
    P_VIEW_DISTANCE,
    fog_factor,
    hash2,
    rain_streak,
    sky_color,
)
from geql.envs.voxel.sim.blocks import Block

# Brightness by face: top, east/west, north/south, bottom (Minecraft-like directional shading).
FACE_SHADE = (1.0, 0.82, 0.68, 0.5)
SKIN = (205.0, 152.0, 112.0)
S_TC = N_S  # extra per-ray slots used here: nearest creature distance, index, face axis
I_C, I_CAXIS = N_I, N_I + 1
_WATER = int(Block.WATER)


class Rays(NamedTuple):
    """The camera rays of a frame (a numba record argument).

    Attributes
    ----------
    eye : np.ndarray
        float64 (3,): the camera position.
    dirs : np.ndarray
        float64 (width, height, 3): the unit ray direction of every pixel, column-major.
    """

    eye: np.ndarray
    dirs: np.ndarray


class Surfaces(NamedTuple):
    """What the rays can show besides the sky (a numba record argument).

    Attributes
    ----------
    atlas : np.ndarray
        float32 (256, 3, 16, 16, 3): the texels of every block id and texture face.
    mean : np.ndarray
        float32 (256, 3, 3): the mean colour of every block id and texture face.
    creatures : np.ndarray
        float64 (n, 9): creature boxes, min corner, max corner, RGB colour.
    arm : np.ndarray
        float32 (width, height, 2): the arm's coverage and brightness per pixel, column-major.
    """

    atlas: np.ndarray
    mean: np.ndarray
    creatures: np.ndarray
    arm: np.ndarray


@njit(cache=True, fastmath=FASTMATH, inline="always")
def nearest_creature(creatures, ox, oy, oz, invx, invy, invz, t_max):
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
def creature_color(creatures, c, px, py, pz, axis, dz):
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
def _shade(i, j, st, ist, rays, surfaces, sky, out):
    """Colour pixel (i, j) from its ray's walk record and write it to ``out``."""
    eye, dirs = rays.eye, rays.dirs
    atlas, mean, creatures, arm = surfaces.atlas, surfaces.mean, surfaces.creatures, surfaces.arm
    p, cloud_mask = sky.p, sky.cloud_mask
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
        r, g, b = creature_color(creatures, c, ox + t * dx, oy + t * dy, oz + t * dz, caxis, dz)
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
def raycast_columns(j0, j1, coherent, world, rays, surfaces, sky, out):
    """Render screen columns [j0, j1) of ``out`` (width, height, 3): set up each ray, walk, shade.

    ``coherent`` walks the rays of a screen column together (only valid at pitch 0); ``world``
    is a ``raymarch.World``, ``rays`` :class:`Rays`, ``surfaces`` :class:`Surfaces` and ``sky``
    a ``skylight.Sky``.
    """
    height = out.shape[1]
    st = np.empty((height, N_S + 1), dtype=np.float64)
    ist = np.empty((height, N_I + 2), dtype=np.int64)
    rows = np.arange(height)
    eye, dirs, creatures = rays.eye, rays.dirs, surfaces.creatures
    ox, oy, oz = eye[0], eye[1], eye[2]
    vd = sky.p[P_VIEW_DISTANCE]
    for j in range(j0, j1):
        for i in range(height):
            dx, dy, dz = dirs[j, i, 0], dirs[j, i, 1], dirs[j, i, 2]
            invx = 1.0 / dx if dx != 0.0 else BIG
            invy = 1.0 / dy if dy != 0.0 else BIG
            invz = 1.0 / dz if dz != 0.0 else BIG
            c, tc, caxis = nearest_creature(creatures, ox, oy, oz, invx, invy, invz, vd)
            hl = max(np.sqrt(dx * dx + dy * dy), 1e-12)
            st[i, S_M], st[i, S_IHL], st[i, S_SEND], st[i, S_TC] = dz / hl, 1.0 / hl, tc * hl, tc
            ist[i, I_C], ist[i, I_CAXIS] = c, caxis
            if not coherent:
                plane = Plane(ox, oy, oz, dx / hl, dy / hl)
                march_group(world, plane, rows[i : i + 1], st, ist)
        if coherent:
            mid = height // 2
            dx, dy = dirs[j, mid, 0], dirs[j, mid, 1]
            hl = max(np.sqrt(dx * dx + dy * dy), 1e-12)
            march_group(world, Plane(ox, oy, oz, dx / hl, dy / hl), rows, st, ist)
        for i in range(height):
            _shade(i, j, st, ist, rays, surfaces, sky, out)


@njit(cache=True, fastmath=FASTMATH, parallel=True)
def raycast_parallel(coherent, world, rays, surfaces, sky, out):
    """:func:`raycast_columns` over the whole frame, in 16 column chunks run in parallel."""
    width = out.shape[0]
    n_chunks = 16
    for k in prange(n_chunks):
        j0, j1 = k * width // n_chunks, (k + 1) * width // n_chunks
        raycast_columns(j0, j1, coherent, world, rays, surfaces, sky, out)
