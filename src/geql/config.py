"""Typed, validated hyperparameters: each component declares a dataclass of its parameters.

A field is declared once with :func:`hyper` (its default, a one-line doc, and its constraints:
an interval, a set of options, integer-ness, whether ``None`` is allowed); :func:`validate` checks
a mapping of values against the dataclass in one place (type, range, NaN, infinity, unknown keys)
and returns an instance. The model is scikit-learn's ``_parameter_constraints`` and CleanRL's
documented ``Args`` dataclass.

:func:`describe`, :func:`preset_table` and :func:`reference_markdown` read those declarations
with the presets' values beside the paper's: what ``geql presets`` prints and what the
hyperparameter reference page (docs/guide/hyperparameters.md) is generated from. They reach
each component's dataclass through the registry's entry points, so this module imports nothing
heavy until one of them is called.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from geql import presets, registry
from geql.errors import ConfigError

P = TypeVar("P")


@dataclass(frozen=True)
class Interval:
    """A range of numbers; ``low``/``high`` of ``None`` mean unbounded on that side."""

    low: float | None = None
    high: float | None = None
    closed: str = "both"  # which ends belong to the range: "both", "left", "right", "neither"

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the interval."""
        if self.low is not None:
            if value < self.low or (value == self.low and self.closed in ("right", "neither")):
                return False
        if self.high is not None:
            if value > self.high or (value == self.high and self.closed in ("left", "neither")):
                return False
        return True

    def __str__(self) -> str:
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        return f"{left}{low}, {high}{right}"


def hyper(
    default: Any,
    doc: str,
    *,
    interval: Interval | None = None,
    options: tuple[Any, ...] | None = None,
    kind: type = float,
    nullable: bool = False,
) -> Any:
    """A dataclass field for a hyperparameter, with its documentation and constraints.

    ``kind`` is ``float``, ``int``, ``bool`` or ``str``. Integers are accepted for floats, not
    floats for integers (``3.0`` is refused for an ``int``); numpy's integer and float scalars
    are accepted wherever Python's are, and stored as Python's.
    """
    metadata = {
        "doc": doc,
        "interval": interval,
        "options": options,
        "kind": kind,
        "nullable": nullable,
    }
    return dataclasses.field(default=default, metadata=metadata)


def _kind_name(kind: type) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}[kind]


def check_value(where: str, name: str, value: Any, metadata: Mapping[str, Any]) -> Any:
    """``value`` converted to the field's kind, or a one-line ConfigError saying what is wrong."""
    kind = metadata["kind"]
    if value is None:
        if metadata["nullable"]:
            return None
        raise ConfigError(f"{where}: {name} must be {_kind_name(kind)}, got None")
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: {name} must be true or false, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: {name} must be a string, got {value!r}")
        value = str(value)  # numpy's str_ too
    # numbers.Integral and numbers.Real take numpy's scalars (np.int64, np.float32) as well as
    # Python's; bools are ints to Python but never a number here. Converting to int or float
    # keeps configs JSON-serializable (agent.save writes them).
    elif isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{where}: {name} must be {_kind_name(kind)}, got {value!r}")
    elif kind is int:
        # A float is refused even when whole (3.0), as Python's own integer arguments are
        # (range, list indices): whether a value is accepted should not hang on its digits.
        if not isinstance(value, numbers.Integral):
            raise ConfigError(f"{where}: {name} must be an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {name} must be finite, got {value!r}")
    options = metadata["options"]
    if options is not None and value not in options:
        raise ConfigError(f"{where}: {name} must be one of {list(options)}, got {value!r}")
    interval = metadata["interval"]
    if interval is not None and not interval.contains(value):
        raise ConfigError(f"{where}: {name} must be in {interval}, got {value!r}")
    return value


def is_count(value: Any) -> bool:
    """Whether ``value`` is a non-negative int (numpy's too); never a bool or a float."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 0


def param_fields(cls: type) -> dict[str, dataclasses.Field]:
    """The hyperparameter fields of a parameter dataclass, by name."""
    return {f.name: f for f in dataclasses.fields(cls)}


def defaults(cls: type) -> dict[str, Any]:
    """Every parameter of ``cls`` with its default."""
    return {name: f.default for name, f in param_fields(cls).items()}


def non_defaults(params: Any) -> dict[str, Any]:
    """The parameters of the dataclass instance ``params`` whose values differ from the defaults."""
    return {
        name: getattr(params, name)
        for name, f in param_fields(type(params)).items()
        if getattr(params, name) != f.default
    }


def validate(cls: type[P], values: Mapping[str, Any], where: str) -> P:
    """An instance of the parameter dataclass ``cls`` from ``values`` (defaults fill the rest).

    A key ``cls`` does not declare is an error naming the keys it does; every value is checked by
    :func:`check_value`.
    """
    fields = param_fields(cls)
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown parameter(s) {unknown}; it takes {sorted(fields)}")
    checked = {
        name: check_value(where, name, value, fields[name].metadata)
        for name, value in values.items()
    }
    instance = cls(**checked)
    check = getattr(instance, "check", None)
    if check is not None:
        check(where)
    return instance


def constraint_text(metadata: Mapping[str, Any]) -> tuple[str, str]:
    """A field's type and range, as words: ``("an integer", "[0, 1e+09]")``."""
    kind = _kind_name(metadata["kind"])
    if metadata["options"] is not None:
        allowed = "one of " + ", ".join(map(str, metadata["options"]))
    elif metadata["interval"] is not None:
        allowed = str(metadata["interval"])
    else:
        allowed = ""
    if metadata["nullable"]:
        allowed = f"{allowed} or None" if allowed else "or None"
    return kind, allowed


@dataclass(frozen=True)
class ParameterRow:
    """One parameter of one component, with its value under a preset and under ``paper``.

    ``value`` is what the component gets under the preset when the preset names no method of
    its own (for an approximator or a standalone agent: what it gets, full stop);
    ``overrides`` are the methods whose ``"<method>.<name>"`` entry sets it otherwise (a shared
    component such as the Q-learning loop: the booster's ``selection_steps``). ``fixed`` says
    whether the preset names the parameter at all (else ``value`` is the declared default).
    """

    kind: str
    component: str
    name: str
    type: str
    allowed: str
    doc: str
    value: Any
    paper: Any
    overrides: tuple[tuple[str, Any], ...] = ()
    fixed: bool = False

    @property
    def default(self) -> Any:
        """``value``: under the ``geql`` preset, what ``make_agent`` gives with no ``preset``."""
        return self.value

    @property
    def differs(self) -> bool:
        """Whether the preset's value (or one of its per-method ones) is not the paper's."""
        return self.value != self.paper or any(v != self.paper for _, v in self.overrides)

    def shown(self) -> str:
        """The preset's value as text, per-method values after it: ``0 (booster: 2000)``."""
        text = format_value(self.value)
        if self.overrides:
            text += " (" + ", ".join(f"{m}: {format_value(v)}" for m, v in self.overrides) + ")"
        return text

    @property
    def constraint(self) -> str:
        """Type and range in one phrase, as the docs and the errors say them."""
        if self.allowed.startswith("one of"):
            return self.allowed
        return f"{self.type} in {self.allowed}" if self.allowed[:1] in "[(" else self.type


def format_value(value: Any) -> str:
    """A parameter value as a user writes it: ``0.2``, ``20000``, ``shared``, ``True``."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _is_method(component: registry.Component) -> bool:
    """Whether a preset's ``"<name>.<param>"`` keys address this component by its own name."""
    return component.kind == "approximator" or registry.standalone_agent(component.name) is not None


def _rows(component: registry.Component, cls: type, bundle_name: str) -> list[ParameterRow]:
    """Every parameter of ``component`` (its dataclass ``cls``) under preset ``bundle_name``."""
    bundle, paper = presets.preset(bundle_name), presets.preset("paper")
    rows = []
    for name, f in param_fields(cls).items():
        def_value = f.default
        if _is_method(component):
            own = presets.for_method(bundle, component.name)
            value, overrides, fixed = own.get(name, def_value), (), name in own
            paper_value = presets.for_method(paper, component.name).get(name, def_value)
        else:
            value, fixed = bundle.get(name, def_value), name in bundle
            overrides = tuple(
                (key.split(".", 1)[0], v)
                for key, v in bundle.items()
                if "." in key and key.split(".", 1)[1] == name
            )
            fixed = fixed or bool(overrides)
            paper_value = paper.get(name, def_value)
        kind, allowed = constraint_text(f.metadata)
        rows.append(
            ParameterRow(
                component.kind,
                component.name,
                name,
                kind,
                allowed,
                f.metadata["doc"],
                value,
                paper_value,
                overrides,
                fixed,
            )
        )
    return rows


def _components() -> list[tuple[registry.Component, type]]:
    """Every registered component that takes parameters, with its parameter dataclass."""
    found = []
    for kind in ("approximator", "explorer", "agent", "featurizer"):
        for name in registry.names(kind):
            component = registry.get(kind, name)
            cls = component.params_class()
            if cls is not None:
                found.append((component, cls))
    return found


def describe(cls: type, preset: str = presets.DEFAULT_PRESET) -> list[ParameterRow]:
    """Every parameter of the dataclass ``cls``, with its effective default and the paper's.

    The value is the one ``make_agent`` gives when no ``preset`` is passed (the ``geql``
    preset's, or ``preset``'s when given), with the ``paper`` preset's beside it (each row's
    ``differs`` says where they part); a parameter the preset does not name has its declared
    default, which is Algorithm 1's. ``cls`` is read as the first registered component using it
    (an unregistered dataclass as a shared one: the preset's plain values).
    """
    for component, own in _components():
        if own is cls:
            return _rows(component, cls, preset)
    loose = registry.Component("parameters", cls.__name__, "", "")
    return _rows(loose, cls, preset)


def preset_table(name: str, every: bool = False) -> list[ParameterRow]:
    """The settings preset ``name`` fixes, per component, each beside the paper's value.

    ``name`` is a public preset or an archived one (``"archive:geql-v1"``, or its bare name);
    ``every=True`` lists the parameters it leaves at their declared defaults as well. A
    parameter several components take (``gamma``) has a row for each.
    """
    canonical = presets.canonical_name(name)
    rows = [r for c, cls in _components() for r in _rows(c, cls, canonical)]
    return rows if every else [r for r in rows if r.fixed]


def format_preset_table(name: str, every: bool = False) -> str:
    """:func:`preset_table` as plain text, one block per component: ``geql presets NAME``."""
    canonical = presets.canonical_name(name)
    component = registry.get("preset", canonical)
    shown = presets.ARCHIVE_PREFIX + canonical if component.archived else canonical
    lines = [f"preset {shown}: {component.summary}", "", "  (* differs from the paper's value)"]
    rows = preset_table(canonical, every)
    width = max((len(r.name) for r in rows), default=10)
    value_width = max((len(r.shown()) for r in rows), default=5)
    current = None
    for row in rows:
        if (row.kind, row.component) != current:
            current = (row.kind, row.component)
            lines += ["", f"{row.kind} {row.component}"]
            lines.append(f"  {'parameter':<{width}}  {'value':<{value_width}}  paper")
        mark = "*" if row.differs else " "
        lines.append(
            f"{mark} {row.name:<{width}}  {row.shown():<{value_width}}  {format_value(row.paper)}"
        )
    return "\n".join(lines)


def reference_markdown() -> str:
    """The hyperparameter reference page (docs/guide/hyperparameters.md), from the declarations.

    One table per component: each parameter's type, range and meaning, the paper preset's
    value and each public preset's beside it (bold where it is not the paper's).
    """
    names = [n for n in registry.names("preset") if n != "paper"]
    tables = {n: preset_table(n, every=True) for n in names}
    lines = [
        "# Hyperparameter reference",
        "",
        "<!-- Generated by scripts/docs_reference.py from geql.config.reference_markdown(): "
        "do not edit; tests/test_presets_archive.py fails when it differs. -->",
        "",
        "Every parameter each component declares (its dataclass, read through "
        "`geql.registry`), with the paper's value and each public preset's beside it; a value "
        "in bold differs from the paper's, and `0 (booster: 2000)` is a value the preset sets "
        "for one method only. A preset's full table is also `geql presets NAME` or "
        "`geql.config.preset_table(NAME)`; [Choosing a preset](presets.md) says which to use. "
        "Keyword arguments to `make_agent`, `geql train --set KEY=VALUE` and a spec's "
        "`agent_kwargs` override single values.",
        "",
        "Presets: "
        + "; ".join(f"`{n}`: {registry.get('preset', n).summary}" for n in registry.names("preset"))
        + ".",
    ]
    header = "| parameter | type | range | meaning | `paper` | " + " | ".join(
        f"`{n}`" for n in names
    )
    rule = "|---|---|---|---|---:|" + "---:|" * len(names)
    current = None
    for index, paper_row in enumerate(tables[names[0]]):
        if (paper_row.kind, paper_row.component) != current:
            current = (paper_row.kind, paper_row.component)
            lines += ["", f"## {paper_row.kind.capitalize()} `{paper_row.component}`", ""]
            lines += [header + " |", rule]
        cells = []
        for n in names:
            row = tables[n][index]
            text = f"`{row.shown()}`"
            cells.append(f"**{text}**" if row.differs else text)
        doc = paper_row.doc.replace("|", "\\|")
        allowed = paper_row.allowed.replace("|", "\\|") or "any"
        lines.append(
            f"| `{paper_row.name}` | {paper_row.type} | {allowed} | {doc} | "
            f"`{format_value(paper_row.paper)}` | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"
