"""Errors that the CLI reports as one line (exit code 2) instead of a traceback."""

from __future__ import annotations


class GeqlError(Exception):
    """A user-facing problem: a wrong name, an unfit env, a corrupt file, a bad config."""


class ConfigError(GeqlError, ValueError):
    """A hyperparameter, spec or option is invalid."""


class EnvironmentMismatchError(GeqlError, ValueError):
    """An environment's spaces do not fit what the agent or featurizer needs."""


class CorruptFileError(GeqlError, OSError):
    """A model or results file is missing, truncated or not what it claims to be."""
