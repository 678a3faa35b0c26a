"""``make_agent`` and ``load``: the public way to build, train and restore agents."""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql.agents.base import Agent, read_agent_file
from geql.agents.q_learning import QLearningAgent
from geql.agents.rmax import RMaxAgent
from geql.approximators.batch import BatchTreeQ
from geql.approximators.booster import BoostedQ
from geql.approximators.linear import LinearQ
from geql.approximators.tabular import TabularQ
from geql.errors import ConfigError, CorruptFileError, EnvironmentMismatchError
from geql.exploration import IAUU, EpsilonUniform, StateCollapser
from geql.featurizers import Featurizer, resolve_featurizer
from geql.presets import DEFAULT_PRESET, PAPER
from geql.presets import preset as preset_values
from geql.schedules import HarmonicSchedule

APPROXIMATORS = ("booster", "linear", "batchboost", "forest", "tabular", "rmax")
EXPLORATIONS = ("uniform", "iauu")

# Every hyperparameter with its base value; a preset (geql.presets) then sets the learning ones:
# make_agent's defaults are ``DEFAULTS | preset(DEFAULT_PRESET)``. The README explains the choices.
DEFAULTS: dict[str, Any] = PAPER | {
    "rho": 1.0,
    "n_clusters": 16,
    "collapser_samples": 2000,
    "uniform_mix": 0.0,
    "count": "all",
    "retrain_every": 50,
    "batch_window": 50,
    "n_trees": None,
    "learning_rate": 0.1,
    "rmax_m": 5,
    "rmax_rmax": None,
    "vision_frames": 600,
    "vision_every": 20,
    "vision_clusters": 10,
    "vision_detector": "sift",
    "vision_max_keypoints": 200,
}


def _resolve_env(env: gym.Env | str) -> gym.Env:
    if isinstance(env, str):
        import geql.envs  # noqa: F401  (registers the geql/ ids)

        try:
            return gym.make(env)
        except gym.error.Error as error:
            raise EnvironmentMismatchError(f"cannot make environment {env!r}: {error}") from error
    if not isinstance(env, gym.Env):
        raise EnvironmentMismatchError(f"expected a gymnasium.Env or an env id, got {type(env)}")
    return env


def _check_action_space(env: gym.Env) -> int:
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise EnvironmentMismatchError(
            f"geql agents need a Discrete action space; this env has {space}"
        )
    if int(space.start) != 0:
        raise EnvironmentMismatchError(f"the Discrete action space must start at 0, got {space}")
    return int(space.n)


def _random_states(
    env: gym.Env, featurizer: Featurizer, n_samples: int, seed_seq: np.random.SeedSequence
) -> np.ndarray:
    """Feature vectors of states visited by a uniformly random policy (to fit phi)."""
    rng = np.random.default_rng(seed_seq)
    n_actions = int(env.action_space.n)
    states = []
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    while len(states) < n_samples:
        states.append(featurizer(obs))
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(n_actions)))
        if terminated or truncated:
            obs, _ = env.reset()
    return np.asarray(states)


def _visual_featurizer(
    env: gym.Env, config: dict[str, Any], arrays: dict[str, np.ndarray] | None
) -> Featurizer:
    """The paper's keypoint featurizer: restored from a saved agent, or fit on ``env`` now."""
    from geql.vision import VisualFeaturizer, fit_visual_featurizer

    if arrays is not None:
        return VisualFeaturizer.from_arrays(arrays, prefix="featurizer_")
    return fit_visual_featurizer(
        env,
        n_frames=config["vision_frames"],
        every=config["vision_every"],
        n_keypoint_clusters=config["vision_clusters"],
        detector=config["vision_detector"],
        max_keypoints=config["vision_max_keypoints"],
        seed=np.random.SeedSequence(config["seed_entropy"], spawn_key=(13,)),
    )


def _build(
    env: gym.Env,
    config: dict[str, Any],
    seed: int | np.random.SeedSequence | None,
    featurizer: Featurizer | str | None,
    fit: bool,
    arrays: dict[str, np.ndarray] | None = None,
) -> Agent:
    approximator, exploration = config["approximator"], config["exploration"]
    n_actions = _check_action_space(env)
    tabular = approximator in ("tabular", "rmax")
    if featurizer == "visual":
        featurizer = _visual_featurizer(env, config, arrays)
    featurizer = resolve_featurizer(featurizer, env.observation_space, tabular)
    config["featurizer"] = featurizer.name
    if tabular and featurizer.n_states is None:
        raise EnvironmentMismatchError(f"{approximator} needs a featurizer with discrete states")
    gamma = config["gamma"]
    if approximator == "rmax":
        r_max = config["rmax_rmax"]
        if r_max is None and hasattr(env.unwrapped, "transition_model"):
            r_max = float(np.max(env.unwrapped.transition_model()[1]))
        if r_max is None:
            raise ConfigError("rmax needs rmax_rmax (the largest one-step reward) for this env")
        config["rmax_rmax"] = float(r_max)
        return RMaxAgent(
            env, featurizer, config, seed, m=config["rmax_m"], r_max=r_max, gamma=gamma
        )

    alpha = HarmonicSchedule(config["alpha0"], config["alpha_decay"], config["alpha_min"])
    epsilon = HarmonicSchedule(config["epsilon0"], config["epsilon_decay"], config["epsilon_min"])
    d = featurizer.n_features
    if approximator == "booster":
        q = BoostedQ(
            n_actions,
            d,
            gamma,
            alpha,
            config["max_depth"],
            config["action_encoding"],
            config["window"],
            config["min_transitions"],
            config["steps_per_tree"],
            config["target_every"],
            config["double_q"],
            config["batch_size"],
            config["max_trees"],
            config["n_step"],
            config["huber_quantile"],
            seed=np.random.SeedSequence(config["seed_entropy"], spawn_key=(5,)),
        )
    elif approximator == "linear":
        q = LinearQ(n_actions, d, gamma, alpha, config["window"])
    elif approximator == "tabular":
        q = TabularQ(n_actions, int(featurizer.n_states), gamma, alpha)
    else:
        q = BatchTreeQ(
            n_actions,
            d,
            approximator,
            gamma,
            config["retrain_every"],
            config["batch_window"],
            config["n_trees"],
            config["max_depth"],
            config["learning_rate"],
            seed=np.random.SeedSequence(config["seed_entropy"], spawn_key=(7,)),
        )

    agent_seed = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    if exploration == "uniform":
        explorer = EpsilonUniform(n_actions, epsilon)
    else:
        if tabular:
            collapser = StateCollapser(int(featurizer.n_states), identity=True).fit(
                np.empty((0, 1)), np.random.default_rng(0)
            )
        else:
            collapser = StateCollapser(config["n_clusters"])
            if fit:
                collapse_seq = np.random.SeedSequence(config["seed_entropy"], spawn_key=(11,))
                states = _random_states(env, featurizer, config["collapser_samples"], collapse_seq)
                collapser.fit(states, np.random.default_rng(collapse_seq.spawn(1)[0]))
            else:
                collapser.n_clusters_ = config["n_clusters_fitted"]
        explorer = IAUU(
            n_actions, epsilon, collapser, config["rho"], config["uniform_mix"], config["count"]
        )
        config["n_clusters_fitted"] = collapser.n_clusters_
    return QLearningAgent(env, q, explorer, featurizer, config, agent_seed)


def make_agent(
    env: gym.Env | str,
    approximator: str = "booster",
    exploration: str | None = "uniform",
    *,
    seed: int | np.random.SeedSequence | None = None,
    featurizer: Featurizer | str | None = None,
    preset: str = DEFAULT_PRESET,
    **hyperparameters: Any,
) -> Agent:
    """Build an agent for ``env``.

    ``approximator`` is one of booster (GEQL), linear, batchboost, forest, tabular (each Q-learning
    with that approximator) or rmax; ``exploration`` is uniform or iauu (ignored by rmax).
    ``featurizer`` is a :class:`~geql.featurizers.Featurizer`, a registered name, or ``None`` for
    the default one of the observation space. ``preset`` names a bundle of hyperparameters in
    :mod:`geql.presets`: ``"geql"`` (geql's measured defaults) or ``"paper"`` (Algorithm 1 with the
    paper's constants); ``hyperparameters`` override :data:`DEFAULTS` and the preset.
    The same seed gives the same agent and the same learning run, bit for bit.
    """
    if approximator not in APPROXIMATORS:
        raise ConfigError(f"unknown approximator {approximator!r}; choose one of {APPROXIMATORS}")
    if approximator == "rmax":
        exploration = None
    elif exploration not in EXPLORATIONS:
        raise ConfigError(f"unknown exploration {exploration!r}; choose one of {EXPLORATIONS}")
    bundle = preset_values(preset)
    unknown = sorted(set(hyperparameters) - set(DEFAULTS))
    if unknown:
        raise ConfigError(f"unknown hyperparameter(s) {unknown}; known: {sorted(DEFAULTS)}")
    env = _resolve_env(env)
    seed_seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    config = (
        DEFAULTS
        | bundle
        | hyperparameters
        | {
            "preset": preset,
            "approximator": approximator,
            "exploration": exploration,
            "seed_entropy": int(seed_seq.generate_state(1, np.uint64)[0]),
        }
    )
    return _build(env, config, seed_seq, featurizer, fit=True)


def load(
    path: str | os.PathLike[str], env: gym.Env | str, featurizer: Featurizer | None = None
) -> Agent:
    """Restore an agent written by ``agent.save(path)``, acting in ``env``."""
    meta, arrays = read_agent_file(path)
    env = _resolve_env(env)
    config = dict(meta["config"])
    try:
        saved = featurizer if featurizer is not None else config.get("featurizer")
        if saved not in ("visual",) and not isinstance(saved, Featurizer):
            saved = None  # fixed featurizers are rebuilt from the env's observation space
        agent = _build(
            env,
            config,
            np.random.SeedSequence(config["seed_entropy"]),
            saved,
            fit=False,
            arrays=arrays,
        )
    except KeyError as error:
        raise CorruptFileError(f"model file {path} lacks the setting {error}") from error
    if agent.featurizer.n_features != meta["n_features"]:
        raise EnvironmentMismatchError(
            f"model file {path} was trained on {meta['n_features']} features, but this env's "
            f"featurizer gives {agent.featurizer.n_features}"
        )
    try:
        agent._load_state_arrays(arrays)
    except (KeyError, ValueError) as error:
        raise CorruptFileError(
            f"model file {path} is incomplete or inconsistent: {error}"
        ) from error
    agent.episodes_done_ = int(meta["episodes_done"])
    return agent
