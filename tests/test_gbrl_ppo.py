"""The comparison's PPO on GBRL's trees (benchmarks/gbrl_ppo.py): its closed-form gradients are
PPO's loss differentiated by torch, and it learns CartPole far past a random policy."""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
from gbrl_ppo import DEFAULTS, PUBLISHED, ppo_gradients  # noqa: E402


@pytest.mark.parametrize("ent_coef", [0.0, 0.08])
def test_gradients_are_the_loss_differentiated(ent_coef: float) -> None:
    torch = pytest.importorskip("torch", reason="the [compare] extra is not installed")
    rng = np.random.default_rng(3)
    n, a = 257, 3
    settings = replace(DEFAULTS, clip_range=0.2, ent_coef=ent_coef, vf_coef=0.7)
    logits = rng.normal(size=(n, a))
    values, returns = rng.normal(size=n), rng.normal(size=n)
    actions = rng.integers(0, a, n)
    # Old log-probabilities a little off the current ones, so that some ratios leave the clip
    # range on each side and their samples must get no policy gradient.
    z = logits - logits.max(axis=1, keepdims=True)
    log_prob = z[np.arange(n), actions] - np.log(np.exp(z).sum(axis=1))
    old = log_prob + rng.normal(scale=0.4, size=n)
    advantages = rng.normal(size=n)
    g_policy, g_value = ppo_gradients(logits, values, actions, old, advantages, returns, settings)

    t_logits = torch.tensor(logits, requires_grad=True)
    t_values = torch.tensor(values, requires_grad=True)
    dist = torch.distributions.Categorical(logits=t_logits)
    ratio = torch.exp(dist.log_prob(torch.tensor(actions)) - torch.tensor(old))
    adv = torch.tensor(advantages)
    surrogate = -torch.min(adv * ratio, adv * torch.clamp(ratio, 0.8, 1.2)).mean()
    value_loss = 0.5 * torch.nn.functional.mse_loss(torch.tensor(returns), t_values)
    loss = surrogate - ent_coef * dist.entropy().mean() + 0.7 * value_loss
    loss.backward()
    clipped = ((ratio > 1.2) & (adv > 0)) | ((ratio < 0.8) & (adv < 0))
    assert 10 < int(clipped.sum()) < n - 10  # both kinds of sample are in the test
    np.testing.assert_allclose(g_policy, t_logits.grad.numpy() * n, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(g_value, t_values.grad.numpy() * n, rtol=1e-4, atol=1e-6)


def test_learns_cartpole_past_random() -> None:
    pytest.importorskip("gbrl", reason="the [compare] extra is not installed")
    from compare_sb3 import TASKS, train_gbrl_ppo

    task = replace(TASKS["cartpole"], budget=12_000)
    assert PUBLISHED["CartPole-v1"].n_envs * PUBLISHED["CartPole-v1"].n_steps == 1024
    policy, env, _, _, steps = train_gbrl_ppo(task, "gbrl ppo", 0)
    assert steps == 12_000  # the last rollout is cut at the budget
    returns = []
    for episode in range(10):
        obs, _ = env.reset(seed=500 + episode)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total, done = total + reward, terminated or truncated
        returns.append(total)
    assert np.mean(returns) > 60, returns  # a uniformly random policy averages about 22


def test_the_library_loads_on_one_thread_and_the_environment_is_put_back(monkeypatch) -> None:
    pytest.importorskip("gbrl", reason="the [compare] extra is not installed")
    import types

    import gbrl_ppo

    seen = []

    class Recording(types.ModuleType):  # what the variable is while the library loads
        def __getattr__(self, name: str):
            seen.append(os.environ.get("OMP_NUM_THREADS"))
            return type(name, (), {})

    monkeypatch.setitem(sys.modules, "gbrl.models.actor_critic", Recording("actor_critic"))
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    assert gbrl_ppo._load_actor_critic().__name__ == "ActorCritic"
    assert seen and set(seen) == {"1"} and os.environ["OMP_NUM_THREADS"] == "7"
    seen.clear()
    monkeypatch.delenv("OMP_NUM_THREADS")
    gbrl_ppo._load_actor_critic()
    assert seen and set(seen) == {"1"} and "OMP_NUM_THREADS" not in os.environ
    # A load that fails puts it back too.
    monkeypatch.setitem(sys.modules, "gbrl.models.actor_critic", None)
    with pytest.raises(ImportError):
        gbrl_ppo._load_actor_critic()
    assert "OMP_NUM_THREADS" not in os.environ
