"""Rebuilding the env a saved model records, from data only: a model file never names code.

A model file stores its env's Gymnasium spec as JSON. Gymnasium's ``gym.make(EnvSpec)`` would
import and call whatever entry points that JSON names (the env's, its wrappers'), so a crafted
file could run any function on load. Here the stored spec is read as data and checked against
what is registered in this process before anything is imported or called:

- the id must be registered (by Gymnasium, geql, or a package the user imported) and may not be
  Gymnasium's ``"module:Env-v0"`` form, which imports ``module``;
- the entry points must be the registered ones; the env is built from the *registered* spec;
- each keyword argument must be one the registered constructor takes (or one the registration
  sets); its value is plain JSON data;
- wrappers may only be Gymnasium's own (``gymnasium.wrappers``), with arguments they take;
- fields this module does not know (a later Gymnasium's) are ignored: they are never used.

Anything else is refused with one line that names the field; the caller can always pass the env
itself. See the trust model in the docs (docs/security.md).
"""

from __future__ import annotations

import dataclasses
import inspect
import json
from collections.abc import Callable
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec, WrapperSpec

import geql.envs  # noqa: F401  (registers the geql/ ids, so that they count as registered)
from geql.envs.registration import register_on_demand
from geql.errors import CorruptFileError, EnvironmentMismatchError, UnsafeFileError

# The stored spec's fields that are metadata only (never imported or called): checked for type.
_METADATA_TYPES: dict[str, tuple[type, ...]] = {
    "reward_threshold": (int, float, type(None)),
    "nondeterministic": (bool,),
    "order_enforce": (bool,),
    "disable_env_checker": (bool,),
}


def make_recorded_env(
    spec_json: Any, env_id: Any, where: str, own_wrappers: frozenset[str] = frozenset()
) -> gym.Env:
    """The env a model file records, rebuilt from the registry; nothing the file names is run.

    Parameters
    ----------
    spec_json
        The stored ``EnvSpec.to_json()`` string, or ``None`` for a file that records only an id.
    env_id
        The stored env id (``None`` if the file records none).
    where
        What to call the file in messages, e.g. ``"model file evil.npz"``.
    own_wrappers
        Entry points of wrappers the caller puts on the env itself (the agent's step-info
        recorder): dropped from the stored list rather than applied or refused.

    Returns
    -------
    gymnasium.Env
        A fresh env made by ``gym.make`` from the registered spec with the checked arguments.

    Raises
    ------
    UnsafeFileError
        The file names code (an entry point, a module to import, a wrapper) that differs from
        what is registered here.
    EnvironmentMismatchError
        The env id is not registered here, or the env cannot be made.
    CorruptFileError
        The stored spec is not well-formed data.
    """
    if spec_json is None and env_id is None:
        raise EnvironmentMismatchError(
            f"{where} does not record the env it was trained on; pass the env"
        )
    stored = _parse(spec_json, where) if spec_json is not None else {"id": env_id}
    if env_id is not None and stored.get("id") != env_id:
        raise CorruptFileError(f"{where} records two env ids, {env_id!r} and {stored.get('id')!r}")
    registered = _registered_spec(stored.get("id"), where)
    spec = _checked_spec(stored, registered, where, own_wrappers)
    try:
        return gym.make(spec)
    except Exception as error:  # the registered env's own failure: a missing package, a bad value
        raise EnvironmentMismatchError(
            f"cannot make the env {where} was trained on ({registered.id}): {error}; pass the env"
        ) from error


def _parse(spec_json: Any, where: str) -> dict[str, Any]:
    if not isinstance(spec_json, str):
        raise CorruptFileError(f"{where}: the stored env spec is not JSON text")
    try:
        stored = json.loads(spec_json)
    except (ValueError, RecursionError) as error:
        raise CorruptFileError(f"{where}: the stored env spec is not valid JSON") from error
    if not isinstance(stored, dict):
        raise CorruptFileError(f"{where}: the stored env spec is not a JSON object")
    return stored


def _registered_spec(env_id: Any, where: str) -> EnvSpec:
    if not isinstance(env_id, str) or not env_id:
        raise CorruptFileError(f"{where}: the stored env id is not a name ({env_id!r})")
    if ":" in env_id:
        raise UnsafeFileError(
            f"{where}: env id {env_id!r} names a module to import; a model file may only name a "
            "registered env id (import the package that registers it, or pass the env)"
        )
    register_on_demand(env_id)  # geql's own table (MinAtar's ids), never the file's spec
    registered = gym.registry.get(env_id)
    if registered is None:
        raise EnvironmentMismatchError(
            f"{where} was trained on {env_id!r}, which is not registered here; import the "
            "package that registers it, or pass the env"
        )
    return registered


def _entry_point_name(entry_point: Any) -> Any:
    """A registered entry point as the string ``to_json`` writes (callables by their name)."""
    if entry_point is None or isinstance(entry_point, str):
        return entry_point
    return f"{getattr(entry_point, '__module__', '')}:{getattr(entry_point, '__qualname__', '')}"


def _checked_spec(
    stored: dict[str, Any], registered: EnvSpec, where: str, own_wrappers: frozenset[str]
) -> EnvSpec:
    for field in ("entry_point", "vector_entry_point"):
        expected = _entry_point_name(getattr(registered, field))
        if field in stored and stored[field] != expected:
            raise UnsafeFileError(
                f"{where}: the stored env spec's {field} {stored[field]!r} is not the one "
                f"registered for {registered.id} ({expected!r}); pass the env to choose it yourself"
            )
    for field, types in _METADATA_TYPES.items():
        if field in stored and (not isinstance(stored[field], types)):
            raise CorruptFileError(f"{where}: the stored env spec's {field} is {stored[field]!r}")
    steps = stored.get("max_episode_steps", registered.max_episode_steps)
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise CorruptFileError(f"{where}: the stored env spec's max_episode_steps is {steps!r}")
    kwargs = stored.get("kwargs", {})
    if not isinstance(kwargs, dict):
        raise CorruptFileError(f"{where}: the stored env spec's kwargs is not a table")
    if registered.entry_point is None:
        raise EnvironmentMismatchError(f"{registered.id} is registered without an entry point")
    creator = (
        registered.entry_point
        if callable(registered.entry_point)
        else _load_registered(registered.entry_point, registered.id, where)
    )
    _check_arguments(kwargs, creator, set(registered.kwargs), f"{where}: env {registered.id}")
    wrappers = stored.get("additional_wrappers", [])
    if not isinstance(wrappers, list):
        raise CorruptFileError(f"{where}: the stored env spec's additional_wrappers is not a list")
    return dataclasses.replace(
        registered,
        kwargs=dict(kwargs),
        max_episode_steps=steps,
        order_enforce=stored.get("order_enforce", registered.order_enforce),
        disable_env_checker=stored.get("disable_env_checker", registered.disable_env_checker),
        additional_wrappers=tuple(
            _checked_wrapper(raw, f"{where}: additional_wrappers[{i}]")
            for i, raw in enumerate(wrappers)
            if not (isinstance(raw, dict) and raw.get("entry_point") in own_wrappers)
        ),
    )


def _load_registered(entry_point: str, env_id: str, where: str) -> Callable[..., Any]:
    """The registered creator: code registered in this process, not named by the file."""
    from gymnasium.envs.registration import load_env_creator

    try:
        return load_env_creator(entry_point)
    except Exception as error:  # the registered package is missing (Box2D for LunarLander, ...)
        raise EnvironmentMismatchError(
            f"cannot make the env {where} was trained on ({env_id}): {error}; pass the env"
        ) from error


def _check_arguments(
    kwargs: dict[str, Any], target: Callable[..., Any], allowed: set[str], where: str
) -> None:
    """Each keyword must be a named parameter of ``target`` (or in ``allowed``)."""
    try:
        parameters = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: only what is allowed
        parameters = ()
    named = {
        p.name
        for p in parameters
        if p.name not in ("self", "env")
        and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    }
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    for key in kwargs:
        if not isinstance(key, str) or key == "env":
            raise CorruptFileError(f"{where} has the keyword argument {key!r}")
        if key not in named | allowed and not takes_any:
            raise UnsafeFileError(
                f"{where} has the keyword argument {key!r}, which its constructor does not take"
            )


def _gymnasium_wrappers() -> dict[str, type]:
    """Gymnasium's own wrapper classes by the entry point ``to_json`` writes for them."""
    import gymnasium.wrappers as wrappers

    found: dict[str, type] = {}
    for name in wrappers.__all__:
        try:
            cls = getattr(wrappers, name)
        except Exception:  # noqa: S112 - a lazily imported wrapper whose extra is missing
            continue
        if isinstance(cls, type) and issubclass(cls, gym.Wrapper):
            found[f"{cls.__module__}:{cls.__name__}"] = cls
    return found


def _checked_wrapper(raw: Any, where: str) -> WrapperSpec:
    if not isinstance(raw, dict) or set(raw) != {"name", "entry_point", "kwargs"}:
        raise CorruptFileError(f"{where} is not a wrapper spec (name, entry_point, kwargs)")
    entry_point, kwargs = raw["entry_point"], raw["kwargs"]
    cls = _gymnasium_wrappers().get(entry_point) if isinstance(entry_point, str) else None
    if cls is None:
        raise UnsafeFileError(
            f"{where} names the wrapper {entry_point!r}; a model file may only name "
            "Gymnasium's own wrappers (pass the env, wrapped as you want it)"
        )
    if kwargs is None:
        raise EnvironmentMismatchError(
            f"{where}: the wrapper {cls.__name__} did not record its arguments; pass the env"
        )
    if not isinstance(kwargs, dict):
        raise CorruptFileError(f"{where}: the wrapper's kwargs is not a table")
    _check_arguments(kwargs, cls.__init__, set(), f"{where} ({cls.__name__})")
    return WrapperSpec(name=cls.__name__, entry_point=entry_point, kwargs=dict(kwargs))
