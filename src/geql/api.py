"""``make_agent`` and ``load``: look the components up in the registry, validate, build.

Nothing here is specific to a component: every approximator, explorer, agent and featurizer is
a :mod:`geql.registry` entry with a parameter dataclass and a builder. Choosing, validating and
building live in :mod:`geql.assembly` (``Agent.load`` builds through it too); this module
re-exports its public names. ``DEFAULTS`` (every registered parameter's default) is computed
when it is first read, since it imports every component's module.
"""

from __future__ import annotations

import os
import tomllib
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from geql import registry
from geql.agents.base import Agent
from geql.agents.checks import check_seed
from geql.assembly import (
    Choice,
    all_defaults,
    build_agent,
    choose,
    flat_parameters,
    make_env,
    options_taken,
    resolve_parameters,
)
from geql.errors import ConfigError
from geql.featurizers import Featurizer
from geql.presets import DEFAULT_PRESET, canonical_name

if TYPE_CHECKING:
    from geql.visual_system import VisualSystem

__all__ = [
    "APPROXIMATORS",
    "DEFAULTS",  # noqa: F822 - supplied by the module's __getattr__
    "EXPLORATIONS",
    "Choice",
    "all_defaults",
    "choose",
    "load",
    "load_params",
    "make_agent",
    "make_env",
    "options_taken",
    "resolve_parameters",
]

# The names make_agent takes, as registered when geql was imported (registry.methods() and
# registry.names("explorer") see later registrations too).
APPROXIMATORS = registry.methods()
EXPLORATIONS = registry.names("explorer")


def __getattr__(name: str) -> Any:
    """``DEFAULTS``: every registered parameter with its default, computed when read.

    Computing it imports every registered component's module (the approximators, torch-free
    SB3 parameter classes and all), which ``import geql`` alone does not; each read is a fresh
    dict, with the components registered by then.
    """
    if name == "DEFAULTS":
        return all_defaults()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_agent(
    env: gym.Env | str,
    approximator: str = "booster",
    exploration: str | None = "uniform",
    *,
    seed: int | np.random.SeedSequence | None = None,
    featurizer: Featurizer | str | None = None,
    preset: str = DEFAULT_PRESET,
    visual_system: VisualSystem | None = None,
    **hyperparameters: Any,
) -> Agent:
    """Build an agent for ``env``.

    ``approximator`` is a registered approximator (Q-learning with it: booster is GEQL) or a
    standalone agent (rmax, sb3-dqn, sb3-ppo; the SB3 ones need the ``compare`` extra): the
    names in :data:`APPROXIMATORS`. ``exploration`` is a registered explorer (uniform or iauu,
    :data:`EXPLORATIONS`), ignored by standalone agents. ``featurizer`` is a
    :class:`~geql.featurizers.Featurizer`, a registered name, or ``None`` for the default one of
    the observation space. ``preset`` names a registered bundle of hyperparameters, one of
    ``geql.registry.names("preset")`` (``"geql"``, the default, ``"paper"``, Algorithm 1 with
    the paper's constants, ``"geql-long-horizon"``, ``"geql-long-run"``; each is registered with
    a line on when to use it, and ``geql.reference.preset_table(name)`` lists its values), or one
    of geql's archived earlier defaults, as ``"archive:geql-v1"`` or by its bare name (the
    agent's ``config["preset"]`` records the bare name either way); ``hyperparameters``
    override it, and each must be a parameter of one of the chosen components
    (their dataclasses in :mod:`geql.registry` say which, with ranges).
    ``visual_system`` (a :class:`~geql.visual_system.VisualSystem`) gives the paper's shared
    keypoint featurizer and IAUU's state collapser, fit once per task, instead of fitting them
    for this agent. The same seed gives the same agent and the same learning run, bit for bit.
    """
    seed_seq = check_seed(seed, "make_agent")  # before anything is made or built
    if registry.standalone_agent(approximator) is not None:
        exploration = None  # rmax and the SB3 agents explore their own way
    shared_collapser = None
    if visual_system is not None:
        if featurizer is not None and featurizer != "visual":
            raise ConfigError("pass either a featurizer or a visual_system, not both")
        featurizer, shared_collapser = visual_system.featurizer, visual_system.collapser
    choice = choose(approximator, exploration, featurizer)
    params = resolve_parameters(choice, preset, hyperparameters)
    choice.agent.check_requirements()  # a missing optional package, before any work
    env = make_env(env)
    config = {
        "preset": canonical_name(preset),
        "approximator": approximator,
        "exploration": exploration,
        "seed_entropy": int(seed_seq.generate_state(1, np.uint64)[0]),
    } | flat_parameters(params)
    return build_agent(
        env, choice, params, config, seed_seq, featurizer, True, None, shared_collapser
    )


def load(
    path: str | os.PathLike[str],
    env: gym.Env | str | None = None,
    featurizer: Featurizer | None = None,
) -> Agent:
    """Restore an agent written by ``agent.save(path)``, acting in ``env`` (``Agent.load``).

    Without ``env``, in a fresh copy of the env the file records (its Gymnasium spec).
    """
    return Agent.load(path, env, featurizer)


PARAMS_FILE_KEYS = ("preset", "approximator", "exploration", "params")


def load_params(path: str | os.PathLike[str]) -> dict[str, Any]:
    """``make_agent``'s keyword arguments from a parameter file (``geql tune``'s ``best.toml``).

    The file (TOML) names ``approximator`` (default ``"booster"``), ``exploration`` (default
    ``"uniform"``; ignored by standalone agents), ``preset`` (default ``"geql"``) and a
    ``[params]`` table of hyperparameters over the preset. Everything is validated as
    ``make_agent`` would: a one-line ConfigError names what is wrong. Use it as
    ``make_agent(env, **geql.load_params("best.toml"))``.
    """
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"parameter file {path}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"parameter file {path}: not valid TOML ({error})") from None
    unknown = sorted(set(data) - set(PARAMS_FILE_KEYS))
    if unknown:
        raise ConfigError(
            f"parameter file {path}: unknown key(s) {unknown}; it takes {list(PARAMS_FILE_KEYS)}"
        )
    approximator = data.get("approximator", "booster")
    exploration = data.get("exploration", "uniform")
    preset = data.get("preset", DEFAULT_PRESET)
    params = data.get("params", {})
    for name, value in (
        ("approximator", approximator),
        ("exploration", exploration),
        ("preset", preset),
    ):
        if not isinstance(value, str):
            raise ConfigError(f"parameter file {path}: {name} must be a string, got {value!r}")
    if not isinstance(params, dict):
        raise ConfigError(f"parameter file {path}: [params] must be a table")
    if registry.standalone_agent(approximator) is not None:
        exploration = None
    choice = choose(approximator, exploration)
    resolve_parameters(choice, preset, params, where=f"parameter file {path}")
    return {"approximator": approximator, "exploration": exploration, "preset": preset} | params
