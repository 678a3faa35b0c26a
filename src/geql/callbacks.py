"""Callbacks for :meth:`geql.agents.base.Agent.learn`: periodic greedy evaluation, best model kept.

A callback is any callable taking each finished episode's
:class:`~geql.agents.history.EpisodeRecord`; returning ``False`` stops learning.
:class:`EvalCallback` is Stable-Baselines3's ``EvalCallback`` for geql's agents: every
``eval_freq`` env steps it plays the greedy policy on a separate env and keeps the best one seen.
A value-based learner's greedy policy need not improve monotonically (CartPole's booster peaks
near 50 target refreshes and falls after; see the README), so for a long run the best
evaluated policy is the one to keep.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from geql.agents.history import EpisodeRecord
from geql.atomic import check_output_path
from geql.errors import ConfigError
from geql.evaluation import evaluate_greedy


@dataclass(frozen=True)
class Evaluation:
    """One evaluation: env steps learned so far, and the greedy returns' mean and spread."""

    steps: int
    episodes: int
    mean: float
    std: float


class EvalCallback:
    """Evaluate ``agent``'s greedy policy on ``eval_env`` every ``eval_freq`` env steps.

    Evaluations fall at the end of the first episode that reaches each multiple of
    ``eval_freq`` (geql's agents learn from whole episodes; an episode that passes several
    multiples gets one evaluation). Each plays ``n_eval_episodes``
    episodes from ``eval_env.reset(seed=seed)``, the same start states every time, so two
    evaluations differ only by the policy. ``evaluations`` lists them; ``best`` is the one with
    the highest mean (the earliest on a tie). With ``best_model_save_path`` every new best is
    saved there (``agent.save``, atomically), so an interrupted run keeps the best so far;
    ``geql.load`` reads it back. With ``reward_threshold``, learning stops once an evaluation's
    mean reaches it.
    """

    def __init__(
        self,
        agent: Any,
        eval_env: gym.Env,
        *,
        eval_freq: int = 5_000,
        n_eval_episodes: int = 10,
        seed: int = 0,
        best_model_save_path: str | os.PathLike[str] | None = None,
        reward_threshold: float | None = None,
        verbose: bool = False,
    ) -> None:
        for name, value in (("eval_freq", eval_freq), ("n_eval_episodes", n_eval_episodes)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ConfigError(f"EvalCallback: {name} must be an integer >= 1, got {value!r}")
        number = isinstance(reward_threshold, int | float | np.number)
        if reward_threshold is not None and (
            isinstance(reward_threshold, bool) or not number or not np.isfinite(reward_threshold)
        ):
            raise ConfigError(
                f"EvalCallback: reward_threshold must be a finite number, got {reward_threshold!r}"
            )
        if best_model_save_path is not None:
            check_output_path(best_model_save_path, "best_model_save_path")
        self.agent = agent
        self.eval_env = eval_env
        self.eval_freq = int(eval_freq)
        self.n_eval_episodes = int(n_eval_episodes)
        self.seed = int(seed)
        self.best_model_save_path = (
            None if best_model_save_path is None else Path(best_model_save_path)
        )
        self.reward_threshold = reward_threshold
        self.verbose = verbose
        self.evaluations: list[Evaluation] = []
        self.best: Evaluation | None = None
        self._steps = int(np.sum(agent.history_.lengths))  # a continued run counts on
        self._next = (self._steps // self.eval_freq + 1) * self.eval_freq

    def __call__(self, record: EpisodeRecord) -> bool:
        self._steps += record.length
        if self._steps < self._next:
            return True
        self._next = (self._steps // self.eval_freq + 1) * self.eval_freq
        evaluation = self.evaluate()
        return self.reward_threshold is None or evaluation.mean < self.reward_threshold

    def evaluate(self) -> Evaluation:
        """Evaluate the greedy policy now, as a scheduled evaluation does, and return the result.

        It joins ``evaluations``; if it is the best so far it becomes ``best`` (and is saved to
        ``best_model_save_path``). ``geql train`` calls it once after a run in which no
        scheduled evaluation fell, so ``--save-best`` always leaves a model.
        """
        returns = evaluate_greedy(self.agent, self.eval_env, self.n_eval_episodes, self.seed)
        spread = float(returns.std(ddof=1)) if len(returns) > 1 else 0.0
        evaluation = Evaluation(self._steps, len(returns), float(returns.mean()), spread)
        self.evaluations.append(evaluation)
        improved = self.best is None or evaluation.mean > self.best.mean
        if improved:
            self.best = evaluation
            if self.best_model_save_path is not None:
                self.agent.save(self.best_model_save_path)
        if self.verbose:
            mark = "  new best" if improved else ""
            print(
                f"eval at {evaluation.steps} steps: {evaluation.mean:.4f} ± {spread:.4f} "
                f"(mean ± s.d. of {evaluation.episodes} episodes){mark}",
                flush=True,
            )
        return evaluation
