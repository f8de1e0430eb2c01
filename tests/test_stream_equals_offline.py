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
from diviseme.stream.lipsync import KEEP_BEHIND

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
FPS = [Fraction(24), Fraction(30000, 1001), Fraction(25), Fraction(60), Fraction(120), Fraction(12),
       Fraction(50, 3)]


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


def _streamed(path: Path, settings: ShotSettings, sizes: list[int], **options):
    u = _utterance(path)
    stream = Stream(settings, **options)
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


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(line=st.sampled_from(LINES[:4]), method=st.sampled_from(["diviseme", "cohen-massaro"]),
       living=st.booleans(), reduction=st.booleans(), seed=st.integers(0, 50),
       fps=st.sampled_from(FPS), sizes=st.lists(st.integers(1, 12), min_size=1, max_size=8),
       keep=st.integers(1, 6))
def test_when_the_stream_drops_the_phones_behind_it_then_the_frames_still_equal_offline(
        line, method, living, reduction, seed, fps, sizes, keep):
    config = _settings(method, living, reduction, seed, fps)
    streamed, _, stream = _streamed(line, config, sizes, keep_behind=keep)
    _assert_same(streamed, _offline(line, config))
    total = len(_utterance(line).phones)
    assert stream.forgotten + len(stream.phones) == total
    if total > 100:  # a line of several seconds drops its front as it goes
        assert stream.forgotten > 0


def test_when_an_hour_streams_then_the_stream_holds_a_few_thousand_phones():
    import sys

    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_generator import synthetic_utterance

    hour = synthetic_utterance(60)
    stream = Stream(_settings(living=True))
    phones, held, words = list(hour.phones), 0, 0
    for i in range(0, len(phones), 50):
        stream.push_utterance_phones(phones[i:i + 50], hour.words)
        held, words = max(held, len(stream.phones)), max(words, len(stream.words))
    last = stream.end()
    assert len(phones) > 40_000 and stream.forgotten > len(phones) - 4096 - 200
    # at most KEEP_BEHIND behind, and the chunk and the look-ahead in front
    assert held < KEEP_BEHIND + 200 and words <= held
    assert last.frames[-1] == 1000 + int(np.ceil(phones[-1].end * 24 - 1e-9)) + 1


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


@pytest.mark.parametrize("method", ["diviseme", "cohen-massaro"])
def test_when_timed_emotions_and_another_start_frame_are_set_then_the_stream_still_equals_offline(
        tmp_path, method):
    import json

    marks = tmp_path / "marks.json"
    marks.write_text(json.dumps([{"start": 0.5, "end": 1.8, "emotion": "surprised", "degree": 0.7},
                                 {"start": 1.5, "end": 2.6, "emotion": "sad"}]))
    config = ShotSettings(source=Source(kind="text"), method=method, start_frame=86,
                          fps=Fraction(25), living_head=LivingHead(emotion="happy:0.4",
                                                                   emotion_marks=str(marks),
                                                                   seed=12, expressiveness=1.6))
    line = LINES[4]
    streamed, _, _ = _streamed(line, config, [2, 1, 3])
    offline = offline_frames(make_tracks(config, _utterance(line)))
    assert offline[0].frame == 86 and offline[50].weight("browLower") > 0.1  # sad at 2.0 s
    _assert_same(streamed, offline)
