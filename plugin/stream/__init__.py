"""Streaming lip sync: phonemes in as they arrive, final frames out (docs/real-time.md)."""

from .frames import Frame, offline_frames
from .lipsync import Latency, Stream

__all__ = ["Frame", "Latency", "Stream", "offline_frames"]
