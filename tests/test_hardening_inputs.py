"""Bounded inputs: frame rates, start frames, times and numbers each refused with the value and range."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from diviseme.console import main as cli
from diviseme.errors import InputError
from diviseme.framerate import parse_fps, parse_frame_range
from diviseme.readers import read_utterance

PHO = "_ 100\np 80\nA: 120\n_ 100\n"


def one_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"diviseme {command}: error: ")
    return err[0]


@pytest.fixture
def pho(tmp_path):
    path = tmp_path / "line.pho"
    path.write_text(PHO)
    return path


@pytest.mark.parametrize("fps", ["1e-10", "1e-300", "0", "-24", "1001"])
def test_when_the_frame_rate_is_out_of_range_then_tracks_ends_at_once_naming_the_range(tmp_path, pho, fps):
    # a subprocess with a timeout: a rate near zero once scheduled blinks forever
    done = subprocess.run([sys.executable, "-m", "diviseme", "tracks", str(pho), "--fps", fps,
                           "-o", str(tmp_path / "t.csv")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1] == (
        f"diviseme tracks: error: frame rate '{fps}' is outside [1/1000, 1000] frames a second")
    assert not (tmp_path / "t.csv").exists()


def test_when_a_manifest_row_has_a_tiny_frame_rate_then_batch_refuses_it_at_once(tmp_path, pho):
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"id,phonemes,fps\nhello,{pho},1e-300\n")
    done = subprocess.run([sys.executable, "-m", "diviseme", "batch", str(manifest), "-o",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert "frame rate '1e-300' is outside [1/1000, 1000] frames a second" in done.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text", ["8_0", "２４", "24fps", "nan"])
def test_when_a_frame_rate_is_not_ascii_decimal_then_it_is_refused(text):
    with pytest.raises(InputError, match="is not a number"):
        parse_fps(text)


@pytest.mark.parametrize("value, message", [
    ("2147483648", "start frame 2147483648 is outside USD's int range [-2147483648, 2147483647]"),
    ("8_0", "start frame '8_0' is not a whole number"),
    ("１００１", "start frame '１００１' is not a whole number"),
    ("1e18", "start frame '1e18' is not a whole number"),
])
def test_when_the_start_frame_is_not_a_usd_int_then_the_command_says_so_on_one_line(pho, tmp_path,
                                                                                 capsys, value, message):
    with pytest.raises(SystemExit) as exit_:
        cli(["tracks", str(pho), "--start-frame", value, "-o", str(tmp_path / "t.csv")])
    assert exit_.value.code == 2
    line = one_error(capsys, "tracks")
    assert message in line and line.endswith("(see diviseme tracks --help)")


def test_when_the_last_frame_passes_usds_int_range_then_generate_refuses_before_writing(pho, tmp_path,
                                                                                    capsys):
    out = tmp_path / "shot" / "shot.usda"
    assert cli(["generate", str(pho), "--start-frame", "2147483640", "-o", str(out)]) == 1
    assert "outside USD's int range" in one_error(capsys, "generate")
    assert not out.parent.exists() or list(out.parent.iterdir()) == []


@pytest.mark.parametrize("text, message", [
    ("1-999999999999", "lies outside USD's int range"),
    ("0-99999999", "names more than 10368000 frames"),
    ("１-３", "cannot read frame range part"),
    ("1-10x1_0", "bad step"),
])
def test_when_a_frame_range_is_huge_or_not_ascii_then_it_is_refused_without_allocating(text, message):
    with pytest.raises(InputError, match=message):
        parse_frame_range(text)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def json_utterance(*phonemes, **extra):
    return json.dumps({"schema": "diviseme.Utterance.1", "phonemes": list(phonemes), **extra})


@pytest.mark.parametrize("name, text, message", [
    ("huge.lab", "0 99999999999999999999 sil\n99999999999999999999 199999999999999999999 aa\n",
     r"huge.lab:1: phoneme 'sil' ends at 1e\+13 s, beyond the longest utterance diviseme takes "
     r"\(86400 s, 24 hours\)"),
    ("far.json", json_utterance({"symbol": "p", "start": 1e9, "end": 1e9 + 1}),
     r"phonemes\[0\]: phoneme 'p' ends at 1e\+09 s, beyond the longest utterance"),
    ("big.json", json_utterance({"symbol": "p", "duration": 1e308}, {"symbol": "a", "duration": 0.1}),
     r"phonemes\[0\]: phoneme 'p' ends at 1e\+308 s, beyond"),
    ("long.pho", "_ 360000000\np 80\n", r"long.pho:1: phoneme '_' ends at 360000 s, beyond"),
    ("under.pho", "_ 100\np 8_0\nA: 80\n", r"under.pho:2: duration '8_0' is not a number"),
    ("wide.pho", "_ 100\np ８０\nA: 80\n", r"wide.pho:2: duration '８０' is not a number"),
    ("string.json", json_utterance({"symbol": "p", "duration": "0.08"}),
     r"phonemes\[0\]: duration \"0.08\" is not a JSON number"),
    ("conflict.json", json_utterance({"symbol": "p", "start": 0, "end": 0.1, "duration": 0.5}),
     r"phonemes\[0\]: start 0, end 0.1 and duration 0.5 disagree"),
    ("surrogate.json", json_utterance({"symbol": "p", "duration": 0.1}, text="\ud800"),
     r"'text' holds a lone surrogate"),
])
def test_when_a_reader_meets_a_runaway_or_loose_number_then_it_names_the_field_and_value(
        tmp_path, name, text, message):
    with pytest.raises(InputError, match=message):
        read_utterance(write(tmp_path, name, text))


@pytest.mark.parametrize("value", ["nan", "inf", "-Infinity"])
def test_when_a_textgrid_time_is_not_finite_then_the_value_is_named(tmp_path, value):
    text = ('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\n'
            'tiers? <exists>\nsize = 1\nitem []:\n    item [1]:\n        class = "IntervalTier"\n'
            '        name = "phones"\n        xmin = 0\n        xmax = 1\n'
            '        intervals: size = 1\n        intervals [1]:\n            xmin = 0\n'
            f'            xmax = {value}\n            text = "a"\n')
    with pytest.raises(InputError, match=rf"x.TextGrid:17: interval xmax '{value}' is not a finite number"):
        read_utterance(write(tmp_path, "x.TextGrid", text))


def test_when_a_100_hour_phoneme_is_given_then_tracks_writes_nothing(tmp_path, capsys):
    path = write(tmp_path, "long.pho", "_ 100\np 360000000\n_ 100\n")
    out = tmp_path / "t.csv"
    assert cli(["tracks", str(path), "-o", str(out)]) == 1
    assert "beyond the longest utterance diviseme takes (86400 s, 24 hours)" in one_error(capsys, "tracks")
    assert not out.exists()


def test_when_an_option_is_wrong_then_argparse_says_so_on_one_line_with_exit_2(capsys, pho):
    with pytest.raises(SystemExit) as exit_:
        cli(["tracks", str(pho), "--method", "nope", "-o", "x.csv"])
    assert exit_.value.code == 2
    line = one_error(capsys, "tracks")
    assert "argument --method: invalid choice: 'nope'" in line


def test_when_a_manifest_schema_is_newer_then_it_is_refused(tmp_path, pho):
    from diviseme.batch.manifest import read_manifest
    from diviseme.errors import ManifestError

    path = write(tmp_path, "m.json", json.dumps({"schema": "diviseme.BatchManifest.2",
                                                 "rows": [{"id": "a", "phonemes": str(pho)}]}))
    with pytest.raises(ManifestError, match=r"schema is 'diviseme.BatchManifest.2' \(newer than"):
        read_manifest(path)


@pytest.mark.parametrize("doc, message", [
    ('[' * 100000 + ']' * 100000, "nested too deeply"),
    (json.dumps([{"id": "a", "phonemes": "x\u0000.json"}]), "phonemes holds a NUL character"),
    (json.dumps([{"id": "a", "phonemes": "x.json", "text": "\ud800"}]), "text must be a string"),
    (json.dumps([{"id": "a", "phonemes": "x.pho", "start_frame": "８０"}]), "is not a whole number"),
])
def test_when_a_manifest_value_is_unusable_then_it_is_listed_as_a_problem(tmp_path, doc, message):
    from diviseme.batch.manifest import read_manifest
    from diviseme.errors import ManifestError

    write(tmp_path, "x.pho", PHO)
    with pytest.raises(ManifestError, match=message):
        read_manifest(write(tmp_path, "m.json", doc))


@pytest.mark.parametrize("argv, message", [
    (["render", "shot.usda", "-o", "r", "--spp", "６４"], "argument --spp: value '６４' is not a whole number"),
    (["batch", "m.csv", "-o", "out", "--jobs", "1_0"], "argument --jobs/-j: value '1_0' is not a whole number"),
    (["sync", "a.wav", "--transcript", "hi", "--min-confidence", "nan", "-o", "s.usda"],
     "argument --min-confidence: value 'nan' is not a finite number"),
])
def test_when_a_numeric_option_is_not_ascii_decimal_then_argparse_refuses_it(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        cli(argv)
    assert exit_.value.code == 2
    assert message in one_error(capsys, argv[0])


def test_when_an_emotion_degree_has_an_underscore_then_it_is_refused(pho, tmp_path, capsys):
    assert cli(["tracks", str(pho), "--motion", "--emotion", "happy:0_5", "-o",
                str(tmp_path / "t.csv")]) == 1
    assert "emotion degree '0_5' must be a number in [0, 1]" in one_error(capsys, "tracks")
