"""A chunk of phones is taken as the same phones pushed one at a time: the same run, words,
frames and errors."""

from __future__ import annotations

import numpy as np
import pytest

from diviseme.errors import InputError
from diviseme.pipeline.settings import LivingHead, ShotSettings, Source
from diviseme.stream import Stream
from diviseme.utterance import Phone

WORDS = ("the", "moon", "is", "bright")
#: contiguous phones of three words, with a pause between the second and third
PHONES = [Phone("D", 0.0, 0.05, None, 0), Phone("@", 0.05, 0.1, 0, 0),
          Phone("m", 0.1, 0.18, None, 1), Phone("u:", 0.18, 0.35, 1, 1),
          Phone("n", 0.35, 0.42, None, 1), Phone("_", 0.42, 0.6),
          Phone("I", 0.6, 0.7, 0, 2), Phone("z", 0.7, 0.8, None, 2),
          Phone("b", 0.8, 0.88, None, 3), Phone("r", 0.88, 0.95, None, 3),
          Phone("aI", 0.95, 1.2, 1, 3), Phone("t", 1.2, 1.3, None, 3)]


def _stream() -> Stream:
    return Stream(ShotSettings(source=Source(kind="text"), living_head=LivingHead(enabled=False)))


def _one_by_one(phones, words):
    stream = _stream()
    weights = [stream.push_utterance_phones([p], words).weights for p in phones]
    return stream, np.concatenate(weights + [stream.end().weights])


def _chunked(phones, words, size):
    stream = _stream()
    weights = [stream.push_utterance_phones(phones[i:i + size], words).weights
               for i in range(0, len(phones), size)]
    return stream, np.concatenate(weights + [stream.end().weights])


@pytest.mark.parametrize("phones", [
    PHONES,
    PHONES[:5] + [Phone("I", 0.6, 0.7, 0, 2)] + PHONES[7:],  # a gap: it becomes a pause
    PHONES[:6] + [Phone("_", 0.6, 0.7)] + PHONES[7:],  # a pause after a pause: they merge
    [Phone(p.symbol, p.start, p.end, p.stress, None if p.word is None else p.word + 5)
     for p in PHONES],  # words past the list: no words
    [Phone(p.symbol, p.start, p.end, p.stress, None if p.word is None else 3 - p.word)
     for p in PHONES],  # words out of order: numbered as they come
    [Phone(p.symbol, p.start + 0.2, p.end + 0.2, p.stress, p.word) for p in PHONES],  # late start
], ids=["contiguous", "gap", "pauses", "no-words", "renumbered", "late"])
@pytest.mark.parametrize("size", [3, 12])
def test_when_a_chunk_comes_then_the_stream_holds_what_pushing_its_phones_one_by_one_gives(
        phones, size):
    one, expected = _one_by_one(phones, WORDS)
    chunked, got = _chunked(phones, WORDS, size)
    assert chunked.phones == one.phones
    assert chunked.words == one.words
    assert got.tobytes() == expected.tobytes()
    assert len(got) == (37 if phones[0].start else 33)  # 1.3 s (1.5 s) at 24 fps, the end's too
    assert [p.symbol for p in chunked.phones].count("_") == (2 if phones[0].start else 1)


def test_when_renumbered_words_come_in_a_chunk_then_they_are_numbered_as_they_come():
    phones = [Phone(p.symbol, p.start, p.end, p.stress, None if p.word is None else 3 - p.word)
              for p in PHONES]
    stream = _stream()
    stream.push_utterance_phones(phones, WORDS)
    assert stream.words == ["bright", "is", "moon", "the"]
    assert [p.word for p in stream.phones] == [0, 0, 1, 1, 1, None, 2, 2, 3, 3, 3, 3]


@pytest.mark.parametrize("bad, message", [
    (Phone("m", 0.07, 0.18, None, 1), "starts at 0.07 s, before the previous one ends"),
    (Phone("m", 0.1, 0.1, None, 1), "has duration 0 s"),
    (Phone("mm", 0.1, 0.18, None, 1), "unknown phoneme 'mm'"),
    (Phone("m", 0.1, float("nan"), None, 1), "non-finite time"),
])
def test_when_a_chunk_holds_a_bad_phone_then_the_error_is_the_one_pushing_it_alone_gives(
        bad, message):
    chunk = PHONES[:2] + [bad] + PHONES[3:]
    stream = _stream()
    with pytest.raises(InputError, match=message) as chunked:
        stream.push_utterance_phones(chunk, WORDS)
    alone = _stream()
    alone.push_utterance_phones(PHONES[:2], WORDS)
    with pytest.raises(InputError) as single:
        alone.push_utterance_phones([bad], WORDS)
    assert str(chunked.value) == str(single.value)
    assert stream.phones == PHONES[:2]  # the phones before it stay, it and those after do not
    assert stream.words == ["the"]
