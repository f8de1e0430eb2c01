"""Exports to the tools lip-sync users have: Live Link Face CSV, Oculus visemes, Rhubarb, OTIO."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from diviseme.console import main as diviseme
from diviseme.pipeline import LivingHead, ShotSettings, Source, make_shot

REPO = Path(__file__).resolve().parents[1]
SHOTS = REPO / "sample_stages" / "shots"
AFFLUENCE = SHOTS / "affluence" / "shot.usda"


def _export(capsys, *argv) -> str:
    assert diviseme(["export", *argv, "-o", "-"]) == 0
    return capsys.readouterr().out


def test_when_exported_to_rhubarb_then_the_cues_are_the_phonemes_mouth_shapes(capsys):
    # _ { f l u: @ n s _ : X, C (AE), G (F), H (L), F (UW), C (schwa), B (n s merged), X
    text = _export(capsys, str(AFFLUENCE), "--to", "rhubarb")
    assert text.splitlines() == ["0.00\tX", "0.15\tC", "0.28\tG", "0.38\tH", "0.45\tF",
                                 "0.59\tC", "0.65\tB", "0.85\tX"]
    doc = json.loads(_export(capsys, str(AFFLUENCE), "--to", "rhubarb-json"))
    cues = doc["mouthCues"]
    assert [c["value"] for c in cues] == ["X", "C", "G", "H", "F", "C", "B", "X"]
    assert all(a["end"] == b["start"] for a, b in zip(cues, cues[1:]))
    assert doc["metadata"]["duration"] == cues[-1]["end"] == 1.0


def test_when_a_shot_and_its_phoneme_file_are_exported_then_the_cues_agree(capsys):
    from_shot = _export(capsys, str(AFFLUENCE), "--to", "rhubarb")
    from_input = _export(capsys, str(SHOTS / "affluence" / "input.json"), "--to", "rhubarb", "-q")
    assert from_shot == from_input
    visemes_shot = _export(capsys, str(AFFLUENCE), "--to", "oculus-visemes")
    visemes_input = _export(capsys, str(SHOTS / "affluence" / "input.json"), "--to",
                            "oculus-visemes", "-q")
    assert visemes_shot == visemes_input


def test_when_exported_to_oculus_then_each_frame_shows_the_viseme_of_its_phoneme(capsys):
    rows = list(csv.DictReader(io.StringIO(_export(capsys, str(AFFLUENCE), "--to",
                                                   "oculus-visemes"))))
    names = ["sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh",
             "ou"]
    assert list(rows[0]) == ["frame", "time", *names]
    assert all(sum(int(r[n]) for n in names) == 1 for r in rows)
    shown = {float(r["time"]): next(n for n in names if r[n] == "1") for r in rows}
    assert shown[0.0] == "sil"  # 0-0.15 silence
    assert shown[0.291667] == "FF"  # f sounds 0.28-0.38
    assert shown[0.5] == "ou"  # u: sounds 0.45-0.59
    assert shown[0.75] == "SS"  # s sounds 0.72-0.85


def test_when_exported_to_arkit_csv_then_it_has_live_link_faces_columns_and_the_mapped_mouth(
        capsys):
    rows = list(csv.reader(io.StringIO(_export(capsys, str(AFFLUENCE), "--to", "arkit-csv"))))
    header = rows[0]
    assert header[:2] == ["Timecode", "BlendShapeCount"] and len(header) == 63
    assert header[2] == "EyeBlinkLeft" and header[19] == "JawOpen" and header[53] == "TongueOut"
    assert header[54:] == ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch",
                           "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll"]
    assert rows[1][:2] == ["00:00:41:17.000", "61"]  # frame 1001 at 24 fps
    assert rows[2][0] == "00:00:41:18.000"
    # JawOpen is the arkit mapping's sum over the AUs, read here from the data file itself
    mapping = json.loads((REPO / "plugin" / "data" / "mappings" / "arkit.json").read_text())
    gains = {au: e["shapes"].get("jawOpen", 0.0) for au, e in mapping["action_units"].items()}
    from diviseme.usd.shot_tracks import tracks_from_shot

    tracks = tracks_from_shot(AFFLUENCE)
    expected = np.clip(sum(tracks.weight(au).astype(np.float64) * g
                           for au, g in gains.items() if au in tracks.au_names), 0, 1)
    jaw = np.array([float(r[19]) for r in rows[1:]])
    np.testing.assert_allclose(jaw, expected, atol=2e-6)
    assert jaw.max() > 0.1


def test_when_exported_to_otio_then_opentimelineio_reads_the_clip_and_its_markers(tmp_path):
    otio = pytest.importorskip("opentimelineio")
    settings = ShotSettings(Source("phonemes", str(SHOTS / "affluence" / "input.json")),
                            fps="30000/1001", living_head=LivingHead(enabled=False))
    made = make_shot(settings, tmp_path / "shot.usda")
    out = tmp_path / "line.otio"
    assert diviseme(["export", str(made.paths.shot), "--to", "otio", "-o", str(out), "-q"]) == 0
    timeline = otio.adapters.read_from_file(str(out))
    rate = 30000 / 1001
    assert timeline.global_start_time == otio.opentime.RationalTime(1001, rate)
    (track,) = timeline.tracks
    assert track.kind == otio.schema.TrackKind.Audio
    (clip,) = list(track)
    assert clip.duration() == otio.opentime.RationalTime(len(made.tracks.times), rate)
    phones = [m.name for m in clip.markers if m.metadata["diviseme"]["kind"] == "phoneme"]
    words = [m.name for m in clip.markers if m.metadata["diviseme"]["kind"] == "word"]
    assert phones == ["{", "f", "l", "u:", "@", "n", "s"] and words == ["affluence"]
    f = next(m for m in clip.markers if m.name == "f")
    assert f.marked_range.start_time.to_seconds() == pytest.approx(0.28, abs=1e-9)
    assert f.marked_range.duration.to_seconds() == pytest.approx(0.10, abs=1e-9)


def test_when_a_shot_has_two_characters_then_export_needs_and_follows_the_prim_path(
        tmp_path, capsys):
    shot = tmp_path / "shot.usda"
    for argv in (["-o", str(shot), "--prim-path", "/World/chars/ann"],
                 ["--add-to", str(shot), "--prim-path", "/World/chars/bob"]):
        assert diviseme(["generate", str(SHOTS / ("affluence" if "-o" in argv else "all-visemes")
                                         / "input.json"), "--no-motion", "-q", *argv]) == 0
    assert diviseme(["export", str(shot), "--to", "rhubarb", "-o", str(tmp_path / "x.tsv")]) == 1
    err = capsys.readouterr().err
    assert "2 speaking characters in the shot" in err and "/World/chars/bob/Skel/SpeechAnim" in err
    assert not (tmp_path / "x.tsv").exists()
    bob = _export(capsys, str(shot), "--prim-path", "/World/chars/bob", "--to", "rhubarb")
    alone = _export(capsys, str(SHOTS / "all-visemes" / "shot.usda"), "--to", "rhubarb")
    assert bob == alone


def test_when_the_export_target_does_not_exist_then_the_valid_ones_are_listed(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        diviseme(["export", str(AFFLUENCE), "--to", "maya", "-o", str(tmp_path / "x")])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert "'maya'" in err and "arkit-csv" in err and "otio" in err and "rhubarb" in err
    assert list(tmp_path.iterdir()) == []


def test_every_export_mapping_gives_each_phoneme_a_viseme_with_a_reason():
    from diviseme.exporters.viseme_runs import viseme_table
    from diviseme.phonemes import default_phoneme_set

    for name, count in (("oculus", 15), ("rhubarb", 9)):
        visemes, table = viseme_table(name)
        assert len(visemes) == count
        assert set(default_phoneme_set().symbols) <= set(table)
        doc = json.loads((REPO / "plugin" / "data" / "exports" / f"{name}.json").read_text())
        assert all(len(e["reason"].split()) >= 2 for e in doc["phonemes"].values())
