"""Rules for phonemes Table 1 does not place, phrases, and frame sampling."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from diviseme.database import default_database
from diviseme.generator import generate
from diviseme.tracks import frame_times
from diviseme.utterance import Utterance


def _marks(tracks, symbol):
    phones = tracks.utterance.phones
    return [lm for lm in tracks.landmarks if lm.phone is not None and phones[lm.phone].symbol == symbol]


def test_when_a_diphthong_is_spoken_then_it_gives_two_vowel_targets():
    db = default_database()
    tracks = generate(Utterance.from_items([("_", 0.1), ("aI", 0.3), ("_", 0.1)]))
    marks = _marks(tracks, "aI")
    assert [lm.kind for lm in marks] == ["vowel", "vowel"]
    assert marks[0].action_unit == db.vowel_centres["V1"].action_unit  # the open start, A:
    assert marks[1].action_unit == db.vowel_centres["V3"].action_unit  # the close end, I
    assert marks[0].time == pytest.approx(0.1 + 0.3 * 0.3)
    assert marks[1].time == pytest.approx(0.1 + 0.7 * 0.3)


def test_when_a_velar_is_spoken_then_it_takes_its_vowels_shape():
    db = default_database()
    tracks = generate(Utterance.from_items([("_", 0.1), ("k", 0.08), ("u:", 0.2), ("_", 0.1)]))
    (mark,) = _marks(tracks, "k")
    assert (mark.kind, mark.action_unit) == ("CV", db.vowel_centres["Both"].action_unit)
    coda = generate(Utterance.from_items([("_", 0.1), ("i:", 0.2), ("k", 0.08), ("_", 0.1)]))
    (mark,) = _marks(coda, "k")
    assert (mark.kind, mark.action_unit) == ("VC", db.vowel_centres["V2"].action_unit)


def test_when_an_affricate_is_spoken_then_it_joins_consonant_5():
    db = default_database()
    tracks = generate(Utterance.from_items([("_", 0.1), ("tS", 0.1), ("i:", 0.2), ("_", 0.1)]))
    (mark,) = _marks(tracks, "tS")
    expected = db.transition("CV", "C5", "V2")
    assert (mark.action_unit, mark.degree) == (expected.action_unit, expected.degree)


def test_when_w_is_a_glide_then_it_is_a_rounded_target_and_rounds_the_consonant_before_it():
    db = default_database()
    tracks = generate(Utterance.from_items([("_", 0.1), ("t", 0.07), ("w", 0.06), ("aI", 0.25),
                                            ("s", 0.1), ("_", 0.1)]))
    (w_mark,) = _marks(tracks, "w")
    assert (w_mark.kind, w_mark.action_unit) == ("vowel", db.vowel_centres["Both"].action_unit)
    (t_mark,) = _marks(tracks, "t")
    assert t_mark.action_unit == db.transition("CV", "C6", "Both").action_unit


def test_when_a_pause_separates_phrases_then_vowels_do_not_reach_across_it():
    db = default_database()
    tracks = generate(Utterance.from_items([("_", 0.1), ("u:", 0.2), ("_", 0.4), ("s", 0.1),
                                            ("i:", 0.2), ("_", 0.1)]))
    (s_mark,) = _marks(tracks, "s")
    assert (s_mark.kind, s_mark.action_unit) == ("CV", db.transition("CV", "C4", "V2").action_unit)
    # The mouth is at rest in the middle of the long inner pause.
    mid = np.argmin(np.abs(tracks.times - 0.5))
    assert np.all(tracks.weights[mid] == 0)


def test_when_a_phrase_has_no_vowel_then_consonants_use_the_neutral_vowel():
    db = default_database()
    tracks = generate(Utterance.from_items([("_", 0.1), ("S", 0.3), ("_", 0.1)]))
    (mark,) = _marks(tracks, "S")
    assert mark.action_unit == db.transition("CV", "C5", "V3").action_unit


@pytest.mark.parametrize("fps", [Fraction(24), Fraction(25), Fraction(30000, 1001), Fraction(24000, 1001)])
def test_frames_cover_the_utterance_at_exact_rational_steps(fps):
    times = frame_times(1.0, fps)
    step = fps.denominator / fps.numerator
    assert np.allclose(np.diff(times), step)
    assert times[-1] >= 1.0 - 1e-12 and times[-2] < 1.0


def test_when_a_line_ends_in_speech_then_the_last_frame_is_at_rest():
    tracks = generate(Utterance.from_items([("p", 0.1), ("A:", 0.21)]), fps=24)
    assert tracks.times[-1] >= 0.31 and np.all(tracks.weights[-1] == 0)
    assert len(frame_times(1.0, Fraction(24))) == 25


def test_start_frame_numbers_the_frames():
    tracks = generate(Utterance.from_items([("p", 0.1), ("A:", 0.2)]), fps=25, start_frame=86400)
    assert tracks.frames[0] == 86400 and tracks.end_frame == 86400 + len(tracks.times) - 1


def test_the_smoothing_reads_its_taps_in_one_call_or_one_by_one_to_the_same_floats(monkeypatch):
    """A stream's short windows read every tap of the cross-fade in one call, a whole take
    tap by tap; the weights are the same floats either way."""
    from diviseme.methods import dynamics
    from diviseme.readers import read_utterance

    line = read_utterance(Path(__file__).resolve().parent.parent / "sample_stages" / "shots"
                          / "all-visemes" / "input.json")
    at_once = generate(line, fps=30)  # about 100 frames: one call (9 taps x frames <= 4,096)
    assert 9 * len(at_once.times) <= dynamics.ONE_CALL_ROWS
    monkeypatch.setattr(dynamics, "ONE_CALL_ROWS", 0)
    one_by_one = generate(line, fps=30)
    assert at_once.weights.shape == one_by_one.weights.shape
    assert np.array_equal(at_once.weights, one_by_one.weights)
    assert at_once.weights.max() > 0.5  # the line speaks
