"""The parameters of geql's Stable-Baselines3 agents, and MinAtar's DQN as one bundle of them.

Kept apart from :mod:`geql.agents.sb3` so that reading them (``geql.DEFAULTS``, specs, the CLI's
checks) imports neither torch nor SB3, and so that ``sb3.py`` holds the agents alone. What each
value means for the network and the loop is said in :mod:`geql.agents.sb3`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from geql.config import Interval, hyper

POLICY_INPUTS = ("pixels", "features", "minatar")
DQN_OPTIMIZERS = ("adam", "rmsprop-centered")

POSITIVE = Interval(0, 1e6, "right")
COUNT = Interval(1, 10**8)


@dataclass(frozen=True)
class SB3Params:
    """What both SB3 agents take."""

    policy_input: str = hyper(
        "features", "what the network sees", options=POLICY_INPUTS, kind=str, search=False
    )
    frame_size: int = hyper(
        84, "side of the downsampled frame (pixels input)", interval=Interval(36, 1024), kind=int
    )
    gamma: float = hyper(0.95, "discount", interval=Interval(0, 1, "left"), search=(0.95, 0.999))
    minibatch: int = hyper(
        64,
        "minibatch size (SB3's batch_size)",
        interval=COUNT,
        kind=int,
        search=(16, 512),
        log=True,
    )
    threads: int = hyper(1, "torch threads", interval=Interval(1, 256), kind=int)
    hidden: int = hyper(
        256, "width of the two hidden layers after the inputs (one after MinAtar's convolution)",
        interval=Interval(1, 4096),
        kind=int, search=(32, 512), log=True,
    )  # fmt: skip


@dataclass(frozen=True)
class DQNParams(SB3Params):
    """SB3 DQN's settings (RL Zoo's CartPole-v1, with learning starting after 500 steps)."""

    dqn_learning_rate: float = hyper(
        2.3e-3, "DQN's optimizer's step size", interval=POSITIVE, search=(1e-5, 1e-2), log=True
    )
    dqn_optimizer: str = hyper(
        "adam",
        "DQN's optimizer: SB3's Adam, or MinAtar's centred RMSProp (alpha 0.95, eps 0.01, "
        "momentum 0.95)",
        options=DQN_OPTIMIZERS,
        kind=str,
        search=False,
    )
    dqn_max_grad_norm: float = hyper(
        10.0,
        "DQN's gradient clipping norm (SB3's max_grad_norm; 0: none, as MinAtar's)",
        interval=Interval(0, 1e6),
    )
    buffer_size: int = hyper(
        100_000,
        "replay buffer size",
        interval=COUNT,
        kind=int,
        search=(10_000, 1_000_000),
        log=True,
    )
    learning_starts: int = hyper(
        500, "steps before learning", interval=Interval(0, 10**8), kind=int, search=(0, 5_000)
    )
    target_update_interval: int = hyper(
        10, "steps between target syncs", interval=COUNT, kind=int, search=(1, 10_000), log=True
    )
    # train_freq and gradient_steps bounded so a trial does at most 8 gradient steps per env step
    # (RL Zoo ties the two through a subsampling factor to the same end).
    train_freq: int = hyper(
        256, "steps between training phases", interval=COUNT, kind=int, search=(16, 512), log=True
    )
    gradient_steps: int = hyper(
        128, "gradient steps per phase (-1: as many as steps)", interval=Interval(-1, 10**6),
        kind=int, search=(4, 128), log=True,
    )  # fmt: skip
    exploration_fraction: float = hyper(
        0.16,
        "share of the run over which epsilon falls",
        interval=Interval(0, 1),
        search=(0.0, 0.5),
    )
    exploration_final_eps: float = hyper(
        0.04, "final epsilon", interval=Interval(0, 1), search=(0.0, 0.2)
    )
    exploration_steps: int = hyper(
        0,
        "env steps after learning_starts over which epsilon falls from 1 (0: exploration_fraction "
        "of the run instead)",
        interval=Interval(0, 10**9),
        kind=int,
    )


# MinAtar's DQN (Young and Tian 2019), as its examples/dqn.py runs it (github.com/kenjyoung/MinAtar,
# the code behind the published results): the network (policy_input "minatar", 128 hidden units),
# replay of 100,000 transitions sampled 32 at a time, learning from the 5,000th frame, one
# gradient step per frame, the target synced every 1,000 steps, epsilon from 1 to 0.1 over the
# 100,000 frames after the warm-up, gamma 0.99, centred RMSProp at 2.5e-4 with no gradient
# clipping; the Huber loss is SB3's own. Issue 37 says Adam: the published code uses RMSProp.
MINATAR_DQN: dict[str, Any] = {
    "policy_input": "minatar",
    "hidden": 128,
    "gamma": 0.99,
    "minibatch": 32,
    "buffer_size": 100_000,
    "learning_starts": 5_000,
    "train_freq": 1,
    "gradient_steps": 1,
    "target_update_interval": 1_000,
    "exploration_steps": 100_000,
    "exploration_final_eps": 0.1,
    "dqn_learning_rate": 2.5e-4,
    "dqn_optimizer": "rmsprop-centered",
    "dqn_max_grad_norm": 0.0,
}


@dataclass(frozen=True)
class PPOParams(SB3Params):
    """SB3 PPO's settings (RL Zoo's MiniGrid, one env)."""

    ppo_learning_rate: float = hyper(
        2.5e-4, "PPO's Adam step size", interval=POSITIVE, search=(1e-5, 1e-2), log=True
    )
    n_steps: int = hyper(
        128, "steps per rollout", interval=Interval(2, 10**7), kind=int, search=(16, 2048), log=True
    )
    n_epochs: int = hyper(
        10, "epochs per rollout", interval=Interval(1, 1000), kind=int, search=(1, 20)
    )
    gae_lambda: float = hyper(0.95, "GAE lambda", interval=Interval(0, 1), search=(0.8, 1.0))
    clip_range: float = hyper(
        0.2, "PPO clip range", interval=Interval(0, 10, "right"), search=(0.1, 0.4)
    )
    ent_coef: float = hyper(0.0, "entropy bonus", interval=Interval(0, 10), search=(0.0, 0.1))
