"""Small keyed caches in the user's cache folder: where they live, what identifies a file, how old entries go."""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

__all__ = ["cache_folder", "digest", "file_identity", "layer_identity", "prune", "switched_on",
           "touch"]


def cache_folder(name: str) -> Path:
    """$XDG_CACHE_HOME/diviseme/NAME (~/.cache when it is not set)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "diviseme" / name


def switched_on(variable: str) -> bool:
    """Whether the cache the environment ``variable`` names is on (it is unless set to 0, off,
    no or false)."""
    return os.environ.get(variable, "1").strip().lower() not in ("0", "off", "no", "false")


def file_identity(path: str | os.PathLike) -> str | None:
    """'real path, size, modification time' of a file, or None when it cannot be stat'ed."""
    try:
        real = os.path.realpath(path)
        st = os.stat(real)
    except (OSError, ValueError):
        return None
    return f"{real} {st.st_size} {st.st_mtime_ns}"


def layer_identity(layer) -> str | None:
    """A saved layer's file identity; None for an anonymous layer, one with unsaved edits or
    one with no file of its own (a package's member, another resolver's asset)."""
    if layer is None or layer.anonymous or layer.dirty or not layer.realPath:
        return None
    return file_identity(layer.realPath)


def digest(parts: list[str]) -> str:
    """The key made of ``parts``."""
    return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()[:32]


def touch(path: Path) -> None:
    """Mark an entry recently used, so it is pruned last."""
    with contextlib.suppress(OSError):
        os.utime(path)


def prune(folder: Path, pattern: str, keep: int) -> None:
    """Remove all but the ``keep`` most recently used entries matching ``pattern``."""
    entries = sorted(folder.glob(pattern), key=lambda p: p.stat().st_mtime_ns)
    for old in entries[:-keep]:
        with contextlib.suppress(OSError):
            old.unlink()
