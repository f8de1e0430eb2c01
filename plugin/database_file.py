"""Reads a di-viseme database from the file that holds it: JSON data or a USD DivisemeDatabase prim."""

from __future__ import annotations

from pathlib import Path

from .database import Database, default_database, read_json_database

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")

__all__ = ["load_database"]


def load_database(path: str | Path | None = None) -> Database:
    """Load a database from JSON (default: the bundled one) or from a USD file.

    USD files (.usda/.usdc/.usd/.usdz) are read through diviseme.usd.database, which looks
    for a DivisemeDatabase prim.
    """
    if path is None:
        return default_database()
    path = Path(path)
    if path.suffix.lower() in USD_SUFFIXES:
        from .usd.database import read_database  # USD only when asked for

        return read_database(path)
    return read_json_database(path)
