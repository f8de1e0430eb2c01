"""Opens a USD stage from a path, turning USD's failures into one clear StageError."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import StageError

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def tf_reason(exc) -> str:
    """The messages of a Tf.ErrorException without USD's source locations, first one first."""
    reasons = []
    for line in str(exc).strip().splitlines():
        text = line.strip()
        if " : " in text and text.startswith("Error in"):
            text = text.split(" : ", 1)[1].strip().strip("'")
        text = re.sub(r"pxrInternal_v\w+?__pxrReserved__(::|_)", "", text)
        if text and text not in reasons:
            reasons.append(text)
    return "; ".join(reasons) or "unknown error"


def _other_format(path: Path) -> str:
    """A hint naming the same layer in the other format beside ``path`` (the bundled head
    was head.usda and is head.usdc), else nothing."""
    other = {".usda": ".usdc", ".usdc": ".usda"}.get(path.suffix.lower())
    if other and path.with_suffix(other).is_file():
        return f"; {path.with_suffix(other).name} is beside it"
    return ""


def open_stage(path: str | Path):
    """Open ``path`` as a Usd.Stage, or raise StageError saying why it cannot be opened."""
    from pxr import Tf, Usd

    path = Path(path)
    where = str(path)
    if not path.exists():
        raise StageError("no such file" + _other_format(path), where)
    if path.is_dir():
        raise StageError("is a folder, not a USD file", where)
    if path.suffix.lower() not in USD_SUFFIXES:
        raise StageError(f"not a USD file: the extension must be one of {', '.join(USD_SUFFIXES)}",
                         where)
    from .layer_guard import check_layer_files

    layers = check_layer_files(path)  # held open so that the stage reuses what was checked
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise StageError(f"cannot open as a USD stage: {tf_reason(exc)}", where) from None
    if stage is None:
        raise StageError("cannot open as a USD stage", where)
    del layers
    return stage
