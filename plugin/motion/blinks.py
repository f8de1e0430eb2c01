"""Seeded blink scheduling: natural intervals, a blink in every long pause, never two at once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..phonemes import PAUSE
from ..utterance import Utterance

__all__ = ["Blink", "schedule_blinks", "blink_weights", "long_pauses"]


@dataclass(frozen=True)
class Blink:
    """One blink: lids start closing at ``start``, are shut from ``closed`` for ``hold`` s."""

    start: float
    closed: float
    end: float
    forced: bool = False  # placed for a long pause rather than drawn at random


def long_pauses(utterance: Utterance | None, minimum: float) -> list[tuple[float, float]]:
    """(start, end) of the pauses at least ``minimum`` seconds long."""
    if utterance is None:
        return []
    return [(p.start, p.end) for p in utterance.phones
            if p.symbol == PAUSE and p.duration >= minimum]


def _on_frame(t: float, fps: Fraction) -> float:
    """The first frame time at or after ``t``: a shut-lids frame is never skipped."""
    step = fps.denominator / fps.numerator
    return math.ceil(t / step - 1e-9) * step


def schedule_blinks(duration: float, pauses: list[tuple[float, float]], params: dict,
                    fps: Fraction, rng: np.random.Generator) -> list[Blink]:
    """Blinks over ``[0, duration]``, in time order, none overlapping.

    Intervals (start to start) are drawn from a gamma distribution (shape 4) with the
    configured mean, clipped to [interval_min, interval_max]. A long pause gets a blink
    ``pause_delay`` after it starts, unless one already falls in it; the random clock
    restarts from any blink. Each blink is at least ``min_gap`` after the previous one
    ends, and its shut moment lands on a frame so a sampled track reaches 1.
    """
    close, hold, opening = params["close"], params["hold"], params["open"]
    length = close + hold + opening
    mean, low, high = params["interval_mean"], params["interval_min"], params["interval_max"]

    def draw() -> float:
        return float(np.clip(rng.gamma(4.0, mean / 4.0), low, high))

    def place(start: float, forced: bool) -> Blink:
        closed = _on_frame(start + close, fps)
        return Blink(closed - close, closed, closed + hold + opening, forced)

    blinks: list[Blink] = []
    earliest = params["first_after"]  # the first frame of a shot opens on open eyes
    next_random = earliest + float(rng.uniform(0.0, mean))
    todo = sorted(pauses)
    while True:
        if todo and todo[0][0] + params["pause_delay"] <= next_random:
            p_start, p_end = todo.pop(0)
            if blinks and p_start - length <= blinks[-1].start:
                continue  # the last blink already sits in (or just before) this pause
            blink = place(max(p_start + params["pause_delay"], earliest), True)
            if blink.closed > p_end:
                continue
        else:
            blink = place(max(next_random, earliest), False)
        if blink.end > duration:
            break  # every later candidate starts later still
        if blinks and blink.start <= blinks[-1].start:
            break  # frames too far apart to place another blink
        blinks.append(blink)
        earliest = blink.end + params["min_gap"]
        next_random = blink.start + draw()
    return blinks


def blink_weights(times: np.ndarray, blinks: list[Blink], params: dict) -> np.ndarray:
    """The lid-closure weight (0 open, 1 shut) a frame: eased closing, hold, slower opening."""
    out = np.zeros(len(times))
    close, hold, opening = params["close"], params["hold"], params["open"]
    for b in blinks:
        u = np.clip((times - b.start) / close, 0.0, 1.0)
        shut = u * u  # the lid accelerates as it falls
        v = np.clip((times - b.closed - hold) / opening, 0.0, 1.0)
        reopen = 1.0 - v * (2.0 - v)  # and eases out as it lifts
        w = np.where(times < b.closed, shut, np.where(times <= b.closed + hold, 1.0, reopen))
        w[(times < b.start) | (times > b.end)] = 0.0
        np.maximum(out, w, out=out)
    return out
