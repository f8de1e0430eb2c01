"""A line spoken by eSpeak NG in another voice variant, pitch and rate, with its own phone timing.

The cross-language aligner reads the transcript with the language's default voice at
175 words a minute; these renderings stand for a take by another speaker.
"""

from __future__ import annotations

import numpy as np

PITCH = 3  # speak_lib.h espeakPITCH


def render(text: str, language: str, variant: str = "f3", pitch: int = 70, rate: int = 140):
    """(Audio, its phones after ``build``) for ``text`` in ``language`` spoken with the
    voice variant ``variant`` (eSpeak NG's voices/!v: f3, m3, klatt...)."""
    from diviseme.speech import espeak
    from diviseme.speech.audio import Audio
    from diviseme.speech.synthesis import EventPhones
    from diviseme.utterance import build

    engine = espeak._Engine("variant-take")
    try:
        chosen = espeak.find_voice(language, espeak.voices())
        name = f"{chosen.identifier}+{variant}".encode()
        assert engine.lib.espeak_SetVoiceByName(name) == 0, name
        engine.set_rate(rate)
        engine.lib.espeak_SetParameter(PITCH, pitch, 0)
        pieces, events = [], []
        for samples, found in engine.chunks(text):
            pieces.append(samples)
            events.extend(found)
        rate_hz = engine.rate
    finally:
        engine.close()
    x = np.concatenate(pieces).astype(np.float32) / 32768.0
    maker = EventPhones(language)
    duration = len(x) / rate_hz
    phones = maker.feed(events, duration) + maker.finish(duration)
    return Audio(x, rate_hz, f"eSpeak NG {language}+{variant}"), build(phones, words=maker.words).phones


def boundary_errors(got, truth) -> np.ndarray:
    """|start difference| of each phone, the two runs holding the same phones in order."""
    assert [p.symbol for p in got] == [p.symbol for p in truth]
    return np.abs(np.array([p.start for p in got]) - np.array([p.start for p in truth]))
