"""One registry of geql's components: approximators, explorers, agents, featurizers, presets.

Each entry maps a name to its builder (an ``"module:attribute"`` entry point, imported only
when it is used, so this module imports nothing heavy), its parameter dataclass, what it needs
(discrete states, an explorer) and its plot colour. :func:`geql.make_agent`, the spec loader,
the CLI's choices and the plots all read it, so adding a component is one new module plus one
:func:`register` call (the model is Gymnasium's ``register(id, entry_point)``).

Builders share one signature: ``builder(params, context) -> component``, where ``params`` is the
validated parameter dataclass (``None`` for a component without parameters) and ``context`` a
:class:`BuildContext`. For a class, the builder is its ``from_params`` classmethod and its
parameter dataclass its ``Params`` attribute.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from geql.errors import ConfigError

KINDS = ("approximator", "explorer", "agent", "featurizer", "preset")


@dataclass(frozen=True)
class Component:
    """One registered component.

    ``needs`` may hold ``"discrete_states"`` (a tabular featurizer), ``"approximator"`` and
    ``"explorer"`` (an agent built around them).
    """

    kind: str
    name: str
    entry_point: str
    summary: str
    needs: frozenset[str] = frozenset()
    params_entry_point: str | None = None
    color: str | None = None
    label: str | None = None
    requires: tuple[str, ...] = ()  # importable modules it needs beyond geql's own
    extra: str | None = None  # the pip extra that installs them
    archived: bool = False  # kept so earlier results reproduce; never offered as a choice

    def check_requirements(self) -> None:
        """A one-line ConfigError if a module the component needs is not installed."""
        missing = [m for m in self.requires if importlib.util.find_spec(m) is None]
        if missing:
            hint = f": pip install 'geql[{self.extra}]'" if self.extra else ""
            raise ConfigError(f"{self.kind} {self.name!r} needs {', '.join(missing)}{hint}")

    def load(self) -> Any:
        """The object the entry point names (imported now)."""
        return _resolve(self.entry_point)

    def params_class(self) -> type | None:
        """The component's parameter dataclass, or ``None`` if it takes no parameters."""
        if self.params_entry_point is not None:
            return _resolve(self.params_entry_point)
        return getattr(self.load(), "Params", None)

    def param_names(self) -> frozenset[str]:
        """The names of the parameters this component takes."""
        cls = self.params_class()
        return frozenset(cls.__dataclass_fields__) if cls is not None else frozenset()

    def build(self, params: Any, context: BuildContext) -> Any:
        """Build the component for ``context`` from its validated parameters."""
        target = self.load()
        return getattr(target, "from_params", target)(params, context)


@dataclass
class BuildContext:
    """What a component's builder knows about the agent being built (filled in order).

    ``fit`` is False when a saved agent is being restored: learned state then comes from the
    saved ``arrays`` rather than from the env. ``seed_sequence(key)`` is a component's own random
    stream, derived from the agent's seed entropy and a fixed key per component.
    """

    env: Any
    n_actions: int
    seed: np.random.SeedSequence
    seed_entropy: int
    config: dict[str, Any]
    fit: bool = True
    arrays: dict[str, np.ndarray] | None = None
    tabular: bool = False
    gamma: float = 0.95
    featurizer: Any = None
    q_function: Any = None
    explorer: Any = None
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def n_features(self) -> int:
        """The featurizer's output size."""
        return int(self.featurizer.n_features)

    def seed_sequence(self, key: int) -> np.random.SeedSequence:
        """The random stream of the component with spawn key ``key``."""
        return np.random.SeedSequence(self.seed_entropy, spawn_key=(key,))


def _resolve(entry_point: str) -> Any:
    module_name, _, attribute = entry_point.partition(":")
    target: Any = importlib.import_module(module_name)
    for part in attribute.split("."):
        target = getattr(target, part)
    return target


_REGISTRY: dict[str, dict[str, Component]] = {kind: {} for kind in KINDS}


def register(
    kind: str,
    name: str,
    entry_point: str,
    summary: str = "",
    *,
    needs: tuple[str, ...] = (),
    params: str | None = None,
    color: str | None = None,
    label: str | None = None,
    requires: tuple[str, ...] = (),
    extra: str | None = None,
    archived: bool = False,
) -> Component:
    """Add a component; a name already taken within its kind is an error.

    An ``archived`` component still loads by its name but is left out of :func:`names`, so no
    list of choices (``--help``, argparse's choices, an error's "choose one of") offers it;
    :func:`archived` lists them.
    """
    if kind not in KINDS:
        raise ConfigError(f"unknown component kind {kind!r}; choose one of {KINDS}")
    if name in _REGISTRY[kind]:
        raise ConfigError(f"a {kind} called {name!r} is already registered")
    component = Component(
        kind,
        name,
        entry_point,
        summary,
        frozenset(needs),
        params,
        color,
        label or name,
        tuple(requires),
        extra,
        archived,
    )
    _REGISTRY[kind][name] = component
    return component


def names(kind: str) -> tuple[str, ...]:
    """The registered names of one kind a user chooses among, in registration order.

    Archived components (:func:`archived`) are left out.
    """
    return tuple(name for name, c in _REGISTRY[kind].items() if not c.archived)


def archived(kind: str) -> tuple[str, ...]:
    """The archived names of one kind: loadable, never offered (geql's earlier default presets)."""
    return tuple(name for name, c in _REGISTRY[kind].items() if c.archived)


def get(kind: str, name: str) -> Component:
    """The component ``name`` of ``kind`` (archived ones too), or a ConfigError naming the choices.

    The choices named are :func:`names`', without the archived ones.
    """
    try:
        return _REGISTRY[kind][name]
    except KeyError:
        choices = list(names(kind)) if kind in _REGISTRY else []
        raise ConfigError(f"unknown {kind} {name!r}; choose one of {choices}") from None


def methods() -> tuple[str, ...]:
    """What ``make_agent``'s second argument may name.

    Every approximator (Q-learning with it) and every agent that stands alone (needs no
    approximator), such as ``rmax``.
    """
    standalone = [c.name for c in _REGISTRY["agent"].values() if "approximator" not in c.needs]
    return names("approximator") + tuple(standalone)


def standalone_agent(method: str) -> Component | None:
    """The agent ``method`` names when it is not an approximator (``rmax``), else ``None``."""
    component = _REGISTRY["agent"].get(method)
    if component is not None and "approximator" not in component.needs:
        return component
    return None


# -- the built-in components ------------------------------------------------------------------
register(
    "approximator",
    "booster",
    "geql.approximators.booster:BoostedQ",
    "GEQL: a growing sum of small regression trees fit to TD residuals",
    color="red",
    label="GEQL booster",
)
register(
    "approximator",
    "linear",
    "geql.approximators.linear:LinearQ",
    "linear Q-learning",
    color="black",
    label="linear",
)
register(
    "approximator",
    "batchboost",
    "geql.approximators.batch:BatchBoostQ",
    "gradient boosting, retrained in batch",
    color="green",
    label="batch boost",
)
register(
    "approximator",
    "forest",
    "geql.approximators.batch:ForestQ",
    "a random forest, retrained in batch",
    color="blue",
    label="batch forest",
)
register(
    "approximator",
    "tabular",
    "geql.approximators.tabular:TabularQ",
    "a Q table (discrete states)",
    needs=("discrete_states",),
    color="purple",
    label="tabular Q-learning",
)
register(
    "explorer",
    "uniform",
    "geql.exploration:EpsilonUniform",
    "epsilon-greedy with uniformly random exploration",
)
register(
    "explorer",
    "iauu",
    "geql.exploration:IAUU",
    "epsilon-greedy exploring by a Gibbs distribution over cluster-action counts",
)
register(
    "agent",
    "q_learning",
    "geql.agents.q_learning:QLearningAgent",
    "Algorithm 1 with any approximator and explorer",
    needs=("approximator", "explorer"),
)
register(
    "agent",
    "rmax",
    "geql.agents.rmax:RMaxAgent",
    "RMax: model-based, optimistic about unknown state-action pairs",
    needs=("discrete_states",),
    color="orange",
    label="RMax",
)
register(
    "agent",
    "sb3-dqn",
    "geql.agents.sb3:SB3DQNAgent",
    "Stable-Baselines3 DQN on pixels, features or MinAtar frames (a deep-RL baseline)",
    color="tab:brown",
    label="SB3 DQN",
    requires=("stable_baselines3", "torch"),
    extra="compare",
)
register(
    "agent",
    "sb3-ppo",
    "geql.agents.sb3:SB3PPOAgent",
    "Stable-Baselines3 PPO on pixels, features or MinAtar frames (a deep-RL baseline)",
    color="tab:pink",
    label="SB3 PPO",
    requires=("stable_baselines3", "torch"),
    extra="compare",
)
register(
    "agent",
    "random",
    "geql.agents.random_agent:RandomAgent",
    "the uniform random policy: a baseline that learns nothing",
    color="dimgray",
    label="random",
)
register(
    "featurizer",
    "default",
    "geql.featurizers:build_default_featurizer",
    "follows the observation space (one-hot, flattened, tuple values, state index)",
)
register(
    "featurizer",
    "visual",
    "geql.vision.features:build_visual_featurizer",
    "the paper's keypoint pipeline, fit on the env (section 5.1)",
    params="geql.vision.features:VisualParams",
)
register(
    "featurizer",
    "minatar-flat",
    "geql.envs.minatar:build_flat_featurizer",
    "MinAtar's 10 x 10 x C boolean frame, flattened (what the default gives it)",
)
register(
    "featurizer",
    "minatar-coords",
    "geql.envs.minatar:build_coords_featurizer",
    "MinAtar: per channel, the objects' count and row/column extent, and offsets to the player",
)
# The presets a user chooses among, each with its "use it when" (docs/guide/presets.md has the
# evidence), then geql's earlier defaults, archived: they load by name (the specs and benchmarks
# that ran one spell it out) or as "archive:<name>", and no list of choices offers them.
register(
    "preset",
    "geql",
    "geql.presets:GEQL",
    "start here: a new task, or runs of about 30,000 env steps",
)
register(
    "preset",
    "paper",
    "geql.presets:PAPER",
    "you want Algorithm 1 exactly as the paper states it (it does not learn the control tasks)",
)
register(
    "preset",
    "geql-long-horizon",
    "geql.presets:GEQL_LONG_HORIZON",
    "rewards come a hundred or more steps after the decisions that earn them (Acrobot)",
)
register(
    "preset",
    "geql-long-run",
    "geql.presets:GEQL_LONG_RUN",
    "the run goes well past 30,000 env steps, the task needs more backups than CartPole's, or "
    "its reward is sparse and some actions change nothing (MiniGrid)",
)
register(
    "preset",
    "geql-v1",
    "geql.presets:GEQL_V1",
    "geql's first defaults (no frozen target; what the two deep-RL reports ran)",
    archived=True,
)
register(
    "preset",
    "geql-v2",
    "geql.presets:GEQL_V2",
    "geql's second defaults (no L2-penalized leaves)",
    archived=True,
)
register(
    "preset",
    "geql-v3",
    "geql.presets:GEQL_V3",
    "geql's third defaults (a round per 50 steps)",
    archived=True,
)
register(
    "preset",
    "geql-v4",
    "geql.presets:GEQL_V4",
    "geql's fourth defaults (no policy selection)",
    archived=True,
)
