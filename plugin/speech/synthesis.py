"""Text to speech: eSpeak NG's audio and its own phoneme timing, as an Utterance."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SpeechError
from ..phonemes import PAUSE, default_phoneme_set
from ..utterance import Phone, PhoneChecker, Utterance, build
from . import espeak
from .audio import Audio


@dataclass(frozen=True)
class Speech:
    """What ``say`` made: the timed phonemes, the audio and eSpeak's own labels."""

    utterance: Utterance
    audio: Audio
    mnemonics: tuple[str, ...]  # eSpeak's phoneme events in order, pauses included


def check_text(text: str, where: str | None = None) -> str:
    """The text to speak, or an error for empty or whitespace-only text."""
    if text is None or not text.strip():
        raise InputError("the text is empty: give the line to speak", where)
    return text.strip()


def _checked(text: str, rate: int | None, source: str) -> str:
    text = check_text(text, source or None)
    if rate is not None and not espeak.RATE_RANGE[0] <= rate <= espeak.RATE_RANGE[1]:
        low, high = espeak.RATE_RANGE
        raise InputError(f"--rate {rate} is out of range; eSpeak NG speaks {low} to {high} "
                         "words a minute")
    return text


def _meta(voice: str, rate: int | None, sample_rate: int) -> dict:
    return {"engine": "espeak-ng", "voice": voice, "rate": rate or 175, "sample_rate": sample_rate}


def _nothing_to_speak(voice: str, text: str, source: str) -> SpeechError:
    return SpeechError("eSpeak NG found nothing to speak in this text "
                       f"(voice {voice!r}): {text[:60]!r}", source or None)


def speak(text: str, voice: str = "en", rate: int | None = None, *, unknown: str = "error",
          source: str = "") -> Speech:
    """Synthesise ``text``; phone intervals run from one phoneme event to the next."""
    text = _checked(text, rate, source)
    result = espeak.synthesise(text, voice=voice, rate=rate)
    if len(result.samples) == 0:
        raise SpeechError("eSpeak NG produced no audio for this text", source or None)
    maker = EventPhones(voice)
    phones = maker.feed(result.events, result.duration) + maker.finish(result.duration)
    if not any(p.symbol != PAUSE for p in phones):
        raise _nothing_to_speak(voice, text, source)
    samples = result.samples.astype(np.float32) / 32768.0
    utterance = build(phones, words=maker.words, text=text, source=source or "espeak-ng",
                      unknown=unknown, meta=_meta(voice, rate, result.rate))
    return Speech(utterance, Audio(samples, result.rate, "espeak-ng"), tuple(maker.mnemonics))


class LiveSpeech:
    """A line spoken as synthesis proceeds: ``pieces()`` gives, per eSpeak NG buffer, the
    sample rate, the int16 samples and the Utterance phones that became final (checked and
    normalised as ``build`` does); together they are ``speak``'s audio and phones exactly.

    Its errors are ``speak``'s: the text and rate are checked at once; the audio is held
    back until a phoneme other than a pause has come, so a line with nothing to speak is
    refused before any of it is given. An unknown phoneme is refused where it comes.
    """

    def __init__(self, text: str, voice: str = "en", rate: int | None = None, *,
                 unknown: str = "error", source: str = ""):
        self.text = _checked(text, rate, source)
        self.voice, self.rate, self.unknown, self.source = voice, rate, unknown, source
        self._maker = EventPhones(voice)
        self.words = self._maker.words  # the line's words so far (phones' ``word`` indexes it)
        self.mnemonics = self._maker.mnemonics

    def pieces(self) -> Iterator[tuple[int, np.ndarray, list[Phone]]]:
        """Once only: the line, buffer by buffer (closing it stops the synthesis)."""
        maker = self._maker
        where = self.source or "espeak-ng"
        checker = PhoneChecker(unknown=self.unknown, source=where)
        phones = checker.phones
        given, count, rate, spoken, voiced = 0, 0, 0, False, False
        held: list[np.ndarray] = []  # samples not yet given
        chunks = espeak.synthesise_chunks(self.text, self.voice, self.rate)
        try:
            for samples, events in chunks:
                rate = rate or espeak.sample_rate()
                count += len(samples)
                held.append(samples)
                for p in maker.feed(events, count / rate):
                    spoken = spoken or p.symbol != PAUSE
                    checker.add(p)
                # the last phone, a pause, may still grow into the next
                final = len(phones) - (1 if phones and phones[-1].symbol == PAUSE else 0)
                voiced = voiced or any(p.symbol != PAUSE for p in phones[given:final])
                if voiced:
                    yield rate, _joined_samples(held), phones[given:final]
                    held, given = [], final
        finally:
            chunks.close()
        if count == 0:
            raise SpeechError("eSpeak NG produced no audio for this text", self.source or None)
        for p in maker.finish(count / rate):
            spoken = spoken or p.symbol != PAUSE
            checker.add(p)
        if not spoken:
            raise _nothing_to_speak(self.voice, self.text, self.source)
        if all(p.symbol == PAUSE for p in phones):
            raise InputError("the utterance holds only silence: no phonemes to animate", where)
        yield rate, _joined_samples(held), phones[given:]


def _joined_samples(pieces: list[np.ndarray]) -> np.ndarray:
    if len(pieces) == 1:
        return pieces[0]
    return np.concatenate(pieces) if pieces else np.zeros(0, dtype="<i2")


class EventPhones:
    """eSpeak NG's events as they come, made into Phones: a phone runs from its phoneme
    event to the next (a mnemonic of several phonemes splits its interval), so it is final
    once the next phoneme event has come and the audio reaches it; ``finish`` gives the
    rest once the audio's length is known. Slivers are closed as they come (``_joined``).
    ``voice`` picks how mnemonics become SAMPA: English voices by alphabets/espeak.json,
    the others by the features of their own phoneme table (phone_features.py)."""

    def __init__(self, voice: str | None = None):
        self._to_sampa = _mapper(voice)
        self.words: list[str] = []
        self.mnemonics: list[str] = []  # eSpeak's phoneme events in order, pauses included
        self._latest: espeak.Event | None = None  # the last word event so far
        self._waiting: tuple[espeak.Event, espeak.Event | None] | None = None
        self._held: list[tuple[espeak.Event, espeak.Event | None, float]] = []
        self._n = 0
        self._last: Phone | None = None  # the last phone given

    def feed(self, events, heard: float) -> list[Phone]:
        """The phones that ``events`` (the next ones in order) make final, where the audio
        so far lasts ``heard`` seconds."""
        held = self._held
        for event in events:
            if event.kind == "word":
                self._latest = event
            elif event.kind == "phoneme":
                if self._waiting is not None:
                    before, word = self._waiting
                    held.append((before, word, max(event.time, before.time)))
                self._waiting = (event, self._latest)
        out: list[Phone] = []
        # a phone ends at the next event or at the end of the audio, whichever comes first:
        # final once the audio reaches its end
        ready = 0
        while ready < len(held) and held[ready][2] <= heard:
            self._phone(*held[ready], out)
            ready += 1
        del held[:ready]
        return out

    def finish(self, duration: float) -> list[Phone]:
        """The rest of the phones: the last phoneme event runs to the end of the audio."""
        if self._waiting is not None:
            before, word = self._waiting
            self._held.append((before, word, max(duration, before.time)))
            self._waiting = None
        out: list[Phone] = []
        for event, word, stop in self._held:
            self._phone(event, word, min(stop, duration), out)
        self._held = []
        return out

    def _phone(self, event, latest, stop: float, out: list[Phone]) -> None:
        self._n += 1
        n = self._n
        self.mnemonics.append(event.text)
        parts = self._to_sampa(event.text)
        if not parts:
            return  # a zero-length marker: its (tiny) time stays with the phone before
        words, word = self.words, None
        if parts[0][0] != PAUSE and latest is not None:
            while len(words) <= latest.word:
                words.append("")
            words[latest.word] = latest.text
            word = latest.word
        step = (stop - event.time) / len(parts)
        for k, (symbol, stress) in enumerate(parts):
            if stress is None and k == 0 and _is_vowel(symbol):
                stress = 0  # eSpeak marks every stressed syllable, so an unmarked vowel is not
            start, finish = event.time + k * step, event.time + (k + 1) * step
            p = Phone(symbol, start, finish, stress=stress,
                      word=None if symbol == PAUSE else word, label=event.text,
                      where=f"espeak-ng phoneme {n} {event.text!r} at {start:.3f} s")
            # eSpeak's events can leave zero-length or 1 ms slivers; close them up so that
            # build() sees a sorted, gap-free run
            last = self._last
            if last is not None and p.start < last.end:
                p = Phone(p.symbol, last.end, p.end, p.stress, p.word, p.label, p.where)
            if p.end - p.start > 1e-9:
                out.append(p)
                self._last = p


def _mapper(voice: str | None):
    from ..phone_features import mnemonic_mapper

    if voice is None:
        return mnemonic_mapper(None)
    return mnemonic_mapper(espeak.find_voice(voice, espeak.voices()).identifier)


def _is_vowel(symbol: str) -> bool:
    inventory = default_phoneme_set()
    return symbol in inventory and inventory.kind(symbol) in ("vowel", "diphthong")
