"""Stream: timed phonemes in as they arrive, every frame out as soon as it is final.

A Stream is made from ShotSettings (method, fps, start frame, database, reduction, the
living head) and gives, frame by frame, exactly what diviseme.pipeline.make_tracks gives
for the whole line: the same float32 weights, the same joint rotations, bit for bit,
however the phones are split into pushes.
"""

from __future__ import annotations

import bisect
import copy
import math
from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np

from ..errors import InputError
from ..phonemes import PAUSE
from ..tracks import frame_times
from ..utterance import Phone, PhoneChecker, Utterance
from .frames import FrameRun

__all__ = ["KEEP_BEHIND", "Latency", "Stream"]

#: phones behind everything a stream may still read (its next frame's phone, its window, the
#: word whose stress is being read) that gather before they are dropped: a stream holds the
#: phones ahead of its last frame and at most this many behind, however long the line
KEEP_BEHIND = 4096


def _is_vowel(symbol: str) -> bool:
    from ..reduction import _is_vowel as vowel

    return vowel(symbol)


@dataclass(frozen=True)
class Latency:
    """How far ahead of a frame the phones must be known before it comes out.

    ``bound_s``: the stated bound in seconds (None where the method's look-ahead is a
    number of phones, not of seconds: the di-viseme method waits for the next vowel or
    pause after a frame's consonants); ``seconds`` and ``frames``: the most this stream
    has needed so far.
    """

    seconds: float
    frames: int
    bound_s: float | None
    rule: str


class Stream:
    """Lip sync for phonemes as they arrive: ``push``/``push_many`` return the frames that
    became final, ``end`` the rest of the line."""

    def __init__(self, settings=None, *, living_head: bool = True, database=None,
                 unknown: str | None = None, keep_behind: int = KEEP_BEHIND):
        from ..pipeline.settings import ShotSettings, Source
        from ..pipeline.shot import living_head_options
        from ..visemes import default_viseme_table

        settings = settings or ShotSettings(source=Source(kind="text"))
        self.settings = settings
        self.method = settings.method
        self.fps: Fraction = settings.fps
        self.start_frame = int(settings.start_frame)
        if database is None:
            from ..database_file import load_database

            database = load_database(settings.database) if settings.database else None
        if database is None:
            from ..database import default_database

            database = default_database()
        self.db, self.table = database, default_viseme_table()
        self.reduction = None
        if self.method == "diviseme":
            from .mouth import DivisemeMouth

            if settings.reduction:
                from ..reduction import default_reduction

                self.reduction = default_reduction()
            dynamics = None
            if settings.dynamics:
                from ..methods.dynamics import default_dynamics

                dynamics = default_dynamics()
            self.mouth = DivisemeMouth(self.db, self.table, None, self.fps, dynamics)
            self._rule = ("the next vowel or pause after the consonants that follow a frame "
                          "(and its word's end where stress is read from the words), "
                          "+ 3 frames")
            if dynamics is not None:
                self._rule += f" + {self.mouth.reach:.3f} s for the dynamics' smoothing"
            mouth_bound = None
        else:
            from .mouth import DominanceMouth

            self.mouth = DominanceMouth(self.db, self.table, None, self.fps)
            mouth_bound = self.mouth.ahead
            self._rule = (f"{mouth_bound:.3f} s: the longest reach of a dominance before its "
                          "centre (where it falls to 'negligible')")
        options = living_head_options(settings.living_head) if living_head else None
        self.living = None
        if options is not None:
            from .living import LivingHead

            self.living = LivingHead(self.fps, list(self.db.au_names), **options)
            self._rule += (f"; living head: {self.living.ahead:.3f} s before an accented "
                           "vowel, and a blink's length where one starts")
            mouth_bound = None if mouth_bound is None else max(mouth_bound, self.living.ahead)
        self._bound = mouth_bound
        self.au_names = tuple(self.db.au_names) + (tuple(self.living.names) if self.living else ())
        self.joint_names = tuple(self.living.joint_names) if self.living else ()
        self.checker = PhoneChecker(unknown=unknown or settings.source.unknown)
        self.words: list[str] = []
        self._word_key = None
        self._starts: list[float] = []
        self._stressed = 0  # phones before it have their final stress
        self._scales: list[float] = []
        self._scale_cache: dict[tuple, float] = {}
        self._next = 0  # index of the next frame to give
        self._ahead = 0.0
        self.ended = False
        self.keep_behind = max(int(keep_behind), 1)
        self.forgotten = 0  # phones dropped from the front (see KEEP_BEHIND)
        self._spoke = False  # a dropped phone was speech
        self.step = self.fps.denominator / self.fps.numerator

    # -- input ------------------------------------------------------------------------

    @property
    def phones(self) -> list[Phone]:
        """The phones held: the line's from ``forgotten`` on (the whole line until
        KEEP_BEHIND phones lie behind every frame still to come)."""
        return self.checker.phones

    def pending(self) -> int:
        """Phones that reach past the last frame given (their frames are still to come)."""
        return len(self._starts) - max(bisect.bisect_right(self._starts, self._next * self.step) - 1, 0)

    @property
    def latency(self) -> Latency:
        return Latency(self._ahead, math.ceil(self._ahead / self.step - 1e-9), self._bound,
                       self._rule)

    def push(self, phone: str | Phone, start: float | None = None, end: float | None = None,
             *, stress: int | None = None, word: str | None = None,
             word_index: int | None = None) -> FrameRun:
        """One phone (SAMPA) from ``start`` to ``end`` s; ``word`` is the text of the word
        it belongs to (a new word starts where ``word_index``, else the text, changes)."""
        self.add(phone, start, end, stress, word, word_index)
        return self.advance()

    def push_many(self, chunk) -> FrameRun:
        """Several phones: Phone objects, (phone, start, end) tuples or dicts with the
        keys of ``push``."""
        for item in chunk:
            if isinstance(item, Phone):
                self.add(item, None, None, None, None, None)
            elif isinstance(item, dict):
                self.add(item.get("phone"), item.get("start"), item.get("end"),
                          item.get("stress"), item.get("word"), item.get("word_index"))
            else:
                self.add(*item, None, None, None)
        return self.advance()

    def push_utterance_phones(self, phones, words) -> FrameRun:
        """Phones of an Utterance (their ``word`` an index into ``words``)."""
        if self._take_run(phones, words):
            return self.advance()
        for p in phones:
            text = words[p.word] if p.word is not None and p.word < len(words) else None
            self.add(p, None, None, None, text, p.word if text is not None else None)
        return self.advance()

    def end(self) -> FrameRun:
        """The end of the line: every frame still to come."""
        if self.ended:
            return self._empty()
        if not self._spoke and (not self.phones or all(p.symbol == PAUSE for p in self.phones)):
            raise InputError("the utterance holds only silence: no phonemes to animate")
        self.ended = True
        return self.advance()

    def _take_run(self, phones, words) -> bool:
        """Phones of an Utterance taken at once, as ``add`` takes them one by one, where none
        needs normalising (the common case); False, with nothing taken, otherwise."""
        if self.ended or not phones:
            return False
        run, added, key = phones, [], self._word_key
        if any(p.word is not None for p in phones):
            count, run, n_words = len(self.words), [], len(words)
            for p in phones:
                w = p.word
                text = words[w] if w is not None and w < n_words else None
                index = None
                if text is None:
                    key = None
                else:
                    if not isinstance(text, str):
                        return False
                    if key != ("index", w) or not count:
                        added.append(text)
                        count += 1
                        key = ("index", w)
                    index = count - 1
                if index != w:
                    p = Phone(p.symbol, p.start, p.end, p.stress, index, p.label, p.where)
                run.append(p)
        else:
            key = None
        starts = [p.start for p in run]
        if not self.checker.add_run(run, starts, [p.end for p in run]):
            return False
        self.words.extend(added)
        self._word_key = key
        self._starts.extend(starts)
        return True

    def add(self, phone, start=None, end=None, stress=None, word=None, word_index=None) -> None:
        """Take one phone as ``push`` does, without making frames (``advance`` makes them)."""
        if self.ended:
            raise InputError("the line has ended: start a new stream for the next one")
        if isinstance(phone, Phone):
            symbol, start, end = phone.symbol, phone.start, phone.end
            stress = phone.stress if stress is None else stress
            label, where = phone.label, phone.where
        else:
            if not isinstance(phone, str) or not phone:
                raise InputError(f"phone {phone!r}: give a SAMPA symbol")
            for name, value in (("start", start), ("end", end)):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InputError(f"phone {phone!r}: {name} {value!r} is not a number (seconds)")
            if stress is not None and (isinstance(stress, bool) or stress not in (0, 1, 2)):
                raise InputError(f"phone {phone!r}: stress {stress!r} must be 0, 1 or 2")
            symbol, start, end, label, where = phone, float(start), float(end), None, None
        index = None
        words_before, key_before = len(self.words), self._word_key
        if word is not None:
            if not isinstance(word, str):
                raise InputError(f"phone {symbol!r}: word {word!r} must be text")
            key = ("index", word_index) if word_index is not None else ("text", word)
            if key != self._word_key or not self.words:
                self.words.append(word)
                self._word_key = key
            index = len(self.words) - 1
        else:
            self._word_key = None
        p = Phone(symbol, start, end, stress, index, label, where)
        try:
            self.checker.add(p)
        except InputError:  # nothing of a refused phone stays
            del self.words[words_before:]
            self._word_key = key_before
            raise
        for q in self.phones[len(self._starts):]:
            self._starts.append(q.start)

    def fork(self) -> Stream:
        """A copy that phones may be tried on (provisional frames): what it is given and
        what it makes leave this stream as it was. Its phones are those held, so forking
        costs a list copy of them; the mouth's and living head's windows stay as short."""
        twin = copy.copy(self)
        twin.checker = copy.copy(self.checker)
        twin.checker.phones = list(self.checker.phones)
        twin.words, twin._starts = list(self.words), list(self._starts)
        twin._scales = list(self._scales)
        twin.mouth = self.mouth.fork()
        if self.living is not None:
            twin.living = self.living.fork()
        return twin

    @property
    def next_frame(self) -> int:
        """The index (from the start frame) of the next frame this stream will make final."""
        return self._next

    def ended_with(self, phones, first: int, count: int) -> FrameRun:
        """The frames ``first`` .. ``first + count - 1`` as they would be were the line to end
        after ``phones`` (dicts of phone, start, end and stress), made on a fork: this stream
        is left as it was (provisional frames for live audio). Silence so far rests."""
        twin = self.fork()
        twin._next = first  # its frames start here (the head's rate limiter from the last final)
        for item in phones:
            twin.add(item["phone"], item["start"], item["end"], item.get("stress"))
        twin._spoke = True
        return twin.end()[:count]

    # -- output -----------------------------------------------------------------------

    def _stress_final(self) -> int:
        """Mark the stress of the words now complete; the index of the first phone whose
        stress or reduction may still change."""
        phones = self.phones
        n = len(phones)
        upto = n
        last = phones[-1].word
        if not self.ended and last is not None and self.reduction is not None:
            # eSpeak NG's reading of the word gives its unmarked vowels their stress, by
            # their place among the word's vowels: they wait for the word's end
            k = n
            while k > 0 and phones[k - 1].word == last:
                k -= 1
                if phones[k].stress is None and _is_vowel(phones[k].symbol):
                    upto = k
        if self.reduction is not None and upto > self._stressed:
            lo = self._stressed  # from the start of its word: a word is read whole
            while lo > 0 and phones[lo].word is not None and phones[lo - 1].word == phones[lo].word:
                lo -= 1
            chunk = phones[lo:upto]
            if any(p.word is not None for p in chunk):
                from ..speech.stress import mark_stress

                marked = mark_stress(Utterance(tuple(chunk), self.words))
                phones[lo:upto] = list(marked.phones)
            self._scales.extend(self._scale(phones[self._stressed:upto]))
            self._stressed = upto
        return upto

    def _scale(self, chunk) -> list[float]:
        """The reduction factors of ``chunk``, each what ``phone_scales`` gives the phone
        alone in its word (a factor depends on the phone, its stress and its word only)."""
        cache, words = self._scale_cache, self.words
        out = []
        for p in chunk:
            key = (p.symbol, p.stress, None if p.word is None else words[p.word])
            factor = cache.get(key)
            if factor is None:
                alone = replace(p, word=None if p.word is None else 0)
                factor = float(self.reduction.phone_scales(
                    Utterance((alone,), () if p.word is None else (key[2],)))[0])
                if len(cache) < 1 << 16:
                    cache[key] = factor
            out.append(factor)
        return out

    def advance(self) -> FrameRun:
        """The frames that the phones taken so far make final, not given before."""
        phones = self.phones
        if not phones:
            return self._empty()
        upto = self._stress_final()
        scale = self._scales if self.reduction is not None else None
        limit = self.mouth.update(phones, scale, upto, self.ended)
        duration = None
        count = None
        if self.ended:
            count = len(frame_times(phones[-1].end, self.fps))
            duration = float(count - 1) * self.step
        if self.living is not None:
            open_pause = (not self.ended) and phones[-1].symbol == PAUSE
            fed = min(upto, len(phones) - 1) if open_pause else upto
            limit = min(limit, self.living.feed(phones, fed, phones[-1].end, duration))
        last = count if count is not None else self._frames_before(limit)
        if last <= self._next:
            return self._empty()
        times = np.arange(self._next, last, dtype=np.float64) * self.step
        if self.method == "diviseme":
            speech = self.mouth.weights(times, phones[-1].end if self.ended else math.inf)
        else:
            speech = self.mouth.weights_for(phones, times)
        rotations = None
        if self.living is not None:
            weights, rotations = self.living.frames(times, speech)
        else:
            weights = speech
        if not self.ended:
            self._ahead = max(self._ahead, phones[-1].end - float(times[0]))
        lo = max(bisect.bisect_right(self._starts, float(times[0])) - 1, 0)
        index = np.searchsorted(np.asarray(self._starts[lo:]), times, side="right") - 1 + lo
        out = FrameRun(self.start_frame + self._next, times, weights, self.au_names, index,
                       phones, rotations, self.joint_names)
        self._next = last
        if not self.ended:
            self._forget()
        return out

    def _forget(self) -> None:
        """Drop the phones nothing still to come can read, once ``keep_behind`` of them have
        gathered (the runs given keep the list they were made with)."""
        phones = self.phones
        k = max(bisect.bisect_right(self._starts, self._next * self.step) - 1, 0)
        if k < self.keep_behind:
            return
        k = min(k, self.mouth.first_needed(phones, self._next * self.step))
        if self.reduction is not None:  # the word whose stress is read next is read whole
            lo = min(self._stressed, len(phones) - 1)
            while lo > 0 and phones[lo].word is not None and phones[lo - 1].word == phones[lo].word:
                lo -= 1
            k = min(k, lo)
        if self.living is not None:
            k = min(k, self.living.fed)
        if k < self.keep_behind:
            return
        self._spoke = self._spoke or any(p.symbol != PAUSE for p in phones[:k])
        kept = phones[k:]
        first_word = next((p.word for p in kept if p.word is not None), None)
        m = len(self.words) - 1 if first_word is None else first_word
        m = max(min(m, len(self.words) - 1), 0)
        if m:
            kept = [p if p.word is None else Phone(p.symbol, p.start, p.end, p.stress,
                                                   p.word - m, p.label, p.where) for p in kept]
            self.words = self.words[m:]
        self.checker.phones = kept
        self._starts = self._starts[k:]
        self._scales = self._scales[k:]
        self._stressed -= k
        self.mouth.forget(k)
        if self.living is not None:
            self.living.forget(k)
        self.forgotten += k

    def _empty(self) -> FrameRun:
        return FrameRun(self.start_frame + self._next, np.zeros(0),
                        np.zeros((0, len(self.au_names)), np.float32), self.au_names,
                        np.zeros(0, np.int64), self.phones)

    def _frames_before(self, limit: float) -> int:
        """The number of frames whose time is before ``limit``."""
        if limit == math.inf:  # pragma: no cover - only once ended
            raise AssertionError("an open line has no last frame")
        if limit <= 0:
            return 0
        k = int(math.ceil(limit / self.step))
        while k > 0 and float(k - 1) * self.step >= limit:
            k -= 1
        while float(k) * self.step < limit:
            k += 1
        return k
