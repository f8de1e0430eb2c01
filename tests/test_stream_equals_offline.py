"""diviseme.stream gives the offline tracks' frames bit for bit, however the phones are chunked."""

from __future__ import annotations

from fractions import Fraction
from functools import cache, lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diviseme.errors import InputError
from diviseme.pipeline.settings import LivingHead, ShotSettings, Source
from diviseme.pipeline.shot import make_tracks
from diviseme.readers import read_utterance
from diviseme.stream import Stream, offline_frames

REPO = Path(__file__).resolve().parent.parent
DATA = REPO.parent / "shared" / "data" / "alignments"
LINES = [
    DATA / "mfa" / "acoustic_corpus.TextGrid",  # 26.7 s of fast spontaneous speech, stress digits
    DATA / "gentle" / "forced-harvard-sentences-list30.json",  # words without stress: eSpeak's
    DATA / "hts" / "arctic_a0001.lab",
    DATA / "mfa" / "mfa_michael.TextGrid",
    REPO / "sample_stages" / "shots" / "all-visemes" / "input.json",
    REPO / "sample_stages" / "shots" / "affluence" / "input.json",
    REPO / "sample_stages" / "shots" / "table2-syllables" / "input.json",
]
FPS = [Fraction(24), Fraction(30000, 1001), Fraction(25), Fraction(60)]


@pytest.fixture(autouse=True)
def _shared(shared_data):
    """Every test here reads the shared alignments (skipped when they are absent)."""


def _settings(method="diviseme", living=True, reduction=True, seed=0, fps=Fraction(24),
              emotion=None) -> ShotSettings:
    return ShotSettings(source=Source(kind="text"), method=method, fps=fps, reduction=reduction,
                        living_head=LivingHead(enabled=living, seed=seed, emotion=emotion))


@cache
def _utterance(path: Path):
    return read_utterance(path)


@lru_cache(maxsize=64)
def _offline(path: Path, settings: ShotSettings):
    return offline_frames(make_tracks(settings, _utterance(path)))


def _streamed(path: Path, settings: ShotSettings, sizes: list[int]):
    u = _utterance(path)
    stream = Stream(settings)
    phones = list(u.phones)
    out, before_end, i, k = [], 0, 0, 0
    while i < len(phones):
        size = sizes[k % len(sizes)]
        k += 1
        out += stream.push_utterance_phones(phones[i:i + size], u.words)
        i += size
    before_end = len(out)
    out += stream.end()
    return out, before_end, stream


def _assert_same(streamed, offline) -> None:
    assert len(streamed) == len(offline)
    for a, b in zip(streamed, offline):
        assert (a.frame, a.time, a.phoneme) == (b.frame, b.time, b.phoneme)
        assert a.au_names == b.au_names
        assert a.weights.dtype == np.float32 and a.weights.tobytes() == b.weights.tobytes(), a.frame
        if b.rotations is None:
            assert a.rotations is None
        else:
            assert a.joint_names == b.joint_names
            assert a.rotations.tobytes() == b.rotations.tobytes(), a.frame


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(line=st.sampled_from(LINES), method=st.sampled_from(["diviseme", "cohen-massaro"]),
       living=st.booleans(), reduction=st.booleans(), seed=st.integers(0, 50),
       fps=st.sampled_from(FPS), sizes=st.lists(st.integers(1, 12), min_size=1, max_size=8))
def test_when_phones_arrive_in_any_chunks_then_the_frames_equal_the_offline_tracks(
        line, method, living, reduction, seed, fps, sizes):
    config = _settings(method, living, reduction, seed, fps)
    streamed, _, _ = _streamed(line, config, sizes)
    _assert_same(streamed, _offline(line, config))


@pytest.mark.parametrize("method", ["diviseme", "cohen-massaro"])
def test_when_a_long_line_streams_phone_by_phone_then_most_frames_come_before_its_end(method):
    line = LINES[1]  # 51 s
    config = _settings(method, living=True, emotion="happy:0.5", seed=4)
    streamed, before_end, stream = _streamed(line, config, [1])
    _assert_same(streamed, _offline(line, config))
    assert before_end >= 0.95 * len(streamed)
    lat = stream.latency
    assert lat.frames == int(np.ceil(lat.seconds * 24 - 1e-9))
    if method == "cohen-massaro":
        assert lat.bound_s == pytest.approx(0.98682, abs=1e-4)  # ln(1000) / the smallest theta


def test_when_cohen_massaro_streams_then_a_frame_comes_as_soon_as_its_reach_is_known():
    u = _utterance(LINES[0])
    stream = Stream(_settings("cohen-massaro", living=False))
    ahead = stream.latency.bound_s
    previous = 0.0
    for p in u.phones:
        frames = stream.push_utterance_phones([p], u.words)
        last = stream.phones[-1]
        known = last.start if last.symbol == "_" else last.end
        for f in frames:  # final only now: within the reach of the new phones, not before
            assert previous - ahead <= f.time < known - ahead
        previous = known


def test_when_the_line_has_ended_then_no_more_phones_are_taken():
    stream = Stream(_settings(living=False))
    stream.push("A:", 0.0, 0.3)
    stream.end()
    with pytest.raises(InputError, match="ended"):
        stream.push("m", 0.3, 0.4)


def test_when_a_stream_holds_only_silence_then_its_end_says_so():
    stream = Stream(_settings(living=False))
    stream.push("_", 0.0, 0.5)
    with pytest.raises(InputError, match="only silence"):
        stream.end()


@pytest.mark.parametrize("size", [1, 2, 5])
def test_when_some_vowels_of_a_word_lack_stress_then_the_stream_reads_them_as_offline(size):
    from dataclasses import replace

    from diviseme.phonemes import PAUSE
    from diviseme.utterance import Utterance

    u = _utterance(LINES[0])
    vowels = [i for i, p in enumerate(u.phones) if p.stress is not None]
    phones = list(u.phones)
    for i in vowels[1::2]:  # every other vowel unmarked: eSpeak NG reads those words
        phones[i] = replace(phones[i], stress=None)
    mixed = Utterance(tuple(phones), u.words)
    assert any(p.stress is None and p.symbol != PAUSE and p.word is not None for p in phones)
    config = _settings(living=True, seed=9)
    offline = offline_frames(make_tracks(config, mixed))
    stream = Stream(config)
    out = []
    for i in range(0, len(phones), size):
        out += stream.push_utterance_phones(phones[i:i + size], mixed.words)
    out += stream.end()
    _assert_same(out, offline)
