"""Render buffers (triangulated meshes, linear textures) kept on disk between renders.

Building a shot's scene spends most of its time turning USD meshes into render triangles
and decoding 8-bit textures to linear floats; both depend only on their sources, so they
are kept in ``$XDG_CACHE_HOME/diviseme/render-buffers`` and read back by the next render
of the same head. An entry is found by a key made of what it was made from: for a mesh,
the file identity (real path, size, modification time) of every layer that holds an
opinion on the prim with the path of that opinion (a variant's is its own), the prim's
path and the time code read; for a texture, the image file's
identity, the colour space and the scale and bias. A layer that is anonymous or has
unsaved edits has no identity, so its meshes are always read from the stage. A cache
that cannot be read or written only costs the next render the work.
``DIVISEME_RENDER_CACHE=0`` turns it off.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from diviseme.disk_cache import (
    cache_folder,
    digest,
    file_identity,
    layer_identity,
    prune,
    switched_on,
    touch,
)

#: bumped whenever what is cached (or how it is made) changes, so old entries are not read
VERSION = 1
KEEP = 256  # entries kept; the least recently used go first


def enabled() -> bool:
    return switched_on("DIVISEME_RENDER_CACHE")


def folder() -> Path:
    """$XDG_CACHE_HOME/diviseme/render-buffers (~/.cache when it is not set)."""
    return cache_folder("render-buffers")


def mesh_key(prim, time_code: float) -> str | None:
    """The key of a mesh's render buffers: every layer with an opinion on the prim, its path
    and the time its topology is read at; None when a layer has no file identity."""
    parts = [f"mesh {VERSION}", str(prim.GetPath()), repr(float(time_code))]
    for spec in prim.GetPrimStack():
        identity = layer_identity(spec.layer)
        if identity is None:
            return None
        parts.append(f"{identity} {spec.path}")  # the spec's path tells variants apart
    return digest(parts)


def texture_key(path: str, space: str, scale, bias) -> str | None:
    identity = file_identity(path)
    if identity is None:
        return None
    ocio = os.environ.get("OCIO", "")  # another config may decode sRGB otherwise
    return digest([f"texture {VERSION}", identity, space, repr(scale), repr(bias), ocio])


def load(key: str | None) -> dict[str, np.ndarray] | None:
    """The arrays stored under ``key``, or None when there are none (or they are unreadable)."""
    if key is None or not enabled():
        return None
    path = folder() / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, KeyError, EOFError):
        return None
    touch(path)
    return arrays


def store(key: str | None, arrays: dict[str, np.ndarray]) -> None:
    """Keep ``arrays`` under ``key`` (written atomically); failures are silent."""
    if key is None or not enabled():
        return
    from diviseme.atomic import atomic_path
    from diviseme.errors import DivisemeError

    target = folder() / f"{key}.npz"
    with contextlib.suppress(OSError, DivisemeError, ValueError):
        with atomic_path(target) as tmp, open(tmp, "wb") as f:
            np.savez(f, **arrays)
        prune(folder(), "*.npz", KEEP)
