"""A streamed frame: its number, time, phoneme, AU weights and joint rotations."""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from ..phonemes import PAUSE

__all__ = ["Frame", "offline_frames", "phoneme_at"]


@dataclass(frozen=True)
class Frame:
    """One frame as the offline tracks hold it: ``weights`` is the tracks' float32 row
    (in ``au_names`` order), ``rotations`` the joints' (x, y, z, w) float32 quaternions."""

    frame: int
    time: float  # seconds from the start of the line
    phoneme: str | None  # SAMPA, None in silence
    weights: np.ndarray
    au_names: tuple[str, ...]
    rotations: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()

    def weight(self, au: str) -> float:
        return float(self.weights[self.au_names.index(au)])

    def to_message(self) -> dict:
        """The protocol's frame message (data/stream-protocol.schema.json): float32 values
        written with the fewest digits that read back as the same float32."""
        out = {"type": "frame", "frame": self.frame, "time": float(self.time),
               "phoneme": self.phoneme,
               "weights": {n: _short(w) for n, w in zip(self.au_names, self.weights)}}
        if self.rotations is not None:
            out["joints"] = {n: [_short(x) for x in q]
                             for n, q in zip(self.joint_names, self.rotations)}
        return out


def _short(value) -> float:
    return float(np.format_float_positional(np.float32(value), unique=True, trim="-"))


def phoneme_at(starts: list[float], phones, t: float) -> str | None:
    """The phoneme sounding at ``t`` s (the later one on a boundary; None in a pause or
    outside the line), ``starts`` being the phones' start times."""
    i = bisect.bisect_right(starts, t) - 1
    if i < 0 or t > phones[i].end or phones[i].symbol == PAUSE:
        return None
    return phones[i].symbol


def offline_frames(tracks) -> list[Frame]:
    """The frames of offline tracks (diviseme.generator / pipeline.make_tracks), as a
    stream of the same line gives them."""
    phones = tracks.utterance.phones if tracks.utterance is not None else ()
    starts = [p.start for p in phones]
    names = tuple(tracks.au_names)
    joints = tracks.joints
    out = []
    for i, (frame, t) in enumerate(zip(tracks.frames.tolist(), tracks.times.tolist())):
        out.append(Frame(frame, t, phoneme_at(starts, phones, t), tracks.weights[i], names,
                         None if joints is None else joints.rotations[i],
                         () if joints is None else tuple(joints.joint_names)))
    return out
