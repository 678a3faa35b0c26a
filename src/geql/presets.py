"""Named bundles of hyperparameters: the paper's Algorithm 1 as written, and geql's defaults.

A preset fills in every hyperparameter it names; keyword arguments passed to
:func:`geql.make_agent` override it. Each preset is one complete, flat table, written once below
(a preset is read without resolving any other). The list of presets, with a line on when to use
each, is their registration in :mod:`geql.registry`, as for every other component.

Four are public, the ones to choose among: ``"geql"`` (the default), ``"paper"``,
``"geql-long-horizon"`` and ``"geql-long-run"``. geql's earlier defaults, ``"geql-v1"`` to
``"geql-v4"``, are archived: kept so that the results run with them stay reproducible, never
offered as a choice. One loads as ``"archive:geql-v1"``, the explicit form, or by its bare name,
which the committed specs and benchmarks that ran one spell out (a spec's hash covers its text,
so those specs keep it); both give the same table.

A key ``"<method>.<name>"`` sets ``name`` for one approximator (or standalone agent) only: the
booster's step size is not the tabular learner's.
"""

from __future__ import annotations

from typing import Any

from geql import registry
from geql.errors import ConfigError

# Algorithm 1 and section 4.1, as the paper states them: one depth-2 tree per action per episode,
# fit on that episode's residuals, decaying exploration and step size, gamma 0.95.
PAPER: dict[str, Any] = {
    "gamma": 0.95,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.0,
    "alpha0": 0.15,
    "alpha_decay": 0.04,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "per_action",
    "window": 1,
    "min_transitions": 0,
    "steps_per_tree": 0,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 0,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 0,
}

# geql's defaults, chosen by benchmarks/ablation_defaults.py across CartPole, Acrobot and Blackjack
# (each entry's effect is a row of the README's ablation tables). What each entry is for: a floor on
# exploration and a constant step, so learning never stops; a longer horizon; a shared tree per
# round before the per-action ones, so a state's value moves apart from the choice; trees fit on
# the latest 30,000 transitions, so a one-step Blackjack hand is not a constant tree; a round per
# 35 steps, so a long episode teaches more than a short one; a frozen target refreshed every 20
# rounds, the booster's step doubled so that 20 rounds nearly fit each target (the other
# approximators keep 0.1); leaves L2-penalized in samples, so a leaf of a few noisy residuals is
# shrunk while one of thousands barely moves; a bounded ensemble; and policy selection by training
# returns (geql.agents.selection), which brings back a greedy policy that peaks and falls.
GEQL: dict[str, Any] = {
    "gamma": 0.99,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 35,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 20,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
    "booster.alpha0": 0.2,
    "booster.l2_regularization": 10.0,
    "booster.selection_steps": 2000,
}

# For tasks whose rewards come a hundred or more steps after the decisions that earn them
# (Acrobot): the defaults with twice the rounds per step (a frozen-target refresh, one Bellman
# backup, twice as often) and a longer discount horizon, which helps only together with the
# faster schedule. The README's section on Stable-Baselines3 has the comparison
# (benchmarks/compare_sb3.py).
GEQL_LONG_HORIZON: dict[str, Any] = {
    "gamma": 0.995,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 17,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 20,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
    "booster.alpha0": 0.2,
    "booster.l2_regularization": 10.0,
    "booster.selection_steps": 2000,
}

# For long runs, and for tasks that need more backups than CartPole's: the defaults with twice the
# rounds per step and persistent advantage learning (Bellemare et al. 2016: every other action's
# gap to the greedy one stretched, no target below what keeping the action earns), which stops
# the fall of the greedy policy that more backups bring under the defaults, so the final policy of
# a long run holds, at the cost of twice the rounds. The README's "A preset for long runs" has the
# measurements (benchmarks/bench_long_run.py, benchmarks/value_horizon.py).
GEQL_LONG_RUN: dict[str, Any] = {
    "gamma": 0.99,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 17,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 20,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
    "booster.alpha0": 0.2,
    "booster.l2_regularization": 10.0,
    "booster.selection_steps": 2000,
    "booster.advantage_learning": 0.9,
    "booster.persistent_advantage": True,
}

# geql's first defaults: no frozen target, a round per 50 steps, one step size for every
# approximator. Still the setting for short runs (a few hundred rounds); the hill-climbing and the
# two deep-RL reports under docs/results were run with it and their specs name it.
GEQL_V1: dict[str, Any] = {
    "gamma": 0.99,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 50,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 0,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
}

# geql's second defaults: v1 with the booster's frozen target, refreshed every 20 rounds, and the
# booster's step doubled. The README's ablation tables that name no lambda were run with it.
GEQL_V2: dict[str, Any] = {
    "gamma": 0.99,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 50,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 20,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
    "booster.alpha0": 0.2,
}

# geql's third defaults: v2 with the booster's leaves L2-penalized (lambda 10 samples).
GEQL_V3: dict[str, Any] = {
    "gamma": 0.99,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 50,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 20,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
    "booster.alpha0": 0.2,
    "booster.l2_regularization": 10.0,
}

# geql's fourth defaults: v3 with a round per 35 steps instead of 50, so the frozen target is
# refreshed more often and a long-horizon task's values propagate in fewer steps. Learning under
# the current defaults is v4's, bit for bit: they add policy selection only.
GEQL_V4: dict[str, Any] = {
    "gamma": 0.99,
    "epsilon0": 0.4,
    "epsilon_decay": 0.04,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "max_depth": 2,
    "action_encoding": "shared",
    "window": 1,
    "min_transitions": 30_000,
    "steps_per_tree": 35,
    "n_step": 1,
    "huber_quantile": 0.0,
    "target_every": 20,
    "double_q": False,
    "batch_size": 0,
    "max_trees": 20_000,
    "booster.alpha0": 0.2,
    "booster.l2_regularization": 10.0,
}


DEFAULT_PRESET = "geql"
ARCHIVE_PREFIX = "archive:"  # "archive:geql-v1": an archived preset, named as such


def canonical_name(name: str) -> str:
    """The registered name ``name`` means: ``"archive:geql-v1"`` is ``"geql-v1"``.

    A public preset, an archived one by its bare name, or ``"archive:<archived name>"``;
    anything else is a one-line ConfigError naming the public presets (and how to list the
    archived ones), or, for ``"archive:<public name>"``, saying to write the name plainly.
    """
    public, archived = registry.names("preset"), registry.archived("preset")
    if isinstance(name, str) and name.startswith(ARCHIVE_PREFIX):
        bare = name[len(ARCHIVE_PREFIX) :]
        if bare in archived:
            return bare
        if bare in public:
            raise ConfigError(f"preset {bare!r} is not archived: name it {bare!r}")
        raise ConfigError(
            f"unknown archived preset {name!r}; the archived presets are "
            f"{[ARCHIVE_PREFIX + n for n in archived]}"
        )
    if isinstance(name, str) and (name in public or name in archived):
        return name
    raise ConfigError(
        f"unknown preset {name!r}; choose one of {list(public)} (`geql presets --all` lists the "
        "archived earlier defaults too)"
    )


def is_archived(name: str) -> bool:
    """Whether ``name`` (either spelling) is one of geql's archived earlier defaults."""
    return canonical_name(name) in registry.archived("preset")


def preset(name: str) -> dict[str, Any]:
    """A copy of the named preset's hyperparameters.

    ``name`` is a public preset (``geql.registry.names("preset")``) or an archived one, as
    ``"archive:<name>"`` or by its bare name (see the module docstring); an unknown name is a
    one-line ConfigError that names the public presets.
    """
    return dict(registry.get("preset", canonical_name(name)).load())


def for_method(bundle: dict[str, Any], method: str) -> dict[str, Any]:
    """``bundle``'s values as ``method`` (an approximator or a standalone agent) takes them.

    Plain keys apply to every method; a key ``"<method>.<name>"`` sets ``name`` for that method
    only, over the plain value.
    """
    plain = {k: v for k, v in bundle.items() if "." not in k}
    prefix = f"{method}."
    return plain | {k[len(prefix) :]: v for k, v in bundle.items() if k.startswith(prefix)}
