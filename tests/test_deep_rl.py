"""SB3 DQN and PPO as geql agents, through the real CLI on a tiny deep-RL spec (`[compare]`)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import geql
from geql.errors import ConfigError
from geql.experiments.specs import available_specs, load_spec

pytest.importorskip("stable_baselines3", reason="needs pip install -e '.[compare]'")


def tiny_spec(tmp_path: Path) -> Path:
    """The shipped visual-grid-deep spec on 64 x 48 frames with a small visual system."""
    spec = load_spec("visual-grid-deep").to_dict()
    spec["env_kwargs"] = {"width": 64, "height": 48}
    spec["agent_kwargs"] |= {"vision_frames": 60, "vision_every": 5}
    spec["scales"] = {"paper": {"trials": 1, "episodes": 2}}
    for config in spec["configs"]:
        if config["approximator"] == "sb3-dqn":
            config["agent_kwargs"] |= {"learning_starts": 20}
    path = tmp_path / "tiny-deep.json"
    path.write_text(json.dumps(spec))
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "geql", *args], capture_output=True, text=True, timeout=600
    )


@pytest.mark.slow
def test_deep_rl_configs_run_resume_and_report_through_the_cli(tmp_path) -> None:
    from geql.experiments.report import write_report
    from geql.experiments.specs import spec_from_dict

    spec_dict = json.loads(tiny_spec(tmp_path).read_text())
    toml_path = tmp_path / "tiny-deep.toml"
    toml_path.write_text(_to_toml(spec_dict))
    out = tmp_path / "results"
    common = ["--scale", "paper", "--workers", "2", "--no-progress", "--out", str(out)]
    first = run_cli("run", str(toml_path), *common)
    assert first.returncode == 0, first.stderr
    assert "6 trial(s) run, 0 already done" in first.stdout
    again = run_cli("run", str(toml_path), *common, "--trials", "2")
    assert again.returncode == 0, again.stderr
    assert "6 trial(s) run, 6 already done" in again.stdout  # resumed, nothing repeated
    run_dir = out / spec_from_dict(spec_dict).name
    summary = write_report(run_dir)
    text = summary.report_path.read_text()
    assert "## Compute" in text and "model on disk" in text
    for name in ("dqn-pixels", "ppo-features", "booster-geql-iauu"):
        assert f"| {name} | 2 |" in text
    assert (run_dir / "running-average-wallclock.png").exists()


def _to_toml(data: dict) -> str:
    """A spec dict as TOML (enough for what specs hold)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f'"{k}" = {value(x)}' for k, x in v.items()) + " }"
        return repr(v)

    lines = []
    tables = {}
    for key, v in data.items():
        if v is None or key in ("configs", "claims", "scales"):
            continue
        if isinstance(v, dict):
            tables[key] = v
        else:
            lines.append(f"{key} = {value(v)}")
    for key, table in tables.items():
        lines.append(f"[{key}]")
        lines += [f'"{k}" = {value(x)}' for k, x in table.items()]
    for name, scale in data["scales"].items():
        lines.append(f"[scales.{name}]")
        lines += [f"{k} = {value(x)}" for k, x in scale.items()]
    for config in data["configs"]:
        lines.append("[[configs]]")
        lines += [f"{k} = {value(x)}" for k, x in config.items() if x is not None]
    for claim in data["claims"]:
        lines.append("[[claims]]")
        lines += [f"{k} = {value(x)}" for k, x in claim.items() if x is not None]
    return "\n".join(lines) + "\n"


def test_sb3_agent_learns_saves_loads_and_logs(tmp_path, monkeypatch) -> None:
    # SB3 left to itself makes an empty SB3-<date> folder in the temp dir at every learn().
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    env_id = "CartPole-v1"
    agent = geql.make_agent(env_id, "sb3-dqn", seed=3, policy_input="features", learning_starts=50)
    returns = agent.learn(6, tensorboard_log=tmp_path / "tb")
    assert len(returns) == 6 and agent.history_.lengths == [int(n) for n in agent.history_.lengths]
    assert agent.name == "sb3-dqn" and (tmp_path / "tb" / "sb3-dqn_1").is_dir()
    agent.save(tmp_path / "dqn.npz")
    again = geql.load(tmp_path / "dqn.npz", env_id)
    obs = np.array([0.01, 0.0, 0.02, 0.0])
    assert again.predict(obs) == agent.predict(obs)
    np.testing.assert_allclose(again.action_values(obs), agent.action_values(obs), rtol=1e-6)
    # Same seed, same run.
    twin = geql.make_agent(env_id, "sb3-dqn", seed=3, policy_input="features", learning_starts=50)
    np.testing.assert_array_equal(twin.learn(6), returns)
    geql.make_agent(env_id, "sb3-ppo", seed=3, n_steps=64).learn(2)
    # SB3's own budget: SB3 stops at the first rollout past it (DQN collects train_freq steps
    # at a time), an unfinished last episode left out.
    budget = geql.make_agent(env_id, "sb3-dqn", seed=3, policy_input="features")
    finished = budget.learn(total_timesteps=300)
    chunk = budget.model_.train_freq.frequency
    assert 300 <= budget.model_.num_timesteps < 300 + chunk
    assert sum(budget.history_.lengths) <= budget.model_.num_timesteps
    assert len(finished) == len(budget.history_) > 0
    assert not [p.name for p in scratch.iterdir() if p.name.startswith("SB3-")]
    with pytest.raises(ConfigError, match="needs frames"):
        geql.make_agent(env_id, "sb3-ppo", seed=0, policy_input="pixels")


def test_deep_specs_are_paper_scale_only_and_the_quick_reproduction_skips_them() -> None:
    for name in ("visual-grid-deep", "hill-climbing-deep"):
        assert name in available_specs() and list(load_spec(name).scales) == ["paper"]
    from geql.cli.experiments import _reproduce_skip

    assert "no quick scale" in _reproduce_skip(load_spec("visual-grid-deep"), "quick")
    assert _reproduce_skip(load_spec("visual-grid-deep"), "paper") == ""
