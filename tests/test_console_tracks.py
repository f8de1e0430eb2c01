"""`diviseme tracks`: files in, CSV/JSON tracks out, one-line errors and nothing written."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from fractions import Fraction

import pytest

from diviseme.console import main
from diviseme.database import default_database
from diviseme.tracks import frame_times

PHO = "_ 100\nt 80\nu: 200\n_ 120\n"  # "two", 0.5 s


@pytest.fixture
def two_pho(tmp_path):
    path = tmp_path / "two.pho"
    path.write_text(PHO, encoding="utf-8")
    return path


def test_csv_has_the_contract_header_and_one_row_a_frame(two_pho, tmp_path, capsys):
    out = tmp_path / "two.csv"
    assert main(["tracks", str(two_pho), "-o", str(out)]) == 0
    rows = list(csv.reader(io.StringIO(out.read_text(encoding="utf-8"))))
    assert rows[0] == ["frame", "time", *default_database().au_names]
    assert len(rows) - 1 == 13  # 0.5 s at 24 fps: frames 0..12
    assert rows[1][:2] == ["1001", "0.000000"] and rows[-1][:2] == ["1013", "0.500000"]
    err = capsys.readouterr().err
    assert "alphabet: detected sampa" in err
    assert f"wrote {out}: 13 frames (1001-1013)" in err


def test_json_has_the_contract_keys_and_options_apply(two_pho, tmp_path, capsys):
    out = tmp_path / "two.json"
    argv = ["tracks", str(two_pho), "--fps", "25", "--start-frame", "1", "--quiet", "-o", str(out)]
    assert main(argv) == 0
    assert capsys.readouterr().err == ""
    doc = json.loads(out.read_text(encoding="utf-8"))
    for key in ("fps", "start_frame", "action_units", "frames", "times", "weights", "phonemes",
                "landmarks"):
        assert key in doc
    assert doc["fps"] == 25 and doc["start_frame"] == 1
    assert doc["frames"][:3] == [1, 2, 3] and doc["times"][1] == pytest.approx(0.04)
    assert [p["symbol"] for p in doc["phonemes"]] == ["_", "t", "u:", "_"]
    assert len(doc["weights"]) == len(doc["frames"]) == len(frame_times(0.5, Fraction(25)))
    # "two": the rounded "Both" vowel u: has its vowel landmark at its mid-point
    vowel = [lm for lm in doc["landmarks"] if lm["kind"] == "vowel"]
    assert vowel and vowel[0]["time"] == pytest.approx(0.28)


def test_stdout_gets_csv_or_json(two_pho, capsys):
    assert main(["tracks", str(two_pho), "-q", "-o", "-"]) == 0
    assert capsys.readouterr().out.startswith("frame,time,")
    assert main(["tracks", str(two_pho), "-q", "--json", "-o", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["start_frame"] == 1001


def test_real_textgrid_reports_the_detected_alphabet(shared_data, tmp_path, capsys):
    src = shared_data / "alignments" / "mfa" / "acoustic_corpus.TextGrid"
    out = tmp_path / "corpus.csv"
    assert main(["tracks", str(src), "-o", str(out)]) == 0
    assert "alphabet: detected arpabet (arpabet knows 203 of 203" in capsys.readouterr().err
    lines = out.read_text(encoding="utf-8").splitlines()
    assert len(lines) - 1 == len(frame_times(26.72325, Fraction(24)))
    assert lines[1].startswith("1001,0.000000,")


def test_cohen_massaro_method_writes_the_same_shape(two_pho, tmp_path):
    out = tmp_path / "cm.json"
    assert main(["tracks", str(two_pho), "--method", "cohen-massaro", "-q", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["method"] == "cohen-massaro" and len(doc["weights"]) == 13


def test_unknown_rest_turns_an_unknown_symbol_into_rest(tmp_path, capsys):
    src = tmp_path / "odd.pho"
    src.write_text("p 100\nQQ 100\nt 100\n", encoding="utf-8")
    out = tmp_path / "odd.json"
    assert main(["tracks", str(src), "--alphabet", "sampa", "--unknown", "rest", "-q",
                 "-o", str(out)]) == 0
    assert [p["symbol"] for p in json.loads(out.read_text())["phonemes"]] == ["p", "_", "t"]


def test_when_the_output_extension_is_wrong_then_nothing_is_read_or_written(two_pho, tmp_path,
                                                                          capsys):
    out = tmp_path / "two.txt"
    assert main(["tracks", str(two_pho), "-o", str(out)]) == 1
    assert capsys.readouterr().err.strip() == (
        f"diviseme tracks: error: -o {out}: the output must end in .csv, .json, .otio or .tsv (or be -)")
    assert not out.exists()


def run_cli(*args):
    code = "import sys; from diviseme.console import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, "tracks", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("content, message", [
    ("p 100\nE: 100\n", "unknown phoneme 'E:'; nearest known SAMPA:"),
    ("p 100\nt 0\n", "phoneme 't' has duration 0 s; durations must be positive"),
    ("; only a comment\n", "the utterance is empty"),
    ("p 100 50\n", "pitch values must come in pairs"),
])
def test_when_input_is_bad_then_one_line_on_stderr_exit_1_and_nothing_written(
        tmp_path, content, message):
    src = tmp_path / "bad.pho"
    src.write_text(content, encoding="utf-8")
    out = tmp_path / "bad.csv"
    result = run_cli(str(src), "--alphabet", "sampa", "-o", str(out))
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"diviseme tracks: error: {src}:")
    assert message in lines[0]
    assert "Traceback" not in result.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [src]


def test_when_a_good_output_exists_then_a_rejected_input_leaves_it_alone(tmp_path, two_pho):
    out = tmp_path / "two.csv"
    out.write_text("keep me\n", encoding="utf-8")
    bad = tmp_path / "bad.TextGrid"
    bad.write_bytes(b"\x00\x01binary\xff")
    result = run_cli(str(bad), "-o", str(out))
    assert result.returncode == 1
    assert "not a text file" in result.stderr and "Traceback" not in result.stderr
    assert out.read_text(encoding="utf-8") == "keep me\n"


def test_when_the_tier_is_missing_then_the_tiers_are_listed(shared_data, tmp_path):
    src = shared_data / "alignments" / "mfa" / "mfa_michael.TextGrid"
    result = run_cli(str(src), "--tier", "segs", "-o", str(tmp_path / "x.csv"))
    assert result.returncode == 1
    assert result.stderr.strip() == (
        f"diviseme tracks: error: {src}: no tier named 'segs'; the tiers are "
        "'words' (IntervalTier), 'phones' (IntervalTier)")


def test_help_explains_formats_alphabets_and_examples(capsys):
    with pytest.raises(SystemExit) as info:
        main(["tracks", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and "diviseme tracks alignment.TextGrid -o tracks.csv" in text
    for name in ("pho", "textgrid", "htk", "festival", "gentle", "json"):
        assert f"\n  {name} " in text
    assert "sampa  xsampa  ipa  arpabet  espeak" in text
