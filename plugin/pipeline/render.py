"""Rendering and review as library calls: EXR frames of a shot stage, then proxies and a movie."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .shot import Log

__all__ = ["RenderSettings", "parse_resolution", "check_size", "render", "preview"]

DEFAULT_SIZE = (640, 480)  # where neither the caller nor the stage's render settings say


@dataclass(frozen=True)
class RenderSettings:
    """How frames are rendered: size, samples, seed, EXR compression, camera, variant and
    denoising. Left at None, ``spp`` and ``denoise`` are ``quality``'s preset (None: the
    ``review`` preset, as ``diviseme render`` without --quality, --spp or --denoise), each
    overridden when given (``diviseme.render.quality.render_settings``)."""

    width: int | None = None  # None (with height): the stage's UsdRenderSettings, else 640x480
    height: int | None = None
    spp: int | None = None  # None: the preset's (review: 16); given alone, no preset
    seed: int = 0
    compression: str = "zip"
    camera: str | None = None  # prim path; None: the stage's camera or a framing one
    variant: str | None = None  # Mitsuba variant; None: the fastest that works here
    denoise: bool | None = None  # OIDN on the CPU, OptiX on CUDA; None: the preset's
    keep_raw: bool = True  # with denoise: the undenoised beauty as the EXR's raw layer
    colorspace: str | None = None  # render/colorspaces.json: lin_rec709 (default) or acescg
    threads: int | None = None  # render threads; None: every core (docs/render-review.md)
    quality: str | None = None  # render/quality.json's preset (none: no preset, 64 spp raw)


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
    of the stage to ``output/<shot>.<frame>.exr``; the stage is opened once. A size or camera
    not given in ``settings`` comes from the stage's UsdRenderSettings where it has them.

    Returns diviseme.render.frames.Result. Progress goes to the stream ``progress`` (a
    bar on a terminal, plain lines elsewhere; None: none), status lines to ``log``.
    """
    from ..framerate import parse_frame_range
    from ..render.frames import Settings, render_frames
    from ..render.quality import render_settings
    from ..render.scene import open_stage
    from ..render.variants import choose

    settings = settings or RenderSettings()
    check_size(None, settings.spp)
    samples = render_settings(settings.quality, settings.spp, settings.denoise)
    if isinstance(frames, str):
        frames = parse_frame_range(frames)
    from ..render.colorspace import resolve as colour_space
    from ..render.usd_settings import read as stage_settings

    colour_space(settings.colorspace)  # an unknown name is refused before the stage is read
    stage = open_stage(stage_path)
    asked = stage_settings(stage, log)
    width, height = ((settings.width, settings.height) if settings.width and settings.height
                     else asked.resolution or DEFAULT_SIZE)
    camera = settings.camera or asked.camera
    if asked.path and log:
        log(f"render settings {asked.path}: {width}x{height}, camera "
            f"{camera or 'the first in the stage'}, {asked.conform}")
    if frames is None:
        first, last = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
        frames = list(range(first, last + 1))
    choice = choose(settings.variant)
    if samples["denoise"]:  # before anything is written: say how to get the denoiser
        from ..render.denoise import check_available

        check_available(choice.variant)
    frame_settings = Settings(width, height, samples["spp"], settings.seed,
                              settings.compression, camera, samples["denoise"],
                              settings.keep_raw, settings.colorspace, asked.conform,
                              settings.threads, samples["aov_spp"],
                              samples["denoiser_quality"])
    return render_frames(stage_path, output, list(frames), frame_settings, choice, resume=resume,
                         log=log, stage=stage, progress_stream=progress)


def preview(frames_dir: str | os.PathLike, output: str | os.PathLike, *, fmt: str = "png",
            movie: bool = True, columns: int = 8, log: Log | None = None,
            shots: list[str] | None = None):
    """sRGB proxies, a contact sheet and an H.264 movie of rendered frames (a Review), for
    the sequences named in ``shots`` (None: every sequence in ``frames_dir``)."""
    from ..errors import UsageError
    from ..render.review import make_review

    if columns < 1:
        raise UsageError(f"--columns must be 1 or more, not {columns}")
    return make_review(Path(frames_dir), Path(output), fmt=fmt, movie=movie, columns=columns,
                       log=log, shots=shots)
