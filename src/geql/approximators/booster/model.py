"""``BoostedQ``: the Q-function as a growing sum of small trees, each fit to TD residuals."""

from __future__ import annotations

from typing import Any

import numpy as np

from geql.approximators.base import EpisodeWindow, QFunction, as_matrix, check_sizes
from geql.approximators.booster import persistence
from geql.approximators.booster.cache import BufferCache
from geql.approximators.booster.distill import Reservoir, distil
from geql.approximators.booster.params import BoosterParams
from geql.approximators.booster.rows import FitRows, Group
from geql.approximators.booster.targets import TargetSchedule, follows, td_targets
from geql.config import validate
from geql.errors import ConfigError
from geql.registry import BuildContext
from geql.transitions import Transitions
from geql.trees import TreeEnsemble

DEFAULTS = BoosterParams()


class BoostedQ(QFunction):
    """Q-function as a growing additive ensemble of small trees (GEQL).

    ``params`` are validated :class:`BoosterParams` (:meth:`build` validates keyword settings);
    ``seed`` seeds the subsamples and the distillation's reservoir.
    """

    Params = BoosterParams

    def __init__(
        self,
        n_actions: int,
        n_features: int,
        params: BoosterParams = DEFAULTS,
        *,
        gamma: float = 0.95,
        seed: int | np.random.SeedSequence | None = None,
    ) -> None:
        check_sizes(n_actions, n_features, gamma)
        # The one rule that needs the env: a distillation halves the trees, so the cap must hold
        # a few rounds' trees of every action.
        if params.max_trees and params.max_trees < 4 * n_actions:
            raise ConfigError(
                f"max_trees must be 0 (no cap) or >= {4 * n_actions} for {n_actions} actions, "
                f"got {params.max_trees}"
            )
        self.n_actions = int(n_actions)
        self.n_features = int(n_features)
        self.gamma = float(gamma)
        self.params = params
        self.alpha = params.alpha()
        self.l2 = params.l2_regularization
        self._rng = np.random.default_rng(seed)
        self._recent = EpisodeWindow(params.window, params.min_transitions)
        self._data: Transitions | None = None  # the transitions the trees are fit on
        self._cache: BufferCache | None = None  # Q and the frozen target on them
        self._fit_rows = FitRows(
            self.n_actions, params.action_encoding, params.max_bins, params.max_depth
        )
        self._groups: list[Group] | None = None  # this update's groups, unless subsampled
        self.target = TargetSchedule(params.target_every, params.target_warmup)
        self._reservoir = Reservoir(self.n_features)
        self.trees_fitted_ = 0  # every small tree ever fit, distilled or not
        self.base_: TreeEnsemble | None = None  # the distilled oldest trees (with max_trees)
        # Snapshots (see ``snapshot``): the id of the ensemble's first tree among every tree it
        # ever held, and the first token still valid (models before a distillation are gone).
        self._first_tree_id = 0
        self._valid_from = 0
        if params.action_encoding != "feature":
            self.ensemble_ = TreeEnsemble(
                n_features, n_outputs=n_actions, max_depth=params.max_depth
            )
        else:
            self.ensemble_ = TreeEnsemble(n_features + n_actions, 1, params.max_depth)
            self._eye = np.eye(n_actions)

    @classmethod
    def build(
        cls,
        n_actions: int,
        n_features: int,
        *,
        gamma: float = 0.95,
        seed: int | np.random.SeedSequence | None = None,
        **settings: Any,
    ) -> BoostedQ:
        """The booster with ``settings`` (:class:`BoosterParams`' fields), validated."""
        return cls(
            n_actions,
            n_features,
            validate(BoosterParams, settings, "booster"),
            gamma=gamma,
            seed=seed,
        )

    @classmethod
    def from_params(cls, params: BoosterParams, context: BuildContext) -> BoostedQ:
        """The booster for ``context``'s env and featurizer (the registry's builder)."""
        return cls(
            context.n_actions,
            context.n_features,
            params,
            gamma=context.gamma,
            seed=context.seed_sequence(5),
        )

    @property
    def frozen_target(self) -> bool:
        """Whether targets read a frozen copy of Q (``target_every``)."""
        return self.params.frozen_target

    @property
    def n_trees(self) -> int:
        return self.ensemble_.n_trees

    @property
    def target_refreshes_(self) -> int:
        """Times the frozen target became Q: each is one Bellman backup (see :meth:`scalars`)."""
        return self.target.refreshes

    # -- reading Q ----------------------------------------------------------------------------
    def _with_actions(self, X: np.ndarray) -> np.ndarray:
        """Rows ``[x, onehot(a)]`` for every row of ``X`` and every action, action-major."""
        n = len(X)
        tiled = np.tile(X, (self.n_actions, 1))
        onehots = np.repeat(self._eye, n, axis=0)
        return np.hstack([tiled, onehots])

    def _values_of(self, X: np.ndarray, start: int, stop: int, bias: bool) -> np.ndarray:
        """Trees ``start..stop-1`` summed (plus the bias if ``bias``) at every row and action."""
        X = as_matrix(X, self.n_features)
        ensemble = self.ensemble_
        if self.params.action_encoding != "feature":
            return ensemble.predict_range(X, start, stop, bias)
        flat = ensemble.predict_range(self._with_actions(X), start, stop, bias)[:, 0]
        return flat.reshape(self.n_actions, len(X)).T.copy()

    def _base_values(self, X: np.ndarray) -> np.ndarray:
        if self.base_ is None:
            return np.zeros((len(X), self.n_actions))
        return self.base_.predict(as_matrix(X, self.n_features))

    def values(self, X: np.ndarray) -> np.ndarray:
        values = self._values_of(X, 0, self.ensemble_.n_trees, True)
        if self.base_ is not None:
            values += self._base_values(X)
        return values

    def values_row(self, x: np.ndarray) -> np.ndarray:
        if self.params.action_encoding == "feature":
            return self.values(x.reshape(1, -1))[0]
        if self.base_ is None:
            return self.ensemble_.predict_row(x)
        return self.ensemble_.predict_row(x) + self.base_.predict_row(x)

    # -- snapshots (policy selection reads earlier models) -------------------------------------
    def snapshot(self) -> int:
        """The model as it is now: the id, among every tree the ensemble ever held, of its end.

        Trees are only ever appended between distillations, so the model a token names is the
        ensemble's first ``token - first id`` trees (and the distilled part), read without a
        copy; a distillation changes the distilled part and the first trees, so every earlier
        token becomes invalid.
        """
        return self._first_tree_id + self.ensemble_.n_trees

    def snapshot_valid(self, token: int) -> bool:
        return self._valid_from <= token <= self.snapshot()

    def values_row_at(self, x: np.ndarray, token: int) -> np.ndarray:
        if not self.snapshot_valid(token):
            raise ValueError(f"snapshot {token} is no longer valid")
        count = token - self._first_tree_id
        if self.params.action_encoding == "feature":
            values = self._values_of(x.reshape(1, -1), 0, count, True)[0]
        else:
            values = self.ensemble_.predict_row(x, count)
        if self.base_ is not None:
            values = values + self.base_.predict_row(x)
        return values

    def scalars(self, t: int) -> dict[str, float]:
        """Episode ``t``'s step size, the trees the model reads and the target's refreshes.

        ``target_refreshes`` is reported under a frozen target only. Each refresh is one
        Bellman backup: starting from Q = 0, after ``k`` refreshes the values see at most
        ``k + 1`` steps ahead (``|Q| <= r_max (1 - gamma**(k + 1)) / (1 - gamma)``), so a task
        whose decisions pay off ``d`` steps later needs about ``d`` refreshes
        (``benchmarks/value_horizon.py``).
        """
        scalars = {"step_size": self.alpha(t), "trees": float(self.ensemble_.n_trees)}
        if self.frozen_target:
            scalars["target_refreshes"] = float(self.target.refreshes)
        return scalars

    # -- learning -----------------------------------------------------------------------------
    def update(self, batch: Transitions, t: int) -> None:
        """Fit ``h`` to the TD residuals of the recent data (Eq. 2) and add it with ``alpha_t``."""
        if len(batch) == 0:
            return
        params = self.params
        if params.max_trees:
            self._reservoir.add(batch.X, self._rng)
        self._extend(batch)
        rounds = 1 if not params.steps_per_tree else -(-len(batch) // params.steps_per_tree)
        alpha_t = self.alpha(t)
        data = self._data
        # Every round of this update fits the same rows unless they are subsampled: sort them once.
        same_rows = not (params.batch_size and len(data) > params.batch_size)
        self._groups = self._fit_rows.groups(data, np.arange(len(data))) if same_rows else None
        for _ in range(rounds):
            self._boost_round(alpha_t)
            if params.max_trees and self.ensemble_.n_trees >= params.max_trees:
                self._distill_oldest_half()

    def _extend(self, batch: Transitions) -> None:
        """Add ``batch`` to the window and the values of Q (and its frozen target) at its rows."""
        data = self._recent.add(batch)
        kept = len(data) - len(batch)
        after = follows(batch)
        Q, Q2, T2, T = self._batch_values(batch, after)
        new = BufferCache(
            left=np.arange(len(batch) - 1, -1, -1, dtype=np.float64),
            Q=Q,
            Q2=Q2,
            T2=T2,
            follows=after,
            T=T if self.params.advantage_learning and self.frozen_target else None,
            codes=self._fit_rows.codes(batch),
        )
        self._cache = new.slid(self._cache, kept)
        self._data = data
        codes = self._fit_rows.slide(data, batch, kept)
        if codes is not None:
            self._cache.codes = codes

    def _batch_values(
        self, batch: Transitions, after: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``Q`` at ``X`` and ``X2`` and the frozen target at ``X2`` and ``X``, in one pass.

        The target is the distilled part (fixed between distillations, each of which refreshes
        the target) and the ensemble's first trees, read on the way. Within an episode ``X2[i]``
        is ``X[i + 1]``: each distinct state is evaluated once. Equal to ``values(X)``,
        ``values(X2)`` and the target's values computed apart, to the last bit. ``after`` is
        ``follows(batch)`` when the caller has it already.
        """
        X, X2 = batch.X, batch.X2
        n = len(X)
        fresh = np.flatnonzero(~(follows(batch) if after is None else after))
        at = np.arange(1, n + 1)
        at[fresh] = n + np.arange(len(fresh))
        states = np.concatenate([X, X2[fresh]])
        if self.params.action_encoding != "feature":
            values, target = self.ensemble_.predict_with_prefix(states, self.target.trees)
        else:
            flat, flat_target = self.ensemble_.predict_with_prefix(
                self._with_actions(states), self.target.trees
            )
            shape = (self.n_actions, len(states))
            values = flat[:, 0].reshape(shape).T.copy()
            target = flat_target[:, 0].reshape(shape).T.copy()
        base = self._base_values(states)
        if self.base_ is not None:
            values += base
        target += base
        return values[:n], values[at], target[at], target[:n]

    def _boost_round(self, alpha_t: float) -> None:
        """One round: every group's tree fit to the residuals, added times ``alpha_t``."""
        data, cache, params = self._data, self._cache, self.params
        targets = td_targets(data, cache, params, self.gamma)
        residuals = targets - cache.Q[np.arange(len(data)), data.A]
        rows = np.arange(len(data))
        groups = self._groups
        if groups is None:  # a fresh subsample this round
            rows = np.sort(self._rng.choice(len(data), params.batch_size, replace=False))
            groups = self._fit_rows.groups(data, rows)
        if params.huber_quantile:
            # The negative gradient of the Huber loss, its threshold a quantile of the residuals'
            # sizes (as scikit-learn's Huber boosting): robust to a few huge TD errors, and
            # still invariant to the reward scale.
            delta = np.quantile(np.abs(residuals[rows]), params.huber_quantile)
            residuals[rows] = np.clip(residuals[rows], -delta, delta)
        first = self.ensemble_.n_trees
        for output, members, X, order in groups:
            if output < 0 and len(members) == len(residuals):  # every row, in order
                residuals -= alpha_t * self._fit_shared_tree(X, members, residuals, alpha_t, order)
            elif output < 0:
                residuals[members] -= alpha_t * self._fit_shared_tree(
                    X, members, residuals[members], alpha_t, order
                )
            else:
                self._fit_tree(X, members, residuals[members], alpha_t, output, order)
        self._after_round(first)

    def _fit_tree(
        self,
        X: np.ndarray | None,
        members: np.ndarray,
        residuals: np.ndarray,
        alpha_t: float,
        output: int,
        order: np.ndarray | None,
        pred: np.ndarray | None = None,
    ) -> None:
        """Fit one tree to ``members``' residuals into column ``output``: exact or binned.

        Exact trees read the boolean features sparse when the buffer has some (``order`` then
        sorts the other features only).
        """
        if X is None and order is not None:
            self.ensemble_.fit_tree_sparse(
                self._data.X, members, np.ascontiguousarray(residuals), self._fit_rows.sparse,
                order, weight=alpha_t, output=output, pred=pred, l2_regularization=self.l2,
            )  # fmt: skip
        elif X is None:
            self.ensemble_.fit_tree_binned(
                self._fit_rows.bins, self._cache.codes, members, residuals, alpha_t, output, pred,
                l2_regularization=self.l2,
            )  # fmt: skip
        else:
            self.ensemble_.fit_tree(
                X, residuals, weight=alpha_t, output=output, presorted=order, pred=pred,
                l2_regularization=self.l2,
            )  # fmt: skip

    def _fit_shared_tree(
        self,
        X: np.ndarray | None,
        members: np.ndarray,
        residuals: np.ndarray,
        alpha_t: float,
        order: np.ndarray | None,
    ) -> np.ndarray:
        """Fit one tree to every row's residual and add it to every action; return its fit."""
        ensemble = self.ensemble_
        fit = np.empty(len(members))
        self._fit_tree(X, members, residuals, alpha_t, 0, order, fit)
        if X is not None or order is not None:
            # What the added tree predicts, alpha_t * fit, over alpha_t: the fit as every later
            # step reads it (the tree's scaled leaves are what Q holds), to the last bit.
            fit = (0.0 + fit * alpha_t) / alpha_t
        feature, threshold, leaf, _ = ensemble.tree(ensemble.n_trees - 1)
        for action in range(1, self.n_actions):
            ensemble.add_tree(feature, threshold, leaf, output=action)
        return fit

    def _after_round(self, first: int) -> None:
        """Move the cached values by the trees ``first..`` just added; refresh the target."""
        data, cache = self._data, self._cache
        last = self.ensemble_.n_trees
        self.trees_fitted_ += last - first
        added = self._values_of(data.X, first, last, False)
        cache.add(added, self._values_of(data.X2[cache.lone_next], first, last, False))
        if self.target.end_round():
            self._refresh_target()

    def _refresh_target(self) -> None:
        """The frozen target becomes the current ``Q`` (its trees: all there are now)."""
        self.target.refreshed(self.ensemble_.n_trees)
        self._cache.refreshed(with_T=bool(self.params.advantage_learning))

    def _distill_oldest_half(self) -> None:
        """Fold the oldest half of the trees, with what was distilled before, into ``base_``.

        The cached values on the buffer follow the change exactly, and the frozen target is
        refreshed to the new ``Q``; every earlier snapshot becomes invalid.
        """
        ensemble, data = self.ensemble_, self._data
        half = ensemble.n_trees // 2

        def replaced(X: np.ndarray) -> np.ndarray:
            return self._base_values(X) + self._values_of(X, 0, half, False)

        old = replaced(self._reservoir.states)
        before_q, before_q2 = replaced(data.X), replaced(data.X2)
        self.base_ = distil(self._reservoir.states, old, self.n_features)
        ensemble.discard_first(half)
        self._first_tree_id += half
        self._valid_from = self.snapshot()
        self._cache.shift(
            self._base_values(data.X) - before_q, self._base_values(data.X2) - before_q2
        )
        self._refresh_target()

    # -- persistence --------------------------------------------------------------------------
    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return persistence.to_arrays(self, prefix)

    def load_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "") -> None:
        persistence.load_arrays(self, arrays, prefix)
        # A loaded model learns on from its own trees, with an empty buffer.
        self.target.trees = self.ensemble_.n_trees
        self._cache = None
        self._fit_rows.forget()
