"""Stop closures found in the audio: a stop starts where the silence before its burst starts.

PocketSphinx's stop models fit the burst, so an aligned /p t k b d g/ often starts at its
release and the silent closure before it is counted in the previous phone. The lips (or
tongue) close when the sound stops, so each stop after speech is moved back over the run of
near-silent 10 ms frames that ends at its aligned start (at most ``MAX_CLOSURE_S``, leaving
the previous phone ``MIN_PREVIOUS_S``). On the Harvard recording the /p/ of "heap" moves
from 28.26 s to 28.20 s, where the vowel's energy falls by 20 dB.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..phonemes import PAUSE
from .audio import Audio

#: frames this far below the speech's median frame level count as closure silence
SILENCE_BELOW_SPEECH_DB = 15.0
MAX_CLOSURE_S = 0.10
MIN_PREVIOUS_S = 0.03
FRAME_S = 0.01
STOPS = frozenset({"p", "b", "t", "d", "k", "g"})
DECODER_STOPS = frozenset({"P", "B", "T", "D", "K", "G"})

__all__ = ["frame_levels", "move_to_closures"]


def frame_levels(audio: Audio) -> np.ndarray:
    """Level in dB of each 10 ms frame of the mono audio."""
    mono = audio.mono()
    samples = np.asarray(mono.samples, dtype=np.float64).reshape(-1)
    size = max(int(round(FRAME_S * mono.rate)), 1)
    count = len(samples) // size
    frames = samples[: count * size].reshape(count, size)
    return 10.0 * np.log10(np.mean(frames**2, axis=1) + 1e-12)


def _closure_start(start: float, floor: float, levels: np.ndarray, threshold: float) -> float:
    k = int(round(start / FRAME_S))
    first = k
    while first - 1 >= 0 and levels[first - 1] < threshold and (k - first + 1) * FRAME_S <= \
            MAX_CLOSURE_S + 1e-9 and (first - 1) * FRAME_S >= floor - 1e-9:
        first -= 1
    return min(start, first * FRAME_S)


def move_to_closures(segments: list, levels: np.ndarray, stops=STOPS, pause=PAUSE) -> list:
    """``segments`` (Phones or (label, start, end) tuples, in order, gap-free) with each stop
    after speech starting at its closure; the previous segment ends there."""
    def parts(seg):
        return (seg.symbol, seg.start, seg.end) if hasattr(seg, "symbol") else seg

    def moved(seg, start=None, end=None):
        if hasattr(seg, "symbol"):
            return replace(seg, start=seg.start if start is None else start,
                           end=seg.end if end is None else end)
        label, a, b = seg
        return (label, a if start is None else start, b if end is None else end)

    speech = [k for k, s in enumerate(segments) if parts(s)[0] not in (pause, "SIL")]
    if not speech or len(levels) == 0:
        return list(segments)
    inside = np.zeros(len(levels), bool)
    for k in speech:
        _, a, b = parts(segments[k])
        inside[int(a / FRAME_S):int(b / FRAME_S)] = True
    threshold = float(_median(levels[inside])) - SILENCE_BELOW_SPEECH_DB if inside.any() \
        else -np.inf
    out = list(segments)
    for k in range(1, len(out)):
        label, start, end = parts(out[k])
        prev_label, prev_start, _ = parts(out[k - 1])
        if label not in stops or prev_label in (pause, "SIL"):
            continue
        new = _closure_start(start, prev_start + MIN_PREVIOUS_S, levels, threshold)
        if new < start - 1e-9:
            out[k - 1] = moved(out[k - 1], end=new)
            out[k] = moved(out[k], start=new)
    return out


def _median(values: np.ndarray):
    """``np.median`` of a 1-D array, the same number: the middle one or the mean of the middle
    two after a partition. numpy's own loads numpy.ma to check for NaN (about 15 ms of a short
    line's start-up)."""
    if np.isnan(values).any():
        return np.nan
    half = len(values) // 2
    if len(values) % 2:
        return np.mean(np.partition(values, half)[half:half + 1])
    return np.mean(np.partition(values, [half - 1, half])[half - 1:half + 1])
