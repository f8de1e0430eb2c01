"""The articulation table's relations: the syllable's largest aperture, a vowel between contacts."""

from __future__ import annotations

import json

import pytest

from diviseme.articulation import load_articulation, parse_articulation
from diviseme.console import main
from diviseme.measure.check import Phone, judge
from diviseme.measure.mouth import FrameMeasure, Measurement

FPS = 10.0  # one frame every 0.1 s: a phone of 0.2 s covers two frames

RELATIONS = {"contacts": {"phonemes": ["p", "b", "m", "f", "v", "T", "D"], "reason": "x"},
             "syllable_peak": {"tolerance_mm": 0.25, "reason": "x"}}


def _table(ranges, phonemes=("A:", "Q")):
    return parse_articulation({"schema": "diviseme.Articulation.1", "relations": RELATIONS,
                               "classes": [{"name": "open", "phonemes": list(phonemes),
                                            "ranges": {"aperture_mm": ranges}}]})


def _measured(phones, apertures, targets=None):
    """A measurement of ``apertures`` (mm), one a frame from frame 0, with the phones as
    (symbol, seconds) in a row from 0."""
    out, clock = [], 0.0
    for symbol, length in phones:
        out.append(Phone(symbol, clock, clock + length, 1))
        clock += length
    frames = [FrameMeasure(i, i / FPS, None, a, 45.0, 0.0) for i, a in enumerate(apertures)]
    m = Measurement("constructed", "/Face", FPS, 0, len(frames) - 1, 0.01, frames,
                    rest={"aperture_mm": 0.5, "width_mm": 45.0},
                    vowel_targets=dict(targets or {}))
    return m, out


def _rule(judged, rule):
    return [j for j in judged if j.rule == rule]


# frames 0-1 b, 2-4 A: (its centre, 0.35 s, shown by frame 4), 5-6 t, 7 s, 8-9 I, 10-11 pause
PHONES = [("b", 0.2), ("A:", 0.3), ("t", 0.2), ("s", 0.1), ("I", 0.2), ("_", 0.2)]


def test_when_the_open_vowel_is_the_widest_of_its_syllable_then_the_peak_is_met():
    # frames:   b    b    A:   A:   A:   t    t    s    I    I    _    _
    apertures = [0.5, 2.0, 9.0, 10.0, 9.5, 6.0, 4.0, 3.0, 12.0, 12.0, 1.0, 1.0]
    m, phones = _measured(PHONES, apertures)
    (peak,) = _rule(judge(m, _table({"syllable_peak": True, "source": "x"}), phones), "syllable_peak")
    # the judged frame is the vowel's centre, 0.35 s: frame 4 (9.5 mm); the widest consonant
    # frame is t's first (6 mm); the 12 mm of the next vowel is another syllable's
    assert (peak.frame, peak.value, peak.other_frame, peak.other_phoneme) == (4, 9.5, 5, "t")
    assert peak.ok and peak.bound == pytest.approx(6.0 - 0.25)


def test_when_a_consonant_opens_wider_than_the_vowel_then_the_peak_fails_naming_that_frame():
    apertures = [0.5, 2.0, 9.0, 10.0, 9.5, 6.0, 9.8, 3.0, 12.0, 12.0, 1.0, 1.0]
    m, phones = _measured(PHONES, apertures)
    (peak,) = _rule(judge(m, _table({"syllable_peak": True, "source": "x"}), phones), "syllable_peak")
    assert not peak.ok and (peak.other_frame, peak.other_phoneme) == (6, "t")
    assert peak.describe() == ("frame 4 /A:/ (open): aperture_mm 9.50, expected the largest of "
                               "its syllable: frame 6 /t/ has 9.80 (tolerance 0.25)")
    assert peak.to_dict()["other_frame"] == 6 and peak.to_dict()["ok"] is False


@pytest.mark.parametrize("consonant, ok", [(9.74, True), (9.75, True), (9.76, False)])
def test_the_syllable_peak_allows_the_tables_tolerance(consonant, ok):
    apertures = [0.5, 2.0, 9.0, 10.0, 9.5, consonant, 4.0, 3.0, 12.0, 12.0, 1.0, 1.0]
    m, phones = _measured(PHONES, apertures)
    (peak,) = _rule(judge(m, _table({"syllable_peak": True, "source": "x"}), phones), "syllable_peak")
    assert peak.ok is ok


def test_a_vowel_between_pauses_has_no_syllable_peak_to_judge():
    m, phones = _measured([("_", 0.2), ("A:", 0.3), ("_", 0.2)], [1, 1, 9, 10, 9, 1, 1])
    judged = judge(m, _table({"min": 8.0, "syllable_peak": True, "source": "x"}), phones)
    assert [j.rule for j in judged] == ["range"] and judged[0].ok


BOB = [("_", 0.2), ("b", 0.2), ("Q", 0.3), ("b", 0.2), ("_", 0.2)]


@pytest.mark.parametrize("centre, ok", [(9.1, True), (9.0, True), (8.9, False)])
def test_a_vowel_between_two_contacts_reaches_the_share_of_its_target(centre, ok):
    # frames: _ _ b b Q Q Q b b _ _ ; Q's centre at 0.55 s: frame 6 (rounded half up)
    apertures = [0.5, 0.5, 0.3, 0.3, 6.0, 8.0, centre, 0.3, 0.3, 0.5, 0.5]
    m, phones = _measured(BOB, apertures, {"V1": 18.0})
    table = _table({"between_contacts_min_share": 0.5, "source": "x"})
    (between,) = _rule(judge(m, table, phones), "between_contacts")
    assert (between.frame, between.target, between.bound) == (6, 18.0, 9.0)
    assert between.ok is ok
    if not ok:
        assert between.describe() == ("frame 6 /Q/ (open): aperture_mm 8.90, expected >= 9.00 "
                                      "between contacts (0.5 of its target 18.00)")


def test_between_contacts_applies_only_with_contacts_on_both_sides_and_a_target():
    table = _table({"between_contacts_min_share": 0.5, "source": "x"})
    apertures = [0.5, 0.5, 0.3, 0.3, 2.0, 2.0, 2.0, 3.0, 3.0, 0.5, 0.5]
    one_side = [("_", 0.2), ("b", 0.2), ("Q", 0.3), ("t", 0.2), ("_", 0.2)]
    m, phones = _measured(one_side, apertures, {"V1": 18.0})
    assert _rule(judge(m, table, phones), "between_contacts") == []
    m, phones = _measured(BOB, apertures, {})  # the head gave no target: not judged
    assert _rule(judge(m, table, phones), "between_contacts") == []
    m, phones = _measured(BOB, apertures, {"V1": 18.0})
    (between,) = _rule(judge(m, table, phones), "between_contacts")
    assert not between.ok and between.value == 2.0


def test_the_bundled_table_asks_open_vowels_for_the_peak_and_every_vowel_between_contacts():
    table = load_articulation()
    (open_class,) = [c for c in table.classes if c.name == "open"]
    aperture = open_class.ranges["aperture_mm"]
    assert aperture.syllable_peak and aperture.low == 8.0  # the range itself stays
    (vowel,) = [c for c in table.classes if c.name == "vowel"]
    assert vowel.ranges["aperture_mm"].between_contacts_min_share == 0.5
    assert {"I", "Q", "A:", "u:", "@"} <= set(vowel.phonemes) and vowel.when == "stressed"
    assert table.relations.contacts == frozenset("p b m f v T D".split())
    assert table.relations.peak_tolerance_mm == 0.25
    (dental,) = [c for c in table.classes if c.name == "dental"]
    assert dental.ranges["tongue_visible_mm"].low == 0.0 and dental.ranges["aperture_mm"].low == 2.0


def test_on_the_sample_shot_the_vowel_targets_come_from_the_heads_own_aus(repo_root):
    from diviseme.measure.mouth import measure_stage

    shot = repo_root / "sample_stages" / "shots" / "all-visemes" / "shot.usda"
    if not (repo_root / "sample_stages" / "head" / "head.usdc").is_file():
        pytest.skip("the sample head is not built yet")
    m = measure_stage(shot, frames=[1001])
    # au09 at 0.85 opens the lips widest, au07 (rounded, "Both") least
    assert set(m.vowel_targets) == {"V1", "V2", "V3", "Both"}
    assert m.vowel_targets["V1"] == pytest.approx(18.10, abs=0.05)
    assert m.vowel_targets["Both"] == pytest.approx(4.30, abs=0.05)
    assert max(m.vowel_targets, key=m.vowel_targets.get) == "V1"
    assert min(m.vowel_targets, key=m.vowel_targets.get) == "Both"


def test_measure_check_reports_a_relational_departure_with_the_larger_neighbour(repo_root,
                                                                                tmp_path, capsys):
    shot = repo_root / "sample_stages" / "shots" / "all-visemes" / "shot.usda"
    if not (repo_root / "sample_stages" / "head" / "head.usdc").is_file():
        pytest.skip("the sample head is not built yet")
    # /t/ of "...O: t S i:..." (4.02 mm at its centre) judged as if it had to be the widest
    # of its consonants, with no tolerance: /S/ opens to 4.17 mm at frame 1031
    table = tmp_path / "peak.json"
    relations = dict(RELATIONS, syllable_peak={"tolerance_mm": 0.0, "reason": "x"})
    table.write_text(json.dumps({"schema": "diviseme.Articulation.1", "relations": relations,
                                 "classes": [{"name": "t-peak", "phonemes": ["t"], "ranges": {
                                     "aperture_mm": {"syllable_peak": True, "source": "x"}}}]},
                                indent=1))
    assert main(["measure", str(shot), "--check", "--table", str(table)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert (f"{shot}: frame 1028 /t/ (t-peak): aperture_mm 4.02, expected the largest of its "
            "syllable: frame 1031 /S/ has 4.17 (tolerance 0)") in out
    assert out[-1].endswith("departures)")
