"""Stable-Baselines3 DQN and PPO as geql agents: deep-RL baselines in geql's specs and reports.

``make_agent(env, "sb3-dqn")`` or ``"sb3-ppo"`` builds an agent with geql's interface (``learn``
by episodes, ``predict``, ``save``/``load``, ``history_``, TensorBoard) around an SB3 model, so a
spec runs, resumes and reports deep RL next to GEQL. What the network sees (``policy_input``):

- ``"pixels"``: the RGB frame downsampled to ``frame_size`` x ``frame_size`` (area averaging, as
  SB3 users do with Atari's 84 x 84) and, if the observation has one, the occupancy grid, through
  SB3's ``MultiInputPolicy`` (its NatureCNN on the frame, concatenated with the grid);
- ``"features"``: the agent's featurizer (the paper's 127 visual features on the visual tasks, the
  default featurizer elsewhere) through ``MlpPolicy``;
- ``"minatar"``: MinAtar's ``10 x 10 x C`` boolean frame, channels first, through MinAtar's
  published network (:mod:`geql.agents.sb3_networks`: one convolution of 16 3 x 3 filters, then
  one hidden layer of ``hidden`` units instead of two). Other envs are refused.

The defaults are RL Zoo's hyperparameters for its closest tasks, adapted to budgets of a few
thousand steps (the paper's 100 episodes of at most 80 steps): DQN from the Zoo's CartPole-v1
settings (its small-budget task), with ``learning_starts`` cut to 500 steps and the exploration
schedule over the first 16% of the run; PPO from the Zoo's MiniGrid settings (frames, one env:
128 steps per rollout, 10 epochs, minibatches of 64). Every value is a parameter
(``geql.DEFAULTS``; declared in :mod:`geql.agents.sb3_params`); the discount follows the preset
like every agent's (0.99 under geql's, the Zoo's value). Torch runs on the CPU with ``threads``
threads (1: workers share the cores).

:data:`MINATAR_DQN` holds every setting of MinAtar's own DQN (``examples/dqn.py``, which ran the
published results): ``make_agent("MinAtar/Breakout-v0", "sb3-dqn", **MINATAR_DQN)``.

SB3 and torch come from ``pip install 'geql[compare]'``; without them ``make_agent`` and
``geql run`` stop with a one-line error before any work. The model is saved inside geql's
``.npz`` (SB3's own zip, as bytes), so ``geql.load`` restores it.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from abc import abstractmethod
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from geql import registry
from geql.agents.base import Agent, LearningRun
from geql.agents.checks import non_finite_message
from geql.agents.sb3_params import (  # noqa: F401  (re-exported: geql.agents.sb3.MINATAR_DQN)
    DQN_OPTIMIZERS,
    MINATAR_DQN,
    POLICY_INPUTS,
    DQNParams,
    PPOParams,
    SB3Params,
)
from geql.envs.minatar import SIDE
from geql.errors import ConfigError, EnvironmentMismatchError
from geql.featurizers import Featurizer
from geql.registry import BuildContext

MODEL_KEY = "sb3_model"
STEPS_PER_EPISODE_FALLBACK = 1000  # the schedule's budget when the env has no time limit


def _check_sb3() -> None:
    registry.get("agent", "sb3-dqn").check_requirements()


class PolicyObservation(gym.ObservationWrapper):
    """The env's observations as the SB3 policy reads them (see the module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        policy_input: str,
        featurizer: Featurizer,
        size: int,
        episode: Callable[[], int] = lambda: 0,
    ) -> None:
        super().__init__(env)
        self.episode = episode  # the index of the episode being played, for error messages
        self.episode_steps = 0
        self.policy_input = policy_input
        self.featurizer = featurizer
        self.size = size
        space = env.observation_space
        if policy_input == "features":
            n = featurizer.n_features
            self.observation_space = spaces.Box(-np.inf, np.inf, (n,), np.float32)
            return
        if policy_input == "minatar":
            # uint8, not float32: the replay buffer stores what this space says, and 100,000
            # frames of 10 x 10 x 10 floats (Seaquest's) would take 800 MB.
            channels = minatar_channels(space)
            self.observation_space = spaces.Box(0, 1, (channels, SIDE, SIDE), np.uint8)
            return
        if not (isinstance(space, spaces.Dict) and "rgb" in space.spaces):
            raise ConfigError(
                f"policy_input 'pixels' needs frames ('rgb' in a Dict observation), "
                f"but the env observes {space}"
            )
        parts = {"rgb": spaces.Box(0, 255, (size, size, 3), np.uint8)}
        if "occupancy" in space.spaces:
            n = int(np.prod(space.spaces["occupancy"].shape))
            parts["occupancy"] = spaces.Box(0.0, 1.0, (n,), np.float32)
        self.observation_space = spaces.Dict(parts)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.episode_steps = 0
        obs, info = super().reset(**kwargs)
        self._check_finite(obs, 0.0)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self.episode_steps += 1
        obs, reward, terminated, truncated, info = super().step(action)
        self._check_finite(obs, reward)
        return obs, reward, terminated, truncated, info

    def _check_finite(self, obs: Any, reward: Any) -> None:
        """SB3's loop steps this wrapper, not the base class's: the same check as there."""
        parts = obs.values() if isinstance(obs, dict) else (obs,)
        floats = [part for part in parts if part.dtype.kind == "f"]  # a frame's bytes are finite
        bad = [("observation", part) for part in floats if not np.isfinite(part).all()]
        if not math.isfinite(reward):
            bad.insert(0, ("reward", reward))
        if bad:
            what, value = bad[0]
            raise EnvironmentMismatchError(
                non_finite_message(self.env, what, value, self.episode(), self.episode_steps)
            )

    def observation(self, observation: Any) -> Any:
        if self.policy_input == "features":
            return np.asarray(self.featurizer(observation), dtype=np.float32)
        if self.policy_input == "minatar":  # channels first, as MinAtar's get_state
            return np.ascontiguousarray(np.moveaxis(observation, 2, 0), dtype=np.uint8)
        import cv2

        frame = cv2.resize(observation["rgb"], (self.size, self.size), interpolation=cv2.INTER_AREA)
        out = {"rgb": frame}
        if "occupancy" in self.observation_space.spaces:
            out["occupancy"] = np.asarray(observation["occupancy"], np.float32).reshape(-1)
        return out


def minatar_channels(space: spaces.Space) -> int:
    """The channel count of MinAtar's ``10 x 10 x C`` frames, or a one-line ConfigError."""
    shape = getattr(space, "shape", None)
    if (
        isinstance(space, spaces.Box)
        and shape is not None
        and len(shape) == 3
        and shape[:2] == (SIDE, SIDE)
        and space.dtype.kind in "bui"
    ):
        return int(shape[2])
    raise ConfigError(
        f"policy_input 'minatar' needs MinAtar's 10 x 10 x C boolean frames, but the env "
        f"observes {space}"
    )


class SB3Agent(Agent):
    """An SB3 model behind geql's agent interface; ``ALGORITHM`` names the SB3 class.

    ``learn`` is :meth:`Agent.learn` (the same history, callback, progress bar and TensorBoard
    log); SB3's loop plays the episodes (:meth:`_play`). On a ``total_timesteps`` budget it stops
    where SB3 does, at the end of the first rollout that reaches it, even within an episode (a
    last, unfinished episode is not in the returns).
    """

    ALGORITHM = ""
    Params: type = SB3Params

    def __init__(
        self,
        env: gym.Env,
        featurizer: Featurizer,
        config: dict[str, Any],
        seed: int | np.random.SeedSequence | None,
        params: SB3Params,
    ) -> None:
        _check_sb3()
        super().__init__(env, featurizer, config, seed)
        self.record_step_info(())  # SB3 resets its env itself: no per-step values
        self.params = params
        self.policy_env = PolicyObservation(
            self.env, params.policy_input, featurizer, params.frame_size, self._episode_index
        )
        self._model_seed = int(self.rng.integers(2**31 - 1))
        self.model_: Any = None

    def _episode_index(self) -> int:
        return self.episodes_done_

    @classmethod
    def from_params(cls, params: SB3Params, context: BuildContext) -> SB3Agent:
        """The registry's builder."""
        return cls(context.env, context.featurizer, context.config, context.seed, params)

    # -- the SB3 model ------------------------------------------------------------------------
    def _algorithm(self) -> Any:
        import stable_baselines3

        return getattr(stable_baselines3, self.ALGORITHM)

    @abstractmethod
    def _model_kwargs(self) -> dict[str, Any]:
        """The SB3 constructor's keyword arguments from the parameters."""

    def _policy_kwargs(self) -> dict[str, Any]:
        """SB3's ``policy_kwargs``: the network (two hidden layers, or MinAtar's)."""
        hidden = self.params.hidden
        if self.params.policy_input != "minatar":
            return {"net_arch": [hidden, hidden]}
        from geql.agents.sb3_networks import MinAtarConv

        return {"net_arch": [hidden], "features_extractor_class": MinAtarConv}

    def _make_model(self) -> Any:
        import torch

        torch.set_num_threads(self.params.threads)
        policy = "MultiInputPolicy" if self.params.policy_input == "pixels" else "MlpPolicy"
        model = self._algorithm()(
            policy,
            self.policy_env,
            seed=self._model_seed,
            device="cpu",
            verbose=0,
            policy_kwargs=self._policy_kwargs(),
            **self._model_kwargs(),
        )
        return self._prepared(model)

    def _prepared(self, model: Any) -> Any:
        """``model`` ready to run: silenced (and, for DQN, its schedule's step count set)."""
        return _silenced(model)

    # -- learning -----------------------------------------------------------------------------
    def _play(self, run: LearningRun) -> None:
        """SB3's loop plays the episodes; :class:`EpisodeFeed` records each one it finishes.

        By episodes, SB3's step budget is that many episodes of the env's time limit (it stops
        earlier, when the feed says the episodes are done), which spreads its schedules (DQN's
        exploration) over them. With ``total_timesteps`` instead, SB3's own budget: its
        schedules are spread over that many env steps, and it stops where SB3 does, at the end
        of the first rollout that reaches them (DQN collects ``train_freq`` steps at a time),
        even within an episode (a last, unfinished episode is not in the returns).
        """
        if not run.budget_left():
            return  # SB3's learn() with no budget would still reset the env
        if self.model_ is None:
            self.model_ = self._make_model()
        limit = getattr(self.env.spec, "max_episode_steps", None) or STEPS_PER_EPISODE_FALLBACK
        budget = run.episodes * int(limit) if run.episodes else run.total_timesteps
        run.start_clock()  # the first episode's time leaves the model's construction out
        self.model_.learn(
            total_timesteps=budget,
            callback=EpisodeFeed(run, self._record_episode),
            reset_num_timesteps=False,
        )

    def training_scalars(self, t: int) -> dict[str, float]:
        """DQN's current exploration rate (PPO reports none)."""
        rate = getattr(self.model_, "exploration_rate", None)
        return {} if rate is None else {"epsilon": float(rate)}

    # -- acting -------------------------------------------------------------------------------
    def _model_for_acting(self) -> Any:
        if self.model_ is None:
            self.model_ = self._make_model()
        return self.model_

    def _action_values(self, obs: Any) -> np.ndarray:
        """What the model says of each action in ``obs`` (:meth:`_values_of`)."""
        import torch

        model = self._model_for_acting()
        tensor, _ = model.policy.obs_to_tensor(self.policy_env.observation(obs))
        with torch.no_grad():
            values = self._values_of(model, tensor)
        return values.cpu().numpy()[0].astype(np.float64)

    @abstractmethod
    def _values_of(self, model: Any, tensor: Any) -> Any:
        """The model's values of the actions for a batch of one observation, as a tensor."""

    def greedy_action(self, obs: Any) -> int:
        """The deterministic action of the SB3 policy."""
        return self._sb3_action(obs, deterministic=True)

    def _behaviour_action(self, obs: Any) -> int:
        """SB3's own ``predict(deterministic=False)``: its policy sampled.

        PPO samples its action distribution; DQN is epsilon-greedy at its current exploration
        rate. SB3 draws these from its own streams, so unlike geql's agents they can change what
        a later ``learn`` does.
        """
        return self._sb3_action(obs, deterministic=False)

    def _sb3_action(self, obs: Any, deterministic: bool) -> int:
        model = self._model_for_acting()
        action, _ = model.predict(self.policy_env.observation(obs), deterministic=deterministic)
        return int(np.asarray(action).reshape(-1)[0])

    # -- persistence --------------------------------------------------------------------------
    def _state_arrays(self) -> dict[str, np.ndarray]:
        buffer = io.BytesIO()
        self._model_for_acting().save(buffer)
        return {MODEL_KEY: np.frombuffer(buffer.getvalue(), dtype=np.uint8)}

    def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        import torch

        torch.set_num_threads(self.params.threads)
        blob = np.asarray(arrays[MODEL_KEY], dtype=np.uint8).tobytes()
        # SB3's zip stores objects (schedules, spaces, the policy class) cloudpickled, and its
        # load() unpickles them: code a crafted file could choose. Every such object is taken
        # from a model built here from the validated config instead; the weights are read by
        # torch's weights-only loader, which SB3 uses for its .pth files.
        fresh = self._make_model()
        objects = {key: getattr(fresh, key, None) for key in _pickled_keys(blob)}
        try:
            model = self._algorithm().load(
                io.BytesIO(blob), env=self.policy_env, device="cpu", custom_objects=objects
            )
        except Exception as error:  # torch's and SB3's errors on a damaged archive are many
            raise ValueError(
                f"the stored Stable-Baselines3 model cannot be loaded ({error})"
            ) from error
        self.model_ = self._prepared(model)


# Settings that name classes: taken from geql's own model even when stored as plain JSON.
_ALWAYS_OURS = ("policy_class", "policy_kwargs")


def _pickled_keys(blob: bytes) -> list[str]:
    """The names of the objects SB3 would unpickle from the zip ``blob`` (read as JSON only)."""
    try:
        with zipfile.ZipFile(io.BytesIO(blob)) as archive:
            data = json.loads(archive.read("data"))
    except (KeyError, ValueError, RecursionError, zipfile.BadZipFile) as error:
        raise ValueError(f"the stored Stable-Baselines3 model is not readable ({error})") from error
    if not isinstance(data, dict):
        raise ValueError("the stored Stable-Baselines3 model's data is not a JSON object")
    return [
        key
        for key, value in data.items()
        if key in _ALWAYS_OURS or (isinstance(value, dict) and ":serialized:" in value)
    ]


def _silenced(model: Any) -> Any:
    """``model`` with a logger that writes nothing.

    SB3's own logger, left to itself, makes an empty ``/tmp/SB3-<date>`` folder at every
    ``learn()``; geql records episodes itself (TensorBoard through ``geql.tensorboard_log``).
    """
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


class EpisodeFeed:
    """SB3's per-step callback (its functional form) handing each finished episode to geql.

    It sums the episode's rewards and steps as SB3's loop plays them and, when SB3 says the
    episode is done, hands its return, length and final info to ``record``
    (:meth:`Agent._record_episode <geql.agents.base.Agent._record_episode>`). Returning False
    stops SB3's loop: when the callback stopped ``run``, or its episodes are done. A step budget
    is SB3's to keep (it counts the steps of an unfinished episode too).
    """

    def __init__(
        self, run: LearningRun, record: Callable[[LearningRun, float, int, dict[str, Any]], None]
    ) -> None:
        self.run = run
        self.record = record
        self.total, self.length = 0.0, 0

    def __call__(self, local_vars: dict[str, Any], global_vars: dict[str, Any]) -> bool:
        """SB3's call after every env step, with its loop's local variables."""
        self.total += float(local_vars["rewards"][0])
        self.length += 1
        if local_vars["dones"][0]:
            self.record(self.run, self.total, self.length, dict(local_vars["infos"][0]))
            self.total, self.length = 0.0, 0
        if self.run.total_timesteps is not None:
            return not self.run.stopped
        return self.run.budget_left()


class SB3DQNAgent(SB3Agent):
    """Stable-Baselines3 DQN (Mnih et al. 2015)."""

    ALGORITHM = "DQN"
    Params = DQNParams

    def _model_kwargs(self) -> dict[str, Any]:
        p = self.params
        return {
            "learning_rate": p.dqn_learning_rate,
            "batch_size": p.minibatch,
            "buffer_size": p.buffer_size,
            "learning_starts": p.learning_starts,
            "gamma": p.gamma,
            "target_update_interval": p.target_update_interval,
            "train_freq": p.train_freq,
            "gradient_steps": p.gradient_steps,
            "exploration_fraction": p.exploration_fraction,
            "exploration_final_eps": p.exploration_final_eps,
            "max_grad_norm": p.dqn_max_grad_norm or math.inf,  # clipping at inf changes nothing
        }

    def _policy_kwargs(self) -> dict[str, Any]:
        """The network, and MinAtar's centred RMSProp when ``dqn_optimizer`` asks for it."""
        kwargs = super()._policy_kwargs()
        if self.params.dqn_optimizer == "rmsprop-centered":
            import torch

            from geql.agents.sb3_networks import RMSPROP_KWARGS

            kwargs |= {
                "optimizer_class": torch.optim.RMSprop,
                "optimizer_kwargs": dict(RMSPROP_KWARGS),
            }
        return kwargs

    def _algorithm(self) -> Any:
        """SB3's DQN, or, with ``exploration_steps``, its subclass with MinAtar's schedule."""
        if self.params.exploration_steps == 0:
            return super()._algorithm()
        from geql.agents.sb3_networks import StepScheduledDQN

        return StepScheduledDQN

    def _prepared(self, model: Any) -> Any:
        if self.params.exploration_steps:
            model.exploration_steps = self.params.exploration_steps
        return super()._prepared(model)

    def _values_of(self, model: Any, tensor: Any) -> Any:
        """The Q-values."""
        return model.q_net(tensor)


class SB3PPOAgent(SB3Agent):
    """Stable-Baselines3 PPO (Schulman et al. 2017)."""

    ALGORITHM = "PPO"
    Params = PPOParams

    def _model_kwargs(self) -> dict[str, Any]:
        p = self.params
        return {
            "learning_rate": p.ppo_learning_rate,
            "batch_size": p.minibatch,
            "gamma": p.gamma,
            "n_steps": p.n_steps,
            "n_epochs": p.n_epochs,
            "gae_lambda": p.gae_lambda,
            "clip_range": p.clip_range,
            "ent_coef": p.ent_coef,
        }

    def _values_of(self, model: Any, tensor: Any) -> Any:
        """The policy's action probabilities."""
        return model.policy.get_distribution(tensor).distribution.probs
