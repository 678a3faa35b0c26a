"""Typed, validated hyperparameters: each component declares a dataclass of its parameters.

A field is declared once with :func:`hyper` (its default, a one-line doc, and its constraints:
an interval, a set of options, integer-ness, whether ``None`` is allowed); :func:`validate` checks
a mapping of values against the dataclass in one place (type, range, NaN, infinity, unknown keys)
and returns an instance. The model is scikit-learn's ``_parameter_constraints`` and CleanRL's
documented ``Args`` dataclass. This module imports nothing heavy; what the declarations say
under each preset (``geql presets``, the hyperparameter reference) is :mod:`geql.reference`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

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
    search: tuple[float, float] | bool | None = None,
    log: bool = False,
) -> Any:
    """A dataclass field for a hyperparameter, with its documentation and constraints.

    ``kind`` is ``float``, ``int``, ``bool`` or ``str``. Integers are accepted for floats, not
    floats for integers (``3.0`` is refused for an ``int``); numpy's integer and float scalars
    are accepted wherever Python's are, and stored as Python's.

    ``search`` and ``log`` are hints for ``geql tune`` (:mod:`geql.tuning`): the range
    ``(low, high)`` worth searching for a number (on a log scale with ``log=True``), inside
    ``interval``, which says what is valid, not what is sensible; ``search=False`` keeps an
    option or a bool (searched by default) out of the default search space. A number without
    a ``search`` range is not searched unless a space file asks for it.
    """
    metadata = {
        "doc": doc,
        "interval": interval,
        "options": options,
        "kind": kind,
        "nullable": nullable,
        "search": search,
        "log": log,
    }
    return dataclasses.field(default=default, metadata=metadata)


def kind_name(kind: type) -> str:
    """A kind of value (``float``, ``int``, ``bool``, ``str``) in words, as errors say it."""
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}[kind]


def check_value(where: str, name: str, value: Any, metadata: Mapping[str, Any]) -> Any:
    """``value`` converted to the field's kind, or a one-line ConfigError saying what is wrong."""
    kind = metadata["kind"]
    if value is None:
        if metadata["nullable"]:
            return None
        raise ConfigError(f"{where}: {name} must be {kind_name(kind)}, got None")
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
        raise ConfigError(f"{where}: {name} must be {kind_name(kind)}, got {value!r}")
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
