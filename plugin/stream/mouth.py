"""The mouth of a stream: each method's frames recomputed over a short window of phones.

A frame is computed by the offline method itself (methods/diviseme.py, cohen_massaro.py)
over the phones around it, once nothing that comes later can change it:

- the di-viseme method: a landmark is final when the phones it depends on are known:
  its own, the next one, and for a consonant the next vowel or pause (its right context).
  Every landmark before ``start(q) - 3 frames`` is final, ``q`` being the first phone whose
  right context is not yet known (contacts reach at most a frame beyond their phone and
  neighbouring plateaus meet at their boundary, hence the margin), or, while a word's
  stress is still to be read, the phone after the last vowel or pause before it (k g N h
  take the next vowel's reduced degree); a frame is final when the landmarks either side
  of it are. The look-ahead is structural: up to the next
  vowel or pause after the consonants that follow a frame.
- Cohen & Massaro: every dominance is zero beyond its reach (``negligible``), so a frame
  is final once the phones up to ``reach`` seconds after it are known (and a pause that
  may still grow does not start within that reach).

The window starts far enough back (a vowel or pause several frames before the first
frame still to come) that its left edge changes nothing that is used.
"""

from __future__ import annotations

import bisect
import copy
import math

import numpy as np

from ..landmark_set import LandmarkSet
from ..phonemes import PAUSE
from ..tracks import interpolate
from ..utterance import Utterance

__all__ = ["DivisemeMouth", "DominanceMouth"]

#: frames of margin between what a window's edges can change and what is taken from it
RIGHT_MARGIN, LEFT_MARGIN = 3, 6


class DivisemeMouth:
    """Landmarks made final window by window, interpolated at the frames asked for."""

    def __init__(self, db, table, parameters, fps, dynamics=None):
        from ..methods import diviseme
        from ..methods.dynamics import held_mask

        self.db, self.table, self.fps = db, table, fps
        self.parameters = parameters or diviseme.default_parameters()
        self.dynamics = dynamics  # methods/dynamics.py, or None for the paper's cross-fade
        if dynamics is not None:
            from ..methods.dynamics import lookahead

            self.reach = lookahead(dynamics, fps.denominator / fps.numerator)
        else:
            self.reach = 0.0
        self.held = held_mask(db, db.au_names, self.parameters.contact_groups)
        self.step = fps.denominator / fps.numerator
        self.boundary = -math.inf  # landmarks before it are final and held in ``marks``
        self.marks = [np.zeros(0), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int8),
                      np.zeros(0, np.int64)]
        self._targets: list[int] = []  # indices of vowel-capable phones and pauses
        self._is_target = {s: s == PAUSE or table.is_target(s) for s in table.phonemes.symbols}
        self._seen = 0

    def _index(self, phones) -> None:
        targets, is_target = self._targets, self._is_target
        seen = self._seen
        if targets and targets[-1] == seen:
            seen += 1
        targets.extend(i for i, p in enumerate(phones[seen:], seen) if is_target[p.symbol])
        self._seen = max(len(phones) - 1, 0)  # the last phone may be a pause still growing

    def update(self, phones, scale, final_upto: int, ended: bool) -> float:
        """Make final the landmarks that can be; returns the time before which frames are
        final. ``phones``: the normalised run so far; ``scale``: the reduction factor a
        phone (None: no reduction); ``final_upto``: phones from this index on may still
        change their stress."""
        from ..methods import diviseme

        self._index(phones)
        n = len(phones)
        if ended:
            q, limit = n, math.inf
        else:
            r = self._targets[-1] if self._targets else -1
            q = 0 if r < 0 else (r if (r == n - 1 and phones[r].symbol == PAUSE) else r + 1)
            if final_upto < n:
                # a k g N h before the next vowel takes that vowel's (reduced) degree: the
                # phones before the last target ahead of final_upto are the final ones
                k = bisect.bisect_left(self._targets, final_upto)
                q = min(q, self._targets[k - 1] + 1 if k > 0 else 0)
            edge = phones[q].start if q < n else phones[-1].end
            limit = edge - RIGHT_MARGIN * self.step
        if limit <= self.boundary:
            return self._frames_before()
        w0 = self._window_start(phones)
        window = Utterance(tuple(phones[w0:]))
        factors = None if scale is None else np.asarray(scale[w0:n], dtype=np.float64)
        if factors is not None and len(factors) < n - w0:
            factors = np.concatenate([factors, np.ones(n - w0 - len(factors))])
        found = diviseme.landmarks(window, self.db, self.table, self.parameters, self.fps,
                                   factors, self.dynamics)
        take = (found.times >= self.boundary) & (found.times < limit)
        new = (found.times[take], found.au[take], found.degree[take], found.kind[take],
               found.phone[take] + w0)
        self.marks = [np.concatenate([a, b]) for a, b in zip(self.marks, new)]
        self.boundary = limit
        return self._frames_before()

    def _frames_before(self) -> float:
        if self.boundary == math.inf:
            return math.inf
        if not len(self.marks[0]):
            return -math.inf
        # a smoothed frame reads the cross-fade up to ``reach`` after it
        return float(self.marks[0][-1]) - (self.reach + 1e-9 if self.reach else 0.0)

    def _window_start(self, phones) -> int:
        """A vowel or pause at least LEFT_MARGIN frames before the first landmark still to
        be made final (0 at the start)."""
        if self.boundary == -math.inf:
            return 0
        before = self.boundary - LEFT_MARGIN * self.step
        targets = self._targets
        lo, hi = 0, len(targets)
        while lo < hi:  # the last target starting at or before ``before``
            mid = (lo + hi) // 2
            if phones[targets[mid]].start <= before:
                lo = mid + 1
            else:
                hi = mid
        return targets[lo - 1] if lo > 0 else 0

    def fork(self) -> DivisemeMouth:
        """A copy whose updates leave this one as it was."""
        twin = copy.copy(self)
        twin.marks, twin._targets = list(self.marks), list(self._targets)
        return twin

    def first_needed(self, phones, time: float) -> int:
        """The first phone a window may still start at (windows only move on)."""
        return self._window_start(phones)

    def forget(self, k: int) -> None:
        """The first ``k`` phones are dropped: indices move down by ``k``."""
        self._targets = [t - k for t in self._targets if t >= k]
        self._seen = max(self._seen - k, 0)
        self.marks[4] = self.marks[4] - k

    def weights(self, times: np.ndarray, end: float = math.inf) -> np.ndarray:
        """The AU weights at ``times`` (every one before the last final landmark); ``end``:
        the line's end once it is known."""
        marks = LandmarkSet(*self.marks, self.db.au_names)
        if self.dynamics is not None:
            from ..methods.dynamics import smoothed_weights

            out = smoothed_weights(marks, self.db.au_names, times, self.dynamics, self.held,
                                   self.parameters.contact_degree, self.step, end)
        else:
            out = interpolate(marks, self.db.au_names, times)
        self._trim(float(times[-1]) - self.reach if len(times) else None)
        return out

    def _trim(self, done: float | None) -> None:
        """Drop the landmarks no frame after ``done`` needs (all but the last at or before it)."""
        if done is None or not len(self.marks[0]):
            return
        k = int(np.searchsorted(self.marks[0], done, side="right")) - 1
        if k > 0:
            self.marks = [a[k:] for a in self.marks]


class DominanceMouth:
    """Cohen & Massaro's blend over the phones within the dominances' reach."""

    def __init__(self, db, table, parameters, fps):
        from ..methods import cohen_massaro

        self.db, self.table = db, table
        self.parameters = parameters or cohen_massaro.default_parameters()
        model = cohen_massaro._compiled(self.parameters, db.au_names, table)
        pause = self.parameters.pause.reach(self.parameters.negligible)
        ramp = self.parameters.pause_ramp_s
        self.step = fps.denominator / fps.numerator
        #: seconds of phones a frame needs after it (and before it)
        self.ahead = max(float(model.reach[:, 0].max()), pause[0], ramp)
        self.behind = max(float(model.reach[:, 1].max()), pause[1], ramp)
        self._starts: list[float] = []

    def update(self, phones, scale, final_upto: int, ended: bool) -> float:
        if ended:
            return math.inf
        last = phones[-1]
        known = last.start if last.symbol == PAUSE else last.end
        return known - self.ahead

    def fork(self) -> DominanceMouth:
        """A copy whose updates leave this one as it was."""
        twin = copy.copy(self)
        twin._starts = list(self._starts)
        return twin

    def first_needed(self, phones, time: float) -> int:
        """The first phone the window of a frame at ``time`` or later may start at."""
        starts = self._starts
        starts.extend(p.start for p in phones[len(starts):])
        before = time - self.behind - LEFT_MARGIN * self.step
        return max(bisect.bisect_right(starts, before) - 1, 0)

    def forget(self, k: int) -> None:
        del self._starts[:k]

    def weights_for(self, phones, times: np.ndarray) -> np.ndarray:
        from ..methods import cohen_massaro

        if not len(times):
            return np.zeros((0, len(self.db.au_names)), np.float32)
        before = float(times[0]) - self.behind - LEFT_MARGIN * self.step
        starts = self._starts
        starts.extend(p.start for p in phones[len(starts):])
        w0 = max(bisect.bisect_right(starts, before) - 1, 0)
        window = Utterance(tuple(phones[w0:]))
        return cohen_massaro.weights(window, self.db, self.table, times, self.parameters)
