"""Writing files so that no reader, and no crash, ever leaves half a file behind."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a flushed, fsynced temp file in the same folder.

    ``os.replace`` then swaps it in, so ``path`` holds either the whole old file or the whole new
    one, even if the process is killed mid-write.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_savez(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez`` of ``arrays`` (no pickle) written atomically to ``path``."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())
