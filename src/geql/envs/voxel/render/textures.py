"""Procedural 16x16 block textures, one per block type and face (top, side, bottom).

Flat colours would starve the SIFT/ORB keypoint pipeline of the paper's visual tasks, so every
face carries a deterministic pattern: grain, speckles, rings, planks, weave, ripples. The atlas is
a pure function of ``seed``.

Cut-out convention: a texel that is exactly ``(0, 0, 0)`` in a block that is neither opaque nor
liquid (leaves) is a hole the renderer looks through. Every other texel is clipped to >= 1 so no
texture makes a hole by accident.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from geql.envs.voxel.sim.blocks import BASE_COLOR, N_BLOCK_TYPES, Block

TEXTURE_SIZE = 16
FACE_TOP, FACE_SIDE, FACE_BOTTOM = 0, 1, 2

_S = TEXTURE_SIZE
_ROWS, _COLS = np.mgrid[0:_S, 0:_S]


def _base(block: Block) -> np.ndarray:
    return BASE_COLOR[block].astype(np.float64)


def _tint(color: np.ndarray, brightness: np.ndarray) -> np.ndarray:
    """A (16, 16, 3) image: ``color`` scaled texel by texel."""
    return color[None, None, :] * brightness[:, :, None]


def _smooth_noise(rng: np.random.Generator, cell: int) -> np.ndarray:
    """Value noise in [-1, 1] with features ``cell`` texels wide; tiles across block edges."""
    n = _S // cell
    coarse = rng.uniform(-1.0, 1.0, size=(n, n))
    pos = (np.arange(_S) + 0.5) / cell - 0.5
    i0 = np.floor(pos).astype(int)
    f = pos - i0
    f = f * f * (3.0 - 2.0 * f)
    a, b = i0 % n, (i0 + 1) % n
    rows = coarse[a] * (1 - f)[:, None] + coarse[b] * f[:, None]
    return rows[:, a] * (1 - f)[None, :] + rows[:, b] * f[None, :]


def _voronoi(rng: np.random.Generator, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-site index and edge closeness (second minus first distance), tiling."""
    sites = rng.uniform(0, _S, size=(n_cells, 2))
    d = np.full((n_cells, _S, _S), np.inf)
    for oy in (-_S, 0, _S):
        for ox in (-_S, 0, _S):
            dy = _ROWS[None] + 0.5 - (sites[:, 0, None, None] + oy)
            dx = _COLS[None] + 0.5 - (sites[:, 1, None, None] + ox)
            d = np.minimum(d, np.hypot(dx, dy))
    order = np.sort(d, axis=0)
    return np.argmin(d, axis=0), order[1] - order[0]


def _grainy(block: Block, rng: np.random.Generator, amount: float, speckle: float) -> np.ndarray:
    """Per-texel jitter plus a few dark and light speckles: the look of dirt, sand, snow."""
    b = 1.0 + amount * rng.normal(size=(_S, _S)) + 0.5 * amount * _smooth_noise(rng, 4)
    spots = rng.random((_S, _S))
    b[spots < speckle] *= 0.72
    b[spots > 1.0 - speckle] *= 1.18
    return _tint(_base(block), b)


def _dirt(rng: np.random.Generator) -> np.ndarray:
    return _grainy(Block.DIRT, rng, 0.10, 0.08)


def _grass_top(rng: np.random.Generator) -> np.ndarray:
    blades = rng.choice([0.78, 0.9, 1.0, 1.12], size=(_S, _S), p=[0.2, 0.3, 0.3, 0.2])
    img = _tint(_base(Block.GRASS), blades + 0.12 * _smooth_noise(rng, 4))
    img[..., 0] *= 1.0 + 0.1 * _smooth_noise(rng, 8)  # patches of yellower grass
    return img


def _grass_side(rng: np.random.Generator) -> np.ndarray:
    img = _dirt(rng)
    top = _grass_top(rng)
    depth = rng.integers(2, 6, size=_S)  # ragged fringe: how far the grass hangs down per column
    mask = _ROWS < depth[None, :]
    img[mask] = top[mask]
    return img


def _stone(rng: np.random.Generator) -> np.ndarray:
    b = 1.0 + 0.06 * rng.normal(size=(_S, _S)) + 0.12 * _smooth_noise(rng, 4)
    _, edge = _voronoi(rng, 7)
    b[edge < 0.6] *= 0.8  # faint cracks between rock grains
    spots = rng.random((_S, _S))
    b[spots < 0.07] *= 0.7
    b[spots > 0.95] *= 1.2
    return _tint(_base(Block.STONE), b)


def _pebbles(block: Block, rng: np.random.Generator, n: int, mortar: float) -> np.ndarray:
    """Stones of different shades separated by dark gaps: gravel, cobblestone."""
    cell, edge = _voronoi(rng, n)
    shade = rng.uniform(0.75, 1.25, size=n)[cell]
    b = shade * (1.0 + 0.06 * rng.normal(size=(_S, _S)))
    b[edge < mortar] *= 0.55
    return _tint(_base(block), b)


def _sand(rng: np.random.Generator) -> np.ndarray:
    return _grainy(Block.SAND, rng, 0.05, 0.1)


def _water(rng: np.random.Generator) -> np.ndarray:
    phase = rng.uniform(0, 2 * np.pi, size=3)
    wave = (
        np.sin(2 * np.pi * (_COLS + 0.5 * _ROWS) / 8.0 + phase[0])
        + 0.6 * np.sin(2 * np.pi * (_ROWS - 0.3 * _COLS) / 16.0 + phase[1])
        + 0.4 * _smooth_noise(rng, 4)
    )
    b = 1.0 + 0.1 * wave
    b[wave > 1.25] *= 1.25  # ripple crests catch the light
    return _tint(_base(Block.WATER), b)


def _bark(rng: np.random.Generator) -> np.ndarray:
    columns = rng.uniform(0.7, 1.15, size=_S)
    b = columns[None, :] * (1.0 + 0.08 * rng.normal(size=(_S, _S)))
    grooves = rng.random((_S, _S)) < 0.12
    b[grooves] *= 0.7
    return _tint(_base(Block.LOG), b)


def _log_end(rng: np.random.Generator) -> np.ndarray:
    centre = 7.5 + rng.uniform(-0.5, 0.5, size=2)
    r = np.hypot(_ROWS - centre[0], _COLS - centre[1])
    rings = 1.0 + 0.14 * np.sin(r * 2.2) + 0.05 * rng.normal(size=(_S, _S))
    img = _tint(_base(Block.PLANKS), rings)
    border = np.maximum(np.abs(_ROWS - 7.5), np.abs(_COLS - 7.5)) > 6.5
    img[border] = _bark(rng)[border]
    return img


def _leaves(rng: np.random.Generator) -> np.ndarray:
    b = rng.uniform(0.75, 1.2, size=(_S, _S)) + 0.15 * _smooth_noise(rng, 4)
    img = _tint(_base(Block.LEAVES), b)
    spots = rng.random((_S, _S))
    img[spots < 0.15] *= 0.55
    img = np.clip(img, 1, 255)
    img[spots > 0.82] = 0.0  # holes the renderer sees through
    return img


def _snow(rng: np.random.Generator) -> np.ndarray:
    img = _grainy(Block.SNOW, rng, 0.03, 0.05)
    img[..., 2] *= 1.0 + 0.02 * _smooth_noise(rng, 4)
    return img


def _bedrock(rng: np.random.Generator) -> np.ndarray:
    b = 1.0 + 0.6 * _smooth_noise(rng, 2) + 0.2 * rng.normal(size=(_S, _S))
    return _tint(_base(Block.BEDROCK), np.clip(b, 0.3, 2.5))


def _wool(block: Block) -> Callable[[np.random.Generator], np.ndarray]:
    def make(rng: np.random.Generator) -> np.ndarray:
        weave = np.where(((_ROWS // 2) + (_COLS // 2)) % 2 == 0, 1.06, 0.92)
        diagonal = np.where((_ROWS + _COLS) % 4 == 0, 0.9, 1.0)
        b = weave * diagonal * (1.0 + 0.04 * rng.normal(size=(_S, _S)))
        return _tint(_base(block), b)

    return make


def _planks(rng: np.random.Generator) -> np.ndarray:
    board = _ROWS // 4
    shade = rng.uniform(0.88, 1.1, size=4)[board]
    grain = 0.06 * np.sin(_COLS * rng.uniform(0.6, 1.4) + _ROWS * 1.7) + 0.05 * rng.normal(
        size=(_S, _S)
    )
    b = shade + grain
    b[_ROWS % 4 == 3] *= 0.6  # gaps between boards
    joint = rng.integers(0, _S, size=4)[board]  # each board ends at its own place
    b[(_COLS == joint) & (_ROWS % 4 != 3)] *= 0.7
    return _tint(_base(Block.PLANKS), b)


def _same(make: Callable) -> tuple[Callable, Callable, Callable]:
    return make, make, make


_FACES: dict[Block, tuple[Callable, Callable, Callable]] = {
    Block.GRASS: (_grass_top, _grass_side, _dirt),
    Block.DIRT: _same(_dirt),
    Block.STONE: _same(_stone),
    Block.SAND: _same(_sand),
    Block.GRAVEL: _same(lambda rng: _pebbles(Block.GRAVEL, rng, 14, 0.5)),
    Block.WATER: _same(_water),
    Block.LOG: (_log_end, _bark, _log_end),
    Block.LEAVES: _same(_leaves),
    Block.SNOW: _same(_snow),
    Block.BEDROCK: _same(_bedrock),
    Block.WOOL_BLUE: _same(_wool(Block.WOOL_BLUE)),
    Block.WOOL_RED: _same(_wool(Block.WOOL_RED)),
    Block.WOOL_YELLOW: _same(_wool(Block.WOOL_YELLOW)),
    Block.WOOL_WHITE: _same(_wool(Block.WOOL_WHITE)),
    Block.PLANKS: _same(_planks),
    Block.COBBLESTONE: _same(lambda rng: _pebbles(Block.COBBLESTONE, rng, 8, 0.9)),
}


def make_atlas(seed: int = 0) -> np.ndarray:
    """Build the texture atlas.

    Parameters
    ----------
    seed : int
        Seed of the texture patterns; the same seed always gives the same bytes.

    Returns
    -------
    np.ndarray
        uint8 array of shape ``(N_BLOCK_TYPES, 3, 16, 16, 3)``: block id, face (0 top, 1 side,
        2 bottom), texel row (row 0 is the top of a side face), texel column, RGB. Block types
        without a pattern of their own (air, or ids added later) get speckled base colour.
    """
    atlas = np.zeros((N_BLOCK_TYPES, 3, _S, _S, 3), dtype=np.uint8)
    for block in Block:
        if block == Block.AIR:
            continue
        makers = _FACES.get(block) or _same(lambda rng, b=block: _grainy(b, rng, 0.08, 0.08))
        for face, make in enumerate(makers):
            rng = np.random.default_rng([seed, int(block), face])
            img = np.clip(make(rng), 0, 255)
            holes = np.all(img < 0.5, axis=-1)
            img = np.clip(np.rint(img), 1, 255)
            if block == Block.LEAVES:
                img[holes] = 0
            atlas[block, face] = img.astype(np.uint8)
    return atlas


def flat_atlas(atlas: np.ndarray) -> np.ndarray:
    """The atlas with every face filled by its mean colour (holes kept): a texture-less control."""
    flat = np.empty_like(atlas)
    solid = np.any(atlas > 0, axis=-1, keepdims=True)
    for block in range(atlas.shape[0]):
        for face in range(atlas.shape[1]):
            texels = atlas[block, face][solid[block, face, ..., 0]]
            mean = texels.mean(axis=0) if len(texels) else np.zeros(3)
            flat[block, face] = np.clip(np.rint(mean), 1, 255).astype(np.uint8)
    return np.where(solid, flat, 0).astype(np.uint8)
