"""The file formats diviseme writes layers in: crate by default, text when asked."""

from __future__ import annotations

from pathlib import Path

#: The animation layer's formats, the default first: a crate (.usdc) holds the per-frame
#: samples compactly and loads fast; .usda keeps every layer readable in review and diffs.
LAYER_FORMATS = ("usdc", "usda")
DEFAULT_LAYER_FORMAT = LAYER_FORMATS[0]

__all__ = ["LAYER_FORMATS", "DEFAULT_LAYER_FORMAT", "anim_path_for"]


def anim_path_for(shot: str | Path, layer_format: str = DEFAULT_LAYER_FORMAT,
                  character: str = "") -> Path:
    """``shot.usda`` -> ``shot.anim.usdc`` beside it (``character``: ``shot.bob.anim.usdc``)."""
    shot = Path(shot)
    middle = f".{character}" if character else ""
    return shot.with_name(f"{shot.stem}{middle}.anim.{layer_format}")
