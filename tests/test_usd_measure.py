"""Measuring the posed mouth through UsdSkel: aperture, width and protrusion in mm."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Gf, Usd, UsdSkel
from usd_test_heads import LANDMARKS, arkit_head

from diviseme.console import main as diviseme
from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.measure.mouth import FRAME_KEYS, measure_stage
from diviseme.usd.shot import write_shot
from diviseme.utterance import Utterance

AFFLUENCE = [("_", 0.15), ("{", 0.13), ("f", 0.10), ("l", 0.07), ("u:", 0.14), ("@", 0.06),
             ("n", 0.07), ("s", 0.13), ("_", 0.15)]
PIP_WIW = [("_", 0.2), ("p", 0.09), ("i:", 0.16), ("p", 0.09), ("_", 0.25),
           ("w", 0.09), ("i:", 0.16), ("w", 0.09), ("_", 0.2)]


def _shot(tmp_path, items, name, **head_options):
    head = arkit_head(tmp_path / f"{name}-head.usda", **head_options)
    tracks = generate(Utterance.from_items(items, text=name))
    return write_shot(tracks, tmp_path / name / "shot.usda", head=head, mapping="arkit").shot


@pytest.fixture(scope="module")
def affluence(tmp_path_factory):
    return measure_stage(_shot(tmp_path_factory.mktemp("aff"), AFFLUENCE, "affluence"))


@pytest.fixture(scope="module")
def pip_wiw(tmp_path_factory):
    return measure_stage(_shot(tmp_path_factory.mktemp("pip"), PIP_WIW, "pipwiw"))


def _by_phoneme(m, symbol):
    return [f for f in m.frames if f.phoneme == symbol]


def test_when_silent_then_the_mouth_is_at_rest(affluence):
    first, last = affluence.frames[0], affluence.frames[-1]
    assert first.phoneme is None and last.phoneme is None
    assert first.aperture_mm == pytest.approx(0.0, abs=1e-6)
    assert first.width_mm == pytest.approx(50.0, abs=1e-4)  # 5 cm at metersPerUnit 0.01
    assert first.protrusion_mm == pytest.approx(0.0, abs=1e-6)


def test_on_affluence_the_open_vowel_opens_widest_and_u_protrudes_most(affluence):
    apertures = affluence.column("aperture_mm")
    widest = affluence.frames[int(np.argmax(apertures))]
    assert widest.phoneme in ("{", "@")  # both V3: the jaw-open AU au11 at its vowel centre
    peak = {s: max(f.aperture_mm for f in _by_phoneme(affluence, s)) for s in ("{", "f", "s")}
    assert peak["{"] > peak["f"] and peak["{"] > peak["s"]
    forward = affluence.column("protrusion_mm")
    most = affluence.frames[int(np.argmax(forward))]
    assert most.phoneme == "u:" and most.protrusion_mm > 3.0
    rounded = min(f.width_mm for f in _by_phoneme(affluence, "u:"))
    assert rounded < affluence.frames[0].width_mm - 8  # the corners come in on /u:/


def test_on_pip_the_lips_close_on_p_and_on_wiw_they_round(pip_wiw):
    p_frames = _by_phoneme(pip_wiw, "p")
    assert p_frames and max(f.aperture_mm for f in p_frames[:1]) < 0.8
    assert min(f.aperture_mm for f in p_frames) < 0.3
    vowel = max(f.aperture_mm for f in _by_phoneme(pip_wiw, "i:"))
    assert vowel > 1.0
    w_protrusion = max(f.protrusion_mm for f in _by_phoneme(pip_wiw, "w"))
    p_protrusion = max(f.protrusion_mm for f in p_frames)
    assert w_protrusion > 2.0 > p_protrusion


def test_the_json_frames_have_exactly_the_documented_keys(affluence):
    data = affluence.to_json_dict()
    assert all(tuple(f) == FRAME_KEYS for f in data["frames"])
    assert data["frames"][0]["frame"] == 1001 and data["frames"][0]["phoneme"] is None
    assert data["peaks"]["protrusion_mm"]["phoneme"] == "u:"
    assert [p["symbol"] for p in data["phonemes"]] == [s for s, _ in AFFLUENCE]


def test_the_measure_agrees_with_usdskel_bake_skinning(tmp_path):
    shot = _shot(tmp_path, AFFLUENCE, "baked", jaw_translate=(0.0, -1.5, 0.5))
    measured = measure_stage(shot)
    stage = Usd.Stage.Open(str(shot))
    stage.SetEditTarget(stage.GetSessionLayer())  # bake into memory, never into the files
    assert UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(1001, measured.end_frame))
    points = stage.GetPrimAtPath("/World/Head/Geom/Face").GetAttribute("points")
    for f in measured.frames[::3]:
        p = np.array(points.Get(f.frame), dtype=np.float64)
        aperture = np.linalg.norm(p[LANDMARKS["upperLipCenter"]] - p[LANDMARKS["lowerLipCenter"]])
        width = np.linalg.norm(p[LANDMARKS["mouthCornerLeft"]] - p[LANDMARKS["mouthCornerRight"]])
        assert f.aperture_mm == pytest.approx(aperture * 10, abs=1e-4)
        assert f.width_mm == pytest.approx(width * 10, abs=1e-4)


def test_when_frames_are_given_then_only_those_are_measured(tmp_path):
    m = measure_stage(_shot(tmp_path, AFFLUENCE, "some"), frames=[1001, 1005, 1012])
    assert [f.frame for f in m.frames] == [1001, 1005, 1012]


def test_when_the_stage_has_no_landmarks_then_stage_error(tmp_path):
    shot = _shot(tmp_path, AFFLUENCE, "bare", landmarks=False)
    with pytest.raises(StageError, match="DivisemeFaceLandmarksAPI"):
        measure_stage(shot)


def test_the_cli_prints_json_and_draws_the_plot(tmp_path, capsys):
    shot = _shot(tmp_path, AFFLUENCE, "cli")
    plot = tmp_path / "mouth.png"
    assert diviseme(["measure", str(shot), "--json", "--plot", str(plot), "-q"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["frames"]) == 25 and set(data["frames"][0]) == set(FRAME_KEYS)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_cli_prints_a_table_by_default(tmp_path, capsys):
    shot = _shot(tmp_path, AFFLUENCE, "table")
    assert diviseme(["measure", str(shot), "--frames", "1001-1005x2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["frame", "time", "phoneme"] and len(lines) == 4


@pytest.fixture(scope="module")
def sample_head(repo_root):
    path = repo_root / "sample_stages" / "head" / "head.usdc"
    if not path.is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    return path


def test_on_the_sample_head_lips_close_on_p_open_on_a_and_protrude_on_u(tmp_path, sample_head):
    items = [("_", 0.2), ("p", 0.09), ("A:", 0.18), ("p", 0.09), ("_", 0.2), ("w", 0.09),
             ("u:", 0.18), ("w", 0.09), ("_", 0.2)]
    tracks = generate(Utterance.from_items(items))
    m = measure_stage(write_shot(tracks, tmp_path / "shot.usda", head=sample_head).shot)
    assert min(f.aperture_mm for f in _by_phoneme(m, "p")) < 1.0
    assert m.frames[int(np.argmax(m.column("aperture_mm")))].phoneme == "A:"
    assert m.frames[int(np.argmax(m.column("protrusion_mm")))].phoneme in ("u:", "w")
    assert max(f.protrusion_mm for f in _by_phoneme(m, "u:")) > 2.0


def test_the_committed_affluence_shot_rounds_on_u_and_table2_closes_on_p(repo_root, sample_head):
    shots = repo_root / "sample_stages" / "shots"
    affluence = measure_stage(shots / "affluence" / "shot.usda")
    assert affluence.frames[int(np.argmax(affluence.column("protrusion_mm")))].phoneme == "u:"
    assert affluence.frames[int(np.argmin(affluence.column("width_mm")))].phoneme == "u:"
    syllables = measure_stage(shots / "table2-syllables" / "shot.usda")
    assert min(f.aperture_mm for f in _by_phoneme(syllables, "p")) < 1.0
    assert max(f.protrusion_mm for f in _by_phoneme(syllables, "w")) > 2.0
