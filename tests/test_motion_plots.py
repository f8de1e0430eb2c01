"""The living head drawn as lanes of its own: `diviseme compare --motion` and `measure --plot`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from diviseme.console import compare
from diviseme.console import main as diviseme
from diviseme.generator import generate
from diviseme.motion.combine import animate
from diviseme.motion.emotion import default_emotion_set
from diviseme.plots import ANGLES_LANE, SHAPES_LANE, VISIBLE, draw_lanes
from diviseme.utterance import Utterance

LINE = [("_", 0.3), ("p", 0.08), ("A:", 0.2), ("b", 0.07), ("i:", 0.18), ("m", 0.08),
        ("@", 0.12), ("p", 0.09), ("u:", 0.22), ("m", 0.08), ("_", 0.6), ("b", 0.07),
        ("{", 0.16), ("m", 0.09), ("O:", 0.2), ("p", 0.1), ("_", 0.3)]
PNG = b"\x89PNG\r\n\x1a\n"
ANGLES = ("pitch", "yaw", "roll")


def _stressed(items):
    """The line with primary stress on its vowels, so brows rise and the head nods."""
    utt = Utterance.from_items(items)
    from dataclasses import replace

    vowels = {"A:", "i:", "u:", "{", "O:", "@"}
    phones = [replace(p, stress=1) if p.symbol in vowels and p.symbol != "@" else p
              for p in utt.phones]
    return replace(utt, phones=phones)


@pytest.fixture(scope="module")
def face():
    return animate(generate(_stressed(LINE)), emotion="happy:0.8", seed=3)


def _lane(fig, label: str):
    found = [ax for ax in fig.axes if any(t.get_text() == label for t in ax.texts)]
    assert len(found) == 1, [t.get_text() for ax in fig.axes for t in ax.texts]
    return found[0]


def _lines(ax) -> dict:
    return {line.get_label(): line for line in ax.get_lines()
            if not line.get_label().startswith("_")}


def _drawn(line) -> tuple[np.ndarray, np.ndarray]:
    x, y = (np.asarray(v, dtype=np.float64) for v in line.get_data())
    return x, y


def test_when_motion_is_given_then_two_lanes_draw_its_shapes_and_its_head_rotation(face):
    speech = generate(_stressed(LINE))
    fig = draw_lanes([("di-viseme", speech), ("again", speech)], motion=face)
    plain = draw_lanes([("di-viseme", speech), ("again", speech)])
    assert len(fig.axes) == len(plain.axes) + 2
    shapes, angles = _lane(fig, SHAPES_LANE), _lane(fig, ANGLES_LANE)
    extra = default_emotion_set().shape_names
    drawn = _lines(shapes)
    # every non-speech AU that moves is drawn with the values of the tracks; the rest not
    moving = [a for a in extra if face.weight(a).max() > VISIBLE]
    assert set(drawn) == set(moving) and {"smile", "blinkLeft", "browRaise"} <= set(moving)
    for name in moving:
        x, y = _drawn(drawn[name])
        assert np.array_equal(x, face.times)
        values = face.weight(name).astype(np.float64)
        shown = ~np.isnan(y)
        assert shown.sum() > 0 and np.array_equal(y[shown], values[shown])
        assert np.all(values[~shown] <= 1e-4)  # only runs of zero are left out
    assert "frown" not in drawn  # happy: no frown
    lines = _lines(angles)
    assert sorted(line.get_gid() for line in lines.values()) == sorted(ANGLES)
    for line in lines.values():
        x, y = _drawn(line)
        assert np.array_equal(x, face.times)
        assert np.array_equal(y, face.joints.angles[:, ANGLES.index(line.get_gid())])
    low, high = angles.get_ylim()
    assert low == -high and high > np.abs(face.joints.angles).max()


def test_when_the_head_is_still_then_there_is_no_rotation_lane(face):
    speech = generate(_stressed(LINE))
    still = animate(speech, emotion="sad", head_motion=False)
    fig = draw_lanes([("di-viseme", speech)], motion=still)
    assert _lane(fig, SHAPES_LANE)
    assert not [ax for ax in fig.axes if any(t.get_text() == ANGLES_LANE for t in ax.texts)]
    assert "frown" in _lines(_lane(fig, SHAPES_LANE))


@pytest.fixture
def line_file(tmp_path):
    path = tmp_path / "line.json"
    path.write_text(json.dumps({"schema": "diviseme.Utterance.1", "text": "pa bee",
                                "phonemes": [{"symbol": s, "duration": d} for s, d in LINE]}))
    return path


def test_compare_with_motion_draws_the_living_head_with_the_options_of_generate(
        line_file, tmp_path, capsys, monkeypatch):
    seen = {}
    original = compare.picture

    def spy(results, utterance, output, title, motion=None):
        seen["motion"] = motion
        return original(results, utterance, output, title, motion=motion)

    monkeypatch.setattr(compare, "picture", spy)
    out = tmp_path / "living.png"
    rc = compare.main([str(line_file), "-o", str(out), "-q", "--motion", "--emotion", "sad:0.6",
                       "--seed", "5", "--no-blinks"])
    assert rc == 0 and out.read_bytes().startswith(PNG)
    motion = seen["motion"]
    expected = animate(generate(Utterance.from_items(LINE)), emotion="sad:0.6", seed=5,
                       blinks=False)
    assert motion.au_names == expected.au_names
    assert np.array_equal(motion.weights, expected.weights)
    assert np.array_equal(motion.joints.angles, expected.joints.angles)
    assert motion.weight("frown").max() == pytest.approx(0.7 * 0.6, abs=1e-6)
    assert motion.weight("blinkLeft").max() == 0.0
    capsys.readouterr()
    rc = compare.main([str(line_file), "-o", str(tmp_path / "plain.png"), "-q"])
    assert rc == 0 and seen["motion"] is None


def test_when_compare_gets_an_emotion_without_motion_then_one_line_and_no_picture(
        line_file, tmp_path, capsys):
    out = tmp_path / "x.png"
    rc = compare.main([str(line_file), "-o", str(out), "--emotion", "happy"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    assert "--emotion needs --motion" in err[0] and not out.exists()


@pytest.fixture(scope="module")
def sample_head(repo_root):
    head = repo_root / "sample_stages" / "head" / "head.usdc"
    if not head.is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    return head


def test_measure_plot_reads_the_living_head_back_from_the_stage(face, sample_head, tmp_path):
    from diviseme.measure.mouth import measure_stage
    from diviseme.measure.plot import measurement_figure, stage_motion
    from diviseme.usd.shot import write_shot

    paths = write_shot(face, tmp_path / "shot.usda", head=sample_head, camera=False)
    m = measure_stage(paths.shot)
    motion = stage_motion(m)
    assert motion.frames == face.frames.tolist()
    assert motion.shape_names == default_emotion_set().shape_names
    for j, name in enumerate(motion.shape_names):
        assert np.allclose(motion.weights[:, j], face.weight(name), atol=1e-6), name
    # the layer stores float32 quaternions (rest * motion); read back within a thousandth
    assert np.allclose(motion.angles, face.joints.angles, atol=1e-3)
    assert motion.joint_names == ["root/neck", "root/neck/head"]

    fig = measurement_figure(m, motion=motion)
    # strip, aperture, width, protrusion, lip-teeth (the sample head names upperIncisorEdge),
    # tongue (and tongueTip), then the shapes and angles lanes
    assert len(fig.axes) == 8
    assert fig.axes[4].get_ylabel() == "lower lip to\nupper teeth\n(mm)"
    assert fig.axes[5].get_ylabel() == "tongue tip in front\nof upper teeth\n(mm)"
    angles = _lines(_lane(fig, ANGLES_LANE))
    for line in angles.values():
        assert np.array_equal(_drawn(line)[1], motion.angles[:, ANGLES.index(line.get_gid())])
    x, smile = _drawn(_lines(_lane(fig, SHAPES_LANE))["smile"])
    assert np.allclose(x, m.column("time"))
    assert np.array_equal(smile[~np.isnan(smile)], motion.weights[~np.isnan(smile), 0])


def test_measure_plot_of_a_speech_only_shot_has_no_motion_lanes(sample_head, tmp_path):
    from diviseme.measure.mouth import measure_stage
    from diviseme.measure.plot import stage_motion
    from diviseme.usd.shot import write_shot

    paths = write_shot(generate(Utterance.from_items(LINE[:6])), tmp_path / "shot.usda",
                       head=sample_head, camera=False)
    m = measure_stage(paths.shot)
    assert stage_motion(m) is None
    plot = tmp_path / "mouth.png"
    assert diviseme(["measure", str(paths.shot), "--plot", str(plot), "-q", "--json"]) == 0
    assert plot.read_bytes().startswith(PNG)


def test_measure_cli_draws_the_lanes_into_the_png(face, sample_head, tmp_path, capsys):
    from diviseme.usd.shot import write_shot

    paths = write_shot(face, tmp_path / "shot.usda", head=sample_head, camera=False)
    plain = write_shot(generate(_stressed(LINE)), tmp_path / "plain.usda", head=sample_head,
                       camera=False)
    sizes = {}
    for name, shot in (("living", paths.shot), ("plain", plain.shot)):
        png = tmp_path / f"{name}.png"
        assert diviseme(["measure", str(shot), "--plot", str(png), "-q", "--json"]) == 0
        from matplotlib.image import imread

        sizes[name] = imread(str(png)).shape[:2]
    capsys.readouterr()
    assert sizes["living"][0] > sizes["plain"][0] + 300  # two more lanes, 1.9 in at 100 dpi
