"""Screen layouts of the column renderer: where its columns and rows look, per-pixel tables.

A level view has evenly spaced column tangents and row slopes. A pitched view is drawn as a larger
level view covering its frustum plus a map from each pitched pixel to the level pixel nearest to
its ray (a camera rotation maps images by a homography).
"""

from __future__ import annotations

import math

import numpy as np

from geql.envs.voxel.render.columns import FrameBuffers, row_buffers
from geql.envs.voxel.render.raymarch import BIG

# A pitched view may cost at most this many output frames of pixels, else the ray caster draws it.
MAX_VIRTUAL_PIXELS = 4.0


class Screen:
    """Geometry and scratch buffers of the column renderer for one screen layout.

    Column ``j`` looks along ``forward + ucol[j] * right``, row ``i`` has slope ``srow[i]`` (height
    gained per unit of camera depth); both are evenly spaced. A pitched view is rendered level on
    a larger screen and resampled through ``rows`` and ``cols`` (None for a level view). The
    frame is drawn column-major into ``frame`` (with its ``depth``; both in ``buffers``) and then
    copied into the caller's array; ``row_buffers`` is the single-threaded walk's scratch.
    """

    def __init__(
        self,
        ucol: np.ndarray,
        srow: np.ndarray,
        rows: np.ndarray | None = None,
        cols: np.ndarray | None = None,
    ) -> None:
        self.ucol = np.ascontiguousarray(ucol, dtype=np.float64)
        self.srow = np.ascontiguousarray(srow, dtype=np.float64)
        safe = np.where(self.srow != 0.0, self.srow, 1.0)
        self.inv_s = np.where(self.srow != 0.0, 1.0 / safe, BIG)
        # Per-pixel tables are column-major (width, height), the order the kernel walks them.
        nrm = np.sqrt(1.0 + self.ucol[:, None] ** 2 + self.srow[None, :] ** 2)
        self.nrm = np.ascontiguousarray(nrm, dtype=np.float32)
        self.skyw = np.sqrt(np.clip(self.srow[None, :] / nrm, 0.0, 1.0)).astype(np.float32)
        n, w = len(self.srow), len(self.ucol)
        self.rows, self.cols = rows, cols
        self.frame = np.empty((w, n, 3), dtype=np.uint8)
        self.depth = np.empty((w, n), dtype=np.float32)
        self.buffers = FrameBuffers(self.frame, self.depth)
        self.row_buffers = row_buffers(n)


def level_screen(width: int, height: int, half: float) -> Screen:
    """The pixel-centre tangents of a level camera; ``half`` is tan(horizontal fov / 2)."""
    ucol = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * half
    srow = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * half * height / width
    return Screen(ucol, srow)


def pitched_screen(width: int, height: int, half: float, pitch: float) -> Screen | None:
    """A level screen covering the pitched frustum, with the map back to the pitched pixels.

    A pure rotation of the camera maps images by a homography: the pitched pixel with tangents
    (u, v) sees the level tangents u0 = u / den, v0 = (sin p + v cos p) / den, den = cos p -
    v sin p. The level screen is sampled at least as densely as the output everywhere.
    """
    u = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * half
    v = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * half * height / width
    den = math.cos(pitch) - v * math.sin(pitch)
    if den.min() < 0.25:
        return None
    density = width / (2.0 * half) / den.min()  # pixels per unit tangent
    u0 = u[None, :] / den[:, None]
    v0 = (math.sin(pitch) + v * math.cos(pitch)) / den
    n_cols = int(math.ceil(2.0 * np.abs(u0).max() * density)) + 2
    n_rows = int(math.ceil((v0.max() - v0.min()) * density)) + 2
    if n_cols * n_rows > MAX_VIRTUAL_PIXELS * width * height:
        return None
    ucol = (np.arange(n_cols) + 0.5 - n_cols / 2.0) / density
    s_top = v0.max() + 0.5 / density
    srow = s_top - (np.arange(n_rows) + 0.5) / density
    cols = np.rint(u0 * density + n_cols / 2.0 - 0.5).astype(np.int64)
    rows = np.rint((s_top - v0) * density - 0.5).astype(np.int64)
    rows = np.broadcast_to(rows[:, None], (height, width))
    cols = np.clip(cols, 0, n_cols - 1)
    rows = np.ascontiguousarray(np.clip(rows, 0, n_rows - 1))
    return Screen(ucol, srow, rows, np.ascontiguousarray(cols))
