"""Writing files so that no reader, and no crash, ever leaves half a file behind."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from geql.errors import ConfigError


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a flushed, fsynced temp file in the same folder.

    ``os.replace`` then swaps it in, so ``path`` holds either the whole old file or the whole new
    one, even if the process is killed mid-write.
    """
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temp path beside ``path`` for a writer that needs a file name (a video encoder).

    It keeps ``path``'s extension, so writers that pick a format by it still do. When the block
    ends normally the temp file is fsynced and swapped in with ``os.replace``; if it raises, the
    temp file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def check_output_path(
    path: str | os.PathLike[str], what: str, extensions: tuple[str, ...] | None = None
) -> Path:
    """``path`` if a file can be written there, else a one-line ConfigError; checked before work.

    Refused: a directory, a folder that does not exist or cannot be written, and (with
    ``extensions``) any other file extension.
    """
    path = Path(path)
    if extensions is not None and path.suffix.lower() not in extensions:
        raise ConfigError(
            f"{what} {path} must end in {' or '.join(extensions)}, got {path.suffix or 'none'!r}"
        )
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a directory; give a file name")
    folder = path.resolve().parent
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"cannot write {what} {path}: {folder} is a file, not a folder")
    if not folder.is_dir():
        raise ConfigError(f"cannot write {what} {path}: its folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ConfigError(f"cannot write {what} {path}: permission denied")
    return path


def atomic_savez(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez`` of ``arrays`` (no pickle) written atomically to ``path``."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())
