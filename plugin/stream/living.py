"""The living head of a stream: emotion, blinks, brows and head motion frame by frame.

The same functions as diviseme.motion.combine.animate, fed as the phones come: blinks
from a BlinkClock (decided once the pauses before them are known and the line is known
to last until their end), brow raises and nods from the accents picked so far, the head's
rate limiter carried from frame to frame. A frame is final when no accent, pause or
blink still to come can reach it: ``lead`` s before an accented vowel for the brows,
``nod.lead + nod.duration / 2`` before its middle for the nods.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..errors import InputError
from ..motion.blinks import BlinkClock, blink_weights
from ..motion.brows import pick_accents, raise_weights
from ..motion.combine import _check_expressiveness, yield_to_speech
from ..motion.emotion import default_emotion_set, emotion_weights, parse_emotion
from ..motion.head_motion import _limit, joint_motion, max_step, raw_angles, sway_phases
from ..motion.parameters import default_motion_parameters
from ..phonemes import PAUSE

__all__ = ["LivingHead"]


class LivingHead:
    """animate's arrays for a stream, a run of frames at a time."""

    def __init__(self, fps, speech_names: list[str], *, emotion=None, emotion_marks=None,
                 blinks: bool = True, brows: bool = True, head_motion: bool = True,
                 expressiveness: float = 1.0, seed: int = 0, emotions=None, parameters=None):
        self.emotions = emotions or default_emotion_set()
        self.params = params = parameters or default_motion_parameters()
        self.expressiveness = _check_expressiveness(expressiveness, params)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(f"seed {seed!r} must be a whole number >= 0")
        if isinstance(emotion, str):
            emotion = parse_emotion(emotion, self.emotions)
        self.emotion, self.marks = emotion, list(emotion_marks or [])
        self.names = self.emotions.shape_names
        clash = [n for n in self.names if n in speech_names]
        if clash:
            raise InputError(f"the tracks already hold {', '.join(clash)}: animate them only once")
        self.speech_names = list(speech_names)
        self.column = {n: i for i, n in enumerate(self.names)}
        self.fps = fps
        self.blinks = blinks
        self.brows = brows and self.expressiveness > 0
        self.head_motion = head_motion
        shapes = (list(params["blinks"]["shapes"]) if blinks else []) + (
            [params["brows"]["shape"]] if self.brows else [])
        for shape in shapes:
            if shape not in self.column:
                raise InputError(f"motion shape {shape!r} is not in the emotion set "
                                 f"({', '.join(self.names)})", self.emotions.where)
        self.clock = BlinkClock(params["blinks"], fps, np.random.default_rng([seed, 1]))
        self.phases = sway_phases(params["head_motion"], np.random.default_rng([seed, 2]))
        self.accented = {1: [], 2: []}
        self.nodding: list = []
        self.previous = None  # the limited head rotation of the last frame made
        self.joint_names = list(params["head_motion"]["joints"]) if head_motion else []
        self._fed = 0
        nod = params["head_motion"]["nod"]
        self.ahead = max(params["brows"]["lead"] if self.brows else 0.0,
                         nod["lead"] + 0.5 * nod["duration"] if head_motion else 0.0)

    def feed(self, phones, upto: int, lasts: float, duration: float | None) -> float:
        """Take the phones before ``upto`` (final, stress included); the line lasts at
        least ``lasts`` s, and ``duration`` is its last frame's time once it has ended.
        Returns the time before which frames are final."""
        new = phones[self._fed:upto]
        self._fed = max(self._fed, upto)
        bp, brows = self.params["blinks"], self.params["brows"]
        for p in new:
            if p.symbol == PAUSE and p.duration >= bp["long_pause"]:
                self.clock.add_pause(p.start, p.end)
        if self.brows:
            for stress in (1, 2):
                pick_accents(new, stress, brows["min_gap"], self.accented[stress])
        if self.head_motion:
            pick_accents(new, 1, self.params["head_motion"]["nod"]["min_gap"], self.nodding)
        if duration is not None:
            if self.blinks:
                self.clock.advance(math.inf, duration, duration)
            return math.inf
        known = phones[upto].start if upto < len(phones) else phones[-1].end
        limit = known - self.ahead
        if self.blinks:
            limit = min(limit, self.clock.advance(known, lasts))
        return limit

    def fork(self) -> LivingHead:
        """A copy whose feeding and frames leave this one as it was (the blink clock's
        random state included)."""
        twin = copy.copy(self)
        twin.clock = clock = copy.copy(self.clock)
        clock.blinks, clock.todo = list(clock.blinks), list(clock.todo)
        bits = type(clock.rng.bit_generator)()
        bits.state = clock.rng.bit_generator.state
        clock.rng = np.random.Generator(bits)
        twin.accented = {s: list(kept) for s, kept in self.accented.items()}
        twin.nodding = list(self.nodding)
        return twin

    @property
    def fed(self) -> int:
        """The phones taken so far (those before it are not read again)."""
        return self._fed

    def forget(self, k: int) -> None:
        """The first ``k`` phones are dropped (at most those taken)."""
        self._fed -= k

    def frames(self, times: np.ndarray, speech: np.ndarray):
        """(weights float32 with the non-speech AUs after the speech ones, joint rotations
        (frames, joints, 4) or None) at ``times``, which follow the last run's."""
        params = self.params
        extra = emotion_weights(times, self.emotions, self.emotion, self.marks,
                                params["emotion"]["ramp"])
        if len(times):
            t0, t1 = float(times[0]), float(times[-1])
            if self.blinks:
                bp = params["blinks"]
                near = [b for b in self.clock.blinks if b.end >= t0 and b.start <= t1]
                lids = blink_weights(times, near, bp)
                for shape in bp["shapes"]:
                    extra[:, self.column[shape]] += lids
            if self.brows:
                b = params["brows"]
                near = {s: [p for p in kept if p.end + b["release"] >= t0
                            and p.start - b["lead"] <= t1] for s, kept in self.accented.items()}
                extra[:, self.column[b["shape"]]] += raise_weights(times, near, b,
                                                                   self.expressiveness)
        np.clip(extra, 0.0, 1.0, out=extra)
        speech64 = np.asarray(speech, dtype=np.float64)
        extra = yield_to_speech(extra, self.names, speech64, self.speech_names, self.emotions)
        rotations = None
        if self.head_motion and len(times):
            hm = params["head_motion"]
            nod = hm["nod"]
            half = 0.5 * nod["duration"]
            near = [p for p in self.nodding
                    if p.mid - nod["lead"] + half >= t0 and p.mid - nod["lead"] - half <= t1]
            angles = _limit(raw_angles(times, self.phases, near, hm, self.expressiveness),
                            hm["max_angle"], max_step(hm, self.fps), self.previous)
            self.previous = angles[-1].copy()
            rotations = joint_motion(angles, hm).rotations
        weights = np.concatenate([speech64, np.round(extra, 6)], axis=1).astype(np.float32)
        self._prune(times)
        return weights, rotations

    def _prune(self, times) -> None:
        """Forget the accents and blinks no later frame can reach."""
        if not len(times):
            return
        t = float(times[-1])
        release = self.params["brows"]["release"]
        for kept in self.accented.values():
            while len(kept) > 1 and kept[0].end + release < t:
                kept.pop(0)
        blinks = self.clock.blinks
        while len(blinks) > 1 and blinks[0].end < t:
            blinks.pop(0)
        nod = self.params["head_motion"]["nod"]
        while len(self.nodding) > 1 and self.nodding[0].mid - nod["lead"] + nod["duration"] < t:
            self.nodding.pop(0)
