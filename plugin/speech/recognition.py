"""Recorded dialogue without a transcript to timed phonemes, by PocketSphinx phone recognition.

The US English acoustic model decodes the take as a loop of its phones (PocketSphinx's
allphone search) weighted by the phone bigram in data/phone-bigram.arpa; the phones become
SAMPA as the forced aligner's do, stops start at their closures (speech/closures.py), and
the result is the same Alignment the transcript path gives, with no words. Audio that is not
speech (noise, music, a tone) is refused: too few of its sounding frames are heard as
phones, or its level does not rise and fall as syllables do.
"""

from __future__ import annotations

import numpy as np

from ..errors import SpeechError
from ..phonemes import PAUSE
from ..utterance import Phone, build
from .alignment import DECODER_RATE, FRAME, Alignment, arpabet_phones, check_take
from .audio import Audio
from .phone_loop import parameters, phone_loop

#: decoder labels that are not phones of speech
_NOT_SPEECH = ("SIL", "(NULL)", "<s>", "</s>", "<sil>")

__all__ = ["phone_loop", "recognise", "parameters", "speech_evidence"]


def _decode(pcm: bytes) -> list[tuple[str, float, float]]:
    """(decoder label, start, end) of each segment the phone loop hears in 16 kHz PCM.

    A fresh decoder for every take (a quarter of a second to load): PocketSphinx carries its
    noise and cepstral-mean estimates from one utterance to the next, so a take decoded after
    white noise measured other phones than the same take decoded first.
    """
    if parameters().get("decoding", "whole") == "blocks":  # as a live stream decodes it
        from .live_recognition import decode_in_blocks

        return decode_in_blocks(pcm)
    d = phone_loop()
    d.start_utt()
    d.process_raw(pcm, full_utt=True)
    d.end_utt()
    return [(s.word, s.start_frame * FRAME, (s.end_frame + 1) * FRAME) for s in d.seg()]


def _is_speech(label: str) -> bool:
    return label.upper() not in _NOT_SPEECH and not label.startswith(("+", "["))


def speech_evidence(levels: np.ndarray, segments) -> tuple[float, float]:
    """(confidence, level spread in dB): the share of sounding 10 ms frames that lie in a
    recognised phone, and the standard deviation of the frame levels."""
    if len(levels) == 0:
        return 0.0, 0.0
    p = parameters()
    sounding = levels >= np.percentile(levels, 95) - float(p["sounding_within_db"])
    heard = np.zeros(len(levels), bool)
    for label, start, end in segments:
        if _is_speech(label):
            heard[int(round(start / FRAME)):int(round(end / FRAME))] = True
    confidence = float(np.sum(heard & sounding) / max(np.sum(sounding), 1))
    return confidence, float(np.std(levels))


def recognise(audio: Audio, *, unknown: str = "error", source: str = "",
              min_confidence: float | None = None, on_start=None) -> Alignment:
    """The phones heard in ``audio``, timed; refuse audio that is not speech.
    ``on_start`` is called once the audio passes its checks, as decoding begins."""
    where = source or audio.source or None
    check_take(audio, where, "to recognise")
    if on_start is not None:
        on_start()
    from .closures import DECODER_STOPS, frame_levels, move_to_closures

    segments = _decode(audio.mono().resampled(DECODER_RATE).int16())
    levels = frame_levels(audio)
    confidence, spread = speech_evidence(levels, segments)
    p = parameters()
    floor = float(p["min_confidence"]) if min_confidence is None else min_confidence
    if confidence < floor:
        raise SpeechError(f"the audio does not sound like speech: the recogniser hears phones "
                          f"in {100 * confidence:.0f} % of its sounding frames (speech: "
                          f"{100 * floor:.0f} % or more); give a recording of dialogue",
                          where)
    if spread < float(p["min_level_spread_db"]):
        raise SpeechError(f"the audio does not sound like speech: its level stays within "
                          f"{spread:.1f} dB (standard deviation; speech rises and falls by "
                          f"{p['min_level_spread_db']:g} dB or more, syllable by syllable)",
                          where)
    decoder_phones = _merge_pauses([("SIL" if not _is_speech(label) else label, a, b)
                                    for label, a, b in segments], audio.duration)
    phones: list[Phone] = []
    for label, t0, t1 in decoder_phones:
        if label == "SIL":
            phones.append(Phone(PAUSE, t0, t1, label=label, where=f"{t0:.2f} s"))
            continue
        for symbol, start, end, stress in arpabet_phones(label, t0, t1):
            phones.append(Phone(symbol, start, end, stress=stress, label=label,
                                where=f"{label} {t0:.2f}-{t1:.2f} s"))
    phones = move_to_closures(phones, levels)
    decoder_phones = move_to_closures(decoder_phones, levels, stops=DECODER_STOPS)
    utterance = build(phones, source=source or audio.source or "sync", unknown=unknown,
                      meta={"aligner": "pocketsphinx-allphone",
                            "confidence": round(confidence, 4)})
    return Alignment(utterance, (), tuple(decoder_phones), confidence)


def _merge_pauses(segments, duration: float) -> list[tuple[str, float, float]]:
    """Gap-free segments from 0 to ``duration``, neighbouring pauses joined into one."""
    out: list[tuple[str, float, float]] = []
    t = 0.0
    for label, a, b in segments:
        a, b = max(a, t), min(b, duration)
        if b <= a + 1e-9:
            continue
        if a > t + 1e-9:
            out.append(("SIL", t, a))
        if label == "SIL" and out and out[-1][0] == "SIL":
            out[-1] = ("SIL", out[-1][1], b)
        else:
            out.append((label, a, b))
        t = b
    if t < duration - 1e-9:
        if out and out[-1][0] == "SIL":
            out[-1] = ("SIL", out[-1][1], duration)
        else:
            out.append(("SIL", t, duration))
    return out
