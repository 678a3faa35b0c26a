"""The results store: one Parquet file per (config, trial), a manifest, nothing else to trust.

Layout of a run folder (``results/<spec>`` at paper scale, ``results/<spec>-quick`` at quick)::

    manifest.json                    spec (full), spec hash, version, root seed, spawn keys
    <config>/trial-<index>.parquet   one row per episode: return, length, wall_time, extras
    failures.json                    trials that failed after all retries (absent when none)
    report.md, *.png                 written by ``geql report``

Every file is written atomically: a temp file in the same folder, flushed and fsynced, then
``os.replace``-d over the final name, so a reader (or a run killed with ``kill -9``) sees either
the whole old file or the whole new one. A trial file carries its own identity (spec hash,
config, trial index, column list) in the Parquet key-value metadata and CRC page checksums, so a
truncated, corrupt or foreign file is detected, moved aside as ``*.corrupt`` and never read as
data. The metadata also names the software and processor of the worker that computed the trial
(``environment``, see :mod:`geql.experiments.provenance`); it is a record, not part of the
identity, so a run resumed after an upgrade keeps its trials and its report says so.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import stat
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from geql.atomic import atomic_write_bytes
from geql.errors import ConfigError, CorruptFileError
from geql.experiments.trial_files import decode_trial, encode_trial

MANIFEST = "manifest.json"
FAILURES = "failures.json"
_TMP_SUFFIX = ".tmp"


def _json_bytes(data: Any) -> bytes:
    return (json.dumps(data, indent=1, sort_keys=True) + "\n").encode()


def _write_json(path: Path, data: Any) -> None:
    atomic_write_bytes(path, _json_bytes(data))


def read_regular_file(path: Path) -> bytes:
    """The bytes of ``path``, or a CorruptFileError unless it is a regular file.

    A results folder may come from anyone: a FIFO or a link to ``/dev/zero`` in place of a
    trial file would block or exhaust memory, so the file is opened without blocking and
    checked before it is read. ``FileNotFoundError`` passes through (a missing file is news,
    not damage).
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise CorruptFileError(f"{path} is not a regular file")
        return handle.read()


def _load_json(path: Path) -> Any:
    """JSON from ``path``; any damage (bad UTF-8, bad syntax, absurd nesting) is one line."""
    try:
        return json.loads(read_regular_file(path))
    except FileNotFoundError:
        raise
    except CorruptFileError:
        raise
    except (OSError, ValueError, RecursionError) as error:
        raise CorruptFileError(f"{path} is unreadable ({error})") from error


class TrialMismatch(CorruptFileError):
    """A well-formed trial file that belongs to another manifest (spec hash, episodes, index).

    The report counts these apart from damaged files: they usually mean the manifest was
    changed after the trials were written, and they are left where they are.
    """

    def __init__(self, path: Path, problems: list[str]) -> None:
        super().__init__(f"{path}: " + "; ".join(problems))
        self.problems = problems


class ResultStore:
    """Reads and writes one run folder; see the module docstring for the layout."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        # The manifest this store last wrote (bytes, and the file's identity on disk), so a run
        # notices when someone deletes or edits it under the run and puts it back.
        self._manifest_bytes: bytes | None = None
        self._manifest_stat: tuple[int, int, int, int] | None = None

    @property
    def manifest_path(self) -> Path:
        return self.run_dir / MANIFEST

    def trial_path(self, config: str, trial: int) -> Path:
        """Where trial ``trial`` of ``config`` lives."""
        return self.run_dir / config / f"trial-{trial}.parquet"

    # -- manifest -------------------------------------------------------------------------

    def read_manifest(self) -> dict[str, Any] | None:
        """The manifest, or ``None`` when the folder has none.

        A CorruptFileError if it is unreadable or not a JSON object with a string spec hash;
        the caller adds what the user can do about it (``run`` and ``report`` differ).
        """
        try:
            manifest = _load_json(self.manifest_path)
        except FileNotFoundError:
            return None
        if not isinstance(manifest, dict) or not isinstance(manifest.get("spec_hash"), str):
            raise CorruptFileError(f"{self.manifest_path} is not a geql manifest")
        return manifest

    def prepare(self, manifest: dict[str, Any], force: bool = False) -> Path | None:
        """Make the folder ready for ``manifest``'s run; returns the backup folder if any.

        A folder whose manifest has another spec hash (or that holds files but no manifest) is
        refused unless ``force``, which renames it to ``<folder>.backup-<time>`` first: old
        results are moved aside, never deleted. With the same hash the manifest is updated
        (trial count raised to the larger of old and new, spec prose and claims refreshed).
        """
        backup = None
        old = None
        if self.run_dir.exists() and not self.run_dir.is_dir():
            raise ConfigError(f"{self.run_dir} is a file, not a results folder; use another --out")
        # Dot files (the lock, temp files) are bookkeeping, not results.
        if self.run_dir.exists() and any(
            not p.name.startswith(".") for p in self.run_dir.iterdir()
        ):
            try:
                old = self.read_manifest()
            except CorruptFileError as error:
                if not force:
                    raise CorruptFileError(
                        f"{error}; pass --force to move this results folder aside "
                        "or --out to use another one"
                    ) from error
            same = old is not None and old.get("spec_hash") == manifest["spec_hash"]
            if not same:
                if not force:
                    raise ConfigError(_mismatch_message(self.run_dir, old, manifest))
                backup = self._move_aside()
                old = None
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if old is not None:
            manifest = merge_manifests(old, manifest)
        self.write_manifest(manifest)
        return backup

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        """Write ``manifest`` atomically and remember it for :meth:`restore_manifest`."""
        data = _json_bytes(manifest)
        atomic_write_bytes(self.manifest_path, data)
        self._manifest_bytes = data
        self._manifest_stat = self._stat_manifest()

    def _stat_manifest(self) -> tuple[int, int, int, int] | None:
        try:
            info = os.stat(self.manifest_path)
        except OSError:
            return None
        return (info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns)

    def restore_manifest(self) -> str | None:
        """Put back the manifest this store wrote if it was deleted or changed since.

        Cheap when nothing happened (one ``stat``), so a run calls it after every trial it
        stores: a folder whose manifest vanished mid-run would be refused by the next run and
        by the report. Returns what happened (``"deleted"`` or ``"changed"``), or ``None``.
        """
        if self._manifest_bytes is None:
            return None
        now = self._stat_manifest()
        if now is not None and now == self._manifest_stat:
            return None
        try:
            current = read_regular_file(self.manifest_path)
        except FileNotFoundError:
            current, what = None, "deleted"
        except OSError:  # replaced by a folder, a FIFO, an unreadable file: not ours
            current, what = None, "changed"
        else:
            what = "changed"
        if current == self._manifest_bytes:  # touched, not changed
            self._manifest_stat = now
            return None
        if self.manifest_path.is_dir() and not self.manifest_path.is_symlink():
            self._move_manifest_folder_aside()
        atomic_write_bytes(self.manifest_path, self._manifest_bytes)
        self._manifest_stat = self._stat_manifest()
        return what

    def _move_manifest_folder_aside(self) -> None:
        target = self.manifest_path.with_name(f"{MANIFEST}.not-a-manifest")
        counter = 1
        while target.exists():
            target = self.manifest_path.with_name(f"{MANIFEST}.not-a-manifest-{counter}")
            counter += 1
        os.replace(self.manifest_path, target)

    def _move_aside(self) -> Path:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        target = self.run_dir.with_name(f"{self.run_dir.name}.backup-{stamp}")
        counter = 1
        while target.exists():
            target = self.run_dir.with_name(f"{self.run_dir.name}.backup-{stamp}-{counter}")
            counter += 1
        shutil.move(str(self.run_dir), str(target))
        return target

    @property
    def lock_path(self) -> Path:
        """The writer lock: beside the folder, so moving the folder aside keeps it held."""
        return self.run_dir.parent / f".{self.run_dir.name}.lock"

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder's writer lock, so two runs never fill the same folder at once.

        An ``flock`` on :attr:`lock_path`: the kernel drops it when the holder dies, even by
        ``kill -9``, so a killed run never leaves a stale lock behind. A run takes it before it
        looks at the folder, so ``--force`` never moves aside a folder another run is filling.
        """
        self.run_dir.parent.mkdir(parents=True, exist_ok=True)
        with open(self.lock_path, "w") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError as error:
                raise ConfigError(
                    f"another geql run is writing to {self.run_dir}; wait for it or use --out"
                ) from error
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    # -- trials ---------------------------------------------------------------------------

    def write_trial(
        self, config: str, trial: int, columns: dict[str, np.ndarray], meta: dict[str, Any]
    ) -> Path:
        """Atomically store one trial's per-episode columns with its identity ``meta``."""
        data = encode_trial(columns, {**meta, "config": config, "trial": trial})
        path = self.trial_path(config, trial)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, data)
        return path

    def read_trial(
        self,
        config: str,
        trial: int,
        episodes: int | None,
        spec_hash: str,
        steps: int | None = None,
    ) -> dict[str, np.ndarray]:
        """One trial's columns; raises :class:`CorruptFileError` unless the file is exactly right.

        Checked: Parquet structure and page CRCs, the identity metadata (spec hash, config,
        trial), the column list, the core columns' presence and dtypes, and one row per episode.
        On a budget of ``steps`` env steps (``episodes`` None) a trial has as many rows as its
        episodes, at least one, and the record of the budget it ran.
        """
        return self.read_trial_record(config, trial, episodes, spec_hash, steps)[0]

    def read_trial_record(
        self,
        config: str,
        trial: int,
        episodes: int | None,
        spec_hash: str,
        steps: int | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """A trial's columns and its identity metadata (with the worker's ``environment``)."""
        path = self.trial_path(config, trial)
        try:
            data = read_regular_file(path)
        except (FileNotFoundError, CorruptFileError):
            raise
        except OSError as error:  # a folder, a loop of links, no permission: not a trial file
            raise CorruptFileError(f"{path}: not a readable trial file ({error})") from error
        columns, identity = decode_trial(path, data)
        problems = []
        if identity.get("spec_hash") != spec_hash:
            problems.append("its spec hash differs from the manifest's")
        if identity.get("config") != config or identity.get("trial") != trial:
            problems.append("it belongs to another config or trial")
        rows = len(columns["return"])
        if episodes is not None and rows != episodes:
            problems.append(f"it has {rows} rows, expected {episodes}")
        if episodes is None and rows < 1:
            problems.append("it has no rows")
        if identity.get("steps") != steps:
            problems.append(f"it ran a budget of {identity.get('steps')} steps, not {steps}")
        if problems:
            raise TrialMismatch(path, problems)
        return columns, identity

    def quarantine(self, config: str, trial: int) -> Path:
        """Move a bad trial file aside as ``*.corrupt`` (numbered if one exists) and say where."""
        path = self.trial_path(config, trial)
        target = path.with_name(path.name + ".corrupt")
        counter = 1
        while target.exists():
            target = path.with_name(f"{path.name}.{counter}.corrupt")
            counter += 1
        os.replace(path, target)
        return target

    def check_trial(
        self,
        config: str,
        trial: int,
        episodes: int | None,
        spec_hash: str,
        steps: int | None = None,
    ) -> str:
        """``"ok"``, ``"missing"`` or ``"corrupt"`` (a corrupt file is quarantined)."""
        return self.check_trial_record(config, trial, episodes, spec_hash, steps)[0]

    def check_trial_record(
        self,
        config: str,
        trial: int,
        episodes: int | None,
        spec_hash: str,
        steps: int | None = None,
    ) -> tuple[str, dict[str, Any] | None]:
        """:meth:`check_trial`'s status and, for a good file, its identity metadata."""
        try:
            _, identity = self.read_trial_record(config, trial, episodes, spec_hash, steps)
        except FileNotFoundError:
            return "missing", None
        except CorruptFileError:
            self.quarantine(config, trial)
            return "corrupt", None
        return "ok", identity

    def trial_files(self) -> list[Path]:
        """Every ``<config>/trial-<n>.parquet`` in the folder, whatever the manifest says."""
        if not self.run_dir.is_dir():
            return []
        return sorted(self.run_dir.glob("*/trial-*.parquet"))

    def remove_temp_files(self) -> int:
        """Delete temp files left by a killed writer (never a finished file); returns how many."""
        removed = 0
        if not self.run_dir.exists():
            return 0
        for folder in [self.run_dir, *(p for p in self.run_dir.iterdir() if p.is_dir())]:
            for path in folder.glob(f".*{_TMP_SUFFIX}"):
                path.unlink(missing_ok=True)
                removed += 1
        return removed

    # -- failures -------------------------------------------------------------------------

    def write_failures(self, failures: list[dict[str, Any]]) -> None:
        """Record trials that failed for good; an empty list removes the record."""
        path = self.run_dir / FAILURES
        if failures:
            _write_json(path, failures)
        elif path.exists():
            path.unlink()

    def read_failures(self) -> list[dict[str, Any]]:
        path = self.run_dir / FAILURES
        unreadable = [{"config": "?", "trial": -1, "error": f"{path} is unreadable"}]
        try:
            failures = _load_json(path)
        except FileNotFoundError:
            return []
        except CorruptFileError:
            return unreadable
        if not isinstance(failures, list) or not all(
            isinstance(f, dict) and "config" in f and "trial" in f for f in failures
        ):
            return unreadable
        return failures


def merge_manifests(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """The manifest after re-running with the same hash: the larger trial set, the newer prose."""
    merged = dict(new)
    if isinstance(old.get("created"), str):
        merged["created"] = old["created"]
    shared = old.get("shared")  # the artefacts every trial of this run uses (their SHA-256)
    if isinstance(shared, dict) and all(isinstance(v, str) for v in shared.values()):
        merged["shared"] = shared
    trials = old.get("trials")
    if (
        isinstance(trials, int)
        and not isinstance(trials, bool)
        and trials > new["trials"]
        and isinstance(old.get("configs"), list)
    ):
        merged["trials"] = trials
        merged["configs"] = old["configs"]
    return merged


def _budget(manifest: dict[str, Any]) -> str:
    if manifest.get("steps") is not None:
        return f"steps={manifest.get('steps')}"
    return f"episodes={manifest.get('episodes')}"


def _mismatch_message(run_dir: Path, old: dict[str, Any] | None, new: dict[str, Any]) -> str:
    if old is None:
        found = "holds files but no manifest"
    else:
        found = (
            f"holds results of spec hash {str(old.get('spec_hash'))[:12]} "
            f"({_budget(old)}), but this run has spec hash "
            f"{new['spec_hash'][:12]} ({_budget(new)})"
        )
    return (
        f"{run_dir} {found}; pass --force to move the old results aside "
        "or --out to write somewhere else"
    )
