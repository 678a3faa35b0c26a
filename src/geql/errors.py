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


class UnsafeFileError(CorruptFileError):
    """A file names code to import or call (an entry point, a module) that geql will not run.

    Raised before anything the file names is imported: a model file's env spec must name what
    is registered in this process; see the trust model in docs/security.md.
    """
