"""Named bundles of hyperparameters: the paper's Algorithm 1 as written, and geql's defaults.

A preset fills in every hyperparameter it names; keyword arguments passed to
:func:`geql.make_agent` override it. ``"paper"`` is Algorithm 1 with the constants of section 4.1
(one depth-2 tree per episode fit on that episode's residuals, ``epsilon_t = 0.4 / (1 + 0.04 t)``,
``alpha_t = 0.15 / (1 + 0.04 t)``, gamma 0.95). ``"geql"`` (the default) is geql's own
recommendation, chosen by ``benchmarks/ablation_defaults.py`` across CartPole, Acrobot and
Blackjack; the README's hyperparameter table gives both and what each change bought.
``"geql-long-horizon"`` is the defaults for tasks whose rewards come a hundred or more steps
after the decisions that earn them (Acrobot): more backups per step and a longer discount.
``"geql-long-run"`` is the defaults for runs that go on past the point where the defaults' greedy
policy peaks (about 50 target refreshes): twice the backups per step, and persistent advantage
learning, which keeps the policy as they accumulate.
``"geql-v1"`` to ``"geql-v4"`` are geql's first to fourth defaults, kept so that the results run
with them stay reproducible (the specs that were run with one name it).

A key ``"<method>.<name>"`` sets ``name`` for one approximator (or standalone agent) only: the
booster's step size is not the tabular learner's.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from geql.errors import ConfigError

# Algorithm 1 and section 4.1, as the paper states them.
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

# geql's first defaults (v1): the paper's exploration schedule with a floor, a constant step size,
# a longer horizon, a shared tree per round before the per-action ones, trees fit on the latest
# 30,000 transitions, a boosting round per 50 steps, and a bounded ensemble. The hill-climbing and
# the two deep-RL reports under docs/results were run with it; their specs name it.
GEQL_V1: dict[str, Any] = PAPER | {
    "gamma": 0.99,
    "epsilon_min": 0.01,
    "alpha0": 0.1,
    "alpha_decay": 0.0,
    "alpha_min": 0.0,
    "action_encoding": "shared",
    "min_transitions": 30_000,
    "steps_per_tree": 50,
    "max_trees": 20_000,
}

# geql's second defaults (v2): v1 with a frozen target for the booster, refreshed every 20
# rounds, and the booster's step size doubled to 0.2 so that 20 rounds nearly fit each target
# (the other approximators keep 0.1). A key ``"<method>.<name>"`` applies to that approximator
# (or agent) only. The ablation tables in the README that name no lambda were run with it.
GEQL_V2: dict[str, Any] = GEQL_V1 | {
    "target_every": 20,
    "booster.alpha0": 0.2,
}

# geql's third defaults (v3): v2 with the booster's leaves L2-penalized (lambda 10 samples: a leaf
# of a few noisy residuals is shrunk towards 0, one of thousands barely moves).
GEQL_V3: dict[str, Any] = GEQL_V2 | {
    "booster.l2_regularization": 10.0,
}

# geql's fourth defaults (v4): v3 with a boosting round per 35 env steps instead of 50, so the
# frozen target (every 20 rounds) is refreshed every 700 steps instead of 1,000: Acrobot's value
# propagates in fewer steps.
GEQL_V4: dict[str, Any] = GEQL_V3 | {
    "steps_per_tree": 35,
}

# geql's defaults: v4 with policy selection by training returns for the booster (after learn it
# acts with the policy that played its best 2,000-step window of training episodes when that
# window is more than 3 standard errors ahead of the last one; geql.agents.selection): CartPole's
# greedy policy, which peaks and falls, goes back to its peak. Learning itself is v4's, bit for
# bit. Each entry's effect is one row of the ablation tables in the README.
GEQL: dict[str, Any] = GEQL_V4 | {
    "booster.selection_steps": 2000,
}

# For tasks whose rewards come a hundred or more steps after the decisions that earn them
# (Acrobot): the defaults with twice the rounds per step (a frozen-target refresh, one Bellman
# backup, every 340 steps instead of 700) and a longer discount horizon, gamma 0.995. Acrobot's
# greedy return at 30,000 steps -90.5 instead of -106.1; CartPole's, whose greedy policy is best
# after about 50 backups, 268 instead of 394. The README's section on Stable-Baselines3 has both.
GEQL_LONG_HORIZON: dict[str, Any] = GEQL | {
    "steps_per_tree": 17,
    "gamma": 0.995,
}

# For long runs, and for tasks that need more backups than CartPole's 50 (Acrobot, n-Chain's short
# run): the defaults with twice the rounds per step and persistent advantage learning at 0.9
# (Bellemare et al. 2016: every other action's gap to the greedy one stretched tenfold, no target
# below what keeping the action earns), which stops the fall of CartPole's greedy policy that more
# backups bring under the defaults, so the final policy of a long run holds. It costs twice the
# rounds. The README's "A preset for long runs" has the measurements, against the defaults.
GEQL_LONG_RUN: dict[str, Any] = GEQL | {
    "steps_per_tree": 17,
    "booster.advantage_learning": 0.9,
    "booster.persistent_advantage": True,
}

PRESETS = MappingProxyType(
    {
        "paper": MappingProxyType(PAPER),
        "geql": MappingProxyType(GEQL),
        "geql-long-horizon": MappingProxyType(GEQL_LONG_HORIZON),
        "geql-long-run": MappingProxyType(GEQL_LONG_RUN),
        "geql-v1": MappingProxyType(GEQL_V1),
        "geql-v2": MappingProxyType(GEQL_V2),
        "geql-v3": MappingProxyType(GEQL_V3),
        "geql-v4": MappingProxyType(GEQL_V4),
    }
)
DEFAULT_PRESET = "geql"


def preset(name: str) -> dict[str, Any]:
    """A copy of the named preset's hyperparameters.

    Presets are registered components of kind ``preset``; an unknown name is a ConfigError that
    names the choices.
    """
    from geql import registry

    if not isinstance(name, str) or name not in registry.names("preset"):
        raise ConfigError(
            f"unknown preset {name!r}; choose one of {list(registry.names('preset'))}"
        )
    return dict(registry.get("preset", name).load())


def for_method(bundle: dict[str, Any], method: str) -> dict[str, Any]:
    """``bundle``'s values as ``method`` (an approximator or a standalone agent) takes them.

    Plain keys apply to every method; a key ``"<method>.<name>"`` sets ``name`` for that method
    only, over the plain value.
    """
    plain = {k: v for k, v in bundle.items() if "." not in k}
    prefix = f"{method}."
    return plain | {k[len(prefix) :]: v for k, v in bundle.items() if k.startswith(prefix)}
