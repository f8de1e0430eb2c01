"""A shot's animation read back as Tracks: its speech data and UsdSkel's weights at each frame."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Usd, UsdMedia, UsdSkel

from ..errors import StageError
from ..tracks import Tracks
from ..utterance import Phone, Utterance
from .open_stage import open_stage
from .schema import SPEECH_API, read_speech

__all__ = ["speaking_prims", "tracks_from_shot"]


def speaking_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    """The SkelAnimations with DivisemeSpeechAPI, one a character, in stage order."""
    return [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)
            and SPEECH_API in p.GetAppliedSchemas()]


def tracks_from_shot(path: str | os.PathLike, character: str | None = None) -> Tracks:
    """The Tracks of the character at ``character`` (a prim path; default the only one).

    The weights are what UsdSkel computes at each frame (so keys and per-frame samples
    read alike), named by the animation's blendShapes, which are the AUs for a head bound
    by name or DivisemeActionUnitAPI.
    """
    stage = open_stage(path)
    found = speaking_prims(stage)
    if character:
        found = [p for p in found if p.GetPath().HasPrefix(character)]
    if len(found) != 1:
        names = ", ".join(str(p.GetPath()) for p in speaking_prims(stage)) or "none"
        what = f"under {character}" if character else "in the shot"
        raise StageError(f"{len(found)} speaking characters {what} (animations: {names}); "
                         "give --prim-path of one", str(path))
    anim = found[0]
    speech = read_speech(anim)
    fps = speech.frame_rate
    names = [str(n) for n in (UsdSkel.Animation(anim).GetBlendShapesAttr().Get() or [])]
    attr = UsdSkel.Animation(anim).GetBlendShapeWeightsAttr()
    last = speech.start_frame + int(np.ceil(max(speech.ends) * fps - 1e-6)) if speech.ends \
        else speech.start_frame
    frames = np.arange(speech.start_frame, last + 1)
    weights = np.array([np.asarray(attr.Get(int(f)) or np.zeros(len(names))) for f in frames],
                       dtype=np.float32).reshape(len(frames), len(names))
    phones = tuple(Phone(s, float(a), float(b), word=(w if w >= 0 else None))
                   for s, a, b, w in zip(speech.phonemes, speech.starts, speech.ends,
                                         speech.words or [-1] * len(speech.phonemes)))
    meta = {"name": Path(path).parent.name if Path(path).stem == "shot" else Path(path).stem}
    if speech.audio:
        audio = UsdMedia.SpatialAudio(stage.GetPrimAtPath(speech.audio))
        asset = audio.GetFilePathAttr().Get() if audio else None
        if asset is not None and (asset.resolvedPath or asset.path):
            meta["audio"] = asset.resolvedPath or asset.path
    utterance = Utterance(phones, tuple(speech.word_texts), speech.text, str(path), meta=meta)
    times = (frames - speech.start_frame) / float(fps)
    return Tracks(fps, speech.start_frame, names, times, weights, [], utterance, speech.method,
                  list(speech.visemes))
