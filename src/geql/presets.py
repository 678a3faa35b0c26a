"""Named bundles of hyperparameters: the paper's Algorithm 1 as written, and geql's defaults.

A preset fills in every hyperparameter it names; keyword arguments passed to
:func:`geql.make_agent` override it. ``"paper"`` is Algorithm 1 with the constants of section 4.1
(one depth-2 tree per episode fit on that episode's residuals, ``epsilon_t = 0.4 / (1 + 0.04 t)``,
``alpha_t = 0.15 / (1 + 0.04 t)``, gamma 0.95). ``"geql"`` (the default) is geql's own
recommendation, chosen by ``benchmarks/ablation_defaults.py`` across CartPole, Acrobot and
Blackjack; the README's hyperparameter table gives both and what each change bought.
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

# geql's defaults: the paper's exploration schedule with a floor, a constant step size, a longer
# horizon, a shared tree per round before the per-action ones, trees fit on the latest 30,000
# transitions, a boosting round per 50 steps, and a bounded ensemble. Each entry's effect is one
# row of the ablation table in the README.
GEQL: dict[str, Any] = PAPER | {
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

PRESETS = MappingProxyType({"paper": MappingProxyType(PAPER), "geql": MappingProxyType(GEQL)})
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
