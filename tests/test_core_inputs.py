"""Utterance checks, frame rates, frame ranges, atomic writes and database validation."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from diviseme.atomic import atomic_path, write_text
from diviseme.database import Database, default_database
from diviseme.database_file import load_database
from diviseme.errors import DatabaseError, DivisemeError, InputError, UnknownPhonemeError
from diviseme.framerate import format_fps, parse_fps, parse_frame_range
from diviseme.utterance import Utterance


@pytest.mark.parametrize("text,expected", [
    ("24", Fraction(24)), ("25", Fraction(25)), ("30", Fraction(30)), ("48", Fraction(48)),
    ("60", Fraction(60)), ("23.976", Fraction(24000, 1001)), ("29.97", Fraction(30000, 1001)),
    ("30000/1001", Fraction(30000, 1001)), (23.976, Fraction(24000, 1001)),
])
def test_when_a_frame_rate_is_parsed_then_it_is_an_exact_rational(text, expected):
    assert parse_fps(text) == expected


def test_ntsc_rates_print_as_editorial_writes_them():
    assert format_fps(Fraction(24000, 1001)) == "23.976"
    assert format_fps(Fraction(30000, 1001)) == "29.97"
    assert format_fps(Fraction(24)) == "24"


@pytest.mark.parametrize("bad", ["abc", "0", "-24", "1/0", ""])
def test_when_a_frame_rate_is_bad_then_input_error(bad):
    with pytest.raises(InputError):
        parse_fps(bad)


def test_frame_ranges_in_farm_syntax():
    assert parse_frame_range("1001-1005") == [1001, 1002, 1003, 1004, 1005]
    assert parse_frame_range("1001-1009x4") == [1001, 1005, 1009]
    assert parse_frame_range("1001,1010,1020-1022") == [1001, 1010, 1020, 1021, 1022]
    for bad in ["1005-1001", "a-b", "1001-1010x0", "", "1001:", "1005:1001", "1001:1005:2"]:
        with pytest.raises(InputError):
            parse_frame_range(bad)


def test_when_a_range_is_written_first_colon_last_then_it_reads_as_usdrecord_means_it():
    assert parse_frame_range("1001:1004") == parse_frame_range("1001-1004") == [1001, 1002,
                                                                                1003, 1004]
    assert parse_frame_range("1001:1009x4") == [1001, 1005, 1009]
    assert parse_frame_range("-2:1") == [-2, -1, 0, 1]


def test_when_render_gets_dash_f_then_it_is_the_frames_option():
    from diviseme.console.render import build_parser

    args = build_parser().parse_args(["shot.usda", "-o", "renders", "-f", "1001:1002"])
    assert args.frames == "1001:1002"


def test_when_items_are_durations_then_times_accumulate_and_gaps_become_pauses():
    u = Utterance.from_items([("p", 0.1), ("A:", 0.2)])
    assert [(p.symbol, p.start, p.end) for p in u.phones] == [("p", 0.0, 0.1), ("A:", 0.1, pytest.approx(0.3))]
    gapped = Utterance.from_items([("p", 0.2, 0.3), ("A:", 0.5, 0.7)])
    assert gapped.symbols() == ["_", "p", "_", "A:"]


@pytest.mark.parametrize("items,fragment", [
    ([("p", 0.0)], "duration"),
    ([("p", -0.1)], "duration"),
    ([("p", 0.0, 0.2), ("A:", 0.1, 0.3)], "before the previous one ends"),
    ([], "empty"),
    ([("_", 0.5)], "only silence"),
    ([("p", "x")], "not a number"),
])
def test_when_an_utterance_is_bad_then_the_message_says_why(items, fragment):
    with pytest.raises(InputError, match=fragment):
        Utterance.from_items(items, source="line.json")


def test_when_a_symbol_is_unknown_then_nearest_are_suggested_or_rest_is_used():
    with pytest.raises(UnknownPhonemeError, match=r"'ii'.*nearest known SAMPA: .*i:"):
        Utterance.from_items([("p", 0.1), ("ii", 0.1)])
    u = Utterance.from_items([("p", 0.1), ("ii", 0.1)], unknown="rest")
    assert u.symbols() == ["p", "_"]


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    write_text(target, "whole")
    assert target.read_text() == "whole" and len(list(tmp_path.iterdir())) == 1


def test_when_the_database_is_broken_then_every_problem_is_named(tmp_path):
    data = default_database().to_dict()
    data["transitions"] = [t for t in data["transitions"] if not (t["from"] == "C1" and t["to"] == "V1")]
    data["transitions"][0]["degree"] = 1.5
    data["vowel_centres"][0]["action_unit"] = "au99_nothing"
    path = tmp_path / "db.json"
    path.write_text(json.dumps(data))
    with pytest.raises(DatabaseError) as err:
        load_database(path)
    text = str(err.value)
    assert "missing CV transition C1->V1" in text
    assert "degree 1.5 must be a number in [0, 1]" in text
    assert "'au99_nothing' is not defined" in text
    assert str(path) in text


def test_database_round_trips_through_its_dict_form():
    db = default_database()
    again = Database(db.to_dict())
    assert again.transitions == db.transitions and again.vowel_centres == db.vowel_centres


def test_database_with_wrong_schema_tag_is_refused(tmp_path):
    path = tmp_path / "db.json"
    path.write_text(json.dumps({"schema": "something.1"}))
    with pytest.raises(DivisemeError, match="expected 'diviseme.Database.<version>'"):
        load_database(path)


def test_atomic_outputs_get_ordinary_permissions(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        path = write_text(tmp_path / "shared.txt", "x")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


@pytest.mark.parametrize("name", ["frame.exr", "frame.1-10#.exr"])
def test_when_render_is_given_a_file_name_without_a_frame_token_then_it_is_refused(
        tmp_path, capsys, name):
    from diviseme.console import main

    target = tmp_path / "renders" / name
    assert main(["render", "shot.usda", "-o", str(target)]) == 1
    err = capsys.readouterr().err
    assert f"-o {target}" in err and "name.####.exr" in err and "or a folder" in err
    assert not (tmp_path / "renders").exists()
