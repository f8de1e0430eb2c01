"""Words looked up in CMUdict by bisection, and the light decoder against the whole dictionary's."""

from __future__ import annotations

import os
import re
import threading

import pytest

from diviseme.speech import alignment
from diviseme.speech.audio import read_audio
from diviseme.speech.cmudict import dictionary_path, entries
from diviseme.speech.dictionary import transcript_words

HARVARD_WORDS = "harvard-sentences-list30.txt"


def _whole_file() -> dict[str, list[tuple[str, str]]]:
    found: dict[str, list[tuple[str, str]]] = {}
    with open(dictionary_path(), encoding="utf-8") as f:
        for line in f:
            name, _, phones = line.rstrip("\n").partition(" ")
            if name:
                found.setdefault(re.sub(r"\(\d+\)$", "", name), []).append((name, phones.strip()))
    return found


def test_the_installed_dictionary_is_sorted_by_word_as_bisection_needs():
    with open(dictionary_path(), "rb") as f:
        words = [re.sub(rb"\(\d+\)$", b"", line.split(b" ", 1)[0]) for line in f if line.strip()]
    assert len(words) > 130000
    assert all(a <= b for a, b in zip(words, words[1:]))


def test_when_words_are_looked_up_then_each_has_every_pronunciation_in_file_order():
    found = entries(["the", "read", "he", "'bout", "zywicki", "a's", "nosuchwordxyz"])
    assert found["the"] == [("the", "DH AH"), ("the(2)", "DH IY")]
    assert found["read"] == [("read", "R EH D"), ("read(2)", "R IY D")]
    assert found["'bout"] == [("'bout", "B AW T")]
    assert found["a's"] == [("a's", "EY Z")]
    assert "nosuchwordxyz" not in found
    assert list(found) == ["the", "read", "he", "'bout", "zywicki", "a's"]


def test_when_every_word_of_the_dictionary_is_looked_up_then_bisection_agrees_with_reading_it_all():
    whole = _whole_file()
    sample = sorted(whole)[::97] + sorted(whole)[-3:]  # a spread through the file, and its end
    assert entries(sample) == {w: whole[w] for w in sample}


def _whole_dictionary_aligner() -> alignment._Aligner:
    """The aligner as it was: the whole CMUdict and PocketSphinx's default language model."""
    import pocketsphinx

    old = alignment._Aligner.__new__(alignment._Aligner)
    model = pocketsphinx.get_model_path()
    old.decoder = pocketsphinx.Decoder(
        hmm=os.path.join(model, "en-us", "en-us"), dict=dictionary_path(),
        samprate=alignment.DECODER_RATE, loglevel="FATAL", beam=alignment._BEAM,
        wbeam=alignment._BEAM, pbeam=alignment._BEAM, silprob=alignment._SILPROB, bestpath=False)
    old.lock = threading.Lock()
    return old


@pytest.mark.parametrize("recording,text", [
    ("arctic_a0009.wav", "He turned sharply, and faced Gregson across the table."),
    ("harvard-sentences-list30.16k.wav", None),
])
def test_when_a_line_is_aligned_then_the_light_decoder_finds_what_the_whole_dictionary_found(
        shared_data, recording, text):
    audio = read_audio(shared_data / "audio" / recording)
    words = transcript_words(text or (shared_data / "audio" / HARVARD_WORDS).read_text())
    pcm = audio.mono().resampled(alignment.DECODER_RATE).int16()
    old = _whole_dictionary_aligner()
    new = alignment._Aligner()
    assert old.ensure_words(words) == new.ensure_words(words) == {}
    expected = old.align(pcm, words)
    assert expected and len(expected) >= len(words)
    assert new.align(pcm, words) == expected


def test_when_a_word_is_not_in_cmudict_then_espeak_pronounces_it_for_the_light_decoder_too():
    new = alignment._Aligner()
    added = new.ensure_words(["the", "gregsonia", "the"])
    assert list(added) == ["gregsonia"] and added["gregsonia"][0] == "G"
    assert new.decoder.lookup_word("the") == "DH AH"
    assert new.decoder.lookup_word("gregsonia") == " ".join(added["gregsonia"])
    assert new.ensure_words(["gregsonia"]) == {}  # known from now on
