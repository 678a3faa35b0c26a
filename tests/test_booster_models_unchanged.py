"""The booster's models do not move under refactoring: each case below trains for a few thousand
steps with seed 0 and its learned arrays (``agent._state_arrays()``) must hash to the digest
recorded on the commit before the booster was split into parts (issue 34).

The cases are CartPole, Acrobot and Blackjack under the ``paper`` and ``geql`` presets, and
CartPole under settings that reach the booster's other paths (the shared and feature encodings,
the distilled cap, histogram splits, subsamples, n-step, Double-Q, Huber, advantage learning,
the target's warm-up). Rewriting a digest is a decision about results, never a refactor's.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import geql

STEPS = 3000

CASES: dict[str, tuple[str, str, dict]] = {
    "cartpole-paper": ("CartPole-v1", "paper", {}),
    "cartpole-geql": ("CartPole-v1", "geql", {}),
    "acrobot-paper": ("Acrobot-v1", "paper", {}),
    "acrobot-geql": ("Acrobot-v1", "geql", {}),
    "blackjack-paper": ("Blackjack-v1", "paper", {}),
    "blackjack-geql": ("Blackjack-v1", "geql", {}),
    "cartpole-long-run": ("CartPole-v1", "geql-long-run", {}),
    "cartpole-v1": ("CartPole-v1", "geql-v1", {}),
    "cartpole-feature-cap": (
        "CartPole-v1",
        "geql",
        {"action_encoding": "feature", "max_trees": 40, "n_step": 3, "huber_quantile": 0.9},
    ),
    "cartpole-shared-cap-bins": (
        "CartPole-v1",
        "geql-v1",
        {"max_trees": 30, "max_bins": 64, "double_q": True, "target_every": 5},
    ),
    "cartpole-subsample": (
        "CartPole-v1",
        "geql",
        {"batch_size": 500, "target_warmup": 50, "advantage_learning": 0.5},
    ),
    "cartpole-feature-bins": (
        "CartPole-v1",
        "geql",
        {"action_encoding": "feature", "max_bins": 32, "batch_size": 300},
    ),
}

DIGESTS: dict[str, str] = {
    "acrobot-geql": "d717a4fef958560be69eaf0e6a66c912a9345e67b93aeba21e2eae221a1ab0d6",
    "acrobot-paper": "6e8997c5039f817506a26a2b0e70698a9dfe0dc18316e293a0bd390d50ce6a5f",
    "blackjack-geql": "022725143aa0e2de9c085a0b7e9cf96a51763f776d33a3451c1b84a225a8e18d",
    "blackjack-paper": "46c26bbe1f309e1e649817910d3869bf3f9d1570695894af1dd0cf4e42bb4e5d",
    "cartpole-feature-bins": "aea38ed30e960744dcbe73dba0f451ed2eea677b7847a699918037cd5631c7bb",
    "cartpole-feature-cap": "c2c79637f1c589abf3fd25841cb7bc29c4c15a75574ca96b08257484b922bf5e",
    "cartpole-geql": "96e5ccc053a5e25c9ae10a2e63853a8715427ee5171a3e475540de564fada4f3",
    "cartpole-long-run": "5841a2a1a6bf7bf0b1c33bbb3539da4be1ddebc8bf47cea4360d58cf6ffe8a1d",
    "cartpole-paper": "b1d148ad5bca744448992baade7c4846d5d3814a190974f18309cce1f7d3675f",
    "cartpole-shared-cap-bins": "b57259645a37d1f392bf30545d5d1835bb7c65ed14d78fb50ef5694d01ed13b1",
    "cartpole-subsample": "82a26b4547fd3c7db09b59e909d8fbd27746f98ac783d26aeedae5ed4c473720",
    "cartpole-v1": "40b4680145b3659568e31a25babb2aae1ff45b013fb51dd4003a9060d5241c09",
}


def model_digest(env: str, preset: str, settings: dict) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of the trained agent's arrays."""
    agent = geql.make_agent(env, "booster", seed=0, preset=preset, **settings)
    agent.learn(total_timesteps=STEPS)
    digest = hashlib.sha256()
    for name, array in sorted(agent._state_arrays().items()):
        array = np.ascontiguousarray(array)
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_trained_booster_models_match_the_recorded_digests(case: str) -> None:
    env, preset, settings = CASES[case]
    assert model_digest(env, preset, settings) == DIGESTS[case]


if __name__ == "__main__":  # print the digests, to pin them
    for case in sorted(CASES):
        print(f'    "{case}": "{model_digest(*CASES[case])}",')
