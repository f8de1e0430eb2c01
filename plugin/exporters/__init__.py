"""Exporters that write AU weight tracks to files, found in the plugin registry.

Each exporter is a module listed in a plugin manifest with its name, suffixes and
description. It defines ``to_text(tracks) -> str`` (which also serves stdout) and may
define ``write(tracks, path)`` for a format that is not text; what a module can do is
learned from the functions it defines. A new format is one module and one manifest line.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import UsageError
from ..registry import Entry, check_module, registry

__all__ = ["exporters", "exporter_for", "export", "to_text"]


def exporters() -> dict[str, str]:
    """Exporter name -> one-line description, in registry order."""
    return {e.name: e.description for e in registry().all("exporters")}


def exporter_for(path: str | os.PathLike | None = None, name: str | None = None) -> Entry:
    """The exporter named ``name``, else the first that claims ``path``'s suffix."""
    reg = registry()
    if name is not None:
        return reg.get("exporters", name)
    suffix = Path(path).suffix.lower()
    found = reg.by_suffix("exporters", suffix)
    if not found:
        known = reg.suffixes("exporters")
        listed = " or ".join([", ".join(known[:-1]), known[-1]] if len(known) > 1 else known)
        raise UsageError(f"-o {path}: the output must end in {listed} (or be -)")
    return found[0]


def to_text(tracks, entry: Entry) -> str:
    """The tracks as the exporter's text."""
    return check_module(entry, "to_text").to_text(tracks)


def export(tracks, path: str | os.PathLike, entry: Entry | None = None) -> Path:
    """Write the tracks to ``path`` (atomically) with ``entry`` or the exporter of its suffix."""
    from ..atomic import write_text

    entry = entry or exporter_for(path)
    module = entry.load()
    if callable(getattr(module, "write", None)):
        module.write(tracks, Path(path))
        return Path(path)
    return write_text(path, to_text(tracks, entry))
