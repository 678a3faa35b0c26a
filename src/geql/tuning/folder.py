"""A tuning run's folder: its recorded settings, the per-seed results, and its lock.

Layout::

    <out>/tune.json                         the settings (a rerun must match them) and folder id
    <out>/study.journal                     Optuna's journal (the default storage)
    <out>/results/<params-sha>/seed-<s>.json  one finished (parameters, seed) computation
    <out>/best.toml, report.md, summary.json, history.png, importance.png

Results are keyed by the parameters' hash, not by Optuna's trial number: a trial interrupted by
a kill is re-enqueued under a new number with the same parameters, and finds the seeds it had
finished. Every file here goes through :mod:`geql.atomic`, except the journal, which Optuna
appends to under its own lock (an append-only log that a kill leaves readable).
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from geql.atomic import atomic_write_bytes
from geql.errors import ConfigError

SETTINGS_FILE = "tune.json"
JOURNAL_FILE = "study.journal"
LOCK_FILE = ".lock"


def params_key(overrides: dict[str, Any]) -> str:
    """A short hash naming a set of parameter values (the results' folder)."""
    text = json.dumps(overrides, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def result_path(out: Path, key: str, seed: int) -> Path:
    """Where the result of parameters ``key`` on ``seed`` is kept."""
    return out / "results" / key / f"seed-{seed}.json"


def read_result(out: Path, key: str, seed: int) -> dict[str, Any] | None:
    """A finished computation's record, or ``None`` if there is none (or it is unreadable)."""
    path = result_path(out, key, seed)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("value") is not None else None


def write_result(out: Path, key: str, record: dict[str, Any]) -> None:
    """Keep one finished computation (atomically: a kill leaves it whole or absent)."""
    path = result_path(out, key, int(record["seed"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, json.dumps(record, indent=1).encode())


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON, atomically."""
    atomic_write_bytes(path, (json.dumps(data, indent=2) + "\n").encode())


def recorded_folder(out: Path, settings: dict[str, Any]) -> str | None:
    """The folder's id if ``out`` was tuned already (``None`` if not); reads, never writes.

    A recorded field that differs from ``settings`` is a one-line ConfigError naming it: the
    trials already run measured something else.
    """
    path = out / SETTINGS_FILE
    if not path.exists():
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {out} is a file, not a folder")
        return None
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as error:
        raise ConfigError(f"{path} is not readable JSON ({error})") from None
    old = recorded.get("settings", {})
    for name in sorted(set(old) | set(settings)):
        if old.get(name) != settings.get(name):
            raise ConfigError(
                f"{out} was tuned with other settings: {name} was {old.get(name)!r}, now "
                f"{settings.get(name)!r}; use another --out or the same settings"
            )
    return str(recorded["folder_id"])


def check_settings(out: Path, settings: dict[str, Any]) -> str:
    """The folder's id, after checking a rerun's ``settings`` (:func:`recorded_folder`).

    A new folder is made and records them.
    """
    folder_id = recorded_folder(out, settings)
    if folder_id is not None:
        return folder_id
    out.mkdir(parents=True, exist_ok=True)
    folder_id = uuid.uuid4().hex
    write_json(out / SETTINGS_FILE, {"folder_id": folder_id, "settings": settings})
    return folder_id


def task_costs(records: list[dict[str, Any]]) -> dict[str, Any]:
    """``tasks``, summed wall ``seconds`` and ``cpu_seconds`` of finished computations.

    ``cpu_seconds`` is ``None`` (unknown) if a record predates it.
    """
    cpu = [r.get("cpu_seconds") for r in records]
    return {
        "tasks": len(records),
        "seconds": float(sum(r.get("seconds", 0.0) for r in records)),
        "cpu_seconds": None if None in cpu else float(sum(cpu)),
    }


def all_results(out: Path) -> list[dict[str, Any]]:
    """Every finished computation kept in the folder (unreadable files skipped)."""
    found = []
    for path in sorted((out / "results").glob("*/seed-*.json")):
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and record.get("value") is not None:
            found.append(record)
    return found


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the folder's lock: one driver per folder (a killed one's lock goes with it)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, one driver per folder is then up to the user
        yield
        return
    handle = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"another geql tune is running on {out}") from None
        yield
    finally:
        os.close(handle)
