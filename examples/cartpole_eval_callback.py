"""CartPole with an EvalCallback that keeps the best policy, logged to TensorBoard.

Run ``python examples/cartpole_eval_callback.py`` (about a minute; ``--small`` for a smoke run),
then ``tensorboard --logdir example-output/tensorboard``. As Stable-Baselines3's EvalCallback,
``geql.EvalCallback`` evaluates the greedy policy every ``eval_freq`` env steps, on the same start
states each time, and saves each new best: a booster's greedy policy need not improve
monotonically, so a long run should keep its best. TensorBoard needs the ``tensorboard`` extra
(``pip install -e '.[tensorboard]'``); without it the example trains and evaluates all the same.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import gymnasium as gym

import geql


def main() -> None:
    """Learn CartPole, keeping the best greedy policy the evaluations find."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true", help="a smoke run of 3,000 env steps")
    parser.add_argument("--out", default="example-output", help="folder for best.npz and logs")
    args = parser.parse_args()
    steps, eval_freq = (3_000, 1_000) if args.small else (60_000, 5_000)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    has_tensorboard = importlib.util.find_spec("tensorboard") is not None
    if not has_tensorboard:
        print("tensorboard is not installed (pip install -e '.[tensorboard]'): no logs written")
    agent = geql.make_agent("CartPole-v1", "booster", seed=0)
    best = geql.EvalCallback(
        agent,
        gym.make("CartPole-v1"),
        eval_freq=eval_freq,
        n_eval_episodes=10,
        best_model_save_path=out / "best.npz",
        verbose=True,  # one line per evaluation
    )
    agent.learn(
        total_timesteps=steps,
        callback=best,
        tensorboard_log=out / "tensorboard" if has_tensorboard else None,
        tb_log_name="cartpole",
    )
    print(f"best evaluation: {best.best.mean:.1f} at {best.best.steps} env steps")
    kept = geql.load(out / "best.npz")  # the file records CartPole-v1's spec
    again = geql.evaluate_greedy(kept, gym.make("CartPole-v1"), episodes=10, seed=0)
    print(f"the saved best, loaded back: {again.mean():.1f} over the same 10 start states")
    if has_tensorboard:
        print(f"TensorBoard: tensorboard --logdir {out / 'tensorboard'}")


if __name__ == "__main__":
    main()
