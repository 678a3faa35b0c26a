"""Plain-data checks for spec files: is a value of a field's declared type, and TOML tables.

The spec dataclasses (:mod:`geql.experiments.specs`) declare each field's type once; these
functions check what a TOML file (or a results manifest's JSON) holds against those types and
name the field in one readable line when it does not fit. Nothing here knows what a spec means:
that is :mod:`geql.experiments.spec_rules`.
"""

from __future__ import annotations

import difflib
import functools
import math
import reprlib
from dataclasses import MISSING, fields
from types import UnionType
from typing import Any, Union, get_args, get_origin, get_type_hints

from geql.errors import ConfigError

# How deep arrays and tables may nest inside a spec value (env_kwargs, agent_kwargs): far beyond
# any real option, far below what would exhaust Python's stack when the spec is hashed or written
# as JSON (a results manifest) or when an error message shows the value.
MAX_DEPTH = 32
# TOML's integers are 64-bit; a longer one is refused rather than carried into NumPy seeds,
# counts and error messages (Python will not even print an integer of more than 4,300 digits).
_INT_RANGE = range(-(2**63), 2**63)
# Error messages show at most this much of a value the user wrote.
_SHOWN = reprlib.Repr()
_SHOWN.maxstring = _SHOWN.maxother = 60
_SHOWN.maxlevel = 3


def shown(value: Any) -> str:
    """``repr(value)``, cut short: a message stays one readable line whatever the spec holds."""
    return _SHOWN.repr(value)


def plain(value: Any) -> bool:
    """Whether ``value`` is plain data: strings, numbers, booleans, arrays and tables of them.

    Iterative, so depth is counted rather than recursed into; TOML's dates and times are not
    plain (a spec is written back as JSON, and no option of geql's takes one).
    """
    stack = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list | tuple):
            if depth >= MAX_DEPTH:
                return False
            if isinstance(item, dict):
                if not all(isinstance(key, str) for key in item):
                    return False
                item = item.values()
            stack.extend((child, depth + 1) for child in item)
        elif isinstance(item, bool | str | float) or item is None:
            continue
        elif not isinstance(item, int) or item not in _INT_RANGE:
            return False
    return True


def matches(value: Any, hint: Any) -> bool:
    """Whether ``value`` is of the type annotation ``hint`` (the spec dataclasses' field types).

    Strict where TOML is loose about nothing but Python is: a bool is not an int, a string is
    never a bool, an int is a float (TOML's ``alpha = 1``), floats are finite.
    """
    origin, args = get_origin(hint), get_args(hint)
    if hint is Any:
        return plain(value)
    if origin in (UnionType, Union):
        return any(matches(value, option) for option in args)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if isinstance(value, bool):
        return False
    if hint is int:
        return isinstance(value, int) and value in _INT_RANGE
    if hint is float:
        if isinstance(value, int):
            return value in _INT_RANGE
        return isinstance(value, float) and math.isfinite(value)
    if origin is dict:
        return isinstance(value, dict) and all(
            matches(k, args[0]) and matches(v, args[1]) for k, v in value.items()
        )
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if args[1:] == (Ellipsis,):
            return all(matches(item, args[0]) for item in value)
        return len(value) == len(args) and all(map(matches, value, args))
    return isinstance(value, hint)  # one of the spec dataclasses


def describe(hint: Any, plural: bool = False) -> str:
    """``hint`` in the spec's terms: ``'a list of strings'``, ``'true or false'``."""
    words = {
        str: ("a string", "strings"),
        bool: ("true or false", "booleans"),
        int: ("an integer", "integers"),
        float: ("a finite number", "finite numbers"),
        Any: (f"plain data (no dates or times, nested at most {MAX_DEPTH} deep)",) * 2,
    }
    if hint in words:
        return words[hint][plural]
    origin, args = get_origin(hint), get_args(hint)
    if origin in (UnionType, Union):  # TOML has no null: an optional field is left out
        return " or ".join(describe(h, plural) for h in args if h is not type(None))
    if origin is dict:
        return ("tables" if plural else "a table") + f" of {describe(args[1], True)}"
    if origin is tuple:
        # Every tuple field holds one type: tuple[str, ...] or a pair, tuple[str, str].
        count = "" if args[1:] == (Ellipsis,) else f"{len(args)} "
        return ("lists" if plural else "a list") + f" of {count}{describe(args[0], True)}"
    return "tables" if plural else "a table"


def check_types(where: str, values: dict[str, Any], hints: dict[str, Any]) -> None:
    """Each of ``values`` against its type in ``hints``: one message naming the field."""
    for name, hint in hints.items():
        if name in values and not matches(values[name], hint):
            raise ConfigError(
                f"{where}: {name} must be {describe(hint)}, got {shown(values[name])}"
            )


def check_fields(where: str, instance: Any) -> None:
    """Every field of a spec dataclass against its annotation (one mechanism for all five)."""
    hints = field_types(type(instance))
    check_types(where, {name: getattr(instance, name) for name in hints}, hints)


@functools.cache
def field_types(cls: type) -> dict[str, Any]:
    """The type of each field of the spec dataclass ``cls``, as its annotations declare."""
    return get_type_hints(cls)


def label(value: Any) -> str:
    """How a message names a spec, config or claim: its name, or what stands in its place."""
    return repr(value) if isinstance(value, str) else shown(value)


def duplicate(items: Any) -> Any:
    """The first item of ``items`` that repeats an earlier one, else ``None``."""
    seen: list[Any] = []
    for item in items:
        if item in seen:
            return item
        seen.append(item)
    return None


def required_fields(cls: type) -> list[str]:
    """The fields of dataclass ``cls`` without a default."""
    return [
        f.name
        for f in fields(cls)
        if f.default is MISSING and f.default_factory is MISSING  # type: ignore[misc]
    ]


def table(where: str, raw: Any, known: Any, required: Any = ()) -> dict[str, Any]:
    """``raw`` as a dict with only ``known`` keys and every ``required`` one, or one message."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{where} must be a table, got {shown(raw)}")
    unknown = sorted(set(raw) - set(known))
    if unknown:
        close = [m for k in unknown for m in difflib.get_close_matches(k, known, n=1)]
        hint = f" (did you mean {', '.join(repr(m) for m in close)}?)" if close else ""
        raise ConfigError(
            f"{where} has unknown keys {unknown}{hint}; expected one of {sorted(known)}"
        )
    missing = [k for k in required if k not in raw]
    if missing:
        raise ConfigError(f"{where} is missing required keys {missing}")
    return dict(raw)


def tuples(value: Any, hint: Any) -> Any:
    """TOML's (and JSON's) arrays as the tuples ``hint`` declares; anything else as it is."""
    origin, args = get_origin(hint), get_args(hint)
    if origin in (UnionType, Union):
        for option in args:
            if get_origin(option) is tuple:
                return tuples(value, option)
        return value
    if origin is not tuple or not isinstance(value, list):
        return value
    if args[1:] == (Ellipsis,):
        return tuple(tuples(item, args[0]) for item in value)
    if len(value) != len(args):
        return tuple(value)  # the wrong length: the type check names it
    return tuple(map(tuples, value, args))


def build(cls: type, where: str, raw: Any, optional: tuple[str, ...] = ()) -> Any:
    """An instance of the spec dataclass ``cls`` from a TOML table, keys checked first.

    ``optional`` names fields without a default that a table may leave out (``None`` then).
    """
    hints = field_types(cls)
    raw = table(where, raw, hints, [k for k in required_fields(cls) if k not in optional])
    values = dict.fromkeys(optional) | {k: tuples(v, hints[k]) for k, v in raw.items()}
    return cls(**values)


def entries(where: str, raw: Any, what: str) -> list[Any]:
    """``raw`` if it is a list (an array of tables, e.g. ``[[configs]]``), else one message."""
    if not isinstance(raw, list):
        raise ConfigError(f"{where}: {what} must be an array of tables, got {shown(raw)}")
    return raw


def entry_where(where: str, what: str, raw: Any, key: str, index: int) -> str:
    """``spec 'x', config 'a'``, or by position when the entry has no usable name."""
    name = raw.get(key) if isinstance(raw, dict) else None
    return f"{where}, {what} {label(name) if name is not None else f'number {index + 1}'}"
