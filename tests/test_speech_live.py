"""eSpeak NG spoken buffer by buffer: the same samples, events and phones as the whole line,
the engine held while a line is spoken and given back when its consumer stops early."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import threading

import numpy as np
import pytest
from espeak_table_gap import restore, without_french_u

from diviseme.errors import InputError, SpeechError, UnknownPhonemeError
from diviseme.speech import espeak
from diviseme.speech.synthesis import EventPhones, LiveSpeech, speak
from diviseme.utterance import build

LINES = [
    "affluence",
    "Hi, father thought she was very smooth.",
    "pip fif sis SiS TiT kik tit wiw",
    "On 12 March 2024, at 3:45 p.m., Dr. Smith paid $1,250.50 (plus 7% tax)!",
    "The fire was hot, and our tower stood by the choir.",  # aI@, aU@: stress read per word
]


@pytest.fixture(scope="module")
def paragraph(shared_data) -> str:
    """Harvard sentence list 30, read twice: about 50 s of speech."""
    text = (shared_data / "audio" / "harvard-sentences-list30.txt").read_text("utf-8")
    return " ".join(text.split()) + " " + " ".join(text.split())


def _engine_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "diviseme-espeak" and t.is_alive()]


def _fingerprint(speech) -> str:
    u = speech.utterance
    doc = {"phones": [[p.symbol, p.start.hex(), p.end.hex(), p.stress, p.word, p.label, p.where]
                      for p in u.phones],
           "words": list(u.words), "mnemonics": list(speech.mnemonics),
           "audio": hashlib.sha256(speech.audio.samples.tobytes()).hexdigest()}
    return hashlib.sha256(json.dumps(doc).encode()).hexdigest()


@pytest.mark.parametrize("line", LINES)
def test_when_a_line_is_synthesised_buffer_by_buffer_then_it_is_the_whole_lines_synthesis(line):
    whole = espeak.synthesise(line)
    pieces = list(espeak.synthesise_chunks(line))
    assert len(pieces) > 1 or len(whole.samples) <= whole.rate * espeak.BUFFER_MS / 1000
    samples = np.concatenate([s for s, _ in pieces])
    assert samples.dtype == whole.samples.dtype and np.array_equal(samples, whole.samples)
    assert tuple(e for _, events in pieces for e in events) == whole.events
    # each buffer is at most BUFFER_MS of sound
    assert max(len(s) for s, _ in pieces) <= whole.rate * espeak.BUFFER_MS // 1000 + 1


@pytest.mark.parametrize("line", LINES)
def test_when_events_come_buffer_by_buffer_then_the_phones_are_the_whole_lines(line):
    speech = speak(line)
    maker = EventPhones()
    phones, heard = [], 0
    for samples, events in espeak.synthesise_chunks(line):
        rate = espeak.engine().rate
        heard += len(samples)
        phones += maker.feed(events, heard / rate)
    phones += maker.finish(heard / rate)
    assert maker.words == list(speech.utterance.words)
    assert maker.mnemonics == list(speech.mnemonics)
    built = build(phones, words=maker.words, source="espeak-ng")
    assert built.phones == speech.utterance.phones


@pytest.mark.parametrize("line", LINES)
def test_when_a_line_is_spoken_live_then_its_pieces_are_speaks_audio_and_phones(line):
    speech = speak(line, source="text argument")
    live = LiveSpeech(line, source="text argument")
    pieces = list(live.pieces())
    pcm = np.concatenate([s for _, s, _ in pieces])
    expected = np.round(speech.audio.samples.astype(np.float64) * 32768).astype("<i2")
    assert np.array_equal(pcm, expected)
    assert {r for r, _, _ in pieces} == {speech.audio.rate}
    assert tuple(p for _, _, new in pieces for p in new) == speech.utterance.phones
    assert tuple(live.words) == speech.utterance.words
    assert tuple(live.mnemonics) == speech.mnemonics


def test_when_a_long_paragraph_is_spoken_live_then_its_first_piece_comes_while_espeak_speaks(
        paragraph):
    total = sum(1 for _ in espeak.synthesise_chunks(paragraph))
    assert total > 4 * espeak.QUEUE_BUFFERS  # 50 s of speech in 100 ms buffers
    pieces = LiveSpeech(paragraph).pieces()
    rate, samples, phones = next(pieces)
    made = espeak.synthesis_progress()
    # the synthesis waits for its consumer: at most QUEUE_BUFFERS (and the one in hand) ahead
    assert made is not None and made <= espeak.QUEUE_BUFFERS + 8 < total
    assert len(_engine_threads()) == 1
    assert len(samples) < 0.05 * 50 * rate and phones and phones[0].symbol == "_"
    pieces.close()
    assert espeak.synthesis_progress() is None and not _engine_threads()
    assert not espeak._RELOAD.locked() and not espeak.engine().lock.locked()


def test_when_a_live_line_is_closed_early_then_the_next_line_is_spoken_as_in_a_fresh_process(
        paragraph):
    line = LINES[3]
    chunks = espeak.synthesise_chunks(paragraph)
    next(chunks)
    chunks.close()  # the callback answers 1: eSpeak NG stops mid-paragraph
    assert not _engine_threads() and not espeak._RELOAD.locked()
    here = _fingerprint(speak(line))
    code = ("import sys; sys.path.insert(0, 'tests'); from test_speech_live import _fingerprint;"
            "from diviseme.speech.synthesis import speak;"
            f"print(_fingerprint(speak({line!r})))")
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=120, check=True).stdout.strip()
    assert here == fresh


def test_when_a_stress_lookup_comes_during_a_synthesis_then_it_neither_waits_nor_breaks_it():
    chunks = espeak.synthesise_chunks(LINES[1])
    first = next(chunks)
    # the lexicon is a second eSpeak NG: it answers while the synthesis holds its engine
    assert espeak.phonemes("fire", voice="en-us")[0] == "f"
    rest = list(chunks)
    whole = espeak.synthesise(LINES[1])
    assert np.array_equal(np.concatenate([first[0], *[s for s, _ in rest]]), whole.samples)


@pytest.mark.parametrize("text, kwargs, error, match", [
    ("   ", {}, InputError, "the text is empty"),
    ("hello", {"rate": 20}, InputError, "80 to 450"),
])
def test_when_a_live_line_has_bad_text_or_rate_then_it_is_refused_before_synthesis(
        text, kwargs, error, match):
    with pytest.raises(error, match=match):
        LiveSpeech(text, **kwargs)
    assert espeak.synthesis_progress() is None


def test_when_a_live_line_has_nothing_to_speak_then_speaks_error_comes_before_any_piece():
    got = []
    with pytest.raises(SpeechError, match="nothing to speak|no audio") as live_error:
        for piece in LiveSpeech("\u200b\u200b").pieces():
            got.append(piece)
    assert got == []
    with pytest.raises(SpeechError) as whole_error:
        speak("\u200b\u200b")
    assert str(live_error.value) == str(whole_error.value)


def test_when_a_live_line_has_an_unknown_voice_then_the_english_voices_are_listed():
    with pytest.raises(SpeechError, match=r"unknown voice 'xx-nope'.*en-gb"):
        next(LiveSpeech("hello", voice="xx-nope").pieces())
    assert not espeak._RELOAD.locked()


def test_when_a_live_line_meets_an_unknown_phoneme_then_speaks_error_comes_and_espeak_is_free(
        monkeypatch):
    without_french_u(monkeypatch)
    line = "Bonjour, je suis très heureux."
    with pytest.raises(UnknownPhonemeError) as whole_error:
        speak(line, voice="fr")
    with pytest.raises(UnknownPhonemeError) as live_error:
        list(LiveSpeech(line, voice="fr").pieces())
    assert str(live_error.value) == str(whole_error.value)
    assert "unknown phoneme \"'u\"" in str(whole_error.value)
    assert not _engine_threads() and not espeak._RELOAD.locked()
    restore(monkeypatch)
    assert speak(line, voice="fr").utterance.phones  # with the whole table: every phone known
