"""PocketSphinx forced alignment: real recordings against their references, say -> sync, refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from diviseme.errors import InputError, SpeechError
from diviseme.generator import generate
from diviseme.speech.alignment import align
from diviseme.speech.audio import Audio, read_audio
from diviseme.speech.scoring import boundary_agreement, speech_only
from diviseme.speech.synthesis import speak

ARCTIC_TEXT = "He turned sharply, and faced Gregson across the table."


def _arpabet(label: str) -> str:
    # Festvox writes schwa 'ax' where CMUdict writes AH; Gentle adds _B/_I/_E/_S
    base = label.lower().split("_")[0]
    return "ah" if base == "ax" else base


def _hyp(result) -> list[tuple[str, float, float]]:
    return speech_only([(_arpabet(p), s, e) for p, s, e in result.phones], ["sil"])


@pytest.fixture(scope="module")
def arctic(shared_data):
    return read_audio(shared_data / "audio" / "arctic_a0009.wav")


def test_when_the_arctic_sentence_is_aligned_then_95_percent_of_boundaries_are_within_50ms(
        shared_data, arctic):
    ref = []
    for line in (shared_data / "alignments" / "hts" / "arctic_a0009_phone.lab").read_text().split("\n"):
        if line.strip():
            start, end, label = line.split()
            ref.append((_arpabet(label.split("-")[1].split("+")[0]), int(start) / 1e7, int(end) / 1e7))
    result = align(arctic, ARCTIC_TEXT)
    agreement = boundary_agreement(speech_only(ref, ["sil", "pau"]), _hyp(result), 0.05)
    assert agreement.boundaries == 39
    assert agreement.share >= 0.95, f"{agreement.hits}/{agreement.boundaries}"
    assert result.confidence > 0.9
    assert result.utterance.words[:3] == ("he", "turned", "sharply")


@pytest.fixture(scope="module")
def harvard(shared_data):
    gentle = json.loads((shared_data / "alignments" / "gentle" /
                         "forced-harvard-sentences-list30.json").read_text())
    ref = []
    for word in gentle["words"]:
        clock = word["start"]
        for phone in word["phones"]:
            ref.append((_arpabet(phone["phone"]), clock, clock + phone["duration"]))
            clock += phone["duration"]
    audio = read_audio(shared_data / "audio" / "harvard-sentences-list30.16k.wav")
    text = (shared_data / "audio" / "harvard-sentences-list30.txt").read_text()
    result = align(audio, text)
    return boundary_agreement(ref, _hyp(result), 0.05), result


def test_when_the_harvard_sentences_are_aligned_then_most_boundaries_agree_with_gentle(harvard):
    agreement, result = harvard
    assert agreement.boundaries == 309
    # measured 265/309 = 85.8 % (266 before stops moved to their closures, 258 with
    # PocketSphinx's default silence probability)
    assert agreement.share >= 0.83, f"{agreement.hits}/{agreement.boundaries}"
    assert agreement.median_error <= 0.03
    assert len(result.words) == 86 and result.confidence > 0.8


def test_when_the_harvard_sentences_are_aligned_then_85_percent_are_within_50ms(harvard):
    agreement = harvard[0]
    assert agreement.share >= 0.85, f"{agreement.hits}/{agreement.boundaries}"


@pytest.fixture(scope="module")
def spoken():
    return speak("The mute muffled the high tones of the horn, and then it stopped.", voice="en-us")


def test_when_audio_made_by_say_is_aligned_then_boundaries_match_espeaks_timing(spoken):
    result = align(spoken.audio, spoken.utterance.text)
    ref = speech_only([(p.symbol, p.start, p.end) for p in spoken.utterance.phones], ["_"])
    hyp = speech_only([(p.symbol, p.start, p.end) for p in result.utterance.phones], ["_"])
    agreement = boundary_agreement(ref, hyp, 0.06)
    assert agreement.share >= 0.8, f"{agreement.hits}/{agreement.boundaries}"
    said = generate(spoken.utterance)
    synced = generate(result.utterance)
    n = min(len(said.times), len(synced.times))
    a, b = said.weights[:n], synced.weights[:n]
    moving = [k for k in range(a.shape[1]) if a[:, k].std() > 1e-3 and b[:, k].std() > 1e-3]
    per_au = [np.corrcoef(a[:, k], b[:, k])[0, 1] for k in moving]
    # measured 0.68 and 0.67: CMUdict's AH (read as V) and rhotic vowels differ from eSpeak's
    assert len(moving) >= 8 and np.mean(per_au) > 0.6
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] > 0.6


def test_when_a_word_is_not_in_the_dictionary_then_espeak_pronounces_it():
    speech = speak("The zorblax muffled the horn.", voice="en-us")
    result = align(speech.audio, speech.utterance.text)
    assert "zorblax" in result.added_words
    assert result.added_words["zorblax"][:2] == ["Z", "AO"]
    assert "zorblax" in result.utterance.words


def test_when_the_transcript_has_other_words_then_the_alignment_is_refused(arctic):
    with pytest.raises(SpeechError, match="does not match the transcript"):
        align(arctic, "The quick brown fox jumps over the lazy dog.")
    with pytest.raises(SpeechError, match="does not match the transcript"):
        align(arctic, "he turned")


def test_when_the_audio_is_silent_then_sync_says_so():
    with pytest.raises(SpeechError, match="silent"):
        align(Audio(np.zeros(16000, np.float32), 16000), "hello there")
    with pytest.raises(InputError, match="empty"):
        align(Audio(np.zeros(0, np.float32), 16000), "hello there")


@pytest.mark.parametrize("text", ["", "  ", "... !?"])
def test_when_the_transcript_is_empty_then_sync_says_so(arctic, text):
    with pytest.raises(InputError, match="transcript is empty"):
        align(arctic, text)
