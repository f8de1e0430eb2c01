"""A streamed frame: its number, time, phoneme, AU weights and joint rotations."""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..phonemes import PAUSE

__all__ = ["Frame", "FrameRun", "offline_frames", "phoneme_at"]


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
               "weights": dict(zip(self.au_names, _shorts(self.weights)))}
        if self.rotations is not None:
            out["joints"] = {n: _shorts(q) for n, q in zip(self.joint_names, self.rotations)}
        return out


class FrameRun(Sequence):
    """Consecutive frames as arrays (what a push returns); reads as a sequence of Frame,
    each made when it is asked for."""

    def __init__(self, first: int, times: np.ndarray, weights: np.ndarray, au_names,
                 phone: np.ndarray, phones, rotations=None, joint_names=()):
        self.first, self.times, self.weights = first, times, weights
        self.au_names, self.joint_names = tuple(au_names), tuple(joint_names)
        self.phone, self.phones, self.rotations = phone, phones, rotations

    @property
    def frames(self) -> np.ndarray:
        return self.first + np.arange(len(self.times), dtype=np.int64)

    def __len__(self) -> int:
        return len(self.times)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        t = float(self.times[i])
        k = int(self.phone[i])
        p = self.phones[k] if k >= 0 else None
        phoneme = None if p is None or t > p.end or p.symbol == PAUSE else p.symbol
        return Frame(self.first + i, t, phoneme, self.weights[i], self.au_names,
                     None if self.rotations is None else self.rotations[i], self.joint_names)


_SHORT: dict[float, float] = {0.0: 0.0, 1.0: 1.0}


def _shorts(values: np.ndarray) -> list[float]:
    """float32 values as the shortest floats that read back as them (cached: weights repeat)."""
    out = []
    for v in values.tolist():  # each float32 exactly, as a Python float
        s = _SHORT.get(v)
        if s is None:
            s = float(str(np.float32(v)))
            if len(_SHORT) < 1 << 16:
                _SHORT[v] = s
        out.append(s)
    return out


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
