"""Per-frame layers of the column renderer drawn after the terrain walk (``columns.py``).

Creature boxes against the depth buffer, the copy of the column-major frame into the caller's
row-major array (directly, or through the pitched view's resampling map), and the screen-space
rain streaks and arm.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from geql.envs.voxel.render.raycast import creature_color
from geql.envs.voxel.render.raymarch import BIG
from geql.envs.voxel.render.skylight import FASTMATH, P_HORIZON, P_LIGHT, P_VIEW_DISTANCE, hash2

_JIT = {"cache": True, "fastmath": FASTMATH, "boundscheck": False}


@njit(**_JIT)
def draw_creatures(creatures, rays, sky, lit, frame):
    """Draw creature boxes over the frame where they are nearer than its depth (camera depth).

    ``creatures`` is (n, 9): min corner, max corner, RGB colour; ``rays`` the frame's
    ``ColumnRays``, ``sky`` its ``Sky``, ``lit`` its ``LitTables`` (only the fog is read) and
    ``frame`` its ``FrameBuffers``. Each box is ray-tested only inside the screen rectangle its
    corners project to.
    """
    eye, yaw4, ucol, srow, nrm = rays.eye, rays.yaw4, rays.ucol, rays.srow, rays.nrm
    p, fog, out, depth = sky.p, lit.fog, frame.out, frame.depth
    n_cols, n_rows = out.shape[0], out.shape[1]
    ex, ey, ez = eye[0], eye[1], eye[2]
    fx, fy, rx, ry = yaw4[0], yaw4[1], yaw4[2], yaw4[3]
    vd = p[P_VIEW_DISTANCE]
    qscale = fog.shape[0] / vd
    inv_du = 1.0 / (ucol[1] - ucol[0]) if n_cols > 1 else 1.0
    inv_ds = 1.0 / (srow[0] - srow[1]) if n_rows > 1 else 1.0
    for c in range(creatures.shape[0]):
        j_lo, j_hi, i_lo, i_hi = BIG, -BIG, BIG, -BIG
        n_front = 0
        for corner in range(8):
            dx = creatures[c, 3 if corner & 1 else 0] - ex
            dy = creatures[c, 4 if corner & 2 else 1] - ey
            n_front += dx * fx + dy * fy > 1e-3
        if n_front == 0:
            continue  # wholly behind the eye
        for corner in range(8):
            dx = creatures[c, 3 if corner & 1 else 0] - ex
            dy = creatures[c, 4 if corner & 2 else 1] - ey
            dz = creatures[c, 5 if corner & 4 else 2] - ez
            d = dx * fx + dy * fy
            if d <= 1e-3:  # a corner behind the eye: test the whole screen
                j_lo, j_hi, i_lo, i_hi = 0.0, n_cols - 1.0, 0.0, n_rows - 1.0
                break
            col = ((dx * rx + dy * ry) / d - ucol[0]) * inv_du
            row = (srow[0] - dz / d) * inv_ds
            j_lo, j_hi = min(j_lo, col), max(j_hi, col)
            i_lo, i_hi = min(i_lo, row), max(i_hi, row)
        ja, jb = max(int(max(j_lo, -2.0)) - 1, 0), min(int(min(j_hi, n_cols + 1.0)) + 1, n_cols - 1)
        ia, ib = max(int(max(i_lo, -2.0)) - 1, 0), min(int(min(i_hi, n_rows + 1.0)) + 1, n_rows - 1)
        for j in range(ja, jb + 1):
            hx, hy = fx + ucol[j] * rx, fy + ucol[j] * ry
            invx = 1.0 / hx if hx != 0.0 else BIG
            invy = 1.0 / hy if hy != 0.0 else BIG
            t0x, t1x = (creatures[c, 0] - ex) * invx, (creatures[c, 3] - ex) * invx
            t0y, t1y = (creatures[c, 1] - ey) * invy, (creatures[c, 4] - ey) * invy
            t0x, t1x = min(t0x, t1x), max(t0x, t1x)
            t0y, t1y = min(t0y, t1y), max(t0y, t1y)
            for i in range(ia, ib + 1):
                s = srow[i]
                invz = 1.0 / s if s != 0.0 else BIG
                t0z, t1z = (creatures[c, 2] - ez) * invz, (creatures[c, 5] - ez) * invz
                t0z, t1z = min(t0z, t1z), max(t0z, t1z)
                near = max(t0x, t0y, t0z)
                if not (near < min(t1x, t1y, t1z) and 0.0 < near < depth[j, i]):
                    continue
                tt = near * nrm[j, i]
                if tt >= vd:
                    continue
                axis = 0 if near == t0x else (1 if near == t0y else 2)
                r, g, b = creature_color(
                    creatures, c, ex + near * hx, ey + near * hy, ez + near * s, axis, s
                )
                shade = 0.82 if axis == 0 else (0.68 if axis == 1 else (1.0 if s < 0.0 else 0.5))
                r *= shade * p[P_LIGHT]
                g *= shade * p[P_LIGHT + 1]
                b *= shade * p[P_LIGHT + 2]
                f = fog[min(int(tt * qscale), fog.shape[0] - 1)]
                r, g, b = min(max(r, 0.0), 255.0), min(max(g, 0.0), 255.0), min(max(b, 0.0), 255.0)
                out[j, i, 0] = min(int(r + f * (p[P_HORIZON] - r) + 0.5), 255)
                out[j, i, 1] = min(int(g + f * (p[P_HORIZON + 1] - g) + 0.5), 255)
                out[j, i, 2] = min(int(b + f * (p[P_HORIZON + 2] - b) + 0.5), 255)
                depth[j, i] = near


@njit(**_JIT)
def rain_lanes(rain, cloud_offset, lane_on, lane_phase):
    """Which slanted rain lanes carry a streak this frame, and their phase (see rain_streak)."""
    limit = int(rain * 220.0)
    shift = int(np.floor(cloud_offset * 40.0))
    for lane in range(lane_on.shape[0]):
        h = hash2(lane, 17)
        lane_on[lane] = (h % 1000) < limit
        lane_phase[lane] = (h >> 10) % 97 + shift


@njit(**_JIT)
def overlay(out, lane_on, lane_phase, rain, arm_pix, arm_val, skin):
    """Screen-space layers: rain streaks (per slanted lane) and the agent's arm (listed pixels)."""
    n_rows, n_cols = out.shape[0], out.shape[1]
    if rain > 0.0:
        a = 0.35 * rain
        for i in range(n_rows):
            for j in range(n_cols):
                lane = j + (i >> 2)
                if lane_on[lane] and (i + lane_phase[lane]) % 37 < 7:
                    r = out[i, j, 0] + a * (200.0 - out[i, j, 0])
                    g = out[i, j, 1] + a * (205.0 - out[i, j, 1])
                    b = out[i, j, 2] + a * (220.0 - out[i, j, 2])
                    out[i, j, 0] = min(max(int(r + 0.5), 0), 255)
                    out[i, j, 1] = min(max(int(g + 0.5), 0), 255)
                    out[i, j, 2] = min(max(int(b + 0.5), 0), 255)
    for q in range(arm_pix.shape[0]):
        i, j = arm_pix[q, 0], arm_pix[q, 1]
        a, k = arm_val[q, 0], arm_val[q, 1]
        for ch in range(3):
            x = out[i, j, ch] + a * (skin[ch] * k - out[i, j, ch])
            out[i, j, ch] = min(max(int(x + 0.5), 0), 255)


@njit(**_JIT)
def gather(src, rows, cols, out):
    """Resample the pitched view from a level one: out[i, j] = src[cols[i, j], rows[i, j]].

    ``src`` is column-major.
    """
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            a, b = cols[i, j], rows[i, j]
            out[i, j, 0] = src[a, b, 0]
            out[i, j, 1] = src[a, b, 1]
            out[i, j, 2] = src[a, b, 2]


@njit(**_JIT)
def transpose_into(src, out):
    """out[i, j] = src[j, i] in 8 x 8 blocks, so neither side misses the cache on every pixel."""
    n_rows, n_cols = out.shape[0], out.shape[1]
    for i0 in range(0, n_rows, 8):
        for j0 in range(0, n_cols, 8):
            for i in range(i0, min(i0 + 8, n_rows)):
                for j in range(j0, min(j0 + 8, n_cols)):
                    out[i, j, 0] = src[j, i, 0]
                    out[i, j, 1] = src[j, i, 1]
                    out[i, j, 2] = src[j, i, 2]
