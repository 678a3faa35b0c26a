"""Where a short Blackjack run's greedy policy loses to the optimum, split by kind of decision.

Trains the booster (epsilon-uniform, as in ``ablation_defaults.py``) for ``--episodes`` hands on
each seed, then splits the gap between the optimal policy's value and the greedy policy's, both
exact, by decision with ``geql.envs.blackjack.decision_regret``: the probability of reaching each
decision times what the policy's action there gives up against the better one followed by
optimal play. The kinds add up to the whole gap (the performance difference lemma); printed as
the mean over seeds of each kind's share of the value per hand, and of how much of the gap it is.

    python benchmarks/blackjack_regret.py [--seeds 20] [--episodes 500] [--preset geql]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import geql
import geql.envs  # noqa: F401  (registers the geql/ ids)
from geql import registry
from geql.cli.types import bounded_int, positive_int
from geql.envs.blackjack import decision_regret, policy_value

KINDS = (
    "hard 12-21: hits where sticking is better",
    "hard 12-21: sticks where hitting is better",
    "below 12: sticks (a hit cannot bust)",
    "soft (usable ace): hits where sticking is better",
    "soft (usable ace): sticks where hitting is better",
)


def kind_of(obs: tuple[int, int, int], action: int) -> str:
    total, _, usable = obs
    if usable:
        return KINDS[3] if action == 1 else KINDS[4]
    if total < 12:
        return KINDS[2]
    return KINDS[0] if action == 1 else KINDS[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=20)
    parser.add_argument("--first-seed", type=bounded_int(0, 2**31), default=0)
    parser.add_argument("--episodes", type=positive_int, default=500)
    parser.add_argument("--preset", default="geql")
    args = parser.parse_args()
    if args.preset not in registry.names("preset"):
        parser.error(
            f"unknown preset {args.preset!r}; choose one of {list(registry.names('preset'))}"
        )
    best = policy_value("optimal")
    losses = {kind: [] for kind in KINDS}
    gaps, checks = [], []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        env = gym.make("geql/Blackjack-v0")
        agent = geql.make_agent(env, "booster", "uniform", seed=seed, preset=args.preset)
        agent.learn(args.episodes)
        actions: dict[tuple[int, int, int], int] = {}

        def policy(obs, actions=actions, agent=agent) -> int:
            # Memoized: greedy ties are broken at random, and both scores must see one policy.
            if obs not in actions:
                actions[obs] = agent.predict(obs)[0]
            return actions[obs]

        regret = decision_regret(policy)
        gap = best - policy_value(policy)
        by_kind = dict.fromkeys(KINDS, 0.0)
        for obs, value in regret.items():
            if value > 0.0:
                by_kind[kind_of(obs, actions[obs])] += value
        for kind in KINDS:
            losses[kind].append(by_kind[kind])
        gaps.append(gap)
        checks.append(abs(sum(regret.values()) - gap))
    gap = float(np.mean(gaps))
    print(
        f"{args.preset} preset, {args.episodes} hands, {args.seeds} seeds: greedy value "
        f"{best - gap:.4f} per hand against the optimum's {best:.4f} (gap {gap:.4f}; the kinds "
        f"add up to each seed's gap within {max(checks):.1e})"
    )
    print("| decision | value lost per hand, mean ± se | share of the gap |")
    print("|---|---:|---:|")
    for kind in KINDS:
        values = np.asarray(losses[kind])
        se = values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0.0
        print(f"| {kind} | {values.mean():.4f} ± {se:.4f} | {values.mean() / gap:.0%} |")


if __name__ == "__main__":
    main()
