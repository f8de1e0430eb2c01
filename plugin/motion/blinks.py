"""Seeded blink scheduling: natural intervals, a blink in every long pause, never two at once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..phonemes import PAUSE
from ..utterance import Utterance

__all__ = ["Blink", "BlinkClock", "schedule_blinks", "blink_weights", "long_pauses"]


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
    clock = BlinkClock(params, fps, rng)
    for start, end in sorted(pauses):
        clock.add_pause(start, end)
    clock.advance(math.inf, duration, duration)
    return list(clock.blinks)


class BlinkClock:
    """The blink schedule built as time goes on (diviseme.stream): pauses are added as
    they become known, ``advance`` accepts every blink that can be decided. The draws
    come in the same order as for a schedule made in one go, so both give the same
    blinks; a blink is decided once every pause that could come before it is known and
    the line is known to last until the blink's end."""

    def __init__(self, params: dict, fps: Fraction, rng: np.random.Generator):
        self.params, self.fps, self.rng = params, fps, rng
        self.length = params["close"] + params["hold"] + params["open"]
        self.blinks: list[Blink] = []
        self.earliest = params["first_after"]  # the first frame of a shot opens on open eyes
        self.next_random = self.earliest + float(rng.uniform(0.0, params["interval_mean"]))
        self.todo: list[tuple[float, float]] = []
        self.pending: Blink | None = None
        self.stopped = False

    def add_pause(self, start: float, end: float) -> None:
        """A long pause (in time order), known in full."""
        self.todo.append((start, end))

    def _draw(self) -> float:
        p = self.params
        return float(np.clip(self.rng.gamma(4.0, p["interval_mean"] / 4.0),
                             p["interval_min"], p["interval_max"]))

    def _place(self, start: float, forced: bool) -> Blink:
        close, hold, opening = self.params["close"], self.params["hold"], self.params["open"]
        closed = _on_frame(start + close, self.fps)
        return Blink(closed - close, closed, closed + hold + opening, forced)

    def _candidate(self, known: float) -> Blink | None:
        """The next blink, or None while a pause not yet known (one starting at or after
        ``known``) could still come first."""
        delay = self.params["pause_delay"]
        while True:
            if self.todo and self.todo[0][0] + delay <= self.next_random:
                p_start, p_end = self.todo.pop(0)
                if self.blinks and p_start - self.length <= self.blinks[-1].start:
                    continue  # the last blink already sits in (or just before) this pause
                blink = self._place(max(p_start + delay, self.earliest), True)
                if blink.closed > p_end:
                    continue
                return blink
            if known + delay <= self.next_random:
                return None
            return self._place(max(self.next_random, self.earliest), False)

    def advance(self, known: float, lasts: float, duration: float = math.inf) -> float:
        """Accept every blink that can be decided: the phones (and long pauses) starting
        before ``known`` s are known, the line lasts at least ``lasts`` s, and ``duration``
        is its last frame's time (``math.inf`` while it goes on). Returns the time before
        which the blink weights are final."""
        while not self.stopped:
            if self.pending is None:
                self.pending = self._candidate(known)
                if self.pending is None:
                    return known  # the next blink starts after ``known`` + pause_delay
            blink = self.pending
            if blink.end > duration:
                self.stopped = True  # every later candidate starts later still
                break
            if blink.end > lasts:
                return blink.start  # decided once the line is known to last until its end
            if self.blinks and blink.start <= self.blinks[-1].start:
                self.stopped = True  # frames too far apart to place another blink
                break
            self.pending = None
            self.blinks.append(blink)
            self.earliest = blink.end + self.params["min_gap"]
            self.next_random = blink.start + self._draw()
        return math.inf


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
