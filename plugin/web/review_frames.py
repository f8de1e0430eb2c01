"""The review page's frames file: each frame's number, time, phoneme and channel weights."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdMedia

from ..framerate import format_fps
from ..tracks import Tracks

__all__ = ["FRAMES_SCHEMA", "review_frames", "phonemes_at", "audio_offset"]

FRAMES_SCHEMA = "diviseme.ReviewFrames.1"


def phonemes_at(tracks: Tracks, times: np.ndarray) -> list[str]:
    """The phone sounding at each time (seconds from the first frame); "" in a pause or outside."""
    phones = list(tracks.utterance.phones) if tracks.utterance else []
    if not phones:
        return [""] * len(times)
    starts = np.array([p.start for p in phones])
    ends = np.array([p.end for p in phones])
    k = np.searchsorted(starts, times, side="right") - 1
    sounding = (k >= 0) & (times < ends[np.clip(k, 0, None)])
    return ["" if not ok or phones[i].symbol == "_" else phones[i].symbol
            for i, ok in zip(np.clip(k, 0, None), sounding)]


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
                  meshes: dict[str, list[str]], skeleton: dict | None = None,
                  live: dict | None = None) -> dict:
    """The JSON the page reads: ``frames`` rows hold ``weights`` in the order of ``channels``;
    ``live`` (web/live_map.py) poses the head from streamed AU weights."""
    weights = np.round(np.asarray(tracks.weights, dtype=np.float64), 7)
    times = np.asarray(tracks.times, dtype=np.float64)
    rows = [{"frame": int(f), "time": round(float(t), 9), "phoneme": phone,
             "weights": [float(w) for w in weights[i]]}
            for i, (f, t, phone) in enumerate(zip(tracks.frames, times, phonemes_at(tracks, times)))]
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
        "skeleton": skeleton or {},
        "live": live,
        "phones": [{"phone": p.symbol, "start": p.start, "end": p.end}
                   for p in (utterance.phones if utterance else ())],
        "frames": rows,
    }
