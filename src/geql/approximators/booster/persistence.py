"""The booster's learned state as named arrays: its trees, the distilled part, the snapshot ids.

Only the model is saved, not the buffer: a loaded booster acts as the saved one did and learns on
from its trees with an empty buffer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from geql.errors import ConfigError, CorruptFileError
from geql.trees import TreeEnsemble

if TYPE_CHECKING:  # the model imports this module
    from geql.approximators.booster.model import BoostedQ


def to_arrays(q: BoostedQ, prefix: str = "") -> dict[str, np.ndarray]:
    """``q``'s trees, snapshot ids and distilled part, under ``prefix``."""
    arrays = q.ensemble_.to_arrays(f"{prefix}ensemble_")
    arrays[f"{prefix}snapshot_ids"] = np.array([q._first_tree_id, q._valid_from])
    if q.base_ is not None:
        arrays |= q.base_.to_arrays(f"{prefix}base_")
    return arrays


def load_arrays(q: BoostedQ, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
    """Put back into ``q`` what :func:`to_arrays` wrote; refuse a file that does not fit it."""
    ensemble = TreeEnsemble.from_arrays(arrays, f"{prefix}ensemble_")
    if (ensemble.n_features, ensemble.n_outputs) != (
        q.ensemble_.n_features,
        q.ensemble_.n_outputs,
    ):
        raise ConfigError("saved booster ensemble does not match the agent's feature sizes")
    q.ensemble_ = ensemble
    q.base_ = None
    if f"{prefix}base_meta" in arrays:
        q.base_ = TreeEnsemble.from_arrays(arrays, f"{prefix}base_")
    # Files written before snapshots were kept: the loaded model is the only valid one.
    ids = arrays.get(f"{prefix}snapshot_ids")
    first, valid = (0, ensemble.n_trees) if ids is None else (int(ids[0]), int(ids[1]))
    if ids is not None and not (0 <= first and first <= valid <= first + ensemble.n_trees):
        raise CorruptFileError(f"saved booster snapshot ids {ids.tolist()} are inconsistent")
    q._first_tree_id, q._valid_from = first, valid
