"""The voxel ray walk behind the renderer: groups of rays that share one vertical plane.

A ray is walked with the Amanatides-Woo DDA in two levels and by columns: a coarse walk over
8x8-column tiles skips every tile the ray passes above (from a per-frame height map), and inside a
tile the ray visits columns, checking only the cells of its vertical span below that column's top.

Rays whose directions differ only in their slope (all rows of one screen column when the camera
pitch is 0) cross the same sequence of columns, so they are walked together: one column walk,
and at each column only the active rays low enough to touch its blocks are looked at (a linked
list ordered by slope, bottom ray first). Every ray still gets its own exact hit; the shared walk
only removes the per-ray cost of crossing empty columns. A lone ray is a group of one.

Distances along the walk are horizontal (``s``); a ray's slope is ``m = dz / |d_xy|`` and its true
distance is ``t = s * ihl`` with ``ihl = 1 / |d_xy|``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from geql.envs.voxel.render.skylight import FASTMATH

KIND_AIR, KIND_OPAQUE, KIND_CUTOUT, KIND_LIQUID = 0, 1, 2, 3
TILE_SHIFT = 3  # tiles of 8x8 columns for the coarse empty-space skip
BIG = 1e30  # stands in for infinity: fastmath forbids inf

# Per-ray float state st[i, S_*] and int state ist[i, I_*] of a ray group.
S_M, S_IHL, S_SEND, S_WSTART, S_WFIRST, S_WLEN, S_TSURF, S_LAST, S_T = range(9)
N_S = 9
I_NEXT, I_WATER, I_SAXIS, I_HIT, I_BLOCK, I_AXIS = range(6)
N_I = 6


class World(NamedTuple):
    """The blocks and the per-frame tables the ray walk reads (a numba record argument).

    Attributes
    ----------
    blocks : np.ndarray
        uint8 (sx, sy, sz) block ids ``blocks[x, y, z]``.
    hm : np.ndarray
        int32 (sx, sy): 1 + the highest non-air z of each column (0 if none).
    tile_hm : np.ndarray
        int32: the maximum of ``hm`` over each 8 x 8-column tile.
    top : int
        The maximum of ``hm``.
    kind : np.ndarray
        uint8 (256,): ``KIND_*`` of every block id.
    holes : np.ndarray
        bool (256, 3, 16, 16): the cut-out texels of every block id and texture face.
    """

    blocks: np.ndarray
    hm: np.ndarray
    tile_hm: np.ndarray
    top: int
    kind: np.ndarray
    holes: np.ndarray


class Plane(NamedTuple):
    """The vertical plane a ray group walks: its origin and unit horizontal direction."""

    ox: float
    oy: float
    oz: float
    hx: float
    hy: float


@njit(cache=True)
def heightmaps(blocks, hm, tile_hm):
    """Set hm[x, y] = 1 + top non-air z (0 if none) and tile maxima; return the global max."""
    sx, sy, sz = blocks.shape
    tile_hm[:] = 0
    top = 0
    for x in range(sx):
        for y in range(sy):
            h = 0
            for z in range(sz - 1, -1, -1):
                if blocks[x, y, z] != 0:
                    h = z + 1
                    break
            hm[x, y] = h
            tx, ty = x >> TILE_SHIFT, y >> TILE_SHIFT
            if h > tile_hm[tx, ty]:
                tile_hm[tx, ty] = h
            if h > top:
                top = h
    return top


@njit(cache=True, fastmath=FASTMATH, inline="always")
def texel(px, py, pz, axis):
    """Texture column and row of a hit point on a face perpendicular to ``axis``."""
    if axis == 2:
        u, v = px - np.floor(px), py - np.floor(py)
    else:
        u = (py - np.floor(py)) if axis == 0 else (px - np.floor(px))
        v = 1.0 - (pz - np.floor(pz))  # row 0 is the top of a side face
    return min(max(int(u * 16.0), 0), 15), min(max(int(v * 16.0), 0), 15)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _boundary(i, step, o, inv):
    """Walk parameter where the walk leaves cell coordinate ``i`` along one axis."""
    if step == 0:
        return BIG
    return ((i + 1 if step > 0 else i) - o) * inv


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _close_water(st, ist, i, t):
    if ist[i, I_WATER]:
        st[i, S_WLEN] += max(t - st[i, S_WSTART], 0.0)
        ist[i, I_WATER] = 0


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _ray_column(world, plane, ix, iy, h, ca, cb, caxis, st, ist, i):
    """Walk ray i through column (ix, iy) over s in [ca, cb]; return True when the ray is done.

    ``h`` is the column's ``hm`` and ``caxis`` the axis of the face the ray enters it by (-1 in
    the eye's own column).
    """
    blocks, kind, holes = world.blocks, world.kind, world.holes
    ox, oy, oz, hx, hy = plane.ox, plane.oy, plane.oz, plane.hx, plane.hy
    m, ihl, s_end = st[i, S_M], st[i, S_IHL], st[i, S_SEND]
    if ca >= s_end:
        _close_water(st, ist, i, st[i, S_LAST] * ihl)
        return True
    if st[i, S_LAST] < ca:  # skipped columns lay below the ray: it was in air there
        _close_water(st, ist, i, st[i, S_LAST] * ihl)
    sb = min(cb, s_end)
    za, zb = oz + ca * m, oz + sb * m
    invm = 1.0 / m if m != 0.0 else BIG
    air_after, air_from = False, ca
    if m > 0.0:
        k0, k1 = int(np.floor(za)), int(np.floor(zb))
        if k1 > k0 and zb == k1:
            k1 -= 1
        kstep, first, s_first, a_first = 1, k0, ca, caxis
        if k0 < 0:
            first, s_first, a_first = 0, (0.0 - oz) * invm, 2
        last = min(k1, h - 1)
        air_after = k1 >= h
        air_from = ca if k0 >= h else (h - oz) * invm
    elif m < 0.0:
        k0, k1 = int(np.floor(za)), int(np.floor(zb))
        if za == k0 and caxis != -1:
            k0 -= 1
        kstep, first, s_first, a_first = -1, k0, ca, caxis
        if k0 >= h:  # the ray enters this column above its top: in air until the top face
            _close_water(st, ist, i, ca * ihl)
            first, s_first, a_first = h - 1, (h - oz) * invm, 2
        last = max(k1, 0)
    else:
        first = last = int(np.floor(oz))
        kstep, s_first, a_first = 1, ca, caxis
        if first >= h or first < 0:
            last = first - 1  # nothing to visit
        air_after = first >= h
    if (last - first) * kstep < 0:
        last = first - kstep  # empty span: the loop below runs zero times
    # A while loop, not range(first, last + kstep, kstep): a runtime step costs an integer
    # division per call, which dominated the whole walk.
    k = first - kstep
    while k != last:
        k += kstep
        if k == first:
            sk, ak = s_first, a_first
        else:
            sk, ak = ((k if kstep > 0 else k + 1) - oz) * invm, 2
        if ak == -1:
            continue  # the eye's own cell
        block = blocks[ix, iy, k]
        kd = kind[block]
        tk = sk * ihl
        if ist[i, I_WATER]:
            if kd == KIND_LIQUID:
                continue
            _close_water(st, ist, i, tk)
        if kd == KIND_AIR:
            continue
        if kd == KIND_LIQUID:
            ist[i, I_WATER] = 1
            st[i, S_WSTART] = tk
            if st[i, S_WFIRST] < 0.0:
                st[i, S_WFIRST], st[i, S_TSURF], ist[i, I_SAXIS] = tk, tk, ak
            continue
        if kd == KIND_CUTOUT:
            u, v = texel(ox + sk * hx, oy + sk * hy, oz + sk * m, ak)
            face = 1 if ak != 2 else (0 if kstep < 0 else 2)
            if holes[block, face, v, u]:
                continue
        ist[i, I_HIT], ist[i, I_BLOCK], ist[i, I_AXIS] = 1, block, ak
        st[i, S_T] = tk
        return True
    if air_after:
        _close_water(st, ist, i, max(air_from, ca) * ihl)
    if m < 0.0 and zb < 0.0:  # left the world through its floor: nothing more to see
        _close_water(st, ist, i, -oz * invm * ihl)
        return True
    st[i, S_LAST] = sb
    if sb >= s_end:
        _close_water(st, ist, i, sb * ihl)
        return True
    return False


@njit(cache=True, fastmath=FASTMATH)
def march_group(world, plane, rows, st, ist):
    """Walk the rays ``rows`` (slopes non-increasing) through ``world`` in the vertical ``plane``.

    The caller sets st[i, S_M], st[i, S_IHL] and st[i, S_SEND] for each ray; on return
    ist[i, I_HIT], st[i, S_T] (hit distance, or the ray's end), ist[i, I_BLOCK], ist[i, I_AXIS],
    and the water record (S_WFIRST < 0 if no water was crossed, S_WLEN, S_TSURF, I_SAXIS) are set.
    """
    # The world's arrays are read through the record, not bound to locals here: a local array
    # costs a reference count increment and decrement per call, and for a pitched view this
    # runs once per pixel (about 10% of the ray caster's frame time, measured).
    ox, oy, oz, hx, hy = plane.ox, plane.oy, plane.oz, plane.hx, plane.hy
    sx, sy, sz = world.blocks.shape
    top = world.top
    n = rows.shape[0]
    ex, ey, ez = int(np.floor(ox)), int(np.floor(oy)), int(np.floor(oz))
    eye_wet = (
        0 <= ex < sx
        and 0 <= ey < sy
        and 0 <= ez < sz
        and world.kind[world.blocks[ex, ey, ez]] == KIND_LIQUID
    )
    s_max = 0.0
    for g in range(n):
        i = rows[g]
        st[i, S_WSTART], st[i, S_WLEN], st[i, S_TSURF], st[i, S_LAST] = 0.0, 0.0, -1.0, 0.0
        st[i, S_WFIRST] = 0.0 if eye_wet else -1.0
        st[i, S_T] = st[i, S_SEND] * st[i, S_IHL]
        ist[i, I_WATER], ist[i, I_SAXIS], ist[i, I_HIT] = 1 if eye_wet else 0, -1, 0
        ist[i, I_NEXT] = rows[g - 1] if g > 0 else -1  # towards steeper (higher) rays
        s_max = max(s_max, st[i, S_SEND])
    bottom = rows[n - 1] if n > 0 else -1

    invx = 1.0 / hx if hx != 0.0 else BIG
    invy = 1.0 / hy if hy != 0.0 else BIG
    stepx = 1 if hx > 0.0 else (-1 if hx < 0.0 else 0)
    stepy = 1 if hy > 0.0 else (-1 if hy < 0.0 else 0)
    # Clip the walk to the world's xy box: outside it there is only air.
    tx0, tx1, ty0, ty1 = -BIG, BIG, -BIG, BIG
    if stepx == 0:
        if not (0.0 <= ox < sx):
            bottom = -1
    else:
        tx0, tx1 = min(-ox * invx, (sx - ox) * invx), max(-ox * invx, (sx - ox) * invx)
    if stepy == 0:
        if not (0.0 <= oy < sy):
            bottom = -1
    else:
        ty0, ty1 = min(-oy * invy, (sy - oy) * invy), max(-oy * invy, (sy - oy) * invy)
    s_in = max(tx0, ty0, 0.0)
    s_out = min(tx1, ty1, s_max)
    if s_in >= s_out:
        bottom = -1
    axis = -1 if s_in == 0.0 else (0 if tx0 >= ty0 else 1)
    ix = min(max(int(np.floor(ox + s_in * hx)), 0), sx - 1)
    iy = min(max(int(np.floor(oy + s_in * hy)), 0), sy - 1)
    if axis == 0:
        ix = 0 if stepx > 0 else sx - 1
    elif axis == 1:
        iy = 0 if stepy > 0 else sy - 1
    tile = 1 << TILE_SHIFT
    tx, ty = ix >> TILE_SHIFT, iy >> TILE_SHIFT
    ta = s_in
    while bottom != -1:
        tnx = _boundary(tx * tile + tile - 1 if stepx > 0 else tx * tile, stepx, ox, invx)
        tny = _boundary(ty * tile + tile - 1 if stepy > 0 else ty * tile, stepy, oy, invy)
        tb = min(tnx, tny, s_out)
        mb = st[bottom, S_M]
        if oz + min(ta * mb, tb * mb) < world.tile_hm[tx, ty]:
            ca, caxis = ta, axis
            while bottom != -1:
                cnx = _boundary(ix, stepx, ox, invx)
                cny = _boundary(iy, stepy, oy, invy)
                cb = min(cnx, cny, tb)
                h = world.hm[ix, iy]
                i, prev = bottom, -1
                while i != -1:
                    m = st[i, S_M]
                    if oz + min(ca * m, cb * m) >= h:
                        break  # this ray and all steeper ones pass above the column
                    nxt = ist[i, I_NEXT]
                    if _ray_column(world, plane, ix, iy, h, ca, cb, caxis, st, ist, i):
                        if prev == -1:
                            bottom = nxt
                        else:
                            ist[prev, I_NEXT] = nxt
                    else:
                        prev = i
                    i = nxt
                if cb >= tb:
                    break
                if cnx <= cny:
                    ix += stepx
                    ca, caxis = cnx, 0
                else:
                    iy += stepy
                    ca, caxis = cny, 1
        if bottom == -1 or tb >= s_out:
            break
        mb = st[bottom, S_M]
        if mb >= 0.0 and oz + tb * mb >= top:
            break  # every remaining ray climbs above the highest block
        if tnx <= tny:
            tx += stepx
            ta, axis = tnx, 0
            ix = tx * tile if stepx > 0 else min(tx * tile + tile - 1, sx - 1)
            iy = min(max(int(np.floor(oy + ta * hy)), ty * tile), min(ty * tile + tile, sy) - 1)
        else:
            ty += stepy
            ta, axis = tny, 1
            iy = ty * tile if stepy > 0 else min(ty * tile + tile - 1, sy - 1)
            ix = min(max(int(np.floor(ox + ta * hx)), tx * tile), min(tx * tile + tile, sx) - 1)
    for g in range(n):  # rays still active saw no block: they end where their water ended
        i = rows[g]
        if ist[i, I_HIT] == 0 and ist[i, I_WATER]:
            _close_water(st, ist, i, st[i, S_LAST] * st[i, S_IHL])
