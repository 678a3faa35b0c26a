"""The search space of ``geql tune``: read from the components' declarations, narrowed by a file.

Every hyperparameter is declared once with :func:`geql.config.hyper` (kind, valid interval,
options). The default space searches what the declarations mark as worth searching: a number
with a ``search=(low, high)`` hint (on a log scale if ``log=True``), every option and every bool
(categorical) unless declared ``search=False``. Every other parameter is fixed at the base
preset's value. A declared interval alone says what is valid, not what is sensible (``threads``
in [1, 256], ``n_step`` in [1, 1000]), so it never makes a parameter searched by itself.

A space file (TOML) narrows, widens within the declared interval, or fixes parameters, by
component::

    [approximator]
    alpha0 = {low = 0.05, high = 0.5, log = true}
    max_depth = {choices = [2, 3, 4]}
    action_encoding = "shared"      # fixed

    [exploration]
    epsilon_min = 0.01

Sections are ``[agent]`` (the Q-learning loop's own parameters, or a standalone agent's),
``[approximator]`` and ``[exploration]``; for a standalone agent (``rmax``, ``sb3-dqn``,
``sb3-ppo``) ``[approximator]`` and ``[agent]`` both name it. Anything wrong is one
:class:`~geql.errors.ConfigError` line, raised before any trial runs.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import asdict, dataclass
from typing import Any

from geql import registry
from geql.assembly import Choice, choose, flat_parameters, resolve_parameters
from geql.config import check_value, param_fields
from geql.errors import ConfigError

SECTIONS = ("agent", "approximator", "exploration")
RANGE_KEYS = frozenset({"low", "high", "log"})
KIND_NAMES = {float: "float", int: "int", bool: "bool", str: "str"}


@dataclass(frozen=True)
class Dimension:
    """One hyperparameter of the space: searched over a range or choices, or fixed.

    ``source`` says where its treatment comes from: ``"declared"`` (the declaration's hint),
    ``"space file"``, or ``"preset"`` (fixed at the base preset's value).
    """

    name: str
    section: str
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple[Any, ...] | None = None
    value: Any = None  # the fixed value
    source: str = "preset"

    @property
    def searched(self) -> bool:
        """Whether the search varies it."""
        return self.choices is not None or self.low is not None

    def contains(self, value: Any) -> bool:
        """Whether ``value`` is one the search could sample."""
        if self.choices is not None:
            return any(value == c and type(value) is type(c) for c in self.choices)
        if self.low is not None:
            return isinstance(value, int | float) and self.low <= value <= self.high
        return value == self.value

    def describe(self) -> str:
        """``[0.02, 0.5] log``, ``{2, 3, 4}``, ``= 0.01``: how the report shows it."""
        if self.choices is not None:
            return "{" + ", ".join(map(repr, self.choices)) + "}"
        if self.low is not None:
            return f"[{self.low:g}, {self.high:g}]" + (" log" if self.log else "")
        return f"= {self.value!r}"

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready record (the run folder's settings compare it on a rerun)."""
        record = asdict(self)
        if self.choices is not None:
            record["choices"] = list(self.choices)
        return record


@dataclass(frozen=True)
class SearchSpace:
    """The dimensions of one choice of components, and the base preset they start from."""

    approximator: str
    exploration: str | None
    preset: str
    dimensions: tuple[Dimension, ...]
    base: dict[str, Any]  # every parameter's value under the preset (before the space file)

    def searched(self) -> tuple[Dimension, ...]:
        """The dimensions the search varies."""
        return tuple(d for d in self.dimensions if d.searched)

    def fixed_overrides(self) -> dict[str, Any]:
        """The values the space file fixes (each differs from the preset's or is stated)."""
        return {
            d.name: d.value for d in self.dimensions if not d.searched and d.source == "space file"
        }

    def overrides(self, sampled: dict[str, Any]) -> dict[str, Any]:
        """``make_agent``'s keyword arguments for one sample (the preset gives the rest)."""
        return self.fixed_overrides() | dict(sampled)

    def base_sample(self) -> dict[str, Any] | None:
        """The preset's values of the searched dimensions, if the space holds them all."""
        values = {d.name: self.base[d.name] for d in self.searched()}
        if all(d.contains(values[d.name]) for d in self.searched()):
            return values
        return None

    def is_preset(self, overrides: dict[str, Any]) -> bool:
        """Whether ``overrides`` make the very agent the preset alone makes (the defaults).

        True for the enqueued first trial unless the space file fixes a value away from the
        preset's; compared after resolution, so a sample that restates a preset value counts.
        """
        choice = choose(self.approximator, self.exploration)
        try:
            resolved = resolve_parameters(choice, self.preset, overrides, where="trial")
        except ConfigError:
            return False
        return flat_parameters(resolved) == self.base

    def to_json(self) -> list[dict[str, Any]]:
        """Every dimension as a JSON-ready record."""
        return [d.to_json() for d in self.dimensions]


def sections(choice: Choice) -> dict[str, registry.Component]:
    """The components whose parameters are tuned, by space-file section."""
    if choice.approximator is None:  # a standalone agent
        return {"agent": choice.agent, "approximator": choice.agent}
    found = {"agent": choice.agent, "approximator": choice.approximator}
    if choice.explorer is not None:
        found["exploration"] = choice.explorer
    return found


def build_space(
    approximator: str,
    exploration: str | None,
    preset: str,
    entries: dict[str, Any] | None = None,
    where: str = "--space",
) -> SearchSpace:
    """The search space for ``approximator`` with ``exploration`` from ``preset``.

    ``entries`` is a space file's content (:func:`read_space_file`): ``{section: {name:
    entry}}``. The default featurizer is used and not tuned.
    """
    choice = choose(approximator, exploration)
    if choice.approximator is None:
        exploration = None
    base = flat_parameters(resolve_parameters(choice, preset, {}, where="geql tune"))
    by_section = sections(choice)
    declared: dict[str, tuple[str, Any]] = {}  # name -> (section, field); first section wins
    for section, component in by_section.items():
        cls = component.params_class()
        for name, field in (param_fields(cls) if cls is not None else {}).items():
            declared.setdefault(name, (_canonical(section, choice), field))
    dimensions = {
        name: _declared_dimension(name, section, field, base[name])
        for name, (section, field) in declared.items()
    }
    for section, table in (entries or {}).items():
        if section not in SECTIONS:
            raise ConfigError(f"{where}: unknown section [{section}]; use {_section_list()}")
        if section not in by_section:
            raise ConfigError(f"{where}: {choice.describe()} has no [{section}] parameters")
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{section}] must be a table of parameters")
        cls = by_section[section].params_class()
        fields = param_fields(cls) if cls is not None else {}
        for name, entry in table.items():
            if name not in fields:
                raise ConfigError(
                    f"{where}: [{section}] has no parameter {name!r}; "
                    f"{by_section[section].name} takes {sorted(fields)}"
                )
            dimensions[name] = _entry_dimension(
                f"{where}: [{section}] {name}", name, dimensions[name].section, fields[name], entry
            )
    space = SearchSpace(approximator, exploration, preset, tuple(dimensions.values()), base)
    # The fixed values together must make a valid agent (double_q needs target_every, ...).
    resolve_parameters(choice, preset, space.fixed_overrides(), where=where)
    return space


def _canonical(section: str, choice: Choice) -> str:
    return "approximator" if choice.approximator is None else section


def _section_list() -> str:
    return ", ".join(f"[{s}]" for s in SECTIONS)


def _declared_dimension(name: str, section: str, field: Any, base: Any) -> Dimension:
    meta = field.metadata
    kind = meta["kind"]
    hint = meta.get("search")
    common = {"name": name, "section": section, "kind": KIND_NAMES[kind], "value": base}
    if hint is False or base is None:
        return Dimension(**common)
    if kind is bool:
        return Dimension(**common, choices=(False, True), source="declared")
    if meta["options"] is not None:
        return Dimension(**common, choices=tuple(meta["options"]), source="declared")
    if hint is not None:
        low, high = hint
        return Dimension(**common, low=low, high=high, log=bool(meta["log"]), source="declared")
    return Dimension(**common)


def _entry_dimension(where: str, name: str, section: str, field: Any, entry: Any) -> Dimension:
    meta = field.metadata
    kind = meta["kind"]
    common = {"name": name, "section": section, "kind": KIND_NAMES[kind], "source": "space file"}
    if not isinstance(entry, dict):
        return Dimension(**common, value=check_value(where, name, entry, meta))
    keys = set(entry)
    if "choices" in keys:
        if keys != {"choices"}:
            raise ConfigError(f"{where}: give either choices or low/high, not both")
        choices = entry["choices"]
        if not isinstance(choices, list) or not choices:
            raise ConfigError(f"{where}: choices must be a non-empty list")
        checked = tuple(check_value(where, name, c, meta) for c in choices)
        if len(set(checked)) != len(checked):
            raise ConfigError(f"{where}: choices repeat a value")
        return Dimension(**common, choices=checked, value=checked[0])
    unknown = sorted(keys - RANGE_KEYS)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; use low, high, log or choices")
    if kind not in (int, float):
        raise ConfigError(f"{where}: a {KIND_NAMES[kind]} has no range; give choices or a value")
    if "low" not in keys or "high" not in keys:
        raise ConfigError(f"{where}: a range needs both low and high")
    low = check_value(where, f"{name} low", entry["low"], meta)
    high = check_value(where, f"{name} high", entry["high"], meta)
    if not low < high:
        raise ConfigError(f"{where}: low ({low!r}) must be below high ({high!r})")
    log = entry.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"{where}: log must be true or false, got {log!r}")
    if log and low <= 0:
        raise ConfigError(f"{where}: a log scale needs low > 0, got {low!r}")
    if kind is float and not (math.isfinite(low) and math.isfinite(high)):
        raise ConfigError(f"{where}: low and high must be finite")
    return Dimension(**common, low=low, high=high, log=log, value=low)


def read_space_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A space file's tables, or a one-line ConfigError if it cannot be read as TOML."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError(f"--space {path}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"--space {path}: not valid TOML ({error})") from None
