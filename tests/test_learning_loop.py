"""One learning loop and one way to build agents.

Every agent learns through ``Agent.learn`` (SB3's too: its loop hands each finished episode to the
base's bookkeeping); ``geql.assembly`` builds agents for both ``make_agent`` and ``Agent.load``
and imports nothing from ``geql.agents``; ``import geql`` leaves the components unimported until
``DEFAULTS`` is read.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import geql
from geql import api, registry
from geql.agents.base import Agent
from geql.errors import ConfigError
from geql.featurizers import default_featurizer

SRC = Path(__file__).resolve().parents[1] / "src" / "geql"


def _agent_classes() -> list[Any]:
    classes = []
    for name in registry.names("agent"):
        component = registry.get("agent", name)
        try:
            component.check_requirements()
        except ConfigError:
            continue
        classes.append(component.load())
    return classes


def test_every_agent_learns_through_the_base_loop() -> None:
    for cls in _agent_classes():
        assert cls.learn is Agent.learn, cls
        assert cls._record_episode is Agent._record_episode, cls


def test_an_agent_that_plays_no_episodes_is_refused_when_made() -> None:
    class Idle(Agent):
        def _action_values(self, obs: Any) -> np.ndarray:
            return np.zeros(2)

        def _state_arrays(self) -> dict[str, np.ndarray]:
            return {}

        def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
            pass

    env = api.make_env("geql/NChain-v0")
    featurizer = default_featurizer(env.observation_space)
    with pytest.raises(TypeError, match="Idle must implement _run_episode"):
        Idle(env, featurizer, {}, 0)


def _imports(path: Path) -> list[tuple[str, bool, bool]]:
    """``(module, inside a function, under TYPE_CHECKING)`` for every import in ``path``."""
    tree = ast.parse(path.read_text())
    found: list[tuple[str, bool, bool]] = []

    def visit(node: ast.AST, in_function: bool, typing_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            function = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            typing = typing_only or (
                isinstance(child, ast.If) and ast.unparse(child.test) == "TYPE_CHECKING"
            )
            if isinstance(child, ast.Import):
                found.extend((alias.name, in_function, typing_only) for alias in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module:
                found.append((child.module, in_function, typing_only))
            visit(child, function, typing)

    visit(tree, False, False)
    return found


def test_assembly_imports_nothing_from_the_agents_or_the_api() -> None:
    imported = [m for m, _, typing_only in _imports(SRC / "assembly.py") if not typing_only]
    assert [m for m in imported if m.startswith(("geql.agents", "geql.api"))] == []
    assert "geql.assembly" in {m for m, _, _ in _imports(SRC / "agents" / "model_file.py")}


def test_importing_geql_leaves_the_components_unimported_until_defaults_are_read() -> None:
    script = (
        "import json, sys\n"
        "import geql\n"
        "before = sorted(m for m in sys.modules if m.startswith('geql.'))\n"
        "n = len(geql.DEFAULTS)\n"
        "from geql.api import DEFAULTS\n"
        "after = sorted(m for m in sys.modules if m.startswith('geql.'))\n"
        "print(json.dumps([before, after, n, DEFAULTS == geql.DEFAULTS]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120
    )
    before, after, n, same = json.loads(done.stdout)
    components = ("geql.approximators", "geql.agents.q_learning", "geql.agents.rmax", "geql.trees")
    assert [m for m in before if m.startswith(components)] == []
    assert "geql.approximators.booster" in after and "geql.agents.q_learning" in after
    assert n > 0 and same


def test_defaults_hold_every_registered_parameter() -> None:
    defaults = geql.DEFAULTS
    assert defaults == api.all_defaults()
    assert {"gamma", "segment_steps", "rmax_m", "epsilon0"} <= set(defaults)
    from geql.api import DEFAULTS

    assert DEFAULTS == defaults
    with pytest.raises(AttributeError, match="no attribute 'NOT_A_NAME'"):
        api.NOT_A_NAME  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'NOT_A_NAME'"):
        geql.NOT_A_NAME  # noqa: B018


def test_an_sb3_agent_reports_through_the_base_loop() -> None:
    pytest.importorskip("stable_baselines3", reason="needs pip install -e '.[compare]'")
    pytest.importorskip("tqdm")
    agent = geql.make_agent("CartPole-v1", "sb3-ppo", seed=1, n_steps=64)
    seen: list[int] = []

    def stop_after_two(record: geql.EpisodeRecord) -> bool:
        seen.append(record.index)
        return len(seen) < 2

    returns = agent.learn(total_timesteps=10_000, progress_bar=True, callback=stop_after_two)
    assert seen == [0, 1] and len(returns) == 2 and agent.episodes_done_ == 2
    assert agent.model_.num_timesteps == sum(agent.history_.lengths)  # stopped at the episode
    more = agent.learn(3, progress_bar=True)
    assert len(more) == 3 and len(agent.history_) == agent.episodes_done_ == 5
    assert np.isfinite(agent.history_.to_dict()["cpu_time"]).all()
