"""Rendering and review as library calls: EXR frames of a shot stage, then proxies and a movie."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .shot import Log

__all__ = ["RenderSettings", "parse_resolution", "check_size", "render", "preview"]


@dataclass(frozen=True)
class RenderSettings:
    """How frames are rendered: size, samples, seed, EXR compression, camera and variant."""

    width: int = 640
    height: int = 480
    spp: int = 64
    seed: int = 0
    compression: str = "zip"
    camera: str | None = None  # prim path; None: the stage's camera or a framing one
    variant: str | None = None  # Mitsuba variant; None: the fastest that works here


def parse_resolution(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480), each side 8 to 16384."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"resolution {text!r} is not WIDTHxHEIGHT, e.g. 1280x720") from None
    if not (8 <= w <= 16384 and 8 <= h <= 16384):
        raise InputError(f"resolution {text!r} must be between 8x8 and 16384x16384")
    return w, h


def check_size(resolution_text: str | None, spp: int | None) -> tuple[int, int] | None:
    """Check a resolution and spp before any work (render, batch, farm and demo share them)."""
    if spp is not None and spp < 1:
        raise InputError(f"--spp must be 1 or more, not {spp}")
    return parse_resolution(resolution_text) if resolution_text is not None else None


def render(stage_path: str | os.PathLike, output: str | os.PathLike,
           frames: list[int] | str | None = None, settings: RenderSettings | None = None, *,
           resume: bool = False, log: Log | None = None, progress=None):
    """Render ``frames`` (a list, farm syntax such as '1001-1072x2', or None for the whole shot)
    of the stage to ``output/<shot>.<frame>.exr``; the stage is opened once.

    Returns diviseme.render.frames.Result. Progress goes to the stream ``progress`` (a
    bar on a terminal, plain lines elsewhere; None: none), status lines to ``log``.
    """
    from ..framerate import parse_frame_range
    from ..render.frames import Settings, render_frames
    from ..render.scene import open_stage
    from ..render.variants import choose

    settings = settings or RenderSettings()
    check_size(None, settings.spp)
    if isinstance(frames, str):
        frames = parse_frame_range(frames)
    stage = open_stage(stage_path)
    if frames is None:
        first, last = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
        frames = list(range(first, last + 1))
    choice = choose(settings.variant)
    frame_settings = Settings(settings.width, settings.height, settings.spp, settings.seed,
                              settings.compression, settings.camera)
    return render_frames(stage_path, output, list(frames), frame_settings, choice, resume=resume,
                         log=log, stage=stage, progress_stream=progress)


def preview(frames_dir: str | os.PathLike, output: str | os.PathLike, *, fmt: str = "png",
            movie: bool = True, columns: int = 8, log: Log | None = None):
    """sRGB proxies, a contact sheet and an H.264 movie of rendered frames (a Review)."""
    from ..errors import UsageError
    from ..render.review import make_review

    if columns < 1:
        raise UsageError(f"--columns must be 1 or more, not {columns}")
    return make_review(Path(frames_dir), Path(output), fmt=fmt, movie=movie, columns=columns,
                       log=log)
