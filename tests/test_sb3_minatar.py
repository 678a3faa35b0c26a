"""SB3 DQN with MinAtar's published network and hyperparameters (examples/dqn.py of
github.com/kenjyoung/MinAtar): the layers, the settings, the schedule, learning, a model file
that loads without unpickling, and refusal on an env that is not MinAtar."""

from __future__ import annotations

import base64
import io
import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import geql
from geql.errors import ConfigError

pytest.importorskip("stable_baselines3")
pytest.importorskip("minatar")

from geql.agents.sb3 import MINATAR_DQN  # noqa: E402
from geql.agents.sb3_networks import MinAtarConv, minatar_epsilon  # noqa: E402

# MinAtar's dqn.py, read off its constants (the values the test holds geql's bundle to).
PUBLISHED = {
    "batch": 32,
    "replay": 100_000,
    "target_every": 1_000,
    "training_freq": 1,
    "exploration_frames": 100_000,
    "replay_start": 5_000,
    "end_epsilon": 0.1,
    "step_size": 2.5e-4,
    "grad_momentum": 0.95,
    "squared_grad_momentum": 0.95,
    "min_squared_grad": 0.01,
    "gamma": 0.99,
}


def _agent(env_id: str = "MinAtar/Breakout-v0", **overrides: Any) -> geql.Agent:
    return geql.make_agent(env_id, "sb3-dqn", seed=5, **(MINATAR_DQN | overrides))


@pytest.mark.parametrize(
    "env_id, channels", [("MinAtar/Breakout-v0", 4), ("MinAtar/Seaquest-v0", 10)]
)
def test_the_network_is_minatars_layer_by_layer(env_id: str, channels: int) -> None:
    agent = _agent(env_id)
    model = agent._model_for_acting()
    q_net = model.q_net
    assert isinstance(q_net.features_extractor, MinAtarConv)
    conv = q_net.features_extractor.conv
    assert (conv.in_channels, conv.out_channels) == (channels, 16)
    assert conv.kernel_size == (3, 3) and conv.stride == (1, 1) and conv.padding == (0, 0)
    linears = [layer for layer in q_net.q_net if hasattr(layer, "weight")]
    n_actions = agent.env.action_space.n
    # A valid 3 x 3 convolution leaves 8 x 8 maps of the 10 x 10 frame.
    assert [tuple(layer.weight.shape) for layer in linears] == [(128, 16 * 8 * 8), (n_actions, 128)]
    count = sum(p.numel() for p in q_net.parameters())
    assert count == (16 * channels * 9 + 16) + (16 * 8 * 8 * 128 + 128) + (
        128 * n_actions + n_actions
    )
    # What the network reads: the frame channels first, one batch row per frame.
    obs, _ = agent.env.reset(seed=0)
    frame = agent.policy_env.observation(obs)
    assert frame.shape == (channels, 10, 10) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frame, np.moveaxis(obs, 2, 0))
    assert agent.action_values(obs).shape == (n_actions,)


def test_the_bundle_is_minatars_dqn() -> None:
    model = _agent()._model_for_acting()
    assert model.batch_size == PUBLISHED["batch"]
    assert model.buffer_size == PUBLISHED["replay"]
    assert model.target_update_interval == PUBLISHED["target_every"]
    assert model.train_freq.frequency == PUBLISHED["training_freq"] and model.gradient_steps == 1
    assert model.learning_starts == PUBLISHED["replay_start"]
    assert model.exploration_steps == PUBLISHED["exploration_frames"]
    assert model.exploration_final_eps == PUBLISHED["end_epsilon"]
    assert model.gamma == PUBLISHED["gamma"]
    assert math.isinf(model.max_grad_norm)  # MinAtar clips no gradient
    optimizer = model.policy.optimizer
    assert type(optimizer).__name__ == "RMSprop"
    group = optimizer.param_groups[0]
    assert group["lr"] == PUBLISHED["step_size"] and group["centered"] is True
    assert group["momentum"] == PUBLISHED["grad_momentum"]
    assert group["alpha"] == PUBLISHED["squared_grad_momentum"]
    assert group["eps"] == PUBLISHED["min_squared_grad"]
    # The replay buffer keeps frames as bytes, not floats.
    assert model.replay_buffer.observations.dtype == np.uint8


def test_epsilon_falls_as_minatars_over_frames_after_the_warmup() -> None:
    def epsilon(t: int) -> float:
        return minatar_epsilon(t, 5_000, 100_000, 1.0, 0.1)

    assert epsilon(0) == epsilon(5_000) == 1.0
    assert epsilon(55_000) == pytest.approx(0.55)
    assert epsilon(105_000) == epsilon(5_000_000) == 0.1


def test_the_defaults_are_unchanged_without_the_bundle() -> None:
    """No MinAtar setting leaks into sb3-dqn's defaults (results stay as they were)."""
    model = geql.make_agent("CartPole-v1", "sb3-dqn", seed=0)._model_for_acting()
    assert type(model).__name__ == "DQN" and model.max_grad_norm == 10
    assert type(model.policy.optimizer).__name__ == "Adam"
    assert model.policy_kwargs == {"net_arch": [256, 256]}


def test_a_few_hundred_steps_learn_and_follow_the_schedule() -> None:
    agent = _agent(learning_starts=100, exploration_steps=400)
    before = [p.detach().clone() for p in agent._model_for_acting().q_net.parameters()]
    agent.learn(total_timesteps=300)
    model = agent.model_
    assert model.num_timesteps == 300 and len(agent.history_) >= 1
    assert np.isfinite(agent.history_.returns).all()
    assert model.exploration_rate == pytest.approx(minatar_epsilon(300, 100, 400, 1.0, 0.1))
    after = list(model.q_net.parameters())
    assert any(not np.array_equal(a.detach(), b) for a, b in zip(after, before, strict=True))
    # The target network follows every 1,000 steps only: not yet synced after 300.
    assert any(
        not np.array_equal(a.detach(), b.detach())
        for a, b in zip(model.q_net.parameters(), model.q_net_target.parameters(), strict=True)
    )


def test_a_saved_minatar_dqn_loads_without_unpickling(tmp_path: Path, monkeypatch) -> None:
    """The network class and the DQN subclass come from geql's config, not from the file: a
    crafted payload in their places never runs, and nothing is unpickled at all."""
    import cloudpickle

    agent = _agent(learning_starts=50)
    agent.learn(total_timesteps=120)
    agent.save(tmp_path / "dqn.npz")
    marker = tmp_path / "PWNED"

    class Payload:
        def __reduce__(self) -> tuple[Any, tuple[str]]:
            return (os.system, (f"touch {marker}",))

    pickled = {":serialized:": base64.b64encode(cloudpickle.dumps(Payload())).decode()}
    with np.load(tmp_path / "dqn.npz", allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    source = zipfile.ZipFile(io.BytesIO(arrays["sb3_model"].tobytes()))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        for name in source.namelist():
            content = source.read(name)
            if name == "data":
                stored = json.loads(content)
                assert stored["exploration_steps"] == MINATAR_DQN["exploration_steps"]
                stored |= {"policy_kwargs": pickled, "exploration_schedule": pickled}
                content = json.dumps(stored).encode()
            archive.writestr(name, content)
    arrays["sb3_model"] = np.frombuffer(out.getvalue(), dtype=np.uint8)
    np.savez(tmp_path / "crafted.npz", **arrays)

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("something was unpickled")

    monkeypatch.setattr(cloudpickle, "loads", refuse)
    monkeypatch.setattr("pickle.loads", refuse)
    for path in (tmp_path / "dqn.npz", tmp_path / "crafted.npz"):
        loaded = geql.load(path)
        assert isinstance(loaded.model_.q_net.features_extractor, MinAtarConv)
        assert type(loaded.model_).__name__ == "StepScheduledDQN"
        assert loaded.model_.exploration_steps == MINATAR_DQN["exploration_steps"]
        assert type(loaded.model_.policy.optimizer).__name__ == "RMSprop"
        env = gym.make("MinAtar/Breakout-v0")
        for seed in range(3):
            obs, _ = env.reset(seed=seed)
            np.testing.assert_allclose(loaded.action_values(obs), agent.action_values(obs))
            assert loaded.predict(obs) == agent.predict(obs)
    assert not marker.exists()


@pytest.mark.parametrize("env_id", ["CartPole-v1", "geql/Blackjack-v0"])
def test_minatar_input_is_refused_on_another_env_before_any_work(env_id: str) -> None:
    with pytest.raises(ConfigError, match="needs MinAtar's 10 x 10 x C boolean frames") as caught:
        geql.make_agent(env_id, "sb3-dqn", seed=0, policy_input="minatar")
    assert "\n" not in str(caught.value)


def test_the_docs_parameter_file_is_the_bundle(tmp_path: Path) -> None:
    """The minatar-dqn.toml the MinAtar page shows is MINATAR_DQN, and geql reads it."""
    import re

    page = Path(__file__).parent.parent / "docs" / "guide" / "environments" / "minatar.md"
    block = re.search(r"```toml\n(# minatar-dqn.toml.*?)```", page.read_text(), re.S)
    assert block is not None
    (tmp_path / "minatar-dqn.toml").write_text(block.group(1))
    bundle = geql.load_params(tmp_path / "minatar-dqn.toml")
    assert bundle.pop("approximator") == "sb3-dqn"
    assert {k: v for k, v in bundle.items() if k not in ("exploration", "preset")} == MINATAR_DQN


@pytest.mark.slow
def test_the_shipped_spec_runs_and_reports_at_its_quick_scale(tmp_path: Path) -> None:
    """`geql run minatar` (quick scale, made shorter) plays every game and config, then reports."""
    from geql.cli import main
    from geql.experiments.specs import load_spec

    out = tmp_path / "results"
    argv = ["run", "minatar", "--steps", "3000", "--trials", "1", "--workers", "2"]
    assert main([*argv, "--no-progress", "--out", str(out)]) == 0
    run = out / "minatar-quick"
    assert main(["report", str(run)]) == 0
    report = (run / "report.md").read_text()
    for game in load_spec("minatar").games:
        assert game.label in report
    trials = sorted(p.parent.name for p in run.glob("*/trial-0.*"))
    assert len(trials) == len(load_spec("minatar").configs) == 20


def test_a_step_budget_that_ends_before_the_first_episode_is_a_clear_trial_failure() -> None:
    from geql.experiments.runner import make_plan
    from geql.experiments.specs import load_spec
    from geql.experiments.trials import run_trial

    plan = make_plan(load_spec("minatar"), "quick", 1, None, 300)
    (job,) = [job for job in plan.jobs() if job.config == "freeway.sb3-dqn-minatar"]
    with pytest.raises(ValueError, match="300 env steps ended before its first episode did"):
        run_trial(job)  # Freeway's episodes are 2,500 steps; SB3 leaves a cut episode out
