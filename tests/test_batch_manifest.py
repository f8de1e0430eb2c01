"""Manifest reading: CSV and JSON forms, and the whole-manifest check of bad input."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from diviseme.batch.manifest import read_manifest
from diviseme.errors import ManifestError


def _write(folder, text, name="m.csv"):
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture
def inputs(tmp_path):
    (tmp_path / "a.pho").write_text("_ 100\np 80\nA: 200\n_ 100\n")
    (tmp_path / "speech.wav").write_bytes(b"RIFF")
    (tmp_path / "speech.txt").write_text("hello")
    return tmp_path


def test_when_sample_manifest_is_read_then_paths_resolve_beside_it(repo_root):
    manifest = read_manifest(repo_root / "sample_stages" / "batch" / "manifest.csv")
    ids = [r.id for r in manifest.rows]
    assert ids == ["hello", "big_boat", "fish_and_chips", "good_morning", "thank_you"]
    assert manifest.row("thank_you").kind == "audio"
    boat = manifest.row("big_boat")
    assert boat.kind == "phonemes" and boat.get("method") == "cohen-massaro"
    assert boat.paths["phonemes"] == repo_root / "sample_stages/batch/lines/big_boat.pho"
    assert manifest.row("fish_and_chips").fps == Fraction(24000, 1001)
    assert manifest.row("fish_and_chips").start_frame == 1
    assert manifest.row("good_morning").kind == "text"
    assert manifest.row("hello").start_frame == 1001  # built-in default


def test_when_manifest_is_json_then_defaults_apply_and_rows_override(inputs):
    doc = {"schema": "diviseme.BatchManifest.1", "defaults": {"fps": 25, "method": "cohen-massaro"},
           "rows": [{"id": "one", "phonemes": "a.pho"},
                    {"id": "two", "phonemes": "a.pho", "fps": "30", "start_frame": 1},
                    {"id": "three", "audio": "speech.wav", "transcript": "speech.txt"}]}
    manifest = read_manifest(_write(inputs, json.dumps(doc), "m.json"))
    one, two, three = manifest.rows
    assert (one.fps, one.get("method")) == (Fraction(25), "cohen-massaro")
    assert (two.fps, two.start_frame) == (Fraction(30), 1)
    assert three.kind == "audio" and three.paths["transcript"].name == "speech.txt"


def test_when_command_line_defaults_given_then_rows_still_win(inputs):
    path = _write(inputs, "id,phonemes,fps\nx,a.pho,\ny,a.pho,30\n")
    x, y = read_manifest(path, {"fps": "48", "head": None}).rows
    assert (x.fps, y.fps) == (Fraction(48), Fraction(30))


def test_when_manifest_has_many_problems_then_all_are_listed_with_row_numbers(inputs):
    text = ("# comment lines and blank lines are skipped\n"
            "id,phonemes,text,fps,start_frame,method\n"
            "good,a.pho,,,,\n"
            "good,a.pho,,,,\n"           # row 2: duplicate
            "../x,a.pho,,,,\n"           # row 3: escapes OUTDIR
            "/abs,a.pho,,,,\n"           # row 4: absolute
            ".hidden,a.pho,,,,\n"        # row 5: starts with a dot
            "sp ace,a.pho,,,,\n"         # row 6: odd character
            "gone,missing.pho,,,,\n"     # row 7: missing file
            "f,a.pho,,fast,,\n"          # row 8: malformed fps
            "s,a.pho,,,soon,\n"          # row 9: malformed start frame
            "m,a.pho,,,,magic\n"         # row 10: unknown method
            "none,,,,,\n"                # row 11: no input
            "both,a.pho,hi there,,,\n"   # row 12: two inputs
            "GOOD,a.pho,,,,\n")          # row 13: same id but for case
    with pytest.raises(ManifestError) as caught:
        read_manifest(_write(inputs, text))
    problems = caught.value.problems
    expected = {
        "row 2 (line 4)": "already used by row 1",
        "row 3 (line 5)": "cannot name a folder",
        "row 4 (line 6)": "cannot name a folder",
        "row 5 (line 7)": "cannot name a folder",
        "row 6 (line 8)": "cannot name a folder",
        "row 7 (line 9) id 'gone'": "phonemes file not found: missing.pho",
        "row 8 (line 10) id 'f'": "'fast' is not a number",
        "row 9 (line 11) id 's'": "start_frame 'soon' is not a whole number",
        "row 10 (line 12) id 'm'": "method 'magic' is not one of diviseme, cohen-massaro",
        "row 11 (line 13) id 'none'": "no input",
        "row 12 (line 14) id 'both'": "more than one input",
        "row 13 (line 15) id 'GOOD'": "already used by row 1",
    }
    for where, what in expected.items():
        assert any(p.startswith(where) and what in p for p in problems), (where, problems)
    assert len(problems) == len(expected)
    assert "12 problems" in str(caught.value)


def test_when_a_column_is_missing_or_unknown_then_the_header_is_refused(inputs):
    with pytest.raises(ManifestError) as caught:
        read_manifest(_write(inputs, "name,phonemes,methd\nx,a.pho,diviseme\n"))
    text = "\n".join(caught.value.problems)
    assert "missing column 'id'" in text
    assert "unknown column 'name'" in text and "unknown column 'methd'" in text


def test_when_audio_lacks_a_transcript_then_the_row_recognises_its_phones(inputs):
    x, y = read_manifest(_write(inputs, "id,audio,transcript\nx,speech.wav,\n"
                                        "y,speech.wav,speech.txt\n")).rows
    assert x.kind == "audio" and "transcript" not in x.paths
    source = x.settings().source
    assert (source.kind, Path(source.path).name, source.text) == ("audio", "speech.wav", None)
    assert y.settings().source.text == "hello"


def test_when_an_audio_row_has_a_text_rows_column_then_it_is_refused(inputs):
    with pytest.raises(ManifestError) as caught:
        read_manifest(_write(inputs, "id,audio,voice\nx,speech.wav,en\n"))
    assert any("voice is only used with text rows" in p for p in caught.value.problems)


def test_when_values_look_like_code_then_they_stay_text(inputs, tmp_path):
    marker = tmp_path / "pwned"
    payload = f"__import__('os').system('touch {marker}')"
    path = _write(inputs, f'id,text,fps\nx,"{payload}",24\n')
    row = read_manifest(path).rows[0]
    assert row.get("text") == payload
    with pytest.raises(ManifestError):
        read_manifest(_write(inputs, f'id,phonemes,fps\nx,a.pho,"{payload}"\n'))
    assert not marker.exists()


def test_when_json_is_malformed_then_its_line_is_named(inputs):
    with pytest.raises(ManifestError) as caught:
        read_manifest(_write(inputs, '{"rows": [\n{"id": "x",,}]}', "m.json"))
    assert caught.value.problems[0].startswith("line 2: not valid JSON")


def test_when_json_rows_hold_lists_or_booleans_then_they_are_refused(inputs):
    doc = {"schema": "diviseme.BatchManifest.1",
           "rows": [{"id": "x", "phonemes": ["a.pho"]}, {"id": "y", "phonemes": "a.pho", "fps": True}]}
    with pytest.raises(ManifestError) as caught:
        read_manifest(_write(inputs, json.dumps(doc), "m.json"))
    assert any(p.startswith("row 1") and "phonemes must be a string" in p for p in caught.value.problems)
    assert any(p.startswith("row 2") and "fps must be a string" in p for p in caught.value.problems)


def test_when_manifest_is_empty_then_it_says_so(inputs):
    with pytest.raises(ManifestError, match="no rows"):
        read_manifest(_write(inputs, "id,phonemes\n"))
