"""PPO with a gradient-boosted-trees actor-critic on NVIDIA's GBRL tree library, for the comparison.

The issue's table had "a published gradient-boosted-trees PPO (NVIDIA's GBRL)". Its tree library
is on PyPI (``pip install gbrl``, in the ``compare`` extra), but its PPO lives in a separate
repository (NVlabs/gbrl_sb3) that is not, so this module is our implementation of that algorithm
(Fuhrer, Tessler, Dalal: *Gradient Boosting Reinforcement Learning*, 2024) on the library's
``ActorCritic``: one ensemble of oblivious trees whose outputs are the policy's logits and the
state's value. PPO runs as usual (vectorized rollouts, GAE, the clipped surrogate), except that a
minibatch's step is one boosting round: the loss's gradient with respect to each sample's outputs
(computed here in closed form, per sample, as ``gbrl_sb3`` takes them from torch) is fit by one
tree, added with the policy's and the value's learning rates. Rewards are normalized by a running
standard deviation of the discounted return (VecNormalize's ``norm_reward``; observations are
not normalized), as ``gbrl_sb3`` configures PPO.

Hyperparameters: those ``gbrl_sb3`` publishes for CartPole-v1 and Acrobot-v1
(``experiments/gym/ppo_gbrl.sh``), its PPO defaults (``config/defaults.yaml``) for a task it
publishes none for. It is a reimplementation, so its numbers are ours, not NVIDIA's; the issue's
measurement of NVIDIA's (CartPole-v1, 30,000 steps, 3 seeds: 390 +- 75 in 4.2 s) is the check.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np


def _load_actor_critic() -> type:
    """GBRL's ``ActorCritic``, its library loaded on one thread (the comparison's protocol).

    The library carries its own OpenMP runtime, which reads ``OMP_NUM_THREADS`` once, when it
    loads; the variable is set to 1 for that moment and then put back, so nothing else in the
    process is changed. Loaded before (elsewhere in the process), it keeps the setting it had.
    """
    before = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        from gbrl.models.actor_critic import ActorCritic
    finally:
        if before is None:
            del os.environ["OMP_NUM_THREADS"]
        else:
            os.environ["OMP_NUM_THREADS"] = before
    return ActorCritic


@dataclass(frozen=True)
class PPOSettings:
    n_envs: int = 16
    n_steps: int = 256
    batch_size: int = 512
    n_epochs: int = 20
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.62
    ent_coef: float = 0.08
    vf_coef: float = 0.871923
    policy_lr: float = 0.17
    value_lr: float = 0.01
    max_policy_grad_norm: float | None = None
    max_value_grad_norm: float | None = None
    max_depth: int = 4
    n_bins: int = 250


DEFAULTS = PPOSettings()  # gbrl_sb3's config/defaults.yaml, ppo_gbrl
PUBLISHED = {  # gbrl_sb3's experiments/gym/ppo_gbrl.sh
    "CartPole-v1": replace(
        DEFAULTS, n_envs=8, n_steps=128, batch_size=64, n_epochs=1, gamma=0.98, gae_lambda=0.8,
        clip_range=0.2, ent_coef=0.0, policy_lr=0.029, value_lr=0.015,
        max_policy_grad_norm=100.0, max_value_grad_norm=10.0,
    ),
    "Acrobot-v1": replace(
        DEFAULTS, n_envs=16, n_steps=128, batch_size=512, n_epochs=20, gamma=0.99,
        gae_lambda=0.94, clip_range=0.2, ent_coef=0.0, policy_lr=0.160275707585934,
        value_lr=0.034185252451467855,
    ),
}  # fmt: skip


def _softmax(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def ppo_gradients(
    logits: np.ndarray,
    values: np.ndarray,
    actions: np.ndarray,
    old_log_prob: np.ndarray,
    advantages: np.ndarray,
    returns: np.ndarray,
    s: PPOSettings,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample gradients of PPO's loss with respect to each sample's logits and value.

    The loss is ``gbrl_sb3``'s, ``-min(r A, clip(r) A) - ent_coef H + vf_coef (R - V)^2 / 2``
    averaged over the minibatch; a sample's gradient here is the batch size times its share of
    the mean's gradient (what ``gbrl_sb3`` hands the trees). The advantages come normalized.
    """
    n, n_actions = logits.shape
    prob = _softmax(logits)
    rows = np.arange(n)
    log_prob = np.log(prob[rows, actions] + 1e-12)
    ratio = np.exp(log_prob - old_log_prob)
    lo, hi = 1.0 - s.clip_range, 1.0 + s.clip_range
    # The unclipped term is the minimum (so its gradient flows) unless the ratio has left the
    # clip range on the side the advantage pushes it towards.
    active = ~(((ratio > hi) & (advantages > 0)) | ((ratio < lo) & (advantages < 0)))
    onehot = np.zeros_like(prob)
    onehot[rows, actions] = 1.0
    # d(-r A)/d logits = -A r (onehot - prob)
    policy = -(advantages * ratio * active)[:, None] * (onehot - prob)
    if s.ent_coef:
        log_p = np.log(prob + 1e-12)
        entropy = -(prob * log_p).sum(axis=1, keepdims=True)
        policy += s.ent_coef * prob * (log_p + entropy)  # d(-c H)/d logits
    value = s.vf_coef * (values - returns)
    return policy.astype(np.float32), value.astype(np.float32)


class _ReturnScaler:
    """Rewards divided by the running standard deviation of the discounted return, per env, and
    clipped at 10: what SB3's ``VecNormalize(norm_obs=False, norm_reward=True)`` does."""

    def __init__(self, n_envs: int, gamma: float) -> None:
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        self.gamma, self.ret, self.stats = gamma, np.zeros(n_envs), RunningMeanStd()

    def __call__(self, rewards: np.ndarray, dones: np.ndarray) -> np.ndarray:
        self.ret = self.ret * self.gamma + rewards
        self.stats.update(self.ret)
        self.ret[dones] = 0.0
        return np.clip(rewards / np.sqrt(self.stats.var + 1e-8), -10.0, 10.0)


class GBRLPPO:
    """PPO whose actor and critic are one GBRL ensemble; ``learn`` then ``predict`` (greedy).

    ``make_env`` builds one of the ``n_envs`` envs (stepped in turn, each reset when its episode
    ends); their observations must be flat feature vectors (a ``Box``) and their actions
    ``Discrete``. ``seed`` seeds the envs' first resets and the action and minibatch draws.
    """

    def __init__(
        self,
        make_env: Callable[[], gym.Env],
        settings: PPOSettings,
        seed: int,
    ) -> None:
        ActorCritic = _load_actor_critic()  # noqa: N806
        self.s, self.seed = settings, seed
        self.envs = [make_env() for _ in range(settings.n_envs)]
        self.n_actions = int(self.envs[0].action_space.n)
        n_features = int(np.prod(self.envs[0].observation_space.shape))
        a = self.n_actions
        self.model = ActorCritic(
            tree_struct=dict(max_depth=settings.max_depth, grow_policy="oblivious",
                             n_bins=settings.n_bins, min_data_in_leaf=0, par_th=2),
            input_dim=n_features, output_dim=a + 1,
            policy_optimizer=dict(algo="SGD", lr=settings.policy_lr, start_idx=0, stop_idx=a),
            value_optimizer=dict(algo="SGD", lr=settings.value_lr, start_idx=a, stop_idx=a + 1),
            shared_tree_struct=True,
            params=dict(split_score_func="cosine", generator_type="Quantile",
                        control_variates=False),
            device="cpu",
        )  # fmt: skip
        self.rng = np.random.default_rng(seed)
        self.steps = 0

    def _outputs(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        logits, values = self.model(obs, requires_grad=False, tensor=False)
        return np.asarray(logits, np.float64).reshape(len(obs), -1), np.asarray(
            values, np.float64
        ).reshape(len(obs))

    def learn(self, total_timesteps: int) -> GBRLPPO:
        """Rollouts of ``n_envs x n_steps`` and their updates until ``total_timesteps`` are taken.

        The last rollout is cut short at the budget (rounded up to a multiple of ``n_envs``), so
        every method of the comparison trains on the same number of env steps; SB3's PPO would
        complete it instead.
        """
        n = self.s.n_envs
        first = [env.reset(seed=self.seed + i)[0] for i, env in enumerate(self.envs)]
        self._obs = np.stack(first).astype(np.float32)
        self._starts = np.ones(n, bool)  # each env's next step begins an episode
        self._scaler = _ReturnScaler(n, self.s.gamma)
        while self.steps < total_timesteps:
            length = min(self.s.n_steps, -(-(total_timesteps - self.steps) // n))
            self._update(*self._rollout(length))
        return self

    def _rollout(self, length: int) -> tuple[np.ndarray, ...]:
        """``length`` steps of every env; the rollout flattened, with its GAE advantages and
        returns: ``(obs, actions, log_probs, advantages, returns)``."""
        s, n = self.s, self.s.n_envs
        shape = (length, n)
        b_obs = np.zeros((*shape, self._obs.shape[1]), np.float32)
        b_act = np.zeros(shape, np.int64)
        b_rew, b_val, b_logp = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        b_start = np.zeros(shape, bool)
        for t in range(length):
            logits, values = self._outputs(self._obs)
            prob = _softmax(logits)
            actions = (self.rng.random((n, 1)) > np.cumsum(prob, axis=1)).sum(axis=1)
            actions = np.minimum(actions, self.n_actions - 1)
            b_obs[t], b_act[t], b_val[t], b_start[t] = self._obs, actions, values, self._starts
            b_logp[t] = np.log(prob[np.arange(n), actions] + 1e-12)
            rewards, dones = np.zeros(n), np.zeros(n, bool)
            next_obs = self._obs.copy()
            bootstrap = []
            for i, env in enumerate(self.envs):
                o, r, terminated, truncated, _ = env.step(int(actions[i]))
                rewards[i], dones[i] = r, terminated or truncated
                if truncated and not terminated:
                    bootstrap.append((i, o))
                if dones[i]:
                    o, _ = env.reset()
                next_obs[i] = o
            b_rew[t] = self._scaler(rewards, dones)
            for i, final in bootstrap:  # a time limit is not a terminal state
                b_rew[t, i] += s.gamma * self._outputs(np.asarray(final, np.float32)[None])[1][0]
            self._obs, self._starts = next_obs, dones
            self.steps += n
        _, next_v = self._outputs(self._obs)
        nonterminal = ~self._starts
        advantages = np.zeros(shape)
        gae = np.zeros(n)
        for t in reversed(range(length)):
            delta = b_rew[t] + s.gamma * next_v * nonterminal - b_val[t]
            gae = delta + s.gamma * s.gae_lambda * nonterminal * gae
            advantages[t] = gae
            nonterminal, next_v = ~b_start[t], b_val[t]
        returns = advantages + b_val
        size = length * n
        return tuple(
            a.reshape(size, *a.shape[2:]) for a in (b_obs, b_act, b_logp, advantages, returns)
        )

    def _update(self, obs, actions, log_probs, advantages, returns) -> None:
        """``n_epochs`` passes over the rollout in shuffled minibatches, a boosting round each."""
        s, size = self.s, len(obs)
        for _ in range(s.n_epochs):
            order = self.rng.permutation(size)
            for begin in range(0, size, s.batch_size):
                idx = order[begin : begin + s.batch_size]
                adv = advantages[idx]
                if len(idx) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                x = np.ascontiguousarray(obs[idx])
                logits, values = self._outputs(x)
                g_policy, g_value = ppo_gradients(
                    logits, values, actions[idx], log_probs[idx], adv, returns[idx], s
                )
                self.model.step(
                    x, policy_grads=g_policy, value_grads=g_value,
                    policy_grad_clip=s.max_policy_grad_norm, value_grad_clip=s.max_value_grad_norm,
                )  # fmt: skip

    def predict(self, observation: Any) -> int:
        """The greedy action (the largest logit) for an observation of the envs' kind."""
        x = np.asarray(observation, np.float32).reshape(1, -1)
        return int(np.argmax(self._outputs(x)[0][0]))
