"""Q-learning with any approximator and any explorer: the loop of Algorithm 1 (GEQL).

With the ``booster`` approximator and IAUU exploration this is GEQL itself; with the other
approximators and explorers it is each of the paper's baselines, run by the same loop.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from geql.agents.base import Agent
from geql.agents.selection import SelectedPolicy, select_episode
from geql.approximators.base import QFunction
from geql.config import Interval, hyper
from geql.errors import ConfigError, CorruptFileError
from geql.exploration import Explorer
from geql.featurizers import Featurizer
from geql.registry import BuildContext
from geql.transitions import Transitions

# An info key an env sets on a step whose action had no effect; that transition is not learned.
ACTION_IGNORED = "action_ignored"


@dataclass(frozen=True)
class QLearningParams:
    """What the Q-learning loop itself takes (the approximator and explorer take the rest)."""

    gamma: float = hyper(
        0.95, "discount of the TD targets", interval=Interval(0, 1, "left"), search=(0.95, 0.999)
    )
    segment_steps: int = hyper(
        1_000,
        "an episode longer than this is learned in segments: Q is updated after every this many "
        "of its steps, not only at its end (0: at its end only)",
        interval=Interval(0, 10**9),
        kind=int,
    )
    selection_steps: int = hyper(
        0,
        "policy selection by training returns: after learn, act with the policy that played the "
        "best window of consecutive training episodes holding at least this many env steps, if "
        "that window is ahead of the last one by more than selection_z standard errors (0: "
        "always the final model; the booster only, as it keeps its earlier models)",
        interval=Interval(0, 10**9),
        kind=int,
    )
    selection_z: float = hyper(
        3.0,
        "how many standard errors the best window's mean training return must be ahead of the "
        "last window's for policy selection to keep the best window's policy",
        interval=Interval(0, 100),
    )


class QLearningAgent(Agent):
    """Algorithm 1: act with ``Q`` and the explorer for an episode, then update ``Q`` once.

    An episode longer than ``segment_steps`` (an env without a time limit whose policy does not
    reach the goal yet) updates ``Q`` after every ``segment_steps`` of its steps as well, so it
    learns, and holds at most that many transitions in memory, before it ends. The approximator
    takes each segment as it takes an episode's batch (the batch learners count it towards
    ``retrain_every``). Every episode of the paper's tasks is far shorter, so there this is
    Algorithm 1's one update per episode.

    With ``selection_steps`` (the booster under geql's default preset), ``learn`` ends by
    choosing the policy ``predict`` acts with from the training returns (policy selection,
    :mod:`geql.agents.selection`): ``selected_policy_`` says which, ``use_policy`` switches
    between it and the final model. Learning always acts with Q as it is.
    """

    Params = QLearningParams

    def __init__(
        self,
        env: gym.Env,
        q_function: QFunction,
        explorer: Explorer,
        featurizer: Featurizer,
        config: dict[str, Any],
        seed: int | np.random.SeedSequence | None = None,
        segment_steps: int = 1_000,
        selection_steps: int = 0,
        selection_z: float = 3.0,
    ) -> None:
        super().__init__(env, featurizer, config, seed)
        self.q_function = q_function
        self.explorer = explorer
        self.segment_steps = int(segment_steps)
        self.selection_steps = int(selection_steps)
        self.selection_z = float(selection_z)
        # The snapshot of Q that played each episode of history_ (-1: none, or Q changed in it).
        self._played_by: list[int] = []
        self.selected_policy_: SelectedPolicy | None = None
        self._selected_token: int | None = None  # the selected policy's snapshot
        self._acting_with: int | None = None  # the snapshot predict acts with (None: Q as it is)
        self._use_selected = True

    @classmethod
    def from_params(cls, params: QLearningParams, context: BuildContext) -> QLearningAgent:
        """The registry's builder: the loop around ``context``'s approximator and explorer."""
        if params.selection_steps and context.q_function.snapshot() is None:
            raise ConfigError(
                f"selection_steps needs an approximator that keeps snapshots of its model (the "
                f"booster); {type(context.q_function).__name__} keeps none"
            )
        return cls(
            context.env,
            context.q_function,
            context.explorer,
            context.featurizer,
            context.config,
            context.seed,
            params.segment_steps,
            params.selection_steps,
            params.selection_z,
        )

    def _plan(self, episodes: int) -> None:
        self.q_function.plan(episodes)

    def training_scalars(self, t: int) -> dict[str, float]:
        """The explorer's rate and the approximator's step size and size in episode ``t``."""
        return self.explorer.scalars(t) | self.q_function.scalars(t)

    # -- policy selection ---------------------------------------------------------------------
    def _begin_learning(self) -> None:
        self._acting_with = None  # while learning, predict acts with Q as it is

    def _end_learning(self) -> None:
        """Choose the policy ``predict`` acts with: the final model, or a better one it played."""
        self.selected_policy_ = self._selected_token = None
        if self.selection_steps:
            Q = self.q_function
            eligible = [token >= 0 and Q.snapshot_valid(token) for token in self._played_by]
            chosen = select_episode(
                self.history_.returns, self.history_.lengths, np.array(eligible, dtype=bool),
                self.selection_steps, self.selection_z,
            )  # fmt: skip
            if chosen is not None:
                offset = self.episodes_done_ - len(self.history_)  # episodes before a load
                self.selected_policy_ = SelectedPolicy(
                    episode=chosen.episode + offset, first=chosen.first + offset,
                    mean=chosen.mean, last_first=chosen.last_first + offset,
                    last_mean=chosen.last_mean, z=chosen.z,
                )  # fmt: skip
                self._selected_token = self._played_by[chosen.episode]
        self.use_policy("selected" if self._use_selected else "final")

    def use_policy(self, which: str) -> None:
        """Act (``predict``, ``action_values``) with the ``"selected"`` or the ``"final"`` policy.

        ``"selected"`` (what ``learn`` leaves) is the policy policy selection kept
        (``selected_policy_``), or the final model when it kept none; ``"final"`` is always the
        model as learning left it. Learning itself always acts with the model as it is.
        """
        if which not in ("selected", "final"):
            raise ValueError(f"use_policy takes 'selected' or 'final', got {which!r}")
        self._use_selected = which == "selected"
        self._acting_with = self._selected_token if self._use_selected else None

    def _run_episode(self, t: int) -> tuple[float, int, dict[str, Any]]:
        Q, rng = self.q_function, self.rng
        token = Q.snapshot() if self.selection_steps else None
        played_by = -1 if token is None else token
        X: list[np.ndarray] = []
        A: list[int] = []
        R: list[float] = []
        X2: list[np.ndarray] = []
        terminals: list[bool] = []
        x, info = self._reset_features(t)  # line 3: s_1 is the start state
        total, terminated, truncated = 0.0, False, False
        steps, limit, segment = 0, self._step_limit, self.segment_steps
        while not (terminated or truncated):  # line 4: for i = 1..E
            steps += 1
            action = self.explorer.choose(x, Q.values_row(x), t, rng)  # line 5: Q and IAUU
            # line 6: act; the reward and the next state's features come checked finite
            x2, reward, terminated, truncated, info = self._step_features(action, t, steps)
            if limit is not None and steps >= limit:
                truncated = True  # the step budget's last episode is cut (see Agent.learn)
            total += float(reward)
            if info.get(ACTION_IGNORED):
                # The env says the action changed nothing (a Blackjack natural): nothing to learn.
                x = x2
                continue
            Q.observe_step(x, action, float(reward), x2, terminated, t)  # the Q table learns here
            X.append(x)
            A.append(action)
            R.append(reward)
            X2.append(x2)
            terminals.append(terminated)
            x = x2
            if segment and len(A) >= segment and not (terminated or truncated):
                _update(Q, X, A, R, X2, terminals, t)  # a long episode learns as it goes
                played_by = -1  # two models played this episode: its return ranks neither
        _update(Q, X, A, R, X2, terminals, t)  # lines 7-8: fit h to Eq. 2's residuals, add it
        self._played_by.append(played_by)
        return total, steps, info

    def _action_values(self, obs: Any) -> np.ndarray:
        return self._values_at(self.featurizer(obs))

    def _behaviour_action(self, obs: Any) -> int:
        """The explorer's draw at the next episode's rate, on the policy acted with."""
        x = self.featurizer(obs)
        return self.explorer.sample(x, self._values_at(x), self.episodes_done_, self._sampling_rng)

    def _values_at(self, x: np.ndarray) -> np.ndarray:
        """``Q(x, .)`` of the policy acted with (:meth:`use_policy`)."""
        if self._acting_with is None:
            return np.asarray(self.q_function.values_row(x), dtype=np.float64)
        return np.asarray(self.q_function.values_row_at(x, self._acting_with), dtype=np.float64)

    def _state_arrays(self) -> dict[str, np.ndarray]:
        arrays = self.q_function.to_arrays("q_") | self.explorer.to_arrays("explorer_")
        if self._acting_with is not None:  # a loaded agent acts with the policy this one does
            arrays["selected_snapshot"] = np.array(self._acting_with, dtype=np.int64)
            if self.selected_policy_ is not None:
                arrays["selected_policy"] = np.array(astuple(self.selected_policy_), np.float64)
        return arrays

    def _load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.q_function.load_arrays(arrays, "q_")
        self.explorer.load_arrays(arrays, "explorer_")
        if "selected_snapshot" in arrays:
            token = int(arrays["selected_snapshot"])
            if not self.q_function.snapshot_valid(token):
                raise CorruptFileError(f"saved selected snapshot {token} does not exist")
            self._selected_token = self._acting_with = token
            if "selected_policy" in arrays:
                episode, first, mean, last_first, last_mean, z = arrays["selected_policy"]
                self.selected_policy_ = SelectedPolicy(
                    int(episode), int(first), float(mean), int(last_first), float(last_mean),
                    float(z),
                )  # fmt: skip


def _update(
    Q: QFunction,
    X: list[np.ndarray],
    A: list[int],
    R: list[float],
    X2: list[np.ndarray],
    terminals: list[bool],
    t: int,
) -> None:
    """Update ``Q`` on the transitions gathered (Q <- Q + alpha_t h), then forget them."""
    if not A:
        return
    batch = Transitions(
        X=np.asarray(X, dtype=np.float64),
        A=np.asarray(A, dtype=np.int64),
        R=np.asarray(R, dtype=np.float64),
        X2=np.asarray(X2, dtype=np.float64),
        terminated=np.asarray(terminals, dtype=np.bool_),
    )
    Q.update(batch, t)
    for gathered in (X, A, R, X2, terminals):
        gathered.clear()
