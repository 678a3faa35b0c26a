"""A results folder read back for the report: its manifest, spec and verified trials.

The report reads only the folder: the spec (claims and styles included) comes from its
``manifest.json``, every trial file is verified before it is used (a bad one is moved aside as
``*.corrupt`` and counted as missing), and failed or missing trials are listed, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from geql.errors import ConfigError, CorruptFileError, GeqlError
from geql.experiments.provenance import tally
from geql.experiments.specs import ExperimentSpec, spec_from_dict
from geql.experiments.store import MANIFEST, ResultStore, TrialMismatch

# What the report can suggest: it has no options, so the fix is a run (or a backup).
_NO_MANIFEST_HINT = (
    "`geql report` needs the manifest.json that `geql run` writes: restore it, or run the spec "
    "again (`geql run SPEC --force` moves this folder aside and starts over)"
)


@dataclass(frozen=True)
class RunManifest:
    """What the report reads from ``manifest.json`` beside the spec.

    The first four are checked (:func:`load_run`); the last three are only shown, as recorded.
    """

    spec_hash: str
    scale: str
    trials: int
    episodes: int | None  # None: a budget of ``steps`` env steps per trial
    geql_version: str
    root_seed: str
    seeding: str
    steps: int | None = None

    @property
    def budget(self) -> str:
        """Per trial: ``"300 episodes"`` or ``"5,000,000 env steps"``."""
        if self.steps is not None:
            return f"{self.steps:,} env steps"
        return f"{self.episodes} episodes"


@dataclass(frozen=True)
class FailedTrial:
    """A trial that failed after every retry (``failures.json``), as the report shows it."""

    config: str
    trial: str
    attempts: str  # "?" where the record has no count
    error: str


@dataclass
class ConfigResults:
    """The verified trials of one config: their indices and a (trials, episodes) return matrix.

    On a budget of env steps, trials differ in their number of episodes: ``returns`` is then
    empty (trials, 0) and ``ragged`` holds every column as one array per trial.
    """

    name: str
    trials: list[int]
    returns: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    ragged: dict[str, list[np.ndarray]] = field(default_factory=dict)


@dataclass
class LoadedRun:
    """A results folder read back: manifest, spec, per-config results and what is absent."""

    manifest: RunManifest
    spec: ExperimentSpec
    results: dict[str, ConfigResults]
    missing: dict[str, list[int]]
    corrupt: list[str]
    failures: list[FailedTrial]
    # Each software environment the loaded trials were computed under (provenance.describe,
    # or None for trials written before geql recorded it) and how many trials it computed.
    environments: dict[str | None, int] = field(default_factory=dict)
    # Well-formed trial files that do not fit the manifest, left in place and not counted:
    # why (the first reason of each) -> how many; and files of configs or trial indices the
    # manifest does not list. Both usually mean the manifest changed after the trials.
    mismatched: dict[str, int] = field(default_factory=dict)
    unlisted: list[str] = field(default_factory=list)

    def present(self) -> dict[str, ConfigResults]:
        """The configs with at least one verified trial, in the spec's order."""
        return {n: r for n, r in self.results.items() if len(r.trials) > 0}

    def mismatch_warning(self) -> str | None:
        """One line on the trial files that do not fit the manifest, or ``None``."""
        count = sum(self.mismatched.values()) + len(self.unlisted)
        if not count:
            return None
        reasons = [f"{n} because {why}" for why, n in self.mismatched.items()]
        if self.unlisted:
            reasons.append(f"{len(self.unlisted)} of a config or trial index it does not list")
        return (
            f"{count} trial file(s) do not match {MANIFEST} and are not counted "
            f"({'; '.join(reasons)}); was the manifest changed after they were written?"
        )


def _check_manifest(path: Path, manifest: Any) -> RunManifest:
    """The manifest's fields, or a CorruptFileError unless it has the shape the report reads."""

    def count(key: str, most: int) -> bool:
        value = manifest.get(key)
        return isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= most

    by_steps = isinstance(manifest, dict) and manifest.get("steps") is not None
    ok = (
        isinstance(manifest, dict)
        and isinstance(manifest.get("spec"), dict)
        and isinstance(manifest.get("spec_hash"), str)
        and isinstance(manifest.get("scale"), str)
        and count("trials", 1_000_000)
        and (
            count("steps", 10_000_000_000) and manifest.get("episodes") is None
            if by_steps
            else count("episodes", 100_000_000)
        )
    )
    if not ok:
        raise CorruptFileError(f"{path} is not a valid geql manifest")
    return RunManifest(
        manifest["spec_hash"],
        manifest["scale"],
        manifest["trials"],
        manifest["episodes"],
        str(manifest["geql_version"]),
        str(manifest["root_seed"]),
        str(manifest["seeding"]),
        manifest.get("steps"),
    )


def _read_spec(path: Path, manifest: dict[str, Any]) -> ExperimentSpec:
    """The spec a manifest records, checked as a spec file is.

    Component names are looked up in geql's registry, never imported. The env id is only
    printed: the report never makes the env, so an id such as ``"module:Env-v0"`` (which
    ``gym.make`` would import) from a crafted folder runs no code here, while a spec of the
    user's own that registers its env that way still gets its report.
    """
    try:
        return spec_from_dict(manifest["spec"])
    except ConfigError as error:
        raise CorruptFileError(f"{path} holds an invalid spec: {error}") from error


def _failed_trial(record: dict[str, Any]) -> FailedTrial:
    return FailedTrial(
        str(record["config"]),
        str(record["trial"]),
        str(record.get("attempts", "?")),
        str(record.get("error", "")),
    )


@dataclass
class _Tally:
    """What reading the trial files found beside the trials themselves."""

    missing: dict[str, list[int]] = field(default_factory=dict)
    corrupt: list[str] = field(default_factory=list)
    mismatched: dict[str, int] = field(default_factory=dict)
    environments: dict[str | None, int] = field(default_factory=dict)


def _load_config(
    store: ResultStore, name: str, manifest: RunManifest, found: _Tally
) -> ConfigResults:
    """Every promised trial of config ``name`` that reads back verified; the rest tallied."""
    trials, rows, extras = [], [], {}
    for trial in range(manifest.trials):
        try:
            columns, identity = store.read_trial_record(
                name, trial, manifest.episodes, manifest.spec_hash, manifest.steps
            )
        except FileNotFoundError:
            found.missing.setdefault(name, []).append(trial)
            continue
        except TrialMismatch as error:  # not damaged: left in place, counted, warned about
            why = error.problems[0]
            found.mismatched[why] = found.mismatched.get(why, 0) + 1
            found.missing.setdefault(name, []).append(trial)
            continue
        except CorruptFileError:
            found.corrupt.append(str(store.quarantine(name, trial)))
            found.missing.setdefault(name, []).append(trial)
            continue
        trials.append(trial)
        rows.append(columns["return"])
        tally(found.environments, identity.get("environment"))
        for column, values in columns.items():
            if column != "return":  # length and wall_time feed the compute table
                extras.setdefault(column, []).append(values)
    if manifest.episodes is None:  # a step budget: as many episodes as each trial took
        ragged = {"return": rows} | {k: v for k, v in extras.items() if len(v) == len(rows)}
        return ConfigResults(name, trials, np.zeros((len(rows), 0)), {}, ragged)
    returns = np.stack(rows) if rows else np.zeros((0, manifest.episodes))
    stacked = {k: np.stack(v) for k, v in extras.items() if len(v) == len(rows)}
    return ConfigResults(name, trials, returns, stacked)


def load_run(run_dir: str | Path) -> LoadedRun:
    """Read and verify every trial the manifest promises."""
    store = ResultStore(run_dir)
    if not store.run_dir.is_dir():
        raise GeqlError(f"{store.run_dir} is not a results folder")
    try:
        raw = store.read_manifest()
    except CorruptFileError as error:
        raise CorruptFileError(f"{error}; {_NO_MANIFEST_HINT}") from error
    if raw is None:
        raise CorruptFileError(
            f"{store.manifest_path} is missing: not a results folder; {_NO_MANIFEST_HINT}"
        )
    manifest = _check_manifest(store.manifest_path, raw)
    spec = _read_spec(store.manifest_path, raw)
    found = _Tally()
    results = {c.name: _load_config(store, c.name, manifest, found) for c in spec.configs}
    failures = [_failed_trial(record) for record in store.read_failures()]
    listed = {store.trial_path(c.name, t) for c in spec.configs for t in range(manifest.trials)}
    unlisted = [str(p) for p in store.trial_files() if p not in listed]
    return LoadedRun(
        manifest,
        spec,
        results,
        found.missing,
        found.corrupt,
        failures,
        found.environments,
        found.mismatched,
        unlisted,
    )
