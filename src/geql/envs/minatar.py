"""MinAtar (Young and Tian 2019) as Gymnasium ids, registered when first named, and its featurizers.

MinAtar's five games (Asterix, Breakout, Freeway, Seaquest, Space Invaders) play on a 10 x 10
grid and show it as a ``10 x 10 x C`` boolean frame, one channel per kind of object; channel 0
is the player in every game. ``pip install minatar`` ships ``minatar.gym.register_envs``, but
Gymnasium 1.x no longer calls packages' registration hooks, so the ids exist only after someone
registers them. geql does, from the table below, the first time one of these ids is asked for
(:func:`register_minatar`): ``geql train MinAtar/Breakout-v0``, specs, ``geql tune``, the
experiments' workers and model files then find it. The table is geql's, not the package's: a
model file that names a MinAtar id gets the entry point registered here, ``minatar.gym:BaseEnv``,
never one the file names (docs/security.md).

``-v0`` has MinAtar's full action set (6 actions), ``-v1`` each game's minimal one, as MinAtar
registers them. Both keep MinAtar's defaults, the published setting: sticky actions with
probability 0.1 and difficulty ramping. No time limit, as in MinAtar's ``examples/dqn.py``, which
ran the published results: Freeway ends itself after 2,500 frames, the other games when the
player is hit or runs out of oxygen or lives.
"""

from __future__ import annotations

import importlib.util
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.errors import EnvironmentMismatchError
from geql.featurizers import ENV_DEFAULTS, Featurizer
from geql.registry import BuildContext

# Gymnasium names and MinAtar's module names of the five games.
GAMES: dict[str, str] = {
    "Asterix": "asterix",
    "Breakout": "breakout",
    "Freeway": "freeway",
    "Seaquest": "seaquest",
    "SpaceInvaders": "space_invaders",
}
ENTRY_POINT = "minatar.gym:BaseEnv"
# id -> the keyword arguments MinAtar's own register_envs gives it.
MINATAR_SPECS: dict[str, dict[str, Any]] = {
    f"MinAtar/{name}-v{version}": {"game": game, "use_minimal_action_set": minimal}
    for name, game in GAMES.items()
    for version, minimal in ((0, False), (1, True))
}
MINATAR_IDS: tuple[str, ...] = tuple(MINATAR_SPECS)
# GEQL's default featurizer on every game: the per-channel coordinates (measured against the
# flattened frame by the minatar-side-by-side spec; docs/guide/environments/minatar.md).
ENV_DEFAULTS.update(dict.fromkeys(MINATAR_IDS, "minatar-coords"))

# DQN's return at 5 million frames as MinAtar's authors published it: the moving average of
# returns over 100 episodes, mean of 30 runs, v0 ids (full action set, sticky actions 0.1), read
# off the learning curves of Young and Tian (2019), "MinAtar: An Atari-Inspired Testbed for
# Thorough and Reproducible Reinforcement Learning Experiments", arXiv:1903.03176, as shown in
# github.com/kenjyoung/MinAtar's README, section Results, img/learning_curves.gif (commit
# 4241f24). No table of these numbers is published: each is read to about one unit. Seaquest's
# curve predates MinAtar 1.0.11's fix of its oxygen bar (the README's note).
PUBLISHED_DQN_RETURNS: dict[str, float] = {
    "MinAtar/Asterix-v0": 17.0,
    "MinAtar/Breakout-v0": 10.0,
    "MinAtar/Freeway-v0": 50.0,
    "MinAtar/Seaquest-v0": 20.0,
    "MinAtar/SpaceInvaders-v0": 43.0,
}


def register_minatar(env_id: str) -> bool:
    """Register MinAtar's ids if ``env_id`` is one of them; whether it is.

    Ids already in ``gymnasium.registry`` (registered by the user, or by an earlier call) are
    left as they are.

    Raises
    ------
    EnvironmentMismatchError
        ``env_id`` is a MinAtar id and the ``minatar`` package is not installed.
    """
    if env_id not in MINATAR_SPECS:
        return False
    if env_id in gym.registry:
        return True
    if importlib.util.find_spec("minatar") is None:
        raise EnvironmentMismatchError(
            f"{env_id} needs the minatar package: pip install 'geql[minatar]'"
        )
    for name, kwargs in MINATAR_SPECS.items():
        if name not in gym.registry:
            gym.register(id=name, entry_point=ENTRY_POINT, kwargs=dict(kwargs))
    # Gymnasium calls a -v0 id "out of date" once a -v1 exists; MinAtar's -v1 is the minimal
    # action set, not a newer game, and -v0 is what the published results use.
    warnings.filterwarnings("ignore", message=r".*MinAtar/\w+-v0 is out of date")
    return True


# -- featurizers ---------------------------------------------------------------------------------

# The grid's side in every MinAtar game.
SIDE = 10
# Position features of a channel with no object in it: below every row and column index.
ABSENT = -1.0
# Offsets to the player's nearest object of a channel with none (or no player): past any real
# offset (-9 .. 9), so one split separates "none" from "far".
NO_OFFSET = float(SIDE)
# Per channel: count, min/max/mean row, min/max/mean col.
CHANNEL_FEATURES = ("count", "row_min", "row_max", "row_mean", "col_min", "col_max", "col_mean")


def _frame_channels(space: spaces.Space, name: str) -> int:
    """The channel count of a MinAtar frame space, or an EnvironmentMismatchError."""
    shape = getattr(space, "shape", None)
    if (
        not isinstance(space, spaces.Box)
        or shape is None
        or len(shape) != 3
        or shape[:2] != (SIDE, SIDE)
        or space.dtype.kind not in "bui"
    ):
        raise EnvironmentMismatchError(
            f"featurizer {name!r} needs MinAtar's 10 x 10 x C boolean frames, got {space}"
        )
    return int(shape[2])


def flat_featurizer(space: spaces.Space) -> Featurizer:
    """The frame's ``10 * 10 * C`` cells as 0.0 / 1.0 features, in the frame's own order.

    Feature ``(row * 10 + col) * C + channel`` is cell ``(row, col)`` of ``channel``
    (``numpy.ravel`` of the ``(10, 10, C)`` frame): what geql's default featurizer gives for the
    same space, under a name that checks the space. float64, as every featurizer's output is
    (the approximators read float64 matrices); the values are 0 and 1 only.
    """
    channels = _frame_channels(space, "minatar-flat")

    def flat(obs: Any) -> np.ndarray:
        return np.asarray(obs, dtype=np.float64).ravel()

    return Featurizer(flat, SIDE * SIDE * channels, None, "minatar-flat")


def coords_names(channels: int) -> list[str]:
    """The names of :func:`coords_featurizer`'s features, in order."""
    names = [f"c{c}_{feature}" for c in range(channels) for feature in CHANNEL_FEATURES]
    names += [f"c{c}_{axis}_from_player" for c in range(1, channels) for axis in ("row", "col")]
    return names


def coords_featurizer(space: spaces.Space) -> Featurizer:
    """Per-channel object summaries: where each kind of object is, and where from the player.

    For each channel: the number of set cells, their min, max and mean row and column (``-1``
    when the channel is empty). Then, for each channel but the player's (channel 0), the signed
    row and column offsets from the player's (mean) cell to the nearest set cell of that channel
    (Manhattan distance, ties to the first cell in row-major order; ``10`` when either is
    absent). ``7 * C + 2 * (C - 1)`` features (34 for Breakout's 4 channels, 88 for Seaquest's
    10), named by :func:`coords_names`: few, and each a threshold a depth-2 tree can use ("the
    ball is left of the paddle"), where the flattened frame needs a tree per cell.
    """
    channels = _frame_channels(space, "minatar-coords")
    index = np.arange(SIDE, dtype=np.float64)
    cell_rows = np.repeat(index, SIDE)  # each cell's row and column, row-major
    cell_cols = np.tile(index, SIDE)
    n_summary = channels * len(CHANNEL_FEATURES)
    out = np.empty(n_summary + 2 * (channels - 1))
    summary = out[:n_summary].reshape(channels, len(CHANNEL_FEATURES))
    offsets = out[n_summary:].reshape(channels - 1, 2)

    def extent(hits: np.ndarray, present: np.ndarray) -> tuple[np.ndarray, ...]:
        # hits: (10, C) whether a row (or column) holds an object of the channel
        first = np.where(present, np.argmax(hits, axis=0), ABSENT)
        last = np.where(present, SIDE - 1 - np.argmax(hits[::-1], axis=0), ABSENT)
        return first, last

    def coords(obs: Any) -> np.ndarray:
        frame = np.asarray(obs, dtype=bool)
        per_row = frame.sum(axis=1)  # (10, C) objects of each channel in each row
        per_col = frame.sum(axis=0)
        count = per_row.sum(axis=0).astype(np.float64)
        present = count > 0
        safe = np.maximum(count, 1.0)
        summary[:, 0] = count
        summary[:, 1], summary[:, 2] = extent(per_row > 0, present)
        summary[:, 4], summary[:, 5] = extent(per_col > 0, present)
        summary[:, 3] = np.where(present, index @ per_row / safe, ABSENT)
        summary[:, 6] = np.where(present, index @ per_col / safe, ABSENT)
        offsets.fill(NO_OFFSET)
        if present[0] and channels > 1:
            player_row, player_col = round(summary[0, 3]), round(summary[0, 6])
            distance = np.abs(cell_rows - player_row) + np.abs(cell_cols - player_col)
            cells = frame.reshape(SIDE * SIDE, channels)
            # The nearest object of each channel: the smallest distance among its cells.
            masked = np.where(cells[:, 1:], distance[:, None], np.inf)
            nearest = np.argmin(masked, axis=0)
            found = present[1:]
            offsets[found, 0] = cell_rows[nearest[found]] - player_row
            offsets[found, 1] = cell_cols[nearest[found]] - player_col
        return out.copy()

    return Featurizer(coords, len(coords_names(channels)), None, "minatar-coords")


def build_flat_featurizer(params: None, context: BuildContext) -> Featurizer:
    """The registry's builder of ``minatar-flat``."""
    return flat_featurizer(context.env.observation_space)


def build_coords_featurizer(params: None, context: BuildContext) -> Featurizer:
    """The registry's builder of ``minatar-coords``."""
    return coords_featurizer(context.env.observation_space)
