"""The pipeline steps a batch row runs, each a call into diviseme.pipeline."""

from __future__ import annotations

import os
import shutil
from dataclasses import replace
from pathlib import Path

from ..errors import StageError
from .manifest import Row


def warm_up() -> None:
    """Import what every row needs, once a worker (a process pool's initializer calls it)."""
    from pxr import Sdf, Usd  # noqa: F401

    from ..database import default_database

    default_database()
    from .. import pipeline, readers  # noqa: F401
    from ..usd import shot  # noqa: F401


#: head layers a worker keeps loaded: path -> (layer, (mtime_ns, size))
_HELD: dict[str, tuple] = {}


def hold_head(path: Path) -> None:
    """Keep the head's layer loaded for the worker's life.

    The shot writer and the validator each open the head for every row; with its layer
    held, USD finds it in the layer registry instead of parsing it again (about half
    the cost of a row with the sample head). Reloaded if the file changes.
    """
    from pxr import Sdf

    key = str(path)
    stat = os.stat(key)
    stamp = (stat.st_mtime_ns, stat.st_size)
    held = _HELD.get(key)
    if held is not None and held[1] == stamp:
        return
    layer = Sdf.Layer.FindOrOpen(key)
    if held is not None and layer is not None:
        layer.Reload(True)
    if layer is not None:
        _HELD[key] = (layer, stamp)


def make_shot(row: Row, folder: Path, shot: Path):
    """The row's shot and layer (shot.anim.usdc, or .usda by its layer_format) and audio in
    ``folder``: a pipeline.ShotResult.

    The shot carries its own copy of the row's audio (or its spoken WAV), so a row folder
    can be published as it stands.
    """
    from ..pipeline import make_shot as pipeline_shot
    from ..usd.shot import default_head

    settings = row.settings()
    hold_head(Path(settings.head) if settings.head else default_head())
    recording = settings.audio or (settings.source.path if row.kind == "audio" else None)
    if recording is not None:
        copy = folder / f"audio{Path(recording).suffix.lower()}"
        shutil.copyfile(recording, copy)
        settings = replace(settings, audio=str(copy))
    return pipeline_shot(settings, shot, wav=folder / "audio.wav", where=row.where)


def validate_shot(shot: Path) -> None:
    """Fail the row when diviseme's validators or USD's own find an error in its shot stage."""
    from ..usd.validate.rules import validate_file

    errors = [f for f in validate_file(shot) if f.is_error]
    if errors:
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise StageError(f"validation: {errors[0].line()}{more}", str(shot))


def render_shot(shot: Path, out: Path, frames: str, settings) -> None:
    """EXR frames of the shot (pipeline.render, in this process: heavy imports stay loaded)."""
    from ..pipeline import render

    render(shot, out, frames, settings)


def review_movie(renders: Path, out: Path) -> None:
    """Proxies, contact sheet and movie of the rendered frames."""
    from ..pipeline import preview

    preview(renders, out)
