"""Top-down maps of a voxel world, with the agent's path drawn on top (for people, not agents)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from geql.atomic import atomic_write_bytes, check_output_path
from geql.envs.voxel.sim.blocks import BASE_COLOR, LIQUID
from geql.errors import GeqlError


def surface(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height index and block id of the highest non-air block of every column."""
    filled = blocks != 0
    top = blocks.shape[2] - 1 - np.argmax(filled[:, :, ::-1], axis=2)
    top = np.where(filled.any(axis=2), top, 0)
    ids = np.take_along_axis(blocks, top[:, :, None], axis=2)[:, :, 0]
    return top, ids


def top_down_map(
    blocks: np.ndarray,
    path: Sequence[Sequence[int]] | None = None,
    scale: int = 4,
    creatures: np.ndarray | None = None,
) -> np.ndarray:
    """An RGB ``uint8`` map, north up: block colours shaded by height, hill-shaded, with the path.

    ``path`` is a sequence of ``(x, y, ...)`` cells: drawn as a line, a white dot at the start and a
    red dot at the end. ``creatures`` are renderer boxes ``(n, 9)``, drawn as small squares.
    """
    top, ids = surface(blocks)
    sz = blocks.shape[2]
    colour = BASE_COLOR[ids].astype(np.float32)
    # Light from the north-west: slopes facing it are brighter, so hills read as hills.
    gx = np.gradient(top.astype(np.float32), axis=0)
    gy = np.gradient(top.astype(np.float32), axis=1)
    shade = 0.55 + 0.45 * top[:, :, None] / sz + 0.06 * (gy - gx)[:, :, None]
    water = LIQUID[ids][:, :, None]
    shade = np.where(water, 0.9, shade)
    image = np.clip(colour * shade, 0, 255).astype(np.uint8)
    # Array axes are (x east, y north); images are (row down, column right).
    image = np.ascontiguousarray(np.transpose(image, (1, 0, 2))[::-1])
    image = cv2.resize(
        image, (image.shape[1] * scale, image.shape[0] * scale), interpolation=cv2.INTER_NEAREST
    )
    height = image.shape[0]

    def pixel(x: float, y: float) -> tuple[int, int]:
        return int((x + 0.5) * scale), int(height - (y + 0.5) * scale)

    if creatures is not None:
        for box in np.asarray(creatures):
            cx, cy = (box[0] + box[3]) / 2 - 0.5, (box[1] + box[4]) / 2 - 0.5
            colour_box = tuple(int(c) for c in box[6:9])
            px, py = pixel(cx, cy)
            half = max(scale // 2, 1)
            cv2.rectangle(image, (px - half, py - half), (px + half, py + half), colour_box, -1)
    if path is not None and len(path) > 0:
        points = np.array([pixel(p[0], p[1]) for p in path], dtype=np.int32)
        cv2.polylines(image, [points.reshape(-1, 1, 2)], False, (255, 60, 40), max(scale // 3, 1))
        radius = max(scale // 2 + 1, 2)
        cv2.circle(image, tuple(int(v) for v in points[0]), radius, (255, 255, 255), -1)
        cv2.circle(image, tuple(int(v) for v in points[-1]), radius, (220, 20, 20), -1)
    return image


IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp")


def save_map(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB image (PNG, JPEG or BMP, by extension) atomically; GeqlError if it cannot."""
    path = check_output_path(path, "image", IMAGE_EXTENSIONS)
    ok, encoded = cv2.imencode(path.suffix.lower(), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise GeqlError(f"could not encode image {path}")
    atomic_write_bytes(path, encoded.tobytes())
    return path
