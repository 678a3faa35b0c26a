"""The ablation behind geql's default preset: each change from Algorithm 1, across tasks.

For every variant (the ``paper`` preset, the ``geql`` preset, and ``geql`` with one setting put
back or changed; or ``geql-v1``, geql's first defaults, and the changes around it that led to
the current ones) it prints, measured in one run with the same seeds:

- CartPole-v1: mean return of the last 100 of 300 training episodes, and the greedy return
  (20 episodes) after a budget of 30,000 env steps;
- Acrobot-v1: mean return of the last 50 of 200 training episodes;
- Blackjack: mean training return over 500 episodes and the exact value of the greedy policy
  it ends with (``geql.envs.blackjack.policy_value``; the optimum is -0.0431);
- with ``--nchain`` (the current defaults' rows), n-Chain: the greedy return (20 episodes of 50
  steps) after a budget of 1,500 env steps, ``benchmarks/compare_sb3.py``'s short run, where a
  run holds only 30 boosting rounds (60 under the current defaults' round per 35 steps).

Means over seeds, with the standard error. Epsilon-uniform exploration throughout.

    python benchmarks/ablation_defaults.py [--seeds 10] [--blackjack-seeds 20] [--variants ...]

Without ``--variants`` it runs ``paper`` and the ``geql`` rows; name ``geql-v1`` rows (comma
separated) to run those.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql.cli.types import positive_int
from geql.envs.blackjack import policy_value
from geql.evaluation import evaluate_greedy


def _v1(**changes: Any) -> dict[str, Any]:
    """geql's first defaults (the ``geql-v1`` preset) with ``changes``."""
    return {"preset": "geql-v1", **changes}


# The README's rows for balance_rounds, target_tolerance, target_per_episode and uncorrected
# n-step targets (n_step_cut="none") were run with this script before those settings were
# retired (issue 34: none was kept by a default or a preset).
VARIANTS: dict[str, dict[str, Any]] = {
    "paper": {"preset": "paper"},
    # The current defaults and one change from them at a time.
    "geql": {},
    # The preset for rewards long after the decisions (Acrobot): a round per 17 steps, gamma 0.995.
    "geql-long-horizon": {"preset": "geql-long-horizon"},
    # The preset for long runs: a round per 17 steps, persistent advantage learning 0.9.
    "geql-long-run": {"preset": "geql-long-run"},
    "geql without the frozen target": {"target_every": 0},
    "geql with alpha 0.1": {"alpha0": 0.1},
    "geql with gamma 0.95": {"gamma": 0.95},
    "geql with alpha 0.15/(1+0.04t)": {"alpha0": 0.15, "alpha_decay": 0.04},
    "geql with last episode only": {"min_transitions": 0},
    "geql with 10000 transitions": {"min_transitions": 10_000},
    "geql with one round per episode": {"steps_per_tree": 0},
    "geql with a round per 25 steps": {"steps_per_tree": 25},
    "geql with a round per 25 steps and target every 40": {
        "steps_per_tree": 25,
        "target_every": 40,
    },
    "geql with per-action trees only": {"action_encoding": "per_action"},
    "geql with 3-step targets": {"n_step": 3},
    "geql with depth-3 trees": {"max_depth": 3},
    "geql with Huber (0.9 quantile)": {"huber_quantile": 0.9},
    "geql with L2-penalized leaves (lambda 1)": {"l2_regularization": 1.0},
    "geql with L2-penalized leaves (lambda 3)": {"l2_regularization": 3.0},
    "geql with L2-penalized leaves (lambda 10)": {"l2_regularization": 10.0},
    "geql with L2-penalized leaves (lambda 30)": {"l2_regularization": 30.0},
    "geql with Double-Q": {"double_q": True},
    "geql with subsamples of 2000": {"batch_size": 2000},
    "geql with 1024-bin histograms": {"max_bins": 1024},
    "geql with the period warmed up over 60 rounds": {"target_warmup": 60},
    "geql with advantage learning 0.9": {"advantage_learning": 0.9},
    "geql with persistent advantage learning 0.9": {
        "advantage_learning": 0.9,
        "persistent_advantage": True,
    },
    "geql with persistent advantage learning 0.9 and a round per 17 steps": {
        "advantage_learning": 0.9,
        "persistent_advantage": True,
        "steps_per_tree": 17,
    },
    "geql with a round per 17 steps": {"steps_per_tree": 17},
    # Policy selection by training returns (windows of 2,000 steps, 3 standard errors).
    "geql with policy selection": {"selection_steps": 2000},
    "geql with a round per 17 steps and policy selection": {
        "steps_per_tree": 17,
        "selection_steps": 2000,
    },
    "geql-long-horizon with policy selection": {
        "preset": "geql-long-horizon",
        "selection_steps": 2000,
    },
    # geql's third defaults (geql-v3: a round per 50 steps).
    "geql-v3": {"preset": "geql-v3"},
    # geql's second defaults (geql-v2: no L2 penalty), what most of the README's tables ran.
    "geql-v2": {"preset": "geql-v2"},
    # geql's first defaults (geql-v1), the search for the frozen target around them.
    "geql-v1": _v1(),
    "geql-v1 with gamma 0.95": _v1(gamma=0.95),
    "geql-v1 with alpha 0.15/(1+0.04t)": _v1(alpha0=0.15, alpha_decay=0.04),
    "geql-v1 with last episode only": _v1(min_transitions=0),
    "geql-v1 with 10000 transitions": _v1(min_transitions=10_000),
    "geql-v1 with one round per episode": _v1(steps_per_tree=0),
    "geql-v1 with per-action trees only": _v1(action_encoding="per_action"),
    "geql-v1 with 2-step targets": _v1(n_step=2),
    "geql-v1 with 3-step targets": _v1(n_step=3),
    "geql-v1 with depth-3 trees": _v1(max_depth=3),
    "geql-v1 with Huber (0.9 quantile)": _v1(huber_quantile=0.9),
    "geql-v1 with Double-Q target every 20": _v1(target_every=20, double_q=True),
    "geql-v1 with subsamples of 2000": _v1(batch_size=2000),
    "geql-v1 with 256-bin histograms": _v1(max_bins=256),
    "geql-v1 with 1024-bin histograms": _v1(max_bins=1024),
    "geql-v1 with target every 20": _v1(target_every=20),
    "geql-v1 with target every 40": _v1(target_every=40),
    "geql-v1 with target every 80": _v1(target_every=80),
    "geql-v1 with target every 10 and alpha 0.2": _v1(target_every=10, alpha0=0.2),
    "geql-v1 with target every 10 and alpha 0.3": _v1(target_every=10, alpha0=0.3),
    "geql-v1 with target every 15 and alpha 0.25": _v1(target_every=15, alpha0=0.25),
    "geql-v1 with target every 20 and alpha 0.15": _v1(target_every=20, alpha0=0.15),
    "geql-v1 with target every 20 and alpha 0.2": _v1(target_every=20, alpha0=0.2),
    "geql-v1 with target every 20 and alpha 0.3": _v1(target_every=20, alpha0=0.3),
    "geql-v1 with target every 20 and alpha 0.2 warmed up over 400 rounds": _v1(
        target_every=20, alpha0=0.2, target_warmup=400
    ),
    "geql-v1 with target every 20 and alpha 0.2 plus Double-Q": _v1(
        target_every=20, alpha0=0.2, double_q=True
    ),
    "geql-v1 with target every 20 and alpha 0.2 plus depth 3": _v1(
        target_every=20, alpha0=0.2, max_depth=3
    ),
}


def _learn(
    env_id: str,
    settings: dict[str, Any],
    seed: int,
    episodes: int,
    budget: int = 0,
    **env_kwargs: Any,
):
    agent = geql.make_agent(
        gym.make(env_id, **env_kwargs), "booster", "uniform", seed=seed, **settings
    )
    returns = agent.learn(total_timesteps=budget) if budget else agent.learn(episodes)
    return agent, returns


def _nchain_greedy(settings: dict[str, Any], seed: int) -> float:
    agent, _ = _learn("geql/NChain-v0", settings, seed, 0, budget=1500, max_episode_steps=50)
    env = gym.make("geql/NChain-v0", max_episode_steps=50)
    return float(evaluate_greedy(agent, env, 20, 1000 + seed).mean())


def _mean_se(values: list[float]) -> str:
    array = np.asarray(values)
    se = array.std(ddof=1) / np.sqrt(len(array)) if len(array) > 1 else 0.0
    return f"{array.mean():8.1f} ± {se:5.1f}"


def run_variant(
    name: str,
    settings: dict[str, Any],
    seeds: int,
    bj_seeds: int,
    first: int = 0,
    nchain: bool = False,
) -> str:
    began = time.perf_counter()
    cart_last, cart_greedy, acro_last, bj_mean, bj_greedy = [], [], [], [], []
    for seed in range(first, first + seeds):
        _, returns = _learn("CartPole-v1", settings, seed, 300)
        cart_last.append(returns[-100:].mean())
        agent, _ = _learn("CartPole-v1", settings, seed, 0, budget=30_000)
        cart_greedy.append(evaluate_greedy(agent, gym.make("CartPole-v1"), 20, 1000 + seed).mean())
        _, returns = _learn("Acrobot-v1", settings, seed, 200)
        acro_last.append(returns[-50:].mean())
    for seed in range(first, first + bj_seeds):
        agent, returns = _learn("geql/Blackjack-v0", settings, seed, 500)
        bj_mean.append(returns.mean())
        bj_greedy.append(policy_value(agent.greedy_action))
    bj = np.asarray(bj_greedy)
    chain = ""
    if nchain:
        chain = f" {_mean_se([_nchain_greedy(settings, s) for s in range(first, first + seeds)])} |"
    return (
        f"| {name} | {_mean_se(cart_last)} | {_mean_se(cart_greedy)} | {_mean_se(acro_last)} | "
        f"{np.mean(bj_mean):.4f} | {bj.mean():.4f} ± {bj.std(ddof=1) / np.sqrt(len(bj)):.4f} |"
        f"{chain} {time.perf_counter() - began:.0f} s |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--blackjack-seeds", type=positive_int, default=20)
    parser.add_argument("--first-seed", type=int, default=0, help="seeds start here")
    parser.add_argument(
        "--nchain", action="store_true", help="add n-Chain's greedy return after 1,500 steps"
    )
    current = [name for name in VARIANTS if not name.startswith(("geql-v1", "geql-v2", "geql-v3"))]
    parser.add_argument("--variants", default=",".join(current), help="comma-separated names")
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    names = [n.strip() for n in args.variants.split(",") if n.strip()]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {list(VARIANTS)}")
    print(
        f"{args.seeds} seeds (Blackjack {args.blackjack_seeds}) from seed {args.first_seed}; "
        "booster, epsilon-uniform"
    )
    chain = " n-Chain greedy at 1,500 steps |" if args.nchain else ""
    out = table_json.Recorder(args.json, "benchmarks/ablation_defaults.py")
    out(
        "| variant | CartPole last 100 of 300 ep. | CartPole greedy at 30k steps | "
        "Acrobot last 50 of 200 ep. | Blackjack mean (500 ep.) | Blackjack greedy, exact |"
        f"{chain} time |"
    )
    out("|---|---:|---:|---:|---:|---:|" + "---:|" * (2 if args.nchain else 1))
    for name in names:
        row = run_variant(
            name, VARIANTS[name], args.seeds, args.blackjack_seeds, args.first_seed, args.nchain
        )
        out(row, flush=True)
    out.write()


if __name__ == "__main__":
    main()
