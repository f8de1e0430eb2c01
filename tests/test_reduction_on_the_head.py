"""Stress and reduction, and the shapes that read, measured on the sample head through UsdSkel."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from diviseme.errors import DatabaseError
from diviseme.generator import generate
from diviseme.measure.check import judge
from diviseme.measure.mouth import measure_stage
from diviseme.reduction import Reduction, default_reduction
from diviseme.speech.stress import mark_stress
from diviseme.speech.synthesis import speak
from diviseme.usd.shot import write_shot
from diviseme.utterance import Phone, Utterance, build

DEMO = "Philip thought she was too happy to leave."


@pytest.fixture(scope="module")
def head(repo_root):
    path = repo_root / "sample_stages" / "head" / "head.usdc"
    if not path.is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    return path


def _at_centres(m, utterance):
    """(phone, word, frame measure) at the frame nearest each phone's centre."""
    by_frame = {f.frame: f for f in m.frames}
    out = []
    for p in utterance.phones:
        frame = m.speech.start_frame + math.floor(p.mid * m.speech.fps + 0.5)
        word = utterance.words[p.word] if p.word is not None else None
        out.append((p, word, by_frame[frame]))
    return out


@pytest.fixture(scope="module")
def demo(tmp_path_factory, head):
    utterance = speak(DEMO).utterance
    out = {}
    for name, reduction in (("reduced", True), ("unreduced", False)):
        tracks = generate(utterance, fps=24, reduction=reduction)
        shot = write_shot(tracks, tmp_path_factory.mktemp(name) / "shot.usda", head=head).shot
        out[name] = _at_centres(measure_stage(shot), utterance), measure_stage(shot)
    return utterance, out


def _find(rows, symbol, word):
    return next(f for p, w, f in rows if p.symbol == symbol and w.lower().strip(".") == word)


def test_the_unstressed_function_word_was_opens_less_than_the_stressed_a_of_happy(demo):
    _, out = demo
    rows, _ = out["reduced"]
    was, happy = _find(rows, "Q", "was"), _find(rows, "{", "happy")
    assert was.aperture_mm < happy.aperture_mm
    unreduced, _ = out["unreduced"]
    assert _find(unreduced, "Q", "was").aperture_mm > was.aperture_mm + 5  # 18.9 mm unreduced


def test_the_i_of_philip_is_narrower_than_the_a_of_happy(demo):
    rows, _ = demo[1]["reduced"]
    philip_i = _find(rows, "I", "philip")
    assert philip_i.aperture_mm < _find(rows, "{", "happy").aperture_mm - 2


def test_rounded_u_is_narrower_than_i_and_protrudes(demo):
    rows, m = demo[1]["reduced"]
    u, i = _find(rows, "u:", "too"), _find(rows, "i:", "leave")
    rest = m.rest["width_mm"]
    assert u.width_mm / rest <= 0.85 < 1.02 <= i.width_mm / rest
    assert u.protrusion_mm >= 3.0 > i.protrusion_mm


def test_f_and_v_touch_the_upper_teeth(demo):
    rows, m = demo[1]["reduced"]
    for symbol, word in (("f", "philip"), ("v", "leave")):
        frame = _find(rows, symbol, word)
        assert frame.lip_teeth_mm <= 2.0 < m.rest["lip_teeth_mm"] - 4  # 6.3 mm at rest


def test_the_demo_line_meets_the_articulation_table_and_contacts_stay_closed(demo):
    rows, m = demo[1]["reduced"]
    judged = judge(m)
    assert len(judged) >= 15
    # the sample head's au04 opens the jaw but does not carry the tongue past the teeth
    # (tongue_visible_mm -9.1 at rest, -13.5 with au04 at 1): the dentals' tongue range is
    # the one departure its shapes still have
    misses = [j for j in judged if not j.ok]
    assert all((j.class_name, j.quantity) == ("dental", "tongue_visible_mm") for j in misses), [
        j.describe() for j in misses]
    assert all(f.aperture_mm <= 1.0 for p, _, f in rows if p.symbol in "pbm")


def test_when_reduction_is_off_the_vowel_degrees_are_the_databases(demo):
    utterance, _ = demo
    plain = generate(utterance, fps=24, reduction=False)
    full = {lm.degree for lm in plain.landmarks if lm.kind == "vowel"}
    from diviseme.database import default_database

    assert full <= {e.degree for e in default_database().vowel_centres.values()}
    reduced = generate(utterance, fps=24)
    was = [lm for lm in reduced.landmarks if lm.kind == "vowel"
           and utterance.words[utterance.phones[lm.phone].word] == "was"]
    w, q = was  # the glide keeps its rounding; the vowel of the function word reduces
    assert (w.action_unit, w.degree) == ("au07_roundedOpen", 1.0)
    assert (q.action_unit, q.degree) == ("au09_jawOpenWide", pytest.approx(0.85 * 0.4))


def test_contacts_are_never_reduced():
    u = build([Phone("_", 0, 0.3), Phone("@", 0.3, 0.38, stress=0, word=0),
               Phone("m", 0.38, 0.45, word=0), Phone("@", 0.45, 0.52, stress=0, word=0),
               Phone("_", 0.52, 0.8)], words=["of"])
    tracks = generate(u, fps=24)
    k = math.floor(u.phones[2].mid * 24 + 0.5)
    assert tracks.weight("au02_lipsPressed")[k] == pytest.approx(1.0)


def test_stress_is_read_from_espeak_for_words_without_it():
    u = build([Phone("_", 0, 0.2), Phone("h", 0.2, 0.25, word=0), Phone("{", 0.25, 0.35, word=0),
               Phone("p", 0.35, 0.4, word=0), Phone("i:", 0.4, 0.5, word=0), Phone("_", 0.5, 0.7)],
              words=["happy"])
    marked = mark_stress(u)
    assert [p.stress for p in marked.phones] == [None, None, 1, None, 0, None]
    scales = default_reduction().phone_scales(marked)
    assert scales[2] == 1.0 and scales[4] == pytest.approx(0.6)


def test_the_glides_keep_their_rounding_in_a_function_word():
    u = build([Phone("_", 0, 0.2), Phone("w", 0.2, 0.28, word=0), Phone("Q", 0.28, 0.36, stress=0,
               word=0), Phone("z", 0.36, 0.44, word=0), Phone("_", 0.44, 0.7)], words=["was"])
    scales = default_reduction().phone_scales(u)
    assert scales.tolist() == [1.0, 1.0, pytest.approx(0.4), 1.0, 1.0]


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.pop("function_words"), "reduction data missing: function_words"),
    (lambda d: d["stress_scale"].update(unstressed=0.0), "stress_scale.unstressed must be a number "
                                                         "above 0 and at most 1"),
    (lambda d: d["phoneme_scale"].update({"Y": 0.5}), "phoneme_scale: unknown phonemes ['Y']"),
    (lambda d: d.update(function_word_scale=1.5), "function_word_scale must be a number above 0"),
])
def test_when_the_reduction_data_is_broken_then_it_is_refused_naming_the_entry(edit, words):
    from diviseme.datafiles import bundled

    data = json.loads(json.dumps(bundled("reduction.json", "diviseme.Reduction")))
    edit(data)
    with pytest.raises(DatabaseError) as err:
        Reduction.from_dict(data)
    assert words in err.value.message


def test_without_words_or_stress_the_vowels_keep_their_full_degree_but_for_their_height():
    u = Utterance.from_items([("_", 0.2), ("{", 0.1), ("I", 0.1), ("_", 0.2)])
    assert np.allclose(default_reduction().phone_scales(u), [1, 1, 0.55, 1])


def test_with_no_reduction_the_tracks_command_gives_the_papers_degrees(shared_data, tmp_path):
    from diviseme.console import main
    from diviseme.database import default_database

    grid = shared_data / "alignments" / "mfa" / "acoustic_corpus.TextGrid"
    reduced, plain = tmp_path / "reduced.json", tmp_path / "plain.json"
    assert main(["tracks", str(grid), "-o", str(reduced)]) == 0
    assert main(["tracks", str(grid), "--no-reduction", "-o", str(plain)]) == 0
    database = {e.degree for e in default_database().vowel_centres.values()}

    def vowel_degrees(path):
        return [m["degree"] for m in json.loads(path.read_text())["landmarks"]
                if m["kind"] == "vowel"]

    assert set(vowel_degrees(plain)) <= database
    cut = vowel_degrees(reduced)
    assert len(cut) == len(vowel_degrees(plain)) and sum(cut) < 0.8 * sum(vowel_degrees(plain))
    # the ARPAbet stress digits of the MFA file are kept, and its function words are reduced
    phonemes = json.loads(reduced.read_text())["phonemes"]
    assert {p.get("stress") for p in phonemes if "stress" in p} == {0, 1}
