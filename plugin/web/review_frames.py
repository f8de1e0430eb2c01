"""The review page's frames file: each frame's number, time, phoneme and channel weights."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdMedia

from ..framerate import format_fps
from ..tracks import Tracks

__all__ = ["FRAMES_SCHEMA", "review_frames", "phoneme_at", "audio_offset"]

FRAMES_SCHEMA = "diviseme.ReviewFrames.1"


def phoneme_at(tracks: Tracks, time: float) -> str:
    """The phone sounding at ``time`` (seconds from the first frame); "" in a pause or outside."""
    for phone in tracks.utterance.phones if tracks.utterance else ():
        if phone.start <= time < phone.end:
            return "" if phone.symbol == "_" else phone.symbol
    return ""


def audio_offset(stage: Usd.Stage, audio_path: str | None, start_frame: int) -> float:
    """Seconds of shot time before the sound's first sample (UsdMediaSpatialAudio startTime, mediaOffset)."""
    prim = stage.GetPrimAtPath(audio_path) if audio_path else None
    if not prim:
        return 0.0
    audio = UsdMedia.SpatialAudio(prim)
    start = audio.GetStartTimeAttr().Get()
    tcps = stage.GetTimeCodesPerSecond() or 24.0
    begin = (float(start) - start_frame) / tcps if start is not None else 0.0
    offset = audio.GetMediaOffsetAttr().Get() or 0.0
    return begin - float(offset)


def review_frames(tracks: Tracks, shot: str, glb: str, audio: dict | None,
                  meshes: dict[str, list[str]]) -> dict:
    """The JSON the page reads: ``frames`` rows hold ``weights`` in the order of ``channels``."""
    weights = np.round(np.asarray(tracks.weights, dtype=np.float64), 7)
    rows = [{"frame": int(f), "time": round(float(t), 9), "phoneme": phoneme_at(tracks, float(t)),
             "weights": [float(w) for w in weights[i]]}
            for i, (f, t) in enumerate(zip(tracks.frames, tracks.times))]
    utterance = tracks.utterance
    return {
        "schema": FRAMES_SCHEMA,
        "shot": shot,
        "text": utterance.text if utterance else "",
        "fps": {"num": tracks.fps.numerator, "den": tracks.fps.denominator,
                "value": float(tracks.fps), "label": format_fps(tracks.fps)},
        "start_frame": int(tracks.start_frame),
        "channels": list(tracks.au_names),
        "glb": glb,
        "audio": audio,
        "meshes": meshes,
        "phones": [{"phone": p.symbol, "start": p.start, "end": p.end}
                   for p in (utterance.phones if utterance else ())],
        "frames": rows,
    }
