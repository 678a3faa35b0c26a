"""Tests of the voxel textures and renderer on tiny hand-built worlds.

The golden image lives in tests/data/golden_render.png. After an intended change to the look of
the renderer, regenerate it with ``python tests/test_render.py --regen`` (or run pytest with
``GEQL_REGEN_GOLDEN=1``) and check the new picture by eye before committing it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from geql.envs.voxel.render.renderer import Renderer, SkyLight
from geql.envs.voxel.render.textures import flat_atlas, make_atlas
from geql.envs.voxel.sim.blocks import N_BLOCK_TYPES, Block
from geql.errors import ConfigError

GOLDEN = Path(__file__).parent / "data" / "golden_render.png"


def flat_world(size: int = 32, height: int = 16, ground: int = 4) -> np.ndarray:
    blocks = np.zeros((size, size, height), dtype=np.uint8)
    blocks[:, :, : ground - 1] = Block.DIRT
    blocks[:, :, ground - 1] = Block.GRASS
    return blocks


def golden_world() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """8x8x6 world: grass floor, a pond, stone, a tree, wool; one creature."""
    b = np.zeros((8, 8, 6), dtype=np.uint8)
    b[:, :, 0] = Block.GRASS
    b[1:3, 4:7, 0] = Block.WATER
    b[5, 5, 1:4] = Block.LOG
    b[4:7, 4:7, 3:5] = Block.LEAVES
    b[5, 5, 4] = Block.LEAVES
    b[2, 2, 1] = Block.STONE
    b[6, 1, 1:3] = Block.WOOL_RED
    b[0, 7, 1] = Block.PLANKS
    creature = np.array([[3.2, 4.0, 1.0, 3.9, 4.9, 1.8, 220.0, 220.0, 230.0]])
    eye = np.array([4.0, 0.5, 2.6])
    return b, eye, creature


def render_golden() -> np.ndarray:
    blocks, eye, creature = golden_world()
    return Renderer(64, 48).render(blocks, eye, 0.0, -0.25, creatures=creature)


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    return Renderer(96, 72)


def test_atlas_shape_and_determinism():
    a, b = make_atlas(3), make_atlas(3)
    assert a.shape == (N_BLOCK_TYPES, 3, 16, 16, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, make_atlas(4))
    # Every textured face varies (not flat); leaves, and only leaves, have cut-out holes.
    for block in list(Block)[1:]:
        assert a[block].std(axis=(1, 2)).mean() > 2.0, block.name
        holes = np.all(a[block] == 0, axis=-1).any()
        assert holes == (block == Block.LEAVES), block.name


def test_identical_inputs_give_identical_bytes(renderer):
    blocks, eye, creature = golden_world()
    sky = SkyLight(time_of_day=0.1, fog=0.3, rain=0.5, cloud_offset=3.0)
    a = renderer.render(blocks, eye, 0.3, -0.2, sky=sky, creatures=creature)
    b = Renderer(96, 72).render(blocks, eye, 0.3, -0.2, sky=sky, creatures=creature)
    assert a.dtype == np.uint8 and a.shape == (72, 96, 3) and a.flags.c_contiguous
    assert a.tobytes() == b.tobytes()


def scattered_world() -> np.ndarray:
    rng = np.random.default_rng(0)
    blocks = flat_world(24, 12)
    blocks[rng.integers(0, 24, 60), rng.integers(0, 24, 60), rng.integers(3, 9, 60)] = rng.choice(
        [Block.STONE, Block.LEAVES, Block.WATER, Block.LOG], 60
    )
    return blocks


def pooled_world() -> np.ndarray:
    """The scattered world with its water in a pond on the ground, not floating in the air."""
    blocks = scattered_world()
    blocks[blocks == Block.WATER] = Block.STONE
    blocks[4:10, 8:14, 3] = Block.WATER
    blocks[4:10, 8:14, 2] = Block.SAND
    return blocks


def test_column_walk_matches_per_ray_walk():
    blocks, eye = scattered_world(), np.array([12.3, 3.4, 5.1])
    fast = Renderer(80, 60, method="raycast").render(blocks, eye, 0.4)
    slow = Renderer(80, 60, method="raycast", column_walk=False).render(blocks, eye, 0.4)
    diff = np.abs(fast.astype(int) - slow)
    assert diff.mean() < 0.5 and (diff.max(axis=-1) > 8).mean() < 0.005


@pytest.mark.parametrize("yaw", [0.4, np.pi / 2, 2.0])
def test_columns_match_the_ray_caster_at_pitch_zero(yaw):
    # Same geometry, textures, water and sky; only table quantization and the simpler water
    # record (length from the first water face to the hit; the ray caster also notices a ray
    # leaving the water, which only matters for water floating in the air) move a few pixels.
    blocks, eye = pooled_world(), np.array([12.3, 3.4, 5.1])
    creature = np.array([[11.0, 9.0, 4.0, 12.2, 10.5, 5.1, 240.0, 120.0, 160.0]])
    sky = SkyLight(time_of_day=0.1, rain=0.4, cloud_offset=2.0)
    args = (blocks, eye, yaw, 0.0, sky, creature)
    new = Renderer(80, 60, draw_arm=True).render(*args)
    old = Renderer(80, 60, draw_arm=True, method="raycast").render(*args)
    diff = np.abs(new.astype(int) - old)
    assert diff.mean() < 0.6 and (diff.max(axis=-1) > 8).mean() < 0.01


def test_pitched_columns_match_the_ray_caster():
    # The pitched view is resampled from a level one: edges agree, texels shift by < 1 pixel.
    blocks, eye = pooled_world(), np.array([12.3, 3.4, 5.1])
    new = Renderer(160, 120).render(blocks, eye, 0.4, -0.25)
    old = Renderer(160, 120, method="raycast").render(blocks, eye, 0.4, -0.25)
    # Measured: 5.1 raw (texel-edge aliasing of the grass), 1.9 once blurred.
    assert np.abs(new.astype(int) - old).mean() < 6.0
    blur = [cv2.GaussianBlur(img, (7, 7), 2.0).astype(int) for img in (new, old)]
    assert np.abs(blur[0] - blur[1]).mean() < 2.5
    sky = [np.all(img == img[0, 0], axis=-1) for img in (new, old)]  # the plain sky pixels
    assert (sky[0] != sky[1]).mean() < 0.01


def test_steep_pitch_falls_back_to_the_ray_caster():
    blocks, eye = scattered_world(), np.array([12.3, 3.4, 5.1])
    new = Renderer(48, 36).render(blocks, eye, 0.4, 1.3)
    old = Renderer(48, 36, method="raycast").render(blocks, eye, 0.4, 1.3)
    assert np.array_equal(new, old)


def test_world_height_need_not_be_a_multiple_of_eight():
    blocks, eye = scattered_world(), np.array([12.3, 3.4, 5.1])
    padded = np.zeros((24, 24, 16), dtype=np.uint8)
    padded[:, :, :12] = blocks
    renderer = Renderer(64, 48)
    assert np.array_equal(renderer.render(blocks, eye, 0.4), renderer.render(padded, eye, 0.4))


def test_in_place_edits_of_the_world_are_seen():
    blocks, eye = flat_world(), np.array([16.5, 10.5, 5.6])
    renderer = Renderer(64, 48)
    before = renderer.render(blocks, eye, 0.0).copy()
    blocks[14:19, 13, 4:7] = Block.STONE
    assert not np.array_equal(before, renderer.render(blocks, eye, 0.0))


def test_red_block_north_is_in_the_centre_only_when_facing_north(renderer):
    blocks = flat_world()
    blocks[16, 22, 4:6] = Block.WOOL_RED
    eye = np.array([16.5, 16.5, 4 + 1.6])
    north = renderer.render(blocks, eye, 0.0)
    east = renderer.render(blocks, eye, np.pi / 2)

    def is_red(px: np.ndarray) -> bool:
        r, g, b = (int(c) for c in px)
        return r > 60 and r > 2 * g and r > 2 * b

    assert is_red(north[36, 48])
    assert not is_red(east[36, 48])
    assert not any(is_red(px) for px in east.reshape(-1, 3))


def test_pitch_up_shows_sky(renderer):
    blocks = flat_world()
    eye = np.array([16.5, 16.5, 5.6])
    up = renderer.render(blocks, eye, 0.0, 1.2, sky=SkyLight(clouds=False))
    down = renderer.render(blocks, eye, 0.0, -1.2)
    assert up[..., 2].mean() > up[..., 0].mean() + 30  # blue sky everywhere
    assert down[..., 1].mean() > down[..., 2].mean() + 20  # green grass everywhere


def test_midnight_is_darker_than_noon(renderer):
    blocks = flat_world()
    eye = np.array([16.5, 16.5, 5.6])
    noon = renderer.render(blocks, eye, 0.0, sky=SkyLight(time_of_day=0.25))
    night = renderer.render(blocks, eye, 0.0, sky=SkyLight(time_of_day=0.75))
    dawn = renderer.render(blocks, eye, 0.0, sky=SkyLight(time_of_day=0.0))
    assert night.mean() < 0.4 * noon.mean()
    assert night[..., 2].mean() > night[..., 0].mean()  # night is blue-ish
    ground = slice(40, 72)
    warmth = dawn[ground, :, 0].mean() / dawn[ground, :, 2].mean()
    assert warmth > noon[ground, :, 0].mean() / noon[ground, :, 2].mean()  # sunrise is warm


def test_fog_blends_towards_sky_colour(renderer):
    blocks = flat_world(64, 16)
    blocks[20:44, 50:52, 4:12] = Block.STONE  # a grey wall 34 blocks ahead
    eye = np.array([32.5, 16.5, 5.6])
    clear = renderer.render(blocks, eye, 0.0, sky=SkyLight(clouds=False))
    foggy = renderer.render(blocks, eye, 0.0, sky=SkyLight(clouds=False, fog=3.0))
    wall = (slice(36, 40), slice(40, 56))
    horizon_colour = renderer.render(np.zeros_like(blocks), eye, 0.0, sky=SkyLight(clouds=False))[
        36, 48
    ].astype(float)
    d_clear = np.abs(clear[wall].astype(float) - horizon_colour).mean()
    d_foggy = np.abs(foggy[wall].astype(float) - horizon_colour).mean()
    assert d_foggy < 0.3 * d_clear


def test_creatures_appear_and_hide_behind_walls(renderer):
    blocks = flat_world()
    eye = np.array([16.5, 10.5, 5.6])
    pig = np.array([[16.0, 15.0, 4.0, 17.0, 16.5, 5.0, 240.0, 120.0, 160.0]])
    empty = renderer.render(blocks, eye, 0.0, pitch=-0.3)
    seen = renderer.render(blocks, eye, 0.0, pitch=-0.3, creatures=pig)
    changed = np.abs(seen.astype(int) - empty).max(axis=-1) > 30
    assert changed.sum() > 100
    assert seen[changed].std(axis=0).max() > 10  # textured, not flat
    blocks[14:19, 13, 4:7] = Block.STONE  # a wall between the eye and the creature
    hidden = renderer.render(blocks, eye, 0.0, pitch=-0.3, creatures=pig)
    wall_only = renderer.render(blocks, eye, 0.0, pitch=-0.3)
    assert np.array_equal(hidden, wall_only)


def test_creatures_behind_the_eye_or_beside_it_are_handled(renderer):
    blocks = flat_world()
    eye = np.array([16.5, 16.5, 5.6])
    plain = renderer.render(blocks, eye, 0.0)
    behind = np.array([[16.0, 12.0, 4.0, 17.0, 13.5, 5.0, 240.0, 120.0, 160.0]])
    assert np.array_equal(renderer.render(blocks, eye, 0.0, creatures=behind), plain)
    # A box straddling the eye's plane (partly behind it) is still drawn where it is in front.
    beside = np.array([[17.2, 15.5, 4.0, 18.2, 18.5, 6.0, 240.0, 120.0, 160.0]])
    drawn = renderer.render(blocks, eye, 0.0, creatures=beside)
    assert (np.abs(drawn.astype(int) - plain).max(axis=-1) > 30)[:, 48:].mean() > 0.2
    old = Renderer(96, 72, method="raycast").render(blocks, eye, 0.0, creatures=beside)
    assert np.abs(drawn.astype(int) - old).mean() < 2.0


def test_water_lets_the_floor_show_through(renderer):
    blocks = flat_world()
    blocks[10:24, 14:24, 3] = Block.WATER
    blocks[10:24, 14:24, 2] = Block.SAND
    eye = np.array([16.5, 12.5, 5.6])
    sand = renderer.render(blocks, eye, 0.0, pitch=-0.7)
    blocks[10:24, 14:24, 2] = Block.STONE
    stone = renderer.render(blocks, eye, 0.0, pitch=-0.7)
    assert np.abs(sand.astype(int) - stone).mean() > 5  # what lies beneath changes the view


def test_rain_and_arm_change_the_frame(renderer):
    blocks = flat_world()
    eye = np.array([16.5, 16.5, 5.6])
    dry = renderer.render(blocks, eye, 0.0)
    wet = renderer.render(blocks, eye, 0.0, sky=SkyLight(rain=1.0))
    assert wet.mean() < dry.mean()
    arm = Renderer(96, 72, draw_arm=True).render(blocks, eye, 0.0)
    corner = (slice(54, 72), slice(64, 96))
    assert np.abs(arm[corner].astype(int) - dry[corner]).mean() > 10
    assert np.array_equal(arm[:30, :40], dry[:30, :40])


@pytest.mark.parametrize("method", ["columns", "raycast"])
def test_parallel_matches_serial(method):
    blocks, eye, creature = golden_world()
    serial = Renderer(64, 48, method=method).render(blocks, eye, 0.0, creatures=creature)
    parallel = Renderer(64, 48, method=method, parallel=True)
    assert np.array_equal(serial, parallel.render(blocks, eye, 0.0, creatures=creature))


def test_textures_feed_keypoint_detectors():
    blocks = flat_world(48, 20)
    blocks[20:30, 30:32, 4:9] = Block.COBBLESTONE
    blocks[12:16, 26:30, 4:7] = Block.PLANKS
    blocks[30, 24, 4:8] = Block.LOG
    blocks[28:33, 22:27, 8:10] = Block.LEAVES
    eye = np.array([24.5, 16.5, 5.6])
    sift = cv2.SIFT_create()

    def keypoints(atlas: np.ndarray) -> int:
        frame = Renderer(320, 240, atlas=atlas).render(blocks, eye, 0.0, -0.25)
        return len(sift.detect(cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), None))

    textured, flat = keypoints(make_atlas(0)), keypoints(flat_atlas(make_atlas(0)))
    assert textured > 150
    assert flat < 0.5 * textured


def test_bad_arguments_raise_config_errors(renderer):
    with pytest.raises(ConfigError):
        Renderer(width=0)
    with pytest.raises(ConfigError):
        Renderer(fov_deg=180.0)
    with pytest.raises(ConfigError):
        Renderer(method="magic")
    with pytest.raises(ConfigError):
        Renderer(atlas=np.zeros((3, 3, 16, 16, 3), dtype=np.uint8))
    with pytest.raises(ConfigError):
        SkyLight(time_of_day=1.5)
    with pytest.raises(ConfigError):
        SkyLight(rain=2.0)
    blocks = flat_world()
    with pytest.raises(ConfigError):
        renderer.render(blocks.astype(np.int32), np.zeros(3), 0.0)
    with pytest.raises(ConfigError):
        renderer.render(blocks, np.zeros(2), 0.0)
    with pytest.raises(ConfigError):
        renderer.render(blocks, np.zeros(3), 0.0, out=np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ConfigError):
        renderer.render(blocks, np.zeros(3), 0.0, creatures=np.zeros((1, 6)))


def test_golden_image():
    frame = render_golden()
    if os.environ.get("GEQL_REGEN_GOLDEN"):
        write_golden(frame)
    golden = cv2.imread(str(GOLDEN), cv2.IMREAD_COLOR)
    assert golden is not None, f"missing {GOLDEN}; run python tests/test_render.py --regen"
    golden = cv2.cvtColor(golden, cv2.COLOR_BGR2RGB)
    assert golden.shape == frame.shape
    assert np.abs(golden.astype(int) - frame).mean() < 2.0


def write_golden(frame: np.ndarray) -> None:
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(GOLDEN), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))


if __name__ == "__main__":
    if "--regen" in sys.argv:
        write_golden(render_golden())
        print(f"wrote {GOLDEN}")
