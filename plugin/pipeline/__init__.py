"""The library pipeline under every entry point: shot settings in, shots, frames and review out.

Commands, the batch runner, the sample regenerator and the farm template all call these
functions; none of them prints. Status lines go to a ``log`` callback the caller passes
(a command prints them on stderr unless --quiet)::

    from diviseme.pipeline import ShotSettings, Source, make_shot, render
    settings = ShotSettings(Source("phonemes", "line.TextGrid"), fps="50/3")
    made = make_shot(settings, "shots/line/shot.usda", log=print)
    render(made.paths.shot, "renders/", "1001-1010")
"""

from __future__ import annotations

from .render import RenderSettings, check_size, parse_resolution, preview, render
from .settings import GENERATOR_FIELDS, LivingHead, ShotSettings, Source, flat_fields
from .shot import (
                   Log,
                   ShotResult,
                   Spoken,
                   frame_range,
                   living_head_options,
                   make_shot,
                   make_tracks,
                   read_source,
)

__all__ = ["ShotSettings", "Source", "LivingHead", "GENERATOR_FIELDS", "flat_fields",
           "Log", "Spoken", "ShotResult", "read_source", "make_tracks", "make_shot",
           "living_head_options", "frame_range",
           "RenderSettings", "parse_resolution", "check_size", "render", "preview"]
