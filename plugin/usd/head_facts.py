"""What a head's checks and framing found, kept on disk so the next shot of the same files skips them.

Opening the bundled head takes a few milliseconds, but refusing an unusable head (every
prim's arrays, the jaw) and framing its camera (the posed points) cost a short line about
50 ms each time, for an answer that depends only on the head's files. A fact is kept in
``$XDG_CACHE_HOME/diviseme/head-facts`` under a key made of the file identity (real path,
size, modification time) of every layer the composed head uses, the package version and
what was asked. Only a head that passed is remembered: a refusal is always found again,
so its message is the checks' own. A stage with an anonymous layer that holds anything,
or unsaved edits, has no key and is always checked. A cache that cannot be read or
written only costs the work. ``DIVISEME_HEAD_CACHE=0`` turns it off.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

from ..disk_cache import cache_folder, digest, layer_identity, prune, switched_on, touch

#: bumped whenever what is kept (or how a check decides) changes, so old facts are not read
VERSION = 1
KEEP = 256  # facts kept; the least recently used go first

__all__ = ["enabled", "folder", "stage_key", "recall", "remember", "checked_usable",
           "framed_camera"]


def enabled() -> bool:
    return switched_on("DIVISEME_HEAD_CACHE")


def folder() -> Path:
    """$XDG_CACHE_HOME/diviseme/head-facts (~/.cache when it is not set)."""
    return cache_folder("head-facts")


def _identity(layer) -> str | None:
    if layer.anonymous and not layer.dirty:  # the stage's own empty session layer changes nothing
        return "" if layer.empty else None
    return layer_identity(layer)


def stage_key(stage, *asked: str) -> str | None:
    """The key of a fact about ``stage`` for the question ``asked``; None when a layer it
    uses has no file identity (a fact about it could not be told from a changed one)."""
    if not enabled():
        return None
    from .. import __version__

    identities = []
    for layer in stage.GetUsedLayers():
        identity = _identity(layer)
        if identity is None:
            return None
        if identity:
            identities.append(identity)
    parts = [f"head-facts {VERSION}", __version__, *asked, *sorted(identities)]
    return digest(parts)


def recall(key: str | None):
    """The fact kept under ``key``, or None when there is none (or it is unreadable)."""
    if key is None:
        return None
    path = folder() / f"{key}.json"
    try:
        fact = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    touch(path)
    return fact


def remember(key: str | None, fact) -> None:
    """Keep ``fact`` (JSON) under ``key``, written atomically; failures are silent."""
    if key is None:
        return
    from ..atomic import atomic_path
    from ..errors import DivisemeError

    target = folder() / f"{key}.json"
    with contextlib.suppress(OSError, DivisemeError, ValueError):
        with atomic_path(target) as tmp:
            Path(tmp).write_text(json.dumps(fact), encoding="utf-8")
        prune(folder(), "*.json", KEEP)


def checked_usable(stage, where: str) -> None:
    """``validate.gate.refuse_unusable`` of ``stage``, skipped when the same files passed it."""
    from .validate.gate import refuse_unusable

    key = stage_key(stage, "usable")
    if recall(key) is True:
        return
    refuse_unusable(stage, where)
    remember(key, True)


def framed_camera(stage, skel_root: str, up_axis: str):
    """``framing.camera_frame`` of the head, read back when the same files were framed before
    (the same numbers: JSON keeps a float exactly)."""
    from pxr import Gf

    from .framing import camera_frame

    key = stage_key(stage, "camera", skel_root, up_axis)
    kept = recall(key)
    if isinstance(kept, dict) and "frame" in kept:
        if kept["frame"] is None:
            return None
        with contextlib.suppress(TypeError, ValueError):
            matrix, distance, focal = kept["frame"]
            return Gf.Matrix4d(*[float(v) for v in matrix]), float(distance), float(focal)
    frame = camera_frame(stage, skel_root, up_axis)
    if frame is None:
        remember(key, {"frame": None})
    else:
        matrix, distance, focal = frame
        remember(key, {"frame": [[matrix[r][c] for r in range(4) for c in range(4)],
                                 float(distance), float(focal)]})
    return frame
