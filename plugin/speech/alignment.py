"""Recorded dialogue plus its transcript to timed phonemes, by PocketSphinx forced alignment."""

from __future__ import annotations

import os
import re
import threading
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from ..alphabets import to_sampa
from ..errors import InputError, SpeechError
from ..memory import trim_heap
from ..phonemes import PAUSE
from ..utterance import Phone, Utterance, build
from .audio import SILENCE_RMS, Audio
from .dictionary import pronounce, transcript_words
from .take import Take

#: The acoustic model's input rate and frame rate.
DECODER_RATE = 16000
FRAME = 0.01
#: Per-frame acoustic score (log base 1.0001, normalised by PocketSphinx to the frame's best
#: senone) above which a frame fits its phone; matched speech sits near -10 to -25, audio
#: aligned to the wrong words near -60 to -90 (measured on ARCTIC and Harvard recordings).
FIT_SCORE = -40.0
#: Below this share of well-fitting frames the transcript is taken not to match the audio:
#: real speech with its own words measured 0.86-1.00, eSpeak NG voices 0.37-0.85, real speech
#: with other words 0.18-0.27 (when PocketSphinx finds any path at all).
MIN_CONFIDENCE = 0.35
#: Beams far wider than decoding needs: alignment only follows one word sequence.
_BEAM = 1e-100
#: Probability of an optional silence between two words. PocketSphinx's default (0.005) is
#: tuned against word insertions in free decoding; with the words fixed, that penalty only
#: makes the aligner stretch a word's last phone over the pause after it. Making a pause as
#: likely as none moved 8 Harvard boundaries (258 -> 266 of 309 within 50 ms of Gentle) and
#: left ARCTIC and eSpeak's own timing unchanged; 0.5-2 all measured 85.4-86.1 %.
_SILPROB = 1.0
#: Takes longer than this are aligned phone by phone in chunks of about CHUNK_SECONDS, cut
#: in pauses found by a first, word-level pass over the whole take (see _Aligner.align_long).
LONG_TAKE_SECONDS = 90.0
CHUNK_SECONDS = 30.0
_BYTES_PER_FRAME = int(DECODER_RATE * FRAME) * 2  # 16-bit mono
_FILLERS = re.compile(r"^(<s>|</s>|<sil>|\[.*\]|\+.*\+|sil)$", re.IGNORECASE)


@dataclass(frozen=True)
class AlignedWord:
    word: str
    start: float
    end: float
    fit: float  # share of its frames that fit their phones


@dataclass(frozen=True)
class Alignment:
    """The aligned utterance, what was added to the dictionary and how well it fits."""

    utterance: Utterance
    words: tuple[AlignedWord, ...]
    phones: tuple[tuple[str, float, float], ...]  # decoder phone, start, end (pauses as SIL)
    confidence: float
    added_words: dict[str, list[str]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


class _Aligner:
    """One PocketSphinx decoder for the process, holding only the words it has been given.

    Loading all of CMUdict's 134,000 words and the unused language model took a third of
    a second; each line's words are looked up in the file instead (speech/cmudict.py) and added
    with their alternate pronunciations, in the file's order, so the search is the one
    the whole dictionary gave.
    """

    def __init__(self):
        try:
            import pocketsphinx
        except ImportError:
            raise SpeechError("PocketSphinx is not installed: pip install pocketsphinx") from None
        model = pocketsphinx.get_model_path()
        self.decoder = pocketsphinx.Decoder(
            hmm=os.path.join(model, "en-us", "en-us"),
            # no language model: alignment searches the transcript's own word graph
            dict=os.devnull, lm=None, samprate=DECODER_RATE, loglevel="FATAL",
            beam=_BEAM, wbeam=_BEAM, pbeam=_BEAM, silprob=_SILPROB,
            # the lattice pass can hand the phone pass words shorter than their HMMs
            bestpath=False,
        )
        self.lock = threading.Lock()

    def ensure_words(self, words: list[str]) -> dict[str, list[str]]:
        """Add the words the decoder lacks; those CMUdict lacks too (pronounced by eSpeak NG)."""
        from .cmudict import entries

        missing = [w for w in dict.fromkeys(words) if self.decoder.lookup_word(w) is None]
        found = entries(missing)
        lines = [line for word in missing for line in found.get(word, ())]
        added: dict[str, list[str]] = {w: pronounce(w) for w in missing if w not in found}
        lines += [(word, " ".join(phones)) for word, phones in added.items()]
        for n, (word, phones) in enumerate(lines):
            try:
                self.decoder.add_word(word, phones, update=n == len(lines) - 1)
            except RuntimeError:
                raise SpeechError(f"the decoder refused the pronunciation {phones} "
                                  f"for {word!r}") from None
        return added

    def word_segments(self, pcm: bytes, words: list[str]):
        """The first pass alone: (word, first frame, last frame) over the whole take, or None."""
        try:
            if not self._word_pass(pcm, words):
                return None
            return [(s.word, s.start_frame, s.end_frame) for s in self.decoder.seg()]
        except RuntimeError:
            return None

    def _word_pass(self, pcm: bytes, words: list[str]) -> bool:
        """Decode the take against the words; True when the decoder found a hypothesis."""
        d = self.decoder
        d.set_align_text(" ".join(words))
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()
        return d.hyp() is not None

    def align_long(self, pcm: bytes, words: list[str]):
        """Phones of a long take, chunk by chunk between the word boundaries of a first pass.

        The phone pass keeps a table of every frame by every HMM state of its words, so its
        memory grows with the square of the take; in chunks of about CHUNK_SECONDS it grows
        with the take.
        """
        segments = self.word_segments(pcm, words)
        if not segments:
            return None
        out = []
        for first, last, chunk_words in _chunks(segments):
            if not chunk_words:
                out.append(("<sil>", [("SIL", first, last - first + 1, 0)]))
                continue
            found = self.align(pcm[first * _BYTES_PER_FRAME:(last + 1) * _BYTES_PER_FRAME],
                               chunk_words)
            if not found:
                return None
            out += [(name, [(p, start + first, duration, score) for p, start, duration, score
                            in segs]) for name, segs in found]
        return out

    def align(self, pcm: bytes, words: list[str]):
        d = self.decoder
        try:
            if not self._word_pass(pcm, words):
                return None
            d.set_alignment()
            d.start_utt()
            d.process_raw(pcm, full_utt=True)
            d.end_utt()
            found = d.get_alignment()
        except RuntimeError:
            return None
        if found is None:
            return None
        return [(w.name, [(p.name, p.start, p.duration, p.score) for p in w]) for w in found]


def arpabet_phones(label: str, t0: float, t1: float):
    """(SAMPA symbol, start, end, stress) of each phone a decoder's ARPAbet label stands for,
    sharing its time evenly."""
    parts = to_sampa(label, "arpabet")
    step = (t1 - t0) / max(len(parts), 1)
    return [(symbol, t0 + k * step, t0 + (k + 1) * step, stress)
            for k, (symbol, stress) in enumerate(parts)]


def _chunks(segments) -> list[tuple[int, int, list[str]]]:
    """(first frame, last frame, words) runs of about CHUNK_SECONDS, cut in the middle of pauses."""
    chunk_frames = int(CHUNK_SECONDS / FRAME)
    out = []
    start = 0
    words: list[str] = []
    for word, first, last in segments:
        filler = bool(_FILLERS.match(word))
        if filler and words and last - start >= chunk_frames:
            cut = (first + last) // 2
            out.append((start, cut, words))
            start, words = cut + 1, []
        elif not filler:
            words.append(word)
    last_frame = segments[-1][2]
    if start <= last_frame:
        out.append((start, last_frame, words))
    return out


@cache
def _aligner() -> _Aligner:
    return _Aligner()


def release() -> None:
    """Drop the process's decoder and give the memory it held back to the system.

    After a long take the decoder keeps its search tables (44 MiB for a minute); a
    one-shot sync drops them before USD loads, so the two peaks do not add up. The next
    alignment makes a new decoder, in about 15 ms now that it loads no dictionary.
    """
    _aligner.cache_clear()
    trim_heap()


def check_take(audio: Audio | Take, where: str | None,
               purpose: str = "to align the transcript to") -> None:
    """Refuse a take that is empty, too short or too long to decode, or silent."""
    if audio.frames == 0:
        raise InputError("the audio is empty: no samples", where)
    if audio.duration < 0.1:
        raise InputError(f"the audio is {audio.duration * 1000:.0f} ms long: too short to hold "
                         "speech", where)
    from .audio import MAX_TAKE_SECONDS

    if audio.duration > MAX_TAKE_SECONDS:
        raise InputError(f"the take is {audio.duration / 60:.1f} minutes long; at most "
                         f"{MAX_TAKE_SECONDS / 60:g} minutes are aligned at once (split it at a "
                         "pause and sync the parts)", where)
    level = audio.rms()
    if level < SILENCE_RMS:
        db = 20 * np.log10(level) if level > 0 else -np.inf
        raise SpeechError(f"the audio is silent (RMS {db:.0f} dBFS): nothing {purpose}", where)


def align(audio: Audio | Take, transcript: str, *, unknown: str = "error", source: str = "",
          min_confidence: float = MIN_CONFIDENCE, on_start=None) -> Alignment:
    """Align ``transcript`` to ``audio`` at phone level; refuse audio that does not match.
    ``on_start`` is called once the inputs pass their checks, as decoding begins. A Take
    (speech/take.py) brings its 16 kHz PCM and levels read a block at a time."""
    audio = audio if isinstance(audio, Take) else Take.of(audio)
    where = source or audio.source or None
    words = transcript_words(transcript)
    check_take(audio, where)
    if on_start is not None:
        on_start()
    pcm = audio.pcm
    aligner = _aligner()
    with aligner.lock:
        added = aligner.ensure_words(words)
        if audio.duration > LONG_TAKE_SECONDS:
            found = aligner.align_long(pcm, words)
        else:
            found = aligner.align(pcm, words)
    if not found:
        # a signal that lands inside the decoder's C code comes back as a failed decode:
        # a stop asked for is reported as the stop, not as audio that does not match
        from ..interrupts import check

        check()
        raise SpeechError(
            f"the audio does not match the transcript: PocketSphinx found no way to fit the "
            f"{len(words)} words into {audio.duration:.2f} s of audio (check that the "
            "transcript is the words spoken, in order)", where)
    return _result(found, audio, added, transcript, unknown, source, min_confidence)


def _result(found, audio: Take, added, transcript: str, unknown: str, source: str,
            min_confidence: float) -> Alignment:
    phones: list[Phone] = []
    decoder_phones: list[tuple[str, float, float]] = []
    aligned_words: list[AlignedWord] = []
    scores: list[tuple[float, int]] = []
    warnings: list[str] = []
    word_index = 0
    for name, segs in found:
        filler = bool(_FILLERS.match(name))
        base = re.sub(r"\(\d+\)$", "", name)
        fits = 0
        frames = 0
        for phone, start, duration, score in segs:
            if duration <= 0:
                continue
            t0, t1 = start * FRAME, (start + duration) * FRAME
            per_frame = score / duration
            scores.append((per_frame, duration))
            frames += duration
            fits += duration if per_frame > FIT_SCORE else 0
            label = "SIL" if filler or phone.upper() in ("SIL", "+NSN+", "+SPN+") else phone
            decoder_phones.append((label, t0, t1))
            if label == "SIL":
                if filler and t1 - t0 >= 0.5 and per_frame <= FIT_SCORE:
                    warnings.append(f"the pause at {t0:.2f}-{t1:.2f} s sounds like speech: "
                                    "are words missing from the transcript there?")
                phones.append(Phone(PAUSE, t0, t1, label=phone, where=f"{t0:.2f} s"))
                continue
            for symbol, start, end, stress in arpabet_phones(phone, t0, t1):
                phones.append(Phone(symbol, start, end, stress=stress, word=word_index,
                                    label=phone, where=f"{base} {t0:.2f}-{t1:.2f} s"))
        if not filler and segs:
            first, last = segs[0], segs[-1]
            aligned_words.append(AlignedWord(base, first[1] * FRAME,
                                             (last[1] + last[2]) * FRAME, fits / max(frames, 1)))
            word_index += 1
    if phones and phones[-1].end < audio.duration - 1e-6:
        phones.append(Phone(PAUSE, phones[-1].end, audio.duration, where="end of audio"))
    # stops start at their closure, not at the burst the decoder fits (speech/closures.py)
    from .closures import DECODER_STOPS, move_to_closures
    from .stress import mark_stress

    levels = audio.levels
    phones = move_to_closures(phones, levels)
    decoder_phones = move_to_closures(decoder_phones, levels, stops=DECODER_STOPS)
    total = sum(d for _, d in scores)
    confidence = sum(d for s, d in scores if s > FIT_SCORE) / total if total else 0.0
    if confidence < min_confidence:
        weak = ", ".join(f"{w.word!r} at {w.start:.2f} s" for w in aligned_words if w.fit < 0.5)
        raise SpeechError(
            f"the audio does not match the transcript: alignment confidence {confidence:.2f} "
            f"(below {min_confidence:g}); words that do not fit: {weak or 'most of them'}",
            source or audio.source or None)
    utterance = build(phones, words=[w.word for w in aligned_words], text=transcript,
                      source=source or audio.source or "sync", unknown=unknown,
                      meta={"aligner": "pocketsphinx", "confidence": round(confidence, 4)})
    utterance = mark_stress(utterance)  # the decoder's dictionary has no stress marks
    return Alignment(utterance, tuple(aligned_words), tuple(decoder_phones), confidence,
                     added, tuple(warnings))
