"""What every geql agent shares: the one learning loop's bookkeeping, predict, save and load.

Subclasses implement ``_run_episode(t)``, the body of one episode of their algorithm (or, if
another library's loop plays the episodes, as SB3's does, ``_play(run)``, which hands each
finished episode to :meth:`Agent._record_episode`), ``_action_values`` (and ``greedy_action``,
if their greedy action is not the argmax of those), ``_behaviour_action`` (what
``predict(obs, deterministic=False)`` plays; the default refuses) and ``_state_arrays`` /
``_load_state_arrays`` for what they learned; they set ``Params`` and ``from_params`` for the
registry. ``Agent.load`` owns restoring. The public ``predict`` and ``action_values`` check the
observation they are given against the env's space first, so that every agent refuses a bad one
the same way.
"""

from __future__ import annotations

import json
import math
import os
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from geql.agents.checks import check_budget, check_callback, check_seed, non_finite_message
from geql.agents.history import (
    Callback,
    EpisodeHistory,
    EpisodeRecord,
    StepInfoRecorder,
    episode_extras,
)
from geql.agents.model_file import FORMAT_VERSION, env_identity, rebuild_agent
from geql.atomic import atomic_savez, check_output_path
from geql.envs.capabilities import episode_info_keys, step_info_keys
from geql.errors import CorruptFileError, EnvironmentMismatchError
from geql.exploration import greedy_action as argmax_ties_at_random
from geql.featurizers import Featurizer, check_observation
from geql.tensorboard_log import TensorBoardLog, check_log_root, fresh_folder

# How far past a step budget the last episode may run before it is cut (see Agent.learn).
MAX_OVERRUN = 10_000
# The greedy policy's tie-breaking stream: a fixed spawn key of the seed a model file records
# (the components' own keys are 5, 7, 11 and 13, see BuildContext.seed_sequence).
GREEDY_TIES_SEED_KEY = 17


@dataclass
class LearningRun:
    """One call of :meth:`Agent.learn`: its budget, where it reports, how far it has got.

    ``Agent._play`` plays episodes while :meth:`budget_left`, handing each finished one to
    :meth:`Agent._record_episode`, which counts it here. ``bar`` is a tqdm progress bar.
    """

    episodes: int | None
    total_timesteps: int | None
    callback: Callback | None = None
    board: TensorBoardLog | None = None
    bar: Any = None
    steps: int = 0  # env steps of the episodes recorded so far
    done: int = 0  # episodes recorded so far
    stopped: bool = False  # the callback returned False
    began: float = 0.0  # when the episode being played began: wall clock and CPU time
    began_cpu: float = 0.0

    def budget_left(self) -> bool:
        """Whether to play another episode: budget is left and the callback has not stopped."""
        if self.stopped:
            return False
        if self.total_timesteps is None:
            return self.done < self.episodes
        return self.steps < self.total_timesteps

    def start_clock(self) -> None:
        """An episode begins now (its wall and CPU times are measured from here)."""
        self.began, self.began_cpu = time.perf_counter(), time.process_time()


class Agent(ABC):
    """Base class: ``learn``, ``predict``, ``save`` and ``load`` (what ``save`` wrote)."""

    Params: type

    def __init__(
        self,
        env: gym.Env,
        featurizer: Featurizer,
        config: dict[str, Any],
        seed: int | np.random.SeedSequence | None,
    ) -> None:
        self.env = env
        self.featurizer = featurizer
        self.config = dict(config)
        seed_seq = check_seed(seed, type(self).__name__)
        # Separate streams for the agent's choices and the env's resets keep them independent.
        agent_seq, env_seq = seed_seq.spawn(2)
        self.rng = np.random.default_rng(agent_seq)
        # predict(deterministic=False) draws from its own stream, a child of the agent's that
        # nothing else spawns: acting that way never changes what a later learn() does.
        self._sampling_rng = np.random.default_rng(
            np.random.SeedSequence(agent_seq.entropy, spawn_key=(*agent_seq.spawn_key, 0))
        )
        # The greedy policy's draws among exactly tied actions (greedy_action) come from a third
        # stream of their own: a Q with no ties draws nothing, and evaluating never changes
        # what learning, or predict(deterministic=False), draws. Keyed on the seed the model
        # file records, so that a loaded agent, asked what its original was asked, answers alike.
        entropy = self.config.get("seed_entropy")
        self._tie_rng = np.random.default_rng(
            np.random.SeedSequence(agent_seq.entropy, spawn_key=(*agent_seq.spawn_key, 1))
            if entropy is None
            else np.random.SeedSequence(entropy, spawn_key=(GREEDY_TIES_SEED_KEY,))
        )
        self._env_seed = int(env_seq.generate_state(1)[0])
        self._env_seeded = False
        self.episodes_done_ = 0
        # Steps the episode being played may take before it is cut (None: until it ends).
        self._step_limit: int | None = None
        self.history_ = EpisodeHistory()
        self._episode_info = episode_info_keys(env)
        if type(self)._run_episode is Agent._run_episode and type(self)._play is Agent._play:
            raise TypeError(f"{type(self).__name__} must implement _run_episode (or _play)")
        self.record_step_info(step_info_keys(env))

    def record_step_info(self, keys: tuple[str, ...] | list[str]) -> None:
        """Keep ``info[key]`` at every step for ``keys`` (the env's declared ones by default).

        Each episode's values land in ``history_`` as the column ``step_<key>``; an empty
        ``keys`` records nothing (and costs nothing).
        """
        env = self.env.env if isinstance(self.env, StepInfoRecorder) else self.env
        self.env = StepInfoRecorder(env, tuple(keys)) if keys else env

    # -- the loop -----------------------------------------------------------------------------
    def _reset_env(self) -> tuple[Any, dict[str, Any]]:
        if not self._env_seeded:
            self._env_seeded = True
            return self.env.reset(seed=self._env_seed)
        return self.env.reset()

    def _reset_features(self, episode: int) -> tuple[np.ndarray, dict[str, Any]]:
        """The start of ``episode``: the env reset, its observation featurized and checked."""
        obs, info = self._reset_env()
        x = self.featurizer(obs)
        if not np.isfinite(x).all():
            self._non_finite("observation", x, episode, 0)
        return x, info

    def _step_features(
        self, action: int, episode: int, step: int
    ) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        """``env.step(action)`` with the observation featurized: ``(x2, r, term, trunc, info)``.

        The one place the learning loops step the env: a NaN or infinite reward or feature
        stops learning here, naming the env and the step, instead of deep in an approximator
        (or, for the linear one, not at all: it learns NaN values). ``step`` counts from 1.
        """
        obs, reward, terminated, truncated, info = self.env.step(action)
        x = self.featurizer(obs)
        if not math.isfinite(reward):
            self._non_finite("reward", reward, episode, step)
        if not np.isfinite(x).all():
            self._non_finite("observation", x, episode, step)
        return x, reward, terminated, truncated, info

    def _non_finite(self, what: str, value: Any, episode: int, step: int) -> None:
        raise EnvironmentMismatchError(non_finite_message(self.env, what, value, episode, step))

    def _open_board(
        self, tensorboard_log: str | os.PathLike[str] | TensorBoardLog | None, name: str | None
    ) -> TensorBoardLog | None:
        """The TensorBoard log ``learn`` writes to: the one given, or a new run folder."""
        if tensorboard_log is None or isinstance(tensorboard_log, TensorBoardLog):
            return tensorboard_log
        check_log_root(tensorboard_log, "tensorboard_log")
        board = TensorBoardLog(fresh_folder(tensorboard_log, name or self.name))
        board.steps = int(np.sum(self.history_.lengths))  # a later learn() continues the axis
        return board

    def training_scalars(self, t: int) -> dict[str, float]:
        """What TensorBoard shows about learning after episode ``t`` (none by default)."""
        return {}

    def _run_episode(self, t: int) -> tuple[float, int, dict[str, Any]]:
        """Play and learn from episode ``t``; return (return, length, final info).

        The body of the default :meth:`_play`: an agent implements it unless it overrides
        ``_play`` (checked when it is made).
        """
        raise NotImplementedError(f"{type(self).__name__} implements no _run_episode")

    def _play(self, run: LearningRun) -> None:
        """Play episodes while ``run`` has budget left, each handed to :meth:`_record_episode`.

        One at a time, with :meth:`_run_episode`. An agent whose episodes another library's loop
        plays (SB3's) overrides this and records each episode as that loop finishes it.
        """
        while run.budget_left():
            if run.total_timesteps is not None:
                self._step_limit = run.total_timesteps - run.steps + MAX_OVERRUN
            episode_return, length, info = self._run_episode(self.episodes_done_)
            self._record_episode(run, episode_return, length, info)

    def _record_episode(
        self, run: LearningRun, episode_return: float, length: int, info: dict[str, Any]
    ) -> None:
        """The bookkeeping of one finished episode, whichever loop played it.

        Its :class:`EpisodeRecord` goes to ``history_``, TensorBoard, the progress bar and the
        callback (which may stop ``run``); the next episode's clock starts.
        """
        wall_time = time.perf_counter() - run.began
        record = EpisodeRecord(
            index=self.episodes_done_,
            return_=float(episode_return),
            length=int(length),
            wall_time=wall_time,
            info=info,
            extra=episode_extras(info, self._episode_info),
            steps=self.env.pop_episode() if isinstance(self.env, StepInfoRecorder) else {},
            cpu_time=time.process_time() - run.began_cpu,
        )
        self.episodes_done_ += 1
        self.history_.append(record)
        run.steps, run.done = run.steps + record.length, run.done + 1
        if run.board is not None:
            run.board.episode(record.return_, record.length, self.training_scalars(record.index))
        bar = run.bar
        if bar is not None:
            bar.update(min(record.length, bar.total - bar.n) if run.total_timesteps else 1)
            recent = self.history_.returns[-100:]
            bar.set_postfix(mean_return=f"{np.mean(recent):.3f}", refresh=False)
        if run.callback is not None and run.callback(record) is False:
            run.stopped = True
        run.start_clock()

    def _plan(self, episodes: int) -> None:  # noqa: B027 - a hook, a no-op unless overridden
        """Hook: told how many episodes ``learn`` is about to run."""

    def _begin_learning(self) -> None:  # noqa: B027 - a hook, a no-op unless overridden
        """Hook: ``learn`` is about to play its first episode."""

    def _end_learning(self) -> None:  # noqa: B027 - a hook, a no-op unless overridden
        """Hook: ``learn`` has played its last episode (not called if it raised)."""

    def learn(
        self,
        episodes: int | None = None,
        progress_bar: bool | None = False,
        callback: Callback | None = None,
        tensorboard_log: str | os.PathLike[str] | TensorBoardLog | None = None,
        tb_log_name: str | None = None,
        *,
        total_timesteps: int | None = None,
    ) -> np.ndarray:
        """Run ``episodes`` episodes of learning; return their per-episode returns.

        Or, as Stable-Baselines3's ``learn``, a budget of ``total_timesteps`` env steps: geql's
        agents learn from whole episodes, so they stop at the end of the episode in which the
        budget is reached (the last one may run past it, by at most ``MAX_OVERRUN`` = 10,000
        steps: an episode still running then, in an env without a time limit, is cut there as a
        time limit would cut it, truncated). Give one of the two.
        The full per-episode record (returns, lengths, wall times, extras) accumulates in
        ``self.history_``. Calling ``learn`` again continues where the last call stopped.
        With ``tensorboard_log`` (a folder), every episode's return, length and the agent's
        ``training_scalars`` go to TensorBoard, in a new run folder ``<tb_log_name>_<k>``
        (default name: the agent's, e.g. ``booster-iauu``); see :mod:`geql.tensorboard_log`.
        ``progress_bar``: a tqdm bar over the episodes (or steps); ``None`` shows it only on a
        terminal (tqdm's ``disable=None``), as ``geql train`` does.
        """
        episodes, total_timesteps = check_budget(episodes, total_timesteps)
        check_callback(callback)
        board = self._open_board(tensorboard_log, tb_log_name)
        if total_timesteps is None:
            self._plan(self.episodes_done_ + episodes)
        start = len(self.history_)
        run = LearningRun(episodes, total_timesteps, callback, board)
        if progress_bar is not False:
            from tqdm.auto import tqdm

            by_steps = total_timesteps is not None
            run.bar = tqdm(
                total=total_timesteps if by_steps else episodes,
                desc=self.name,
                unit="step" if by_steps else "ep",
                disable=None if progress_bar is None else not progress_bar,
            )
        self._begin_learning()
        try:
            run.start_clock()
            self._play(run)
            self._end_learning()
        finally:
            self._step_limit = None
            if run.bar is not None:
                run.bar.close()
            if board is not None and board is not tensorboard_log:
                board.close()
        return np.asarray(self.history_.returns[start:], dtype=np.float64)

    # -- acting -------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        kind = self.config.get("approximator", "agent")
        exploration = self.config.get("exploration")
        return f"{kind}-{exploration}" if exploration else kind

    def check_observation(self, obs: Any, where: str = "predict") -> None:
        """An EnvironmentMismatchError unless ``obs`` fits the env's observation space.

        Its structure, shape, dtype and finiteness, and a ``Discrete`` index's range
        (:func:`geql.featurizers.observation_problem` says what is checked and why not a
        ``Box``'s bounds). ``predict`` and ``action_values`` check what they are given; the
        learning loop, which featurizes what the env itself returns, does not.
        """
        check_observation(self.env.observation_space, obs, where)

    def action_values(self, obs: Any) -> np.ndarray:
        """The agent's value of each action in ``obs`` (the env's own observation).

        ``obs`` is checked first (:meth:`check_observation`).
        """
        self.check_observation(obs, "action_values")
        return self._action_values(obs)

    @abstractmethod
    def _action_values(self, obs: Any) -> np.ndarray:
        """:meth:`action_values` of an observation already checked."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[int, None]:
        """The action for one observation of the env, as ``(action, state)``.

        Stable-Baselines3's signature, so that ``action, _ = agent.predict(obs)`` runs as it
        does there. geql's agents keep no recurrent state: ``state`` and ``episode_start`` are
        accepted and ignored (as SB3's non-recurrent policies do), and the state returned is
        always None.

        Parameters
        ----------
        observation:
            One observation of the env (not a batch). It is checked first
            (:meth:`check_observation`): one that does not fit the env's observation space is
            an EnvironmentMismatchError naming the space and what came.
        state, episode_start:
            Ignored (for SB3's recurrent policies).
        deterministic:
            True (the default, unlike SB3's False): the greedy action, exact ties broken at
            random (:meth:`greedy_action`), the policy evaluation and ``geql evaluate``
            measure. False: an action drawn from
            the agent's behaviour policy as it stands, as SB3's DQN draws epsilon-greedily at
            its current exploration rate: a Q-learning agent's explorer at the rate of the next
            episode (IAUU from its counts, which are left as they were), RMax's greedy choice
            with ties broken at random, an SB3 model's stochastic policy. Nothing is learned
            from it; geql's own agents draw from a stream of their own, so a later ``learn`` is
            unchanged (SB3 draws from its own streams, which its learning shares).

        Returns
        -------
        tuple
            ``(action, None)``: the action as an ``int``.
        """
        self.check_observation(observation, "predict")
        if not isinstance(deterministic, bool | np.bool_):
            raise TypeError(f"predict: deterministic must be True or False, got {deterministic!r}")
        if deterministic:
            return self.greedy_action(observation), None
        return self._behaviour_action(observation), None

    def _behaviour_action(self, obs: Any) -> int:
        """An action of the behaviour policy for a checked ``obs``, learning nothing.

        ``predict(obs, deterministic=False)``; draws come from ``self._sampling_rng``. An agent
        without a behaviour policy to sample refuses, saying so.
        """
        raise NotImplementedError(
            f"{type(self).__name__} has no behaviour policy to sample: use "
            "predict(obs, deterministic=True)"
        )

    def greedy_action(self, obs: Any) -> int:
        """``predict(obs)[0]`` without the check: for observations the agent's own env produced.

        The action of highest value; among actions whose values are exactly equal, one drawn
        uniformly at random (from a stream of its own, see ``__init__``), as the learning loop
        breaks them. Where Q is flat, as it is everywhere on a sparse-reward task before the
        first reward, the greedy policy is then the random one, not "always action 0", which
        in a gridworld walks into a wall until the time limit. A Q without exact ties gives the
        argmax and draws nothing.

        Evaluation loops use it (:func:`geql.evaluation.greedy_rollouts`), having checked once
        that the env's spaces are the agent's, so the env's own observations are not checked
        again at every step. Subclasses whose greedy action is not the argmax override it
        (SB3's).
        """
        return argmax_ties_at_random(self._action_values(obs), self._tie_rng)

    # -- persistence --------------------------------------------------------------------------
    @abstractmethod
    def _state_arrays(self) -> dict[str, np.ndarray]:
        """What the agent learned, as named arrays."""

    @abstractmethod
    def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`_state_arrays` wrote."""

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the agent to ``path`` (.npz, no pickle), atomically.

        A symlink is written through (its target is replaced, the link stays). A path that cannot
        be written (a folder, a missing or read-only folder, ``newdir/``) is a ``ConfigError``
        naming ``path``, raised before anything is written.
        """
        path = check_output_path(path, "model file")
        meta = {
            "format_version": FORMAT_VERSION,
            "config": self.config,
            "n_features": self.featurizer.n_features,
            "episodes_done": self.episodes_done_,
            "env": env_identity(self.env),
        }
        arrays = (
            {"meta": np.array(json.dumps(meta)), "featurizer_name": np.array(self.featurizer.name)}
            | self.featurizer.to_arrays("featurizer_")
            | self._state_arrays()
        )
        atomic_savez(path, arrays)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        env: gym.Env | str | None = None,
        featurizer: Featurizer | None = None,
    ) -> Agent:
        """Restore an agent written by ``agent.save(path)``, acting in ``env``.

        The file's components are rebuilt through the registry with its parameters, its learned
        arrays put back; a file from another env (id or spaces) is refused with a clear error.
        Without ``env``, a fresh copy of the env the file records (its Gymnasium spec: id,
        keyword arguments and time limit).
        """
        agent, arrays, episodes_done = rebuild_agent(path, env, featurizer)
        try:
            agent._load_state_arrays(arrays)
        except (KeyError, ValueError, TypeError, IndexError) as error:
            raise CorruptFileError(
                f"model file {path} is incomplete or inconsistent: {error}"
            ) from error
        agent.episodes_done_ = episodes_done
        if not isinstance(agent, cls):
            raise EnvironmentMismatchError(
                f"model file {path} holds a {type(agent).__name__}, not a {cls.__name__}"
            )
        return agent
