"""Writing files so that no reader, and no crash, ever leaves half a file behind.

Every writer goes through :func:`atomic_path` (or the helpers on it), and every output the user
names is checked with :func:`check_output_path` before any work starts, so a path that cannot
be written is one line naming the user's path, never the temp file beside it, and never after
an hour of training.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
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


def _separators() -> tuple[str, ...]:
    return (os.sep,) + ((os.altsep,) if os.altsep else ())


def _refuse_folder_name(path: str | os.PathLike[str], what: str) -> None:
    """A ConfigError for an empty path and for ``newdir/`` that is no folder.

    ``Path`` drops the trailing slash, so without this a file named ``newdir`` would be written.
    """
    raw = os.fspath(path)
    if raw == "":
        raise ConfigError(f"{what} needs a file name, got an empty one")
    if raw.endswith(_separators()) and not Path(raw).is_dir():
        folder = Path(raw)
        state = "is a file" if folder.exists() else "does not exist"
        raise ConfigError(
            f"{what} {raw} ends in {raw[-1]!r}, a folder's name, but {folder} {state}; "
            "give a file name"
        )


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temp path beside ``path`` for a writer that needs a file name (a video encoder).

    It keeps ``path``'s extension, so writers that pick a format by it still do. When the block
    ends normally the temp file is fsynced and swapped in with ``os.replace``; if it raises, the
    temp file is removed and ``path`` is left as it was.

    A symlink is written through: the temp file sits beside the file the link points to and
    replaces it, so the link stays a link (replacing the link itself would cut it off from its
    target). An ``OSError`` about the temp file is raised again naming ``path``: the temp name is
    ours, not something the user gave or can find.
    """
    _refuse_folder_name(path, "file")
    target = Path(os.path.realpath(path))
    tmp = target.with_name(f".{target.stem}.{os.getpid()}.tmp{target.suffix}")
    try:
        yield tmp
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except OSError as error:
        named = {os.fspath(n) for n in (error.filename, error.filename2) if _is_path(n)}
        if str(tmp) not in named:
            raise
        # OSError(errno, ...) builds the matching subclass (PermissionError, ...).
        raise OSError(error.errno, error.strerror, os.fspath(path)) from error
    finally:
        if tmp.exists():
            tmp.unlink()


def _is_path(name: object) -> bool:
    return isinstance(name, str | os.PathLike)


def check_output_path(
    path: str | os.PathLike[str], what: str, extensions: tuple[str, ...] | None = None
) -> Path:
    """``path`` if a file can be written there, else a one-line ConfigError; checked before work.

    Refused: an empty path, a directory, a name ending in a separator (``newdir/``) that is not
    an existing folder, a folder that does not exist or cannot be written, a read-only file, and
    (with ``extensions``) any other file extension. A symlink is judged by the file it points
    to, which is where :func:`atomic_path` writes.

    Parameters
    ----------
    path
        The path the user gave.
    what
        How the user named it (``"--save"``, ``"model file"``), for the message.
    extensions
        The accepted suffixes, lower case with the dot (``(".png", ".jpg")``).

    Returns
    -------
    Path
        ``path`` as a ``Path`` (not resolved: messages keep naming the user's path).
    """
    _refuse_folder_name(path, what)
    path = Path(path)
    if extensions is not None and path.suffix.lower() not in extensions:
        raise ConfigError(
            f"{what} {path} must end in {' or '.join(extensions)}, got {path.suffix or 'none'!r}"
        )
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a directory; give a file name")
    # The folder as the user wrote it, so the messages name their own path; a symlink's target
    # folder, which is where the file goes.
    folder = Path(os.path.realpath(path)).parent if path.is_symlink() else path.parent
    blocker = folder
    while not blocker.exists() and blocker != blocker.parent:
        blocker = blocker.parent
    if not blocker.is_dir():
        raise ConfigError(f"cannot write {what} {path}: {blocker} is a file, not a folder")
    if blocker != folder:
        raise ConfigError(f"cannot write {what} {path}: its folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ConfigError(f"cannot write {what} {path}: permission denied")
    return path


def check_distinct_outputs(
    files: Mapping[str, str | os.PathLike[str] | None],
    folders: Mapping[str, str | os.PathLike[str] | None] | None = None,
) -> None:
    """A ConfigError if two outputs would land on one file, or a folder output on a file output.

    Paths are compared resolved (``./a.npz`` and ``a.npz``, a symlink and its target, are one
    file), so the later write cannot silently replace the earlier one.

    Parameters
    ----------
    files
        Option name -> file path (``None``: not given).
    folders
        Option name -> a folder the run creates things under (``--tensorboard``); it may not be
        one of ``files`` or lie under one.
    """
    given = {name: Path(os.path.realpath(p)) for name, p in files.items() if p is not None}
    seen: dict[Path, str] = {}
    for name, resolved in given.items():
        if resolved in seen:
            other = seen[resolved]
            raise ConfigError(
                f"{other} {files[other]} and {name} {files[name]} are the same file: one would "
                "overwrite the other; give each its own path"
            )
        seen[resolved] = name
    for name, folder in (folders or {}).items():
        if folder is None:
            continue
        resolved = Path(os.path.realpath(folder))
        for file_name, file_path in given.items():
            if resolved == file_path or file_path in resolved.parents:
                raise ConfigError(
                    f"{name} {folder} would be made where {file_name} {files[file_name]} is "
                    "written; give it another folder"
                )


def atomic_savez(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez`` of ``arrays`` (no pickle) written atomically to ``path``."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())
