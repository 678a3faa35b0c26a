"""A writable place for numba's on-disk cache, so a read-only install still starts.

geql's kernels are compiled with ``cache=True``. numba writes the cache next to the source
(``__pycache__``) or else under the user's cache folder, and raises at import ("no locator
available") when neither is writable: a read-only source tree with a read-only or missing home.
Before numba is imported, :func:`ensure_cache_dir` then points ``NUMBA_CACHE_DIR`` at a private
folder under the temporary directory. A ``NUMBA_CACHE_DIR`` the user set is left alone.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, MutableMapping
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def _writable(path: Path) -> bool:
    """Whether ``path`` can be written, or created inside its nearest existing parent."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate.is_dir() and os.access(candidate, os.W_OK | os.X_OK)
    return False


def ensure_cache_dir(
    environ: MutableMapping[str, str] = os.environ,
    package_dir: Path = PACKAGE_DIR,
    writable: Callable[[Path], bool] = _writable,
) -> str | None:
    """Set ``NUMBA_CACHE_DIR`` if numba would find nowhere to write; return what was set."""
    if environ.get("NUMBA_CACHE_DIR"):
        return None
    if writable(package_dir / "__pycache__"):
        return None
    home = environ.get("HOME")
    xdg = environ.get("XDG_CACHE_HOME") or (str(Path(home) / ".cache") if home else None)
    if xdg and writable(Path(xdg) / "numba"):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    fallback = Path(tempfile.gettempdir()) / f"geql-numba-cache-{uid}"
    try:
        fallback.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError:
        return None  # nothing writable at all: numba will say so itself
    environ["NUMBA_CACHE_DIR"] = str(fallback)
    return str(fallback)
