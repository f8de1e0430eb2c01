"""The articulation table (data/articulation.json), the lip-teeth distance and measure --check."""

from __future__ import annotations

import json

import pytest
from pxr import Usd

from diviseme.articulation import QUANTITIES, load_articulation
from diviseme.console import main
from diviseme.errors import DatabaseError
from diviseme.measure.check import judge
from diviseme.measure.mouth import measure_stage
from diviseme.usd.schema import INCISOR_EDGE, read_landmarks
from diviseme.usd.validate.data_prims import check_landmarks


def _table_file(tmp_path, classes):
    path = tmp_path / "articulation.json"
    text = json.dumps({"schema": "diviseme.Articulation.1", "classes": classes}, indent=1)
    path.write_text(text)
    return path


def _line_of(path, needle):
    return next(n for n, line in enumerate(path.read_text().splitlines(), 1) if needle in line)


@pytest.fixture(scope="module")
def sample_shot(repo_root):
    if not (repo_root / "sample_stages" / "head" / "head.usdc").is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    return repo_root / "sample_stages" / "shots" / "all-visemes" / "shot.usda"


def test_the_bundled_table_names_a_source_for_every_range():
    table = load_articulation()
    assert {"bilabial", "labiodental", "rounded", "open", "spread", "near-close"} <= {
        c.name for c in table.classes}
    for cls in table.classes:
        assert cls.ranges and set(cls.ranges) <= set(QUANTITIES)
        assert all(r.source.strip() for r in cls.ranges.values())
    bilabial = next(c for c in table.classes if c.name == "bilabial")
    assert bilabial.phonemes == ("p", "b", "m") and bilabial.ranges["aperture_mm"].high == 1.0


def test_when_a_frame_is_checked_then_only_the_ranges_it_leaves_come_back():
    table = load_articulation()
    assert table.check("p", {"aperture_mm": 0.4}) == []
    (miss,) = table.check("p", {"aperture_mm": 2.5})
    assert (miss.class_name, miss.quantity, miss.value) == ("bilabial", "aperture_mm", 2.5)
    rounded = table.check("u:", {"width_ratio": 0.95, "protrusion_mm": 4.0}, stressed=True)
    assert [d.quantity for d in rounded] == ["width_ratio"]
    assert table.check("w", {"width_ratio": 0.95, "protrusion_mm": 4.0})  # /w/ at any stress
    # open vowels are judged only when stressed
    assert table.check("{", {"aperture_mm": 5.0}, stressed=False) == []
    assert [d.class_name for d in table.check("{", {"aperture_mm": 5.0}, stressed=True)] == ["open"]


def test_when_a_class_lists_an_unknown_phoneme_then_the_table_is_refused_with_its_line(tmp_path):
    path = _table_file(tmp_path, [
        {"name": "bilabial", "phonemes": ["p"], "ranges": {"aperture_mm": {"max": 1, "source": "x"}}},
        {"name": "clicks", "phonemes": ["!"], "ranges": {"aperture_mm": {"max": 1, "source": "x"}}}])
    with pytest.raises(DatabaseError) as err:
        load_articulation(path)
    assert err.value.where == f"{path}:{_line_of(path, 'clicks')}"
    assert "unknown phonemes ['!']" in err.value.message


@pytest.mark.parametrize("spec, words", [
    ({"source": "x"}, "empty range (give 'min', 'max' or both)"),
    ({"min": 5, "max": 2, "source": "x"}, "empty range (min 5 > max 2)"),
    ({"max": 2}, "needs a 'source'"),
])
def test_when_a_range_is_empty_or_unsourced_then_the_table_is_refused_with_its_line(tmp_path, spec,
                                                                                     words):
    path = _table_file(tmp_path, [
        {"name": "open", "phonemes": ["A:"], "ranges": {"aperture_mm": {"min": 8, "source": "x"}}},
        {"name": "labiodental", "phonemes": ["f", "v"], "ranges": {"lip_teeth_mm": spec}}])
    with pytest.raises(DatabaseError) as err:
        load_articulation(path)
    assert err.value.where == f"{path}:{_line_of(path, 'labiodental')}"
    assert words in err.value.message and "lip_teeth_mm" in err.value.message


def test_when_a_range_names_an_unknown_quantity_then_the_table_is_refused(tmp_path):
    path = _table_file(tmp_path, [
        {"name": "bilabial", "phonemes": ["p"], "ranges": {"jaw_deg": {"max": 1, "source": "x"}}}])
    with pytest.raises(DatabaseError, match="unknown quantity 'jaw_deg'"):
        load_articulation(path)


def test_the_sample_head_names_the_upper_incisor_edge_on_its_upper_teeth(repo_root, sample_shot):
    stage = Usd.Stage.Open(str(repo_root / "sample_stages" / "head" / "head.usdc"))
    teeth = stage.GetPrimAtPath("/Head/Geom/UpperTeeth")
    index = read_landmarks(teeth)[INCISOR_EDGE]
    points = teeth.GetAttribute("points").Get()
    edge = points[index]
    ys = [p[1] for p in points]
    assert abs(edge[0]) < 0.2  # within 2 mm of the midline, on a central incisor
    assert edge[1] - min(ys) < 0.15  # on the rounded cutting edge: within 1.5 mm of its lowest point
    assert check_landmarks(teeth) == []  # a teeth mesh needs none of the face's landmarks


def test_the_lip_teeth_distance_is_measured_through_usdskel(sample_shot):
    m = measure_stage(sample_shot)
    assert m.teeth == "/World/Head/Geom/UpperTeeth"
    # at rest the inner lower lip sits about 6 mm in front of and below the incisor edge
    assert m.rest["lip_teeth_mm"] == pytest.approx(6.35, abs=0.05)
    first = m.frames[0]
    assert first.phoneme is None and first.lip_teeth_mm == pytest.approx(m.rest["lip_teeth_mm"],
                                                                         abs=1e-3)
    opened = max(m.frames, key=lambda f: f.aperture_mm)
    assert opened.lip_teeth_mm > first.lip_teeth_mm + 5  # the jaw carries the lower lip away


def test_when_every_judgement_is_met_then_check_exits_0(sample_shot, tmp_path, capsys):
    lenient = _table_file(tmp_path, [
        {"name": "bilabial", "phonemes": ["p", "b", "m"],
         "ranges": {"aperture_mm": {"max": 5.0, "source": "a lenient test table"}}}])
    assert main(["measure", str(sample_shot), "--check", "--table", str(lenient)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].endswith("1 of 1 judgements met the articulation table (0 departures)")


def test_when_a_frame_leaves_the_table_then_check_names_it_and_exits_1(sample_shot, tmp_path,
                                                                       capsys):
    strict = _table_file(tmp_path, [
        {"name": "gaping", "phonemes": ["s"],
         "ranges": {"aperture_mm": {"min": 40.0, "source": "a table no mouth meets"}}}])
    assert main(["measure", str(sample_shot), "--check", "--table", str(strict), "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    (j,) = data["check"]["judgements"]
    m = measure_stage(sample_shot)
    speech = m.speech
    i = speech.phonemes.index("s")
    centre = 0.5 * (speech.starts[i] + speech.ends[i])
    assert j["frame"] == speech.start_frame + round(centre * speech.fps)
    value = next(f.aperture_mm for f in m.frames if f.frame == j["frame"])
    assert j["value"] == pytest.approx(value, abs=1e-3) and j["ok"] is False
    assert j["range"] == ">= 40" and data["check"]["departures"] == 1


def test_judgements_are_made_at_the_class_moment_of_each_phone(sample_shot):
    m = measure_stage(sample_shot)
    judged = judge(m)
    assert judged and {j.phoneme for j in judged} <= load_articulation().phonemes
    for j in judged:
        frame = next(f for f in m.frames if f.frame == j.frame)
        assert frame.phoneme == j.phoneme  # the frame shown for the phone lies inside it


def test_on_a_head_without_the_incisor_landmark_the_lip_teeth_range_is_not_judged(tmp_path,
                                                                                   capsys):
    from usd_test_heads import arkit_head

    from diviseme.generator import generate
    from diviseme.usd.shot import write_shot
    from diviseme.utterance import Utterance

    head = arkit_head(tmp_path / "head.usda")
    tracks = generate(Utterance.from_items([("_", 0.2), ("f", 0.1), ("A:", 0.2), ("m", 0.1),
                                            ("_", 0.2)]))
    shot = write_shot(tracks, tmp_path / "shot" / "shot.usda", head=head, mapping="arkit").shot
    m = measure_stage(shot)
    assert m.teeth is None and m.frames[0].lip_teeth_mm is None
    judged = judge(m)
    assert judged and all(j.quantity != "lip_teeth_mm" for j in judged)
    main(["measure", str(shot), "--check"])
    assert "lip_teeth_mm not judged: no mesh names the upperIncisorEdge" in capsys.readouterr().err
