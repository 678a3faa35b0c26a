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
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from geql.atomic import atomic_write_bytes
from geql.errors import ConfigError, CorruptFileError
from geql.experiments.trials import CORE_COLUMNS

MANIFEST = "manifest.json"
FAILURES = "failures.json"
_META_KEY = b"geql.trial"
_TMP_SUFFIX = ".tmp"


def _write_json(path: Path, data: Any) -> None:
    atomic_write_bytes(path, (json.dumps(data, indent=1, sort_keys=True) + "\n").encode())


def columns_to_table(columns: dict[str, np.ndarray]) -> pa.Table:
    """Arrow table of per-episode columns.

    2-D arrays (episodes, k) become fixed-size lists; object arrays of float arrays (per-step
    values, one array per episode) become variable-size lists.
    """
    arrays = {}
    for name, values in columns.items():
        values = np.asarray(values)
        if values.dtype == object:
            arrays[name] = pa.array(
                [np.asarray(v, dtype=np.float64) for v in values], type=pa.list_(pa.float64())
            )
        elif values.ndim == 1:
            arrays[name] = pa.array(values)
        elif values.ndim == 2:
            flat = pa.array(np.ascontiguousarray(values).reshape(-1))
            arrays[name] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
        else:
            raise ValueError(f"column {name!r} must be 1-D or 2-D, got shape {values.shape}")
    return pa.table(arrays)


def table_to_columns(table: pa.Table) -> dict[str, np.ndarray]:
    """Inverse of :func:`columns_to_table`."""
    columns = {}
    for name in table.column_names:
        chunked = table.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(chunked.type):
            width = chunked.type.list_size
            columns[name] = chunked.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
        elif pa.types.is_list(chunked.type):
            offsets = chunked.offsets.to_numpy()
            flat = chunked.values.to_numpy(zero_copy_only=False).astype(np.float64)
            ragged = np.empty(len(chunked), dtype=object)
            ragged[:] = [flat[offsets[i] : offsets[i + 1]] for i in range(len(chunked))]
            columns[name] = ragged
        else:
            columns[name] = chunked.to_numpy(zero_copy_only=False)
    return columns


class ResultStore:
    """Reads and writes one run folder; see the module docstring for the layout."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)

    @property
    def manifest_path(self) -> Path:
        return self.run_dir / MANIFEST

    def trial_path(self, config: str, trial: int) -> Path:
        """Where trial ``trial`` of ``config`` lives."""
        return self.run_dir / config / f"trial-{trial}.parquet"

    # -- manifest -------------------------------------------------------------------------

    def read_manifest(self) -> dict[str, Any] | None:
        """The manifest, or ``None`` when the folder has none."""
        if not self.manifest_path.exists():
            return None
        try:
            return json.loads(self.manifest_path.read_text())
        except (OSError, ValueError) as error:
            raise CorruptFileError(
                f"{self.manifest_path} is unreadable ({error}); pass --force to move this "
                "results folder aside or --out to use another one"
            ) from error

    def prepare(self, manifest: dict[str, Any], force: bool = False) -> Path | None:
        """Make the folder ready for ``manifest``'s run; returns the backup folder if any.

        A folder whose manifest has another spec hash (or that holds files but no manifest) is
        refused unless ``force``, which renames it to ``<folder>.backup-<time>`` first: old
        results are moved aside, never deleted. With the same hash the manifest is updated
        (trial count raised to the larger of old and new, spec prose and claims refreshed).
        """
        backup = None
        old = None
        # Dot files (the lock, temp files) are bookkeeping, not results.
        if self.run_dir.exists() and any(
            not p.name.startswith(".") for p in self.run_dir.iterdir()
        ):
            try:
                old = self.read_manifest()
            except CorruptFileError:
                if not force:
                    raise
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
        _write_json(self.manifest_path, manifest)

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
        table = columns_to_table(columns)
        identity = {**meta, "config": config, "trial": trial, "columns": table.column_names}
        table = table.replace_schema_metadata({_META_KEY: json.dumps(identity).encode()})
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="none", write_page_checksum=True)
        path = self.trial_path(config, trial)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, sink.getvalue().to_pybytes())
        return path

    def read_trial(
        self, config: str, trial: int, episodes: int, spec_hash: str
    ) -> dict[str, np.ndarray]:
        """One trial's columns; raises :class:`CorruptFileError` unless the file is exactly right.

        Checked: Parquet structure and page CRCs, the identity metadata (spec hash, config,
        trial), the column list, the core columns' presence and dtypes, and one row per episode.
        """
        return self.read_trial_record(config, trial, episodes, spec_hash)[0]

    def read_trial_record(
        self, config: str, trial: int, episodes: int, spec_hash: str
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """A trial's columns and its identity metadata (with the worker's ``environment``)."""
        path = self.trial_path(config, trial)
        try:
            data = path.read_bytes()
            parquet = pq.ParquetFile(pa.BufferReader(data), page_checksum_verification=True)
            table = parquet.read()
            identity = json.loads((table.schema.metadata or {})[_META_KEY])
        except FileNotFoundError:
            raise
        except (OSError, KeyError, ValueError, pa.ArrowException) as error:
            raise CorruptFileError(f"{path}: not a readable trial file ({error})") from error
        problems = []
        if identity.get("spec_hash") != spec_hash:
            problems.append("its spec hash differs from the manifest's")
        if identity.get("config") != config or identity.get("trial") != trial:
            problems.append("it belongs to another config or trial")
        if identity.get("columns") != table.column_names:
            problems.append(f"its columns {table.column_names} differ from its own record")
        if table.num_rows != episodes:
            problems.append(f"it has {table.num_rows} rows, expected {episodes}")
        columns = table_to_columns(table)
        for name, dtype in CORE_COLUMNS.items():
            if name not in columns or columns[name].dtype != dtype:
                problems.append(f"column {name!r} is missing or not {np.dtype(dtype)}")
        if problems:
            raise CorruptFileError(f"{path}: " + "; ".join(problems))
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

    def check_trial(self, config: str, trial: int, episodes: int, spec_hash: str) -> str:
        """``"ok"``, ``"missing"`` or ``"corrupt"`` (a corrupt file is quarantined)."""
        return self.check_trial_record(config, trial, episodes, spec_hash)[0]

    def check_trial_record(
        self, config: str, trial: int, episodes: int, spec_hash: str
    ) -> tuple[str, dict[str, Any] | None]:
        """:meth:`check_trial`'s status and, for a good file, its identity metadata."""
        try:
            _, identity = self.read_trial_record(config, trial, episodes, spec_hash)
        except FileNotFoundError:
            return "missing", None
        except CorruptFileError:
            self.quarantine(config, trial)
            return "corrupt", None
        return "ok", identity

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
        if not path.exists():
            return []
        unreadable = [{"config": "?", "trial": -1, "error": f"{path} is unreadable"}]
        try:
            failures = json.loads(path.read_text())
        except ValueError:
            return unreadable
        if not isinstance(failures, list) or not all(
            isinstance(f, dict) and "config" in f and "trial" in f for f in failures
        ):
            return unreadable
        return failures


def merge_manifests(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """The manifest after re-running with the same hash: the larger trial set, the newer prose."""
    merged = dict(new)
    merged["created"] = old.get("created", new.get("created"))
    if "shared" in old:  # the artefacts every trial of this run uses (their SHA-256)
        merged["shared"] = old["shared"]
    if old.get("trials", 0) > new["trials"]:
        merged["trials"] = old["trials"]
        merged["configs"] = old["configs"]
    return merged


def _mismatch_message(run_dir: Path, old: dict[str, Any] | None, new: dict[str, Any]) -> str:
    if old is None:
        found = "holds files but no manifest"
    else:
        found = (
            f"holds results of spec hash {str(old.get('spec_hash'))[:12]} "
            f"(episodes={old.get('episodes')}), but this run has spec hash "
            f"{new['spec_hash'][:12]} (episodes={new['episodes']})"
        )
    return (
        f"{run_dir} {found}; pass --force to move the old results aside "
        "or --out to write somewhere else"
    )
