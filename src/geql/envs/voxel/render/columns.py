"""The fast renderer: one 2-D walk per screen column at pitch 0.

With the camera level, every screen column is a vertical plane through the eye, so its rays cross
the same grid columns (x, y) in the same order. One 2-D DDA per screen column walks them front to
back along the horizontal direction ``h = forward + u * right``; the walk parameter ``t`` is the
camera depth (point = eye + t * (hx, hy, s)), so row ``i`` with slope ``s_i`` is at height
``eye_z + s_i * t``. Each grid column visited in [t0, t1] is tested only against the block heights
that the still unfilled rows can reach there, clamped to the column's top. For one block the rows
it can cover follow from the projections of its bottom and top at t0 and t1; each such row gets its
exact face hit (side at t0, else top or bottom), and is shaded at once from per-frame tables
(lit texels, mip and fog by quantized distance). Rising rows see lower blocks first and falling
rows higher blocks first, so the two halves of the column are walked as two row sets.

Water is not a hit: it records a per-row tint, entry depth and surface colour that the later
opaque hit (or the sky) is blended with, thicker with the length from the first water face to the
hit (the ray caster measures only the length inside water; the two differ for a ray that leaves
the water into air, i.e. for water hanging in the air). Water above a column's solid top is
tested only against rows still dry, so deep water costs no more than shallow. Leaves' cut-out
texels leave the row unfilled. Unfilled rows get the sky when the walk ends. Creature boxes are
drawn afterwards against the depth buffer (``layers.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from geql.envs.voxel.render.raymarch import BIG, KIND_AIR, KIND_CUTOUT, KIND_LIQUID
from geql.envs.voxel.render.skylight import (
    CLOUD_CELL,
    CLOUD_MASK_SIZE,
    FASTMATH,
    P_CLOUD_COLOR,
    P_CLOUD_HEIGHT,
    P_CLOUD_OFFSET,
    P_CLOUDS,
    P_HORIZON,
    P_MOON_COLOR,
    P_RAIN,
    P_STARS,
    P_SUN_COLOR,
    P_SUN_DIR,
    P_VIEW_DISTANCE,
    P_ZENITH,
    hash2,
)

N_FOG = 1024  # distance buckets of the mip and fog tables over [0, view_distance)
N_WATER = 512  # water-length buckets of the water opacity tables over [0, view_distance)
# Shaded faces: 0 top, 1 east/west side, 2 north/south side, 3 bottom; their texture faces.
TEXTURE_FACE = (0, 1, 1, 2)
_JIT = {"cache": True, "fastmath": FASTMATH, "boundscheck": False}


class ColumnWorld(NamedTuple):
    """The blocks and the per-frame tables the column walk reads (a numba record argument).

    Attributes
    ----------
    blocks : np.ndarray
        uint8 (sx, sy, sz) block ids ``blocks[x, y, z]``.
    hm, hsolid : np.ndarray
        int32 (sx, sy) heightmaps of :func:`column_heights`.
    top : int
        The maximum of ``hm``.
    kind : np.ndarray
        uint8 (256,): ``KIND_*`` of every block id.
    tex_id : np.ndarray
        uint8 (256,): the row of the texture tables drawn for every block id.
    holes : np.ndarray
        bool (n_tex, 3, 16, 16): the cut-out texels of every texture and texture face.
    """

    blocks: np.ndarray
    hm: np.ndarray
    hsolid: np.ndarray
    top: int
    kind: np.ndarray
    tex_id: np.ndarray
    holes: np.ndarray


class LitTables(NamedTuple):
    """Per-frame shading tables: lit texels, water, mip and fog (a numba record argument).

    Attributes
    ----------
    texl : np.ndarray
        float32 (n_tex, 4, 16, 16, 3): texels, lit and shaded, per shaded face (top, east/west,
        north/south, bottom).
    meanl : np.ndarray
        float32 (n_tex, 4, 3): their mean colours.
    wtex : np.ndarray
        float32 (2, 16, 16, 3): the lit water surface, top and side.
    wdark : np.ndarray
        float64 (3,): the lit colour of the water's body, seen from inside.
    mip, fog : np.ndarray
        float64 (N_FOG,): fade to the mean colour and fog cover per distance bucket.
    walpha : np.ndarray
        float64 (2, N_WATER): water opacity per water-length bucket, seen from above (0) and
        from inside (1).
    """

    texl: np.ndarray
    meanl: np.ndarray
    wtex: np.ndarray
    wdark: np.ndarray
    mip: np.ndarray
    fog: np.ndarray
    walpha: np.ndarray


class ColumnRays(NamedTuple):
    """The camera and the screen layout of a level view (a numba record argument).

    Attributes
    ----------
    eye : np.ndarray
        float64 (3,): the camera position.
    yaw4 : np.ndarray
        float64 (4,): forward x, forward y, right x, right y.
    eye_wet : int
        1 when the eye is inside water.
    ucol, srow, inv_s : np.ndarray
        float64: column tangents, row slopes and ``1 / srow`` (BIG where 0), see ``Screen``.
    nrm, skyw : np.ndarray
        float32 (width, height): length of each pixel's ray per unit of camera depth, and its
        sky gradient weight.
    """

    eye: np.ndarray
    yaw4: np.ndarray
    eye_wet: int
    ucol: np.ndarray
    srow: np.ndarray
    inv_s: np.ndarray
    nrm: np.ndarray
    skyw: np.ndarray


class FrameBuffers(NamedTuple):
    """The column-major frame the kernels draw into (a numba record argument).

    Attributes
    ----------
    out : np.ndarray
        uint8 (width, height, 3): the colours.
    depth : np.ndarray
        float32 (width, height): the camera depth of each pixel's hit (BIG for the sky).
    """

    out: np.ndarray
    depth: np.ndarray


class RowBuffers(NamedTuple):
    """Per-row scratch buffers of one column walk (a numba record argument).

    Attributes
    ----------
    filled, wet : np.ndarray
        uint8 (height,): the row has its colour; the row's ray is in water.
    wt : np.ndarray
        float64 (height,): the camera depth of the row's water entry.
    wcol : np.ndarray
        float64 (height, 3): the colour of that water surface.
    wkind : np.ndarray
        int64 (height,): the row of ``walpha`` for that water (0 surface, 1 seen from inside).
    """

    filled: np.ndarray
    wet: np.ndarray
    wt: np.ndarray
    wcol: np.ndarray
    wkind: np.ndarray


@njit(**_JIT)
def row_buffers(height: int) -> RowBuffers:
    """Fresh :class:`RowBuffers` for a column of ``height`` rows (also callable in a kernel)."""
    return RowBuffers(
        np.empty(height, dtype=np.uint8),
        np.empty(height, dtype=np.uint8),
        np.empty(height, dtype=np.float64),
        np.empty((height, 3), dtype=np.float64),
        np.empty(height, dtype=np.int64),
    )


@njit(**_JIT)
def column_heights(blocks, words, kind, hm, hsolid):
    """Fill the per-column heightmaps ``hm`` and ``hsolid``; return the maximum of ``hm``.

    Per column (x, y): hm = 1 + its highest non-air z, hsolid = 1 + its highest z that is
    neither air nor liquid (0 if none).

    ``words`` is the same array seen as little-endian 64-bit words along z (8 blocks per read),
    or an empty (sx, sy, 0) array when that view is not available.
    """
    sx, sy, sz = blocks.shape
    nw = words.shape[2]
    top = 0
    for x in range(sx):
        for y in range(sy):
            h = 0
            if nw > 0:
                for w in range(nw - 1, -1, -1):
                    word = words[x, y, w]
                    if word != 0:
                        k = 7
                        while (word >> np.uint64(8 * k)) & np.uint64(0xFF) == 0:
                            k -= 1
                        h = 8 * w + k + 1
                        break
            else:
                for z in range(sz - 1, -1, -1):
                    if blocks[x, y, z] != 0:
                        h = z + 1
                        break
            hm[x, y] = h
            top = max(top, h)
            z = h - 1
            while z >= 0 and (blocks[x, y, z] == 0 or kind[blocks[x, y, z]] == KIND_LIQUID):
                z -= 1
            hsolid[x, y] = z + 1
    return top


@njit(inline="always", **_JIT)
def _unit(f):
    """Texture coordinate (0..15) of the fractional part of f."""
    return min(max(int((f - np.floor(f)) * 16.0), 0), 15)


@njit(inline="always", **_JIT)
def _row_at(s, s0, inv_ds, n):
    """The (fractional) row whose slope is s, clamped to [-1, n] before the int conversion."""
    return min(max((s0 - s) * inv_ds, -1.0), float(n))


@njit(**_JIT)
def render_columns(j0, j1, world, lit, sky, rays, frame, rowbuf):
    """Render screen columns [j0, j1) of ``frame`` (rows have slopes ``srow``, columns ``ucol``).

    ``world`` is a :class:`ColumnWorld`, ``lit`` :class:`LitTables`, ``sky`` a ``skylight.Sky``,
    ``rays`` :class:`ColumnRays`, ``frame`` :class:`FrameBuffers` and ``rowbuf``
    :class:`RowBuffers`. ``frame.out`` (width, height, 3) and the per-pixel ``nrm``, ``skyw``,
    ``depth`` (width, height) are column-major: a column is walked top to bottom, and row-major
    arrays cost a cache miss per pixel there. ``depth`` receives the camera depth of every
    pixel's hit (water surface included, BIG for the sky).

    The per-cell and per-pixel work is written out in this one function on purpose: numba does
    not inline calls between its compiled functions, and passing a dozen arrays per call (or
    ``inline="always"``, which adds reference counting) cost more than the work itself.
    """
    blocks, hm, hsolid, top = world.blocks, world.hm, world.hsolid, world.top
    kind, tex_id, holes = world.kind, world.tex_id, world.holes
    texl, meanl, wtex, wdark = lit.texl, lit.meanl, lit.wtex, lit.wdark
    mip, fog, walpha = lit.mip, lit.fog, lit.walpha
    p, cloud_mask = sky.p, sky.cloud_mask
    eye, yaw4, eye_wet = rays.eye, rays.yaw4, rays.eye_wet
    ucol, srow, inv_s, nrm, skyw = rays.ucol, rays.srow, rays.inv_s, rays.nrm, rays.skyw
    out, depth = frame.out, frame.depth
    filled, wet, wt, wcol, wkind = rowbuf.filled, rowbuf.wet, rowbuf.wt, rowbuf.wcol, rowbuf.wkind
    n = srow.shape[0]
    sx, sy = blocks.shape[0], blocks.shape[1]
    ex, ey, ez = eye[0], eye[1], eye[2]
    fx, fy, rx, ry = yaw4[0], yaw4[1], yaw4[2], yaw4[3]
    vd = p[P_VIEW_DISTANCE]
    n_fog, n_water = fog.shape[0], walpha.shape[1]
    qscale, wscale = n_fog / vd, n_water / vd
    hz_r, hz_g, hz_b = p[P_HORIZON], p[P_HORIZON + 1], p[P_HORIZON + 2]
    s0 = srow[0]
    inv_ds = 1.0 / (srow[0] - srow[1]) if n > 1 else 1.0
    n_up = 0  # rows 0 .. n_up - 1 rise (s > 0), the others are level or fall
    while n_up < n and srow[n_up] > 0.0:
        n_up += 1
    for j in range(j0, j1):
        hx, hy = fx + ucol[j] * rx, fy + ucol[j] * ry
        filled[:] = 0
        wet[:] = eye_wet
        if eye_wet:  # seen from inside, the water is its dark body, whatever the ray meets
            for i in range(n):
                wt[i], wkind[i] = 0.0, 1
                wcol[i, 0], wcol[i, 1], wcol[i, 2] = wdark[0], wdark[1], wdark[2]
        lo_a, hi_a, lo_b, hi_b = 0, n_up - 1, n_up, n - 1
        lo_d, hi_d = (n, -1) if eye_wet else (lo_b, hi_b)  # falling rows not in water yet
        # Clip the walk to the world's xy box (outside it is air) and to the view distance.
        invx = 1.0 / hx if hx != 0.0 else BIG
        invy = 1.0 / hy if hy != 0.0 else BIG
        stepx = 1 if hx > 0.0 else (-1 if hx < 0.0 else 0)
        stepy = 1 if hy > 0.0 else (-1 if hy < 0.0 else 0)
        tx0, tx1, ty0, ty1 = -BIG, BIG, -BIG, BIG
        walk = True
        if stepx == 0:
            walk = 0.0 <= ex < sx
        else:
            tx0, tx1 = min(-ex * invx, (sx - ex) * invx), max(-ex * invx, (sx - ex) * invx)
        if stepy == 0:
            walk = walk and 0.0 <= ey < sy
        else:
            ty0, ty1 = min(-ey * invy, (sy - ey) * invy), max(-ey * invy, (sy - ey) * invy)
        t0 = max(tx0, ty0, 0.0)
        t_out = min(tx1, ty1, vd / max(np.sqrt(hx * hx + hy * hy), 1e-12))
        walk = walk and t0 < t_out
        ax = -1 if t0 == 0.0 else (0 if tx0 >= ty0 else 1)
        ix = min(max(int(np.floor(ex + t0 * hx)), 0), sx - 1)
        iy = min(max(int(np.floor(ey + t0 * hy)), 0), sy - 1)
        if ax == 0:
            ix = 0 if stepx > 0 else sx - 1
        elif ax == 1:
            iy = 0 if stepy > 0 else sy - 1
        tnx = ((ix + 1 if stepx > 0 else ix) - ex) * invx if stepx != 0 else BIG
        tny = ((iy + 1 if stepy > 0 else iy) - ey) * invy if stepy != 0 else BIG
        dtx, dty = abs(invx), abs(invy)
        while walk:
            t1 = min(tnx, tny, t_out)
            t0s = max(t0, 1e-9)
            h = hm[ix, iy]
            hs = hsolid[ix, iy]
            for job in range(3):
                # Job 0: rising rows, lower blocks first. Falling rows meet higher blocks first:
                # job 1 the water above the column's solid top, which only rows still dry can
                # see, then job 2 the solid part for every falling row.
                if job == 0:
                    if lo_a > hi_a:
                        continue
                    low = ez + srow[hi_a] * t0  # the flattest rising row, at entry
                    if low >= top:
                        lo_a = n  # above every block for good: the sky pass paints them
                        continue
                    z_first = max(int(np.floor(low)), 0)
                    z_last = min(int(np.floor(ez + srow[lo_a] * t1)), h - 1)
                    ra, rb, z_step = lo_a, hi_a, 1
                else:
                    if lo_b > hi_b:
                        continue
                    high = ez + srow[lo_b] * t0  # the flattest falling row, at entry
                    if high < 0.0:
                        lo_b = n  # below the world's floor: only sky down there
                        continue
                    if job == 1:
                        if lo_d > hi_d or hs >= h:
                            continue
                        z_first = min(int(np.floor(ez + srow[lo_d] * t0)), h - 1)
                        z_last = max(int(np.floor(ez + srow[hi_d] * t1)), hs)
                        ra, rb = lo_d, hi_d
                    else:
                        z_first = min(int(np.floor(high)), hs - 1)
                        z_last = max(int(np.floor(ez + srow[hi_b] * t1)), 0)
                        ra, rb = lo_b, hi_b
                    z_step = -1
                if (z_last - z_first) * z_step < 0:
                    continue
                changed = False
                z = z_first - z_step
                while z != z_last:
                    z += z_step
                    block = blocks[ix, iy, z]
                    kd = kind[block]
                    if kd == KIND_AIR:
                        continue
                    # Rows whose ray is inside [z, z + 1] somewhere in [t0, t1].
                    lo_h, hi_h = z - ez, z + 1.0 - ez
                    s_min = lo_h / t1 if lo_h >= 0.0 else lo_h / t0s
                    s_max = hi_h / t0s if hi_h >= 0.0 else hi_h / t1
                    ia = max(int(np.floor(_row_at(s_max, s0, inv_ds, n))), ra)
                    ib = min(int(np.ceil(_row_at(s_min, s0, inv_ds, n))), rb)
                    tb = tex_id[block]
                    for i in range(ia, ib + 1):
                        if filled[i] or (kd == KIND_LIQUID and wet[i]):
                            continue
                        s = srow[i]
                        zh = ez + s * t0
                        if z <= zh < z + 1.0:
                            if ax < 0:
                                continue  # the eye's own block
                            td = t0
                            sf = 1 if ax == 0 else 2
                            u = _unit(ey + t0 * hy) if ax == 0 else _unit(ex + t0 * hx)
                            v = min(max(int((z + 1.0 - zh) * 16.0), 0), 15)
                        else:
                            if s < 0.0 and zh >= z + 1.0:
                                td, sf = hi_h * inv_s[i], 0
                            elif s > 0.0 and zh < z:
                                td, sf = lo_h * inv_s[i], 3
                            else:
                                continue
                            if td > t1:
                                continue
                            u, v = _unit(ex + td * hx), _unit(ey + td * hy)
                        nrm_ij = nrm[j, i]
                        tt = td * nrm_ij
                        if tt >= vd:
                            continue
                        if kd == KIND_LIQUID:
                            wet[i], wt[i], wkind[i] = 1, td, 0
                            wf = 0 if sf == 0 or sf == 3 else 1
                            wcol[i, 0] = wtex[wf, v, u, 0]
                            wcol[i, 1] = wtex[wf, v, u, 1]
                            wcol[i, 2] = wtex[wf, v, u, 2]
                            changed = True
                            continue
                        if kd == KIND_CUTOUT and holes[tb, TEXTURE_FACE[sf], v, u]:
                            continue
                        q = min(int(tt * qscale), n_fog - 1)
                        m = mip[q]
                        r = texl[tb, sf, v, u, 0]
                        g = texl[tb, sf, v, u, 1]
                        b = texl[tb, sf, v, u, 2]
                        r += m * (meanl[tb, sf, 0] - r)
                        g += m * (meanl[tb, sf, 1] - g)
                        b += m * (meanl[tb, sf, 2] - b)
                        if wet[i]:
                            length = max(tt - wt[i] * nrm_ij, 0.0)
                            aw = walpha[wkind[i], min(int(length * wscale), n_water - 1)]
                            r += aw * (wcol[i, 0] - r)
                            g += aw * (wcol[i, 1] - g)
                            b += aw * (wcol[i, 2] - b)
                        f = fog[q]
                        out[j, i, 0] = min(int(r + f * (hz_r - r) + 0.5), 255)
                        out[j, i, 1] = min(int(g + f * (hz_g - g) + 0.5), 255)
                        out[j, i, 2] = min(int(b + f * (hz_b - b) + 0.5), 255)
                        depth[j, i] = td
                        filled[i] = 1
                        changed = True
                if changed:
                    if job == 0:
                        while lo_a <= hi_a and filled[lo_a]:
                            lo_a += 1
                        while hi_a >= lo_a and filled[hi_a]:
                            hi_a -= 1
                    else:
                        while lo_b <= hi_b and filled[lo_b]:
                            lo_b += 1
                        while hi_b >= lo_b and filled[hi_b]:
                            hi_b -= 1
                        lo_d, hi_d = max(lo_d, lo_b), min(hi_d, hi_b)
                        while lo_d <= hi_d and (filled[lo_d] or wet[lo_d]):
                            lo_d += 1
                        while hi_d >= lo_d and (filled[hi_d] or wet[hi_d]):
                            hi_d -= 1
            if (lo_a > hi_a and lo_b > hi_b) or t1 >= t_out:
                break
            if tnx <= tny:
                ix += stepx
                t0, ax = tnx, 0
                tnx += dtx
            else:
                iy += stepy
                t0, ax = tny, 1
                tny += dty
            if ix < 0 or ix >= sx or iy < 0 or iy >= sy:
                break
        # The sky behind every unfilled row: gradient, sun glow and disc, moon, stars, clouds.
        # This is sky.sky_color written out in the kernel, kept in step with it by hand: a numba
        # call per pixel with this many arguments cost more than the shading itself (measured).
        sun_h = hx * p[P_SUN_DIR] + hy * p[P_SUN_DIR + 1]
        for i in range(n):
            if filled[i]:
                continue
            s = srow[i]
            nrm_ij = nrm[j, i]
            inv_n = 1.0 / nrm_ij
            dz = s * inv_n
            w = skyw[j, i]
            r = hz_r + (p[P_ZENITH] - hz_r) * w
            g = hz_g + (p[P_ZENITH + 1] - hz_g) * w
            b = hz_b + (p[P_ZENITH + 2] - hz_b) * w
            if dz > -0.02:
                c = (sun_h + s * p[P_SUN_DIR + 2]) * inv_n
                if c > 0.0 and p[P_SUN_DIR + 2] > -0.08:
                    if c > 0.8:  # below that the glow (0.35 c^32) is far under one grey level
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
                    star = hash2(
                        int(np.floor(hx * inv_n * 400.0)) * 7919
                        + int(np.floor(hy * inv_n * 400.0)),
                        int(np.floor(dz * 400.0)),
                    )
                    if star % 1000 < 2:
                        lum = 220.0 * p[P_STARS] * (1.0 - p[P_RAIN])
                        r, g, b = max(r, lum), max(g, lum), max(b, lum)
            if p[P_CLOUDS] > 0.5 and dz > 0.01 and ez < p[P_CLOUD_HEIGHT]:
                k = (p[P_CLOUD_HEIGHT] - ez) * inv_s[i]  # depth where the ray meets the clouds
                cx = int(np.floor((ex + k * hx + p[P_CLOUD_OFFSET]) / CLOUD_CELL))
                cy = int(np.floor((ey + k * hy) / CLOUD_CELL))
                a = cloud_mask[cx & (CLOUD_MASK_SIZE - 1), cy & (CLOUD_MASK_SIZE - 1)]
                a *= 0.9 * max(0.0, 1.0 - k * nrm_ij / 900.0)
                r += a * (p[P_CLOUD_COLOR] - r)
                g += a * (p[P_CLOUD_COLOR + 1] - g)
                b += a * (p[P_CLOUD_COLOR + 2] - b)
            depth[j, i] = BIG
            if wet[i]:  # the ray ended in water: the sky through the water, fogged at its surface
                length = max(vd - wt[i] * nrm_ij, 0.0)
                aw = walpha[wkind[i], min(int(length * wscale), n_water - 1)]
                r += aw * (wcol[i, 0] - r)
                g += aw * (wcol[i, 1] - g)
                b += aw * (wcol[i, 2] - b)
                f = fog[min(int(wt[i] * nrm_ij * qscale), n_fog - 1)]
                r, g, b = r + f * (hz_r - r), g + f * (hz_g - g), b + f * (hz_b - b)
                depth[j, i] = wt[i]
            out[j, i, 0] = min(max(int(r + 0.5), 0), 255)
            out[j, i, 1] = min(max(int(g + 0.5), 0), 255)
            out[j, i, 2] = min(max(int(b + 0.5), 0), 255)


@njit(parallel=True, **_JIT)
def render_columns_parallel(world, lit, sky, rays, frame):
    """``render_columns`` on all cores: chunks of columns, each with its own row buffers."""
    width, n = frame.out.shape[0], frame.out.shape[1]
    n_chunks = 16
    for k in prange(n_chunks):
        j0, j1 = k * width // n_chunks, (k + 1) * width // n_chunks
        render_columns(j0, j1, world, lit, sky, rays, frame, row_buffers(n))
