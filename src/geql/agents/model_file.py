"""The model file ``Agent.save`` writes and ``Agent.load`` reads, and rebuilding its agent.

An ``.npz`` archive (no pickle): a JSON ``meta`` entry (format version, config, the env's
identity, the number of features, the episodes learned) and the learned arrays. The agent is
rebuilt through the registry (:mod:`geql.assembly`) from the recorded config, never from code
the file names.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from geql import registry
from geql.agents.history import StepInfoRecorder
from geql.assembly import build_agent, choose, make_env, validated_parameters
from geql.envs.recorded import make_recorded_env
from geql.errors import CorruptFileError, EnvironmentMismatchError, GeqlError
from geql.featurizers import Featurizer, default_featurizer

if TYPE_CHECKING:  # for the annotations only (base.py imports this module)
    from geql.agents.base import Agent

# 2: the env's id and spaces are recorded; fitted state lives in the arrays, not the config.
FORMAT_VERSION = 2


def env_identity(env: gym.Env) -> dict[str, Any]:
    """What a saved agent records about the env it learned on, to refuse another one.

    ``spec`` is the env's Gymnasium spec as JSON (its id, keyword arguments and time limit), so
    that a saved agent can be loaded without naming its env; ``None`` when the env has no spec or
    its arguments are not JSON.
    """
    while isinstance(env, StepInfoRecorder):  # the agent's own recorder, added again on load
        env = env.env
    spec = getattr(env, "spec", None)
    try:
        spec_json = spec.to_json() if spec is not None else None
    except (TypeError, ValueError, AttributeError):
        spec_json = None
    return {
        "id": getattr(spec, "id", None),
        "spec": spec_json,
        "observation_space": str(env.observation_space),
        "action_space": str(env.action_space),
    }


def recorded_env(saved: dict[str, Any], path: Any) -> gym.Env:
    """A fresh copy of the env a saved agent learned on, from what its file records.

    The recorded spec (id, keyword arguments, time limit, Gymnasium wrappers) is data: the env is
    rebuilt from the spec registered under its id, and a file whose spec names other code is
    refused before anything is imported (:mod:`geql.envs.recorded`).
    """
    return make_recorded_env(
        saved.get("spec"), saved.get("id"), f"model file {path}", _OWN_WRAPPERS
    )


# Files written before env_identity skipped the agent's step-info recorder still list it.
_OWN_WRAPPERS = frozenset({f"{StepInfoRecorder.__module__}:{StepInfoRecorder.__name__}"})


def check_same_env(saved: dict[str, Any], env: gym.Env, path: Any) -> None:
    """An EnvironmentMismatchError if ``env`` is not the env the saved agent learned on."""
    here = env_identity(env)
    if saved["id"] is not None and here["id"] is not None and saved["id"] != here["id"]:
        raise EnvironmentMismatchError(
            f"model file {path} was trained on {saved['id']}, not on {here['id']}"
        )
    for key in ("observation_space", "action_space"):
        if saved[key] != here[key]:
            name = key.replace("_", " ")
            raise EnvironmentMismatchError(
                f"model file {path} was trained with the {name} {saved[key]}, "
                f"but this env has {here[key]}"
            )


def read_agent_file(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The metadata and arrays of a saved agent, or a CorruptFileError naming the problem.

    Only numeric and string arrays are read (``allow_pickle=False``): nothing in the file is
    unpickled, imported or called here.
    """
    path = Path(path)
    if path.is_dir():
        raise CorruptFileError(f"model file {path} is a directory, not a model file")
    if not path.is_file():
        raise CorruptFileError(f"model file {path} does not exist")
    try:
        with open(path, "rb") as handle:
            magic = handle.read(4)
    except OSError as error:
        raise CorruptFileError(f"cannot read model file {path}: {error.strerror}") from error
    if magic not in _ZIP_MAGICS:  # a .npy, a text file, a truncated download
        raise CorruptFileError(
            f"model file {path} is corrupt or not a geql model (not an .npz archive)"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        meta = json.loads(str(arrays.pop("meta")))
    except KeyError as error:
        raise CorruptFileError(f"model file {path} has no metadata: not a geql agent") from error
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, RecursionError) as error:
        reason = "nested too deeply" if isinstance(error, RecursionError) else error
        raise CorruptFileError(
            f"model file {path} is corrupt or not a geql agent ({reason})"
        ) from error
    version = meta.get("format_version") if isinstance(meta, dict) else None
    if version != FORMAT_VERSION:
        raise CorruptFileError(
            f"model file {path} has format version {version!r}; this geql reads version "
            f"{FORMAT_VERSION} (retrain, or load it with the geql that wrote it)"
        )
    return meta, arrays


# The first bytes of a zip archive (np.savez's format): a local file header, or an empty archive.
_ZIP_MAGICS = (b"PK\x03\x04", b"PK\x05\x06")


def rebuild_agent(
    path: str | os.PathLike[str],
    env: gym.Env | str | None = None,
    featurizer: Featurizer | None = None,
) -> tuple[Agent, dict[str, np.ndarray], int]:
    """The agent a model file describes, as built before learning, with the file's arrays.

    Returns ``(agent, arrays, episodes_done)``; :meth:`geql.Agent.load` puts the learned arrays
    back. ``env`` (an env or an id) is checked against the recorded one; without it, a fresh copy
    of the recorded env. Malformed metadata is a CorruptFileError, another env an
    EnvironmentMismatchError.
    """
    meta, arrays = read_agent_file(path)
    if not isinstance(meta.get("env"), dict) or not isinstance(meta.get("config"), dict):
        raise CorruptFileError(f"model file {path} has malformed metadata")
    env = recorded_env(meta["env"], path) if env is None else make_env(env)
    try:
        check_same_env(meta["env"], env, path)
        config = dict(meta["config"])
        saved_featurizer: Featurizer | str | None = featurizer
        name = str(arrays.get("featurizer_name", ""))
        if featurizer is None and name in registry.names("featurizer"):
            saved_featurizer = name  # the fixed featurizers are rebuilt from the env's space
        elif featurizer is None and name == "flatten":
            # The space's flattening, even where the env's default is now another featurizer
            # (MinAtar's files from before its default became minatar-coords).
            saved_featurizer = default_featurizer(env.observation_space)
        choice = choose(config["approximator"], config["exploration"], saved_featurizer)
        agent = build_agent(
            env,
            choice,
            validated_parameters(choice, config),
            config,
            np.random.SeedSequence(config["seed_entropy"]),
            saved_featurizer,
            fit=False,
            arrays=arrays,
        )
    except GeqlError:
        raise
    except KeyError as error:
        raise CorruptFileError(f"model file {path} lacks the setting {error}") from error
    except (TypeError, ValueError, IndexError, AttributeError) as error:
        raise CorruptFileError(f"model file {path} has malformed metadata ({error})") from error
    n_features, episodes_done = meta.get("n_features"), meta.get("episodes_done")
    for key, value, least in (("n_features", n_features, 1), ("episodes_done", episodes_done, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise CorruptFileError(
                f"model file {path} has malformed metadata ({key} = {value!r}, "
                f"expected an integer >= {least})"
            )
    if agent.featurizer.n_features != n_features:
        raise EnvironmentMismatchError(
            f"model file {path} was trained on {n_features} features, but this env's "
            f"featurizer gives {agent.featurizer.n_features}"
        )
    return agent, arrays, episodes_done
