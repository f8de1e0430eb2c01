"""Live audio to timed phonemes: 16 kHz PCM chunks through the incremental phone decoder, as audio-only sync makes them.

Each segment the decoder makes final (speech/live_recognition.py) becomes phones as
speech/recognition.py's ``recognise`` makes them: labels that are not speech become one
pause (neighbouring ones joined), a label becomes its SAMPA phones, and a stop after speech
starts at its closure (speech/closures.py). One phone is held back until the next is final,
since a stop's closure moves the end of the phone before it; the closure's silence threshold
is the median level of the speech heard so far (offline: of the whole take) less 15 dB.
"""

from __future__ import annotations

import numpy as np

from ..phonemes import PAUSE
from ..speech.alignment import DECODER_RATE
from ..speech.closures import (
    FRAME_S,
    MIN_PREVIOUS_S,
    SILENCE_BELOW_SPEECH_DB,
    STOPS,
    _closure_start,
)

#: the sample rates audio may come in (the decoder's; other rates are refused, naming it)
RATES = (DECODER_RATE,)
_FRAME = int(round(FRAME_S * DECODER_RATE))

__all__ = ["RATES", "AudioIn"]


class AudioIn:
    """One utterance of live audio: ``feed(pcm)`` and ``finish()`` return the phones
    (dicts of the protocol's phonemes message) that became final."""

    def __init__(self):
        from ..speech.live_recognition import LiveDecoder

        self.decoder = LiveDecoder()
        self.samples = 0
        self._tail = np.zeros(0, np.float64)      # samples of a 10 ms frame not yet whole
        self._levels: list[float] = []            # dB of each whole 10 ms frame
        self._speech_levels: list[float] = []     # of the frames inside speech phones
        self._held: list | None = None            # [symbol, start, end, stress]

    @property
    def seconds(self) -> float:
        return self.samples / DECODER_RATE

    def feed(self, pcm: bytes) -> list[dict]:
        x = np.frombuffer(pcm, "<i2")
        self.samples += len(x)
        self._add_levels(x)
        return self._phones(self.decoder.feed(pcm))

    def finish(self) -> list[dict]:
        """The rest of the utterance's phones, the last pause reaching the audio's end."""
        out = self._phones(self.decoder.finish())
        end = self.seconds
        held = self._held
        if held is not None and held[0] == PAUSE:
            held[2] = max(held[2], end)
        elif end > (held[2] if held is not None else 0.0) + 1e-9:
            out += self._pass(PAUSE, held[2] if held is not None else 0.0, end, None)
        if self._held is not None:
            out.append(_message(self._held))
            self._held = None
        return out

    def provisional(self, beyond: float = 0.0) -> list[dict]:
        """The phones after the final ones as far as the audio heard, changing nothing:
        the held phone and the decoder's partial segments, the last of them going on for
        ``beyond`` seconds past the audio's end: the sound heard last is taken to continue,
        so the newest frames show the phone being spoken rather than the mouth on its way
        to the rest that ends an utterance (the decoder's partial path also stops a few
        tens of milliseconds short of the audio heard)."""
        held = None if self._held is None else list(self._held)
        levels = len(self._speech_levels)
        try:
            out = self._phones(self.decoder.partial())
            last = self._held
        finally:
            self._held = held
            del self._speech_levels[levels:]
        end = self.seconds
        if last is not None:
            last = [last[0], last[1], max(last[2], end + beyond), last[3]]
        elif end > 1e-9:
            last = [PAUSE, 0.0, end + beyond, None]
        if last is not None:
            out.append(_message(last))
        return out

    def _add_levels(self, x: np.ndarray) -> None:
        # the levels of closures.frame_levels: float samples as a WAV reads them, 10 ms frames
        samples = np.concatenate((self._tail, x.astype(np.float32) / np.float32(32768.0)))
        count = len(samples) // _FRAME
        frames = samples[:count * _FRAME].reshape(count, _FRAME)
        self._levels += list(10.0 * np.log10(np.mean(frames ** 2, axis=1) + 1e-12))
        self._tail = samples[count * _FRAME:]

    def _phones(self, segments) -> list[dict]:
        from ..speech.alignment import arpabet_phones
        from ..speech.recognition import _is_speech

        out: list[dict] = []
        for label, a, b in segments:
            if not _is_speech(label):
                out += self._pass(PAUSE, a, b, None)
                continue
            for symbol, start, end, stress in arpabet_phones(label, a, b):
                out += self._pass(symbol, start, end, stress)
        return out

    def _pass(self, symbol, start, end, stress) -> list[dict]:
        """Take one phone; return the held one if it is now final."""
        held = self._held
        if held is not None and symbol == PAUSE and held[0] == PAUSE:
            held[2] = end
            return []
        if symbol != PAUSE:
            levels = self._levels
            self._speech_levels += levels[int(start / FRAME_S):int(end / FRAME_S)]
            if symbol in STOPS and held is not None and held[0] != PAUSE and self._speech_levels:
                threshold = float(np.median(self._speech_levels)) - SILENCE_BELOW_SPEECH_DB
                new = _closure_start(start, held[1] + MIN_PREVIOUS_S, np.asarray(levels),
                                     threshold)
                if new < start - 1e-9:
                    held[2] = start = new
        self._held = [symbol, start, end, stress]
        return [] if held is None else [_message(held)]


def _message(held: list) -> dict:
    symbol, start, end, stress = held
    out = {"phone": symbol, "start": start, "end": end}
    if stress is not None:
        out["stress"] = stress
    return out
