"""Rhubarb Lip Sync's JSON mouth cues (``metadata``, ``mouthCues``); see exporters.rhubarb."""

from __future__ import annotations

from .rhubarb import to_json as to_text

NAME = "rhubarb-json"

__all__ = ["NAME", "to_text"]
