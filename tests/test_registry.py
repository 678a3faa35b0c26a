"""The component registry: every registered component conforms, parameters are validated in one
place, a new component is one class plus one registration, saved agents know their env."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import geql
from geql import registry
from geql.api import choose, options_taken
from geql.approximators.base import QFunction
from geql.config import hyper, validate
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.experiments.specs import load_spec, spec_from_dict

SMALL = {"retrain_every": 5, "batch_window": 5, "collapser_samples": 200}


def _agents() -> list:
    """Every way make_agent can combine the registered components (an agent whose optional
    packages are missing is skipped, saying which extra it needs)."""
    pairs: list = []
    for method in registry.methods():
        standalone = registry.standalone_agent(method)
        if standalone is not None:
            try:
                standalone.check_requirements()
                pairs.append((method, None))
            except ConfigError as error:
                pairs.append(pytest.param(method, None, marks=pytest.mark.skip(reason=str(error))))
        else:
            pairs += [(method, explorer) for explorer in registry.names("explorer")]
    return pairs


def _env_for(method: str, exploration: str | None, **kwargs) -> gym.Env:
    if choose(method, exploration).discrete_states:
        return gym.make("geql/NChain-v0", max_episode_steps=20, **kwargs)
    return gym.make("geql/Blackjack-v0")


@pytest.mark.parametrize("method,exploration", _agents())
def test_every_registered_agent_trains_saves_loads_and_predicts(
    tmp_path, method: str, exploration: str | None
) -> None:
    settings = options_taken(method, exploration, SMALL)
    agent = geql.make_agent(_env_for(method, exploration), method, exploration, seed=2, **settings)
    assert isinstance(agent, geql.Agent)
    returns = agent.learn(12)
    assert returns.shape == (12,) and np.isfinite(returns).all()
    path = tmp_path / "agent.npz"
    agent.save(path)
    restored = geql.Agent.load(path, _env_for(method, exploration))
    assert type(restored) is type(agent) and restored.episodes_done_ == 12
    env = _env_for(method, exploration)
    for _ in range(30):
        obs = env.observation_space.sample()
        np.testing.assert_array_equal(agent.action_values(obs), restored.action_values(obs))
        assert restored.predict(obs) == agent.predict(obs)
    assert restored.learn(3).shape == (3,)  # a restored agent keeps learning


@pytest.mark.parametrize("method,exploration", _agents())
def test_every_registered_agent_predicts_as_stable_baselines3_does(method, exploration) -> None:
    """``action, _ = agent.predict(obs)``, SB3's habit, works for every agent, with SB3's
    keywords; ``deterministic=False`` draws valid actions from the behaviour policy."""
    env = _env_for(method, exploration)
    settings = options_taken(method, exploration, SMALL)
    agent = geql.make_agent(env, method, exploration, seed=2, **settings)
    agent.learn(3)
    obs, _ = env.reset(seed=0)
    action, state = agent.predict(obs)
    assert type(action) is int and env.action_space.contains(action) and state is None
    if method != "random":  # the random agent's greedy action is a fresh uniform draw each time
        assert action == agent.greedy_action(obs)
        assert agent.predict(obs, None, np.array([True]), deterministic=True) == (action, None)
    else:
        assert agent.predict(obs, None, np.array([True]), deterministic=True)[1] is None
    for _ in range(10):
        drawn, state = agent.predict(obs, state=state, deterministic=False)
        assert type(drawn) is int and env.action_space.contains(drawn) and state is None
    with pytest.raises(TypeError, match="deterministic must be True or False, got 'no'"):
        agent.predict(obs, deterministic="no")


@pytest.mark.parametrize(
    "method,exploration", [p for p in _agents() if not str(p[0]).startswith("sb3")]
)
def test_sampling_the_behaviour_policy_changes_nothing_the_agent_learns(
    method, exploration
) -> None:
    """geql's own agents draw ``deterministic=False`` actions from a stream of their own and
    learn nothing from them (IAUU's counts stay): a twin that never sampled learns the same."""
    settings = options_taken(method, exploration, SMALL)
    sampled, twin = (
        geql.make_agent(_env_for(method, exploration), method, exploration, seed=4, **settings)
        for _ in range(2)
    )
    sampled.learn(4)
    twin.learn(4)
    obs, _ = _env_for(method, exploration).reset(seed=1)
    for _ in range(25):
        sampled.predict(obs, deterministic=False)
    np.testing.assert_array_equal(sampled.learn(4), twin.learn(4))
    np.testing.assert_array_equal(sampled.action_values(obs), twin.action_values(obs))


@pytest.mark.parametrize("method,exploration", _agents())
def test_a_saved_agent_is_refused_on_another_env(tmp_path, method, exploration) -> None:
    if choose(method, exploration).discrete_states:
        env, other = _env_for(method, exploration, n=3), _env_for(method, exploration, n=5)
        message = "observation space"
    else:
        env, other = _env_for(method, exploration), gym.make("geql/NChain-v0", n=3)
        message = "trained on geql/Blackjack-v0, not on geql/NChain-v0"
    settings = options_taken(method, exploration, SMALL)
    agent = geql.make_agent(env, method, exploration, seed=0, **settings)
    agent.learn(2)
    agent.save(tmp_path / "agent.npz")
    with pytest.raises(EnvironmentMismatchError, match=message):
        geql.load(tmp_path / "agent.npz", other)


def _components() -> list[registry.Component]:
    return [
        registry.get(kind, name)
        for kind in ("featurizer", "agent", "approximator", "explorer")
        for name in registry.names(kind)
    ]


@pytest.mark.parametrize("component", _components(), ids=lambda c: f"{c.kind}-{c.name}")
def test_every_parameter_is_documented_and_its_default_is_valid(component) -> None:
    cls = component.params_class()
    if cls is None:
        return
    instance = validate(cls, {}, component.name)
    for field in dataclasses.fields(cls):
        assert field.metadata["doc"], f"{component.name}.{field.name} has no doc"
        # Each default passes its own constraints when given explicitly.
        validate(cls, {field.name: getattr(instance, field.name)}, component.name)


def _bad_values(field: dataclasses.Field) -> list[object]:
    meta = field.metadata
    bad: list[object] = ["text"] if meta["kind"] is not str else [3]
    if meta["kind"] in (int, float):
        bad += [True, math.nan, math.inf] if meta["kind"] is float else [True, 2.5]
        interval = meta["interval"]
        if interval is not None and interval.low is not None:
            bad.append(interval.low - 1)
        if interval is not None and interval.high is not None:
            bad.append(interval.high + 1)
    if meta["options"] is not None:
        bad.append("no-such-option")
    if not meta["nullable"]:
        bad.append(None)
    return bad


@pytest.mark.parametrize("component", _components(), ids=lambda c: f"{c.kind}-{c.name}")
def test_bad_values_of_every_parameter_are_one_line_config_errors(component) -> None:
    cls = component.params_class()
    if cls is None:
        return
    for field in dataclasses.fields(cls):
        for value in _bad_values(field):
            with pytest.raises(ConfigError, match=field.name) as caught:
                validate(cls, {field.name: value}, component.name)
            assert "\n" not in str(caught.value)


def test_shared_parameters_mean_the_same_everywhere() -> None:
    seen: dict[str, dataclasses.Field] = {}
    for component in _components():
        cls = component.params_class()
        for field in dataclasses.fields(cls) if cls is not None else ():
            if field.name in seen:
                other = seen[field.name]
                assert field.default == other.default, field.name
                constraints = {k: v for k, v in field.metadata.items() if k != "doc"}
                assert constraints == {k: v for k, v in other.metadata.items() if k != "doc"}
            seen[field.name] = field
    assert set(geql.DEFAULTS) == set(seen)


def test_a_key_the_chosen_components_do_not_take_is_an_error() -> None:
    with pytest.raises(ConfigError, match=r"unknown hyperparameter\(s\) \['max_depth'\]"):
        geql.make_agent("geql/Blackjack-v0", "linear", max_depth=7)
    with pytest.raises(
        ConfigError, match=r"\['gama'\] for booster with uniform \(did you mean 'gamma'\?\)"
    ):
        geql.make_agent("geql/Blackjack-v0", "booster", "uniform", gama=0.9)
    with pytest.raises(ConfigError, match="rho"):
        geql.make_agent("geql/Blackjack-v0", "booster", "uniform", rho=0.5)
    with pytest.raises(ConfigError, match="unknown approximator 'nope'"):
        geql.make_agent("geql/Blackjack-v0", "nope")
    with pytest.raises(ConfigError, match="unknown exploration 'greedy'"):
        geql.make_agent("geql/Blackjack-v0", "booster", "greedy")
    with pytest.raises(ConfigError, match="unknown preset 'fast'"):
        geql.make_agent("geql/Blackjack-v0", preset="fast")
    # Fitted state is not a hyperparameter: RMax's R_max and IAUU's cluster count are not in
    # the config, they are in the saved arrays.
    agent = geql.make_agent("geql/NChain-v0", "rmax")
    assert agent.config["rmax_rmax"] is None and agent.r_max == pytest.approx(80.4)
    assert "n_clusters_fitted" not in geql.make_agent("geql/Blackjack-v0", "booster", "iauu").config


class ConstantQ(QFunction):
    """A new approximator written as a user would: a class, its Params, one registration."""

    @dataclasses.dataclass(frozen=True)
    class Params:
        value: float = hyper(1.0, "the constant value of every action")

    def __init__(self, n_actions: int, n_features: int, value: float) -> None:
        self.n_actions, self.n_features, self.value = n_actions, n_features, value

    @classmethod
    def from_params(cls, params: Params, context: registry.BuildContext) -> ConstantQ:
        return cls(context.n_actions, context.n_features, params.value)

    def values(self, X: np.ndarray) -> np.ndarray:
        return np.full((len(X), self.n_actions), self.value)

    def values_row(self, x: np.ndarray) -> np.ndarray:
        return np.full(self.n_actions, self.value)

    def update(self, batch, t: int) -> None:
        self.value += 0.0

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return {f"{prefix}value": np.array(self.value)}

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        self.value = float(arrays[f"{prefix}value"])


def test_a_new_component_is_one_class_and_one_registration(tmp_path, monkeypatch) -> None:
    # Registered into a copy of the approximator table, which the test's end puts back: a test
    # that lists every component (the pinned declared defaults) never sees this one.
    approximators = registry._REGISTRY["approximator"]
    monkeypatch.setitem(registry._REGISTRY, "approximator", dict(approximators))
    registry.register("approximator", "constant", f"{__name__}:ConstantQ", "test", color="k")
    with pytest.raises(ConfigError, match="already registered"):
        registry.register("approximator", "constant", f"{__name__}:ConstantQ")
    assert "constant" in registry.methods()
    agent = geql.make_agent("geql/Blackjack-v0", "constant", "iauu", value=2.5, seed=0)
    agent.learn(3)
    assert agent.action_values((12, 3, 0)).tolist() == [2.5, 2.5]
    agent.save(tmp_path / "c.npz")
    assert geql.load(tmp_path / "c.npz", "geql/Blackjack-v0").q_function.value == 2.5
    with pytest.raises(ConfigError, match="value must be a number"):
        geql.make_agent("geql/Blackjack-v0", "constant", value="high")
    data = load_spec("blackjack").to_dict()
    data["configs"].append(
        {"name": "constant-uniform", "approximator": "constant", "exploration": "uniform"}
    )
    spec = spec_from_dict(data)
    assert spec.agent_options(spec.config("constant-uniform")) == {"preset": "paper"}


def test_a_spec_with_a_typo_is_refused_when_it_is_loaded() -> None:
    data = load_spec("blackjack").to_dict()
    data["configs"][0]["agent_kwargs"] = {"max_dpth": 3}
    with pytest.raises(ConfigError, match=r"config 'booster-iauu'.*\['max_dpth'\]"):
        spec_from_dict(data)
    data = load_spec("blackjack").to_dict()
    data["agent_kwargs"]["alpha00"] = 0.1
    with pytest.raises(ConfigError, match=r"agent_kwargs \['alpha00'\] are taken by none"):
        spec_from_dict(data)
    data = load_spec("blackjack").to_dict()
    data["agent_kwargs"]["gamma"] = float("nan")
    with pytest.raises(ConfigError, match="gamma must be finite"):
        spec_from_dict(data)
    data = load_spec("blackjack").to_dict()
    data["featurizer"] = "pixels"
    with pytest.raises(ConfigError, match="unknown featurizer 'pixels'"):
        spec_from_dict(data)


def test_a_read_only_install_points_numba_at_a_writable_cache(tmp_path) -> None:
    from pathlib import Path

    from geql._numba_cache import ensure_cache_dir

    read_only = {Path("/ro/pkg/__pycache__"), Path("/ro/home/.cache/numba")}
    environ = {"HOME": "/ro/home"}
    chosen = ensure_cache_dir(environ, Path("/ro/pkg"), lambda p: p not in read_only)
    assert chosen is not None and environ["NUMBA_CACHE_DIR"] == chosen
    assert Path(chosen).is_dir()
    # Left alone: a user's own setting, or a writable source tree or home.
    assert ensure_cache_dir({"NUMBA_CACHE_DIR": "/mine"}, Path("/ro/pkg"), lambda p: False) is None
    assert ensure_cache_dir({"HOME": "/ro/home"}, Path("/ok"), lambda p: "/ok" in str(p)) is None
    assert ensure_cache_dir({"HOME": "/h"}, Path("/ro/pkg"), lambda p: p not in read_only) is None


def test_a_missing_optional_package_is_one_clear_error_before_any_work(monkeypatch) -> None:
    import importlib.util

    from geql.experiments.runner import check_runnable
    from geql.experiments.specs import load_spec

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "stable_baselines3" else real(name, *a),
    )
    missing = r"needs stable_baselines3: pip install 'geql\[compare\]'"
    with pytest.raises(ConfigError, match=missing):
        geql.make_agent("CartPole-v1", "sb3-dqn", policy_input="features")
    with pytest.raises(ConfigError, match=r"config 'dqn-pixels'.*geql\[compare\]"):
        check_runnable(load_spec("visual-grid-deep"))
