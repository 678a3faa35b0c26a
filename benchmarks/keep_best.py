"""The final greedy policy against the best one kept by ``geql.EvalCallback``, on CartPole-v1.

The booster's greedy return on CartPole peaks near 50 target refreshes (about 30,000 steps
under the defaults) and falls after (README, "Why CartPole loses to more backups"). This trains
the booster (default preset unless ``--preset``) for ``--budget`` env steps on each of
``--seeds`` seeds with an ``EvalCallback`` that plays 10 greedy episodes every ``--eval-every``
steps from fixed start states (seed ``20000 + seed``) and saves each new best; then it plays
the final agent, the policy its policy selection kept (from the training returns alone, no
evaluation episode; the final model again when it kept none, or under a preset without it)
and the saved best one on 20 fresh episodes (seed ``1000 + seed``, as compare_sb3.py), which
took no part in either choice, and prints the three (mean ± standard error over seeds), where
the best was found, and the env steps the evaluations played.

    python benchmarks/keep_best.py [--seeds 10] [--first-seed 0] [--budget 100000]
        [--eval-every 5000] [--preset geql]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import table_json

import geql
from geql import registry
from geql.cli.types import bounded_int, positive_int, step_count
from geql.evaluation import evaluate_greedy

ENV_ID = "CartPole-v1"
EVAL_EPISODES = 10  # per evaluation during training
FRESH_EPISODES = 20  # per final comparison, on start states the choice never saw


class CountingEnv(gym.Wrapper):
    """Counts the env steps played through it (the evaluations' cost)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0

    def step(self, action):
        self.steps += 1
        return self.env.step(action)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=positive_int, default=10)
    parser.add_argument("--first-seed", type=bounded_int(0, 2**31), default=0)
    parser.add_argument("--budget", type=step_count, default=100_000)
    parser.add_argument("--eval-every", type=step_count, default=5_000)
    parser.add_argument("--preset", default="geql", choices=registry.names("preset"))
    table_json.add_option(parser)
    args = parser.parse_args()
    table_json.check(parser, args.json)
    if args.eval_every > args.budget:
        parser.error(
            f"--eval-every {args.eval_every} is past --budget {args.budget}: no evaluation"
        )
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(
        f"{ENV_ID}, preset {args.preset}, {args.budget:,} env steps, an evaluation of "
        f"{EVAL_EPISODES} greedy episodes every {args.eval_every:,}; seeds {seeds[0]}-{seeds[-1]}"
    )
    final, selected, best, found_at, eval_steps = [], [], [], [], []
    with tempfile.TemporaryDirectory() as folder:
        for seed in seeds:
            agent = geql.make_agent(gym.make(ENV_ID), seed=seed, preset=args.preset)
            probe = CountingEnv(gym.make(ENV_ID))
            path = Path(folder) / f"best-{seed}.npz"
            callback = geql.EvalCallback(
                agent,
                probe,
                eval_freq=args.eval_every,
                n_eval_episodes=EVAL_EPISODES,
                seed=20_000 + seed,
                best_model_save_path=path,
            )
            agent.learn(total_timesteps=args.budget, callback=callback)
            fresh = gym.make(ENV_ID)
            agent.use_policy("final")  # the model as learning left it
            final.append(evaluate_greedy(agent, fresh, FRESH_EPISODES, seed=1000 + seed).mean())
            agent.use_policy("selected")  # by the training returns (the final model if none)
            selected.append(evaluate_greedy(agent, fresh, FRESH_EPISODES, seed=1000 + seed).mean())
            kept = geql.load(path)
            best.append(evaluate_greedy(kept, fresh, FRESH_EPISODES, seed=1000 + seed).mean())
            found_at.append(callback.best.steps)
            eval_steps.append(probe.steps)
            print(
                f"seed {seed}: final {final[-1]:.1f}, selected by the training returns "
                f"{selected[-1]:.1f}, best kept {best[-1]:.1f} (found at "
                f"{found_at[-1]:,} steps)",
                flush=True,
            )

    def summary(values: list[float]) -> str:
        spread = np.std(values, ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0.0
        return f"{np.mean(values):.1f} ± {spread:.1f}"

    out = table_json.Recorder(args.json, "benchmarks/keep_best.py")
    out("| policy | greedy return, fresh episodes | found at (mean env steps) |")
    out("|---|---:|---:|")
    out(f"| final, after {args.budget:,} steps | {summary(final)} | |")
    out(f"| selected by the training returns (policy selection) | {summary(selected)} | |")
    out(f"| best kept by EvalCallback | {summary(best)} | {np.mean(found_at):,.0f} |")
    print(f"evaluation env steps per seed: {np.mean(eval_steps):,.0f} (beside the budget)")
    out.write()


if __name__ == "__main__":
    main()
