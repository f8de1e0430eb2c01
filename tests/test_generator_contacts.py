"""Contacts held on every frame: plateaus for p b m, f v, T D in every context and frame rate."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diviseme.database import default_database
from diviseme.errors import DatabaseError
from diviseme.framerate import parse_fps
from diviseme.generator import generate
from diviseme.methods import diviseme as diviseme_method
from diviseme.phonemes import PAUSE, default_phoneme_set
from diviseme.utterance import Utterance
from diviseme.visemes import default_viseme_table

RATES = ["23.976", "24", "25", "29.97", "30", "60"]
PARAMS = diviseme_method.default_parameters()
TABLE = default_viseme_table()
DB = default_database()
CONTACT_AUS = {g: sorted({DB.transition(k, g, v).action_unit for k in ("VC", "CV")
                          for v in ("V1", "V2", "V3", "Both")}) for g in PARAMS.contact_groups}

# every context of a contact: after and before a pause, between vowels, in clusters,
# geminates across a word boundary (durations in seconds)
CONTEXTS = [("_", 0.30), ("p", 0.07), ("A:", 0.12), ("t", 0.05), ("m", 0.07), ("@", 0.08),
            ("n", 0.05), ("t", 0.04), ("m", 0.06), ("I", 0.08), ("m", 0.06), ("p", 0.07),
            ("{", 0.11), ("r", 0.05), ("m", 0.07), ("@", 0.09), ("m", 0.05), ("b", 0.06),
            ("i:", 0.10), ("m", 0.06), ("m", 0.06), ("{", 0.10), ("f", 0.08), ("r", 0.05),
            ("e", 0.09), ("v", 0.07), ("@", 0.08), ("m", 0.06), ("f", 0.08), ("I", 0.08),
            ("p", 0.06), ("m", 0.05), ("O:", 0.1), ("T", 0.06), ("D", 0.05), ("@", 0.07),
            ("p", 0.08), ("_", 0.30)]


def _contact_weight(tracks, group):
    return sum(tracks.weight(au).astype(np.float64) for au in CONTACT_AUS[group])


def _plateau(tracks, i):
    times = [lm.time for lm in tracks.landmarks if lm.phone == i]
    return min(times), max(times)


def _nearest_frame(t, fps):
    return math.floor(t * fps + 0.5)


def _contacts(utterance):
    for i, phone in enumerate(utterance.phones):
        # a partial gesture (the bilabial approximant B) is not a contact
        if (phone.symbol != PAUSE and TABLE.group_of(phone.symbol) in PARAMS.contact_groups
                and TABLE.degree(phone.symbol) == 1.0):
            yield i, phone, TABLE.group_of(phone.symbol)


@pytest.mark.parametrize("rate", RATES)
def test_a_short_contact_is_held_on_the_two_frames_either_side_of_its_centre(rate):
    fps = parse_fps(rate)
    u = Utterance.from_items([("_", 0.3), ("A:", 0.12), ("f", 0.03), ("A:", 0.12), ("m", 0.025),
                              ("i:", 0.15), ("_", 0.3)])
    tracks = generate(u, fps=fps)
    step = fps.denominator / fps.numerator
    for i, group in ((2, "C2"), (4, "C1")):
        k = math.floor(u.phones[i].mid / step)
        assert np.all(np.abs(_contact_weight(tracks, group)[[k, k + 1]] - 1.0) < 1e-6), (rate, i)


@pytest.mark.parametrize("rate", RATES)
def test_every_contact_is_at_full_degree_on_its_nearest_frame_and_through_its_plateau(rate):
    fps = parse_fps(rate)
    u = Utterance.from_items(CONTEXTS)
    tracks = generate(u, fps=fps)
    seen = 0
    for i, phone, group in _contacts(u):
        weight = _contact_weight(tracks, group)
        k = _nearest_frame(phone.mid, fps)
        assert weight[k] == pytest.approx(1.0, abs=1e-6), (rate, i, phone.symbol)
        start, stop = _plateau(tracks, i)
        inside = (tracks.times >= start) & (tracks.times <= stop)
        nxt = u.phones[i + 1]
        if nxt.symbol != PAUSE and TABLE.group_of(nxt.symbol) in PARAMS.contact_groups:
            inside &= tracks.times < _plateau(tracks, i + 1)[0]  # where two meet, the next shows
        assert np.all(np.abs(weight[inside] - 1.0) < 1e-6), (rate, i, phone.symbol)
        seen += 1
    assert seen == 19


def test_the_plateau_keeps_the_middle_of_the_consonant_and_reaches_its_edges_at_a_pause():
    u = Utterance.from_items(CONTEXTS)
    tracks = generate(u, fps=24)
    phones = u.phones
    def contact(k):
        return phones[k].symbol != PAUSE and TABLE.group_of(phones[k].symbol) in PARAMS.contact_groups

    for i, phone, _group in _contacts(u):
        if contact(i - 1) or contact(i + 1):
            continue  # two contacts side by side meet at their boundary
        start, stop = _plateau(tracks, i)
        edge = min(PARAMS.contact_edge_fraction * phone.duration, PARAMS.contact_edge_max_s)
        before, after = math.floor(phone.mid * 24) / 24, (math.floor(phone.mid * 24) + 1) / 24
        after_pause, before_pause = phones[i - 1].symbol == PAUSE, phones[i + 1].symbol == PAUSE
        # contact_min_frames 2: the frames either side of the centre are held too
        assert PARAMS.contact_min_frames == 2
        assert start == pytest.approx(min(phone.start if after_pause else phone.start + edge, before))
        assert stop == pytest.approx(max(phone.end if before_pause else phone.end - edge, after))


def test_when_a_stop_follows_a_pause_then_it_is_closed_by_its_onset_approached_from_rest():
    u = Utterance.from_items([("_", 0.4), ("p", 0.08), ("A:", 0.15), ("_", 0.3)])
    tracks = generate(u, fps=100, dynamics=False)  # fine frames to see the approach
    p = u.phones[1]
    closure = _contact_weight(tracks, "C1")
    at_onset = int(round(p.start * 100))
    assert closure[at_onset] == pytest.approx(1.0)
    leave = p.start - PARAMS.closure_approach_s
    rest = tracks.times <= leave + 1e-9
    assert np.all(tracks.weights[rest] == 0.0)  # at rest until the approach begins
    approach = (tracks.times > leave + 1e-9) & (tracks.times < p.start - 1e-9)
    assert np.all(np.diff(closure[approach]) > 0)  # closing steadily through the silence


def test_when_a_short_bilabial_falls_between_two_frames_then_the_nearer_frame_shows_it():
    k = 10  # the /b/ lies strictly between frames 10 and 11 at 24 fps
    start = k / 24 + 0.006
    u = Utterance.from_items([("_", 0.0, 0.2), ("A:", 0.2, start), ("b", start, start + 0.035),
                              ("i:", start + 0.035, 0.7), ("_", 0.7, 1.0)])
    tracks = generate(u, fps=24)
    b = u.phones[2]
    assert not np.any((tracks.times >= b.start) & (tracks.times <= b.end))
    shown = _nearest_frame(b.mid, 24)
    assert shown == k + 1
    assert _contact_weight(tracks, "C1")[shown] == pytest.approx(1.0)


def test_with_a_geminate_across_a_word_boundary_the_lips_stay_closed_between_the_two():
    u = Utterance.from_items([("_", 0.3), ("{", 0.1), ("m", 0.07), ("m", 0.07), ("@", 0.1),
                              ("_", 0.3)])
    tracks = generate(u, fps=60)
    first, second = u.phones[2], u.phones[3]
    start, _ = _plateau(tracks, 2)
    _, stop = _plateau(tracks, 3)
    held = (tracks.times >= start) & (tracks.times <= stop)
    assert held.sum() >= 6 and stop - start > 0.08
    assert np.all(np.abs(_contact_weight(tracks, "C1")[held] - 1.0) < 1e-6)
    assert first.end == second.start


def test_the_cluster_rule_still_picks_the_contact_shape():
    # /m/ before the rounded /u:/ closes with the rounded lips-pressed AU (the paper's CV
    # /mu/), before /i:/ with the plain one
    rounded = generate(Utterance.from_items([("_", 0.3), ("m", 0.08), ("u:", 0.15), ("_", 0.3)]))
    spread = generate(Utterance.from_items([("_", 0.3), ("m", 0.08), ("i:", 0.15), ("_", 0.3)]))
    k = _nearest_frame(0.34, 24)
    assert rounded.weight("au12_lipsPressedRounded")[k] == pytest.approx(1.0)
    assert spread.weight("au02_lipsPressed")[k] == pytest.approx(1.0)


SPEECH = [s for s in default_phoneme_set().symbols if s != PAUSE]


@st.composite
def _speech(draw):
    n = draw(st.integers(1, 25))
    out = [(PAUSE, draw(st.sampled_from([0.05, 0.3])))]
    for _ in range(n):
        symbol = draw(st.sampled_from(SPEECH + ["p", "m", "f", "T"] * 6 + [PAUSE]))
        out.append((symbol, draw(st.floats(min_value=0.02, max_value=0.25))))
    out.append((PAUSE, draw(st.sampled_from([0.05, 0.3]))))
    return Utterance.from_items(out)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(utterance=_speech(), rate=st.sampled_from(RATES))
def test_any_contact_shows_on_its_nearest_frame_at_any_rate(utterance, rate):
    fps: Fraction = parse_fps(rate)
    tracks = generate(utterance, fps=fps)
    contacts = list(_contacts(utterance))
    frames = [_nearest_frame(p.mid, fps) for _, p, _ in contacts]
    for (i, phone, group), k in zip(contacts, frames):
        if not 0 < k < len(tracks.times) - 1:
            continue  # the first and last frames rest
        sharing = [g for (_, _, g), kk in zip(contacts, frames) if kk == k]
        if len(set(sharing)) > 1:
            continue  # two different contacts nearest the same frame: only one can show
        assert _contact_weight(tracks, group)[k] == pytest.approx(1.0, abs=1e-6), (i, phone)


@pytest.mark.parametrize("key, value, words", [
    ("contact_groups", ["C1", "V1"], "contact_groups: ['V1'] are not consonant groups"),
    ("contact_degree", 0.0, "contact_degree must be above 0"),
    ("contact_edge_fraction", 0.6, "contact_edge_fraction must be from 0 to below 0.5"),
    ("closure_approach_s", -0.1, "closure_approach_s must not be negative"),
    ("contact_min_frames", 3, "contact_min_frames must be 1"),
])
def test_when_a_contact_parameter_is_out_of_range_then_generator_json_is_refused(key, value, words):
    from diviseme.datafiles import bundled

    raw = dict(bundled("generator.json", "diviseme.GeneratorParameters"), **{key: value})
    with pytest.raises(DatabaseError, match=words.replace("[", r"\[").replace("]", r"\]")):
        diviseme_method.Parameters.from_dict(raw)


def test_when_a_contact_parameter_is_missing_then_generator_json_is_refused_naming_it():
    from diviseme.datafiles import bundled

    raw = dict(bundled("generator.json", "diviseme.GeneratorParameters"))
    del raw["contact_edge_max_s"]
    with pytest.raises(DatabaseError, match="generator parameters missing: contact_edge_max_s"):
        diviseme_method.Parameters.from_dict(raw)
