"""The living head in the animation layer and on the command line: joints, shapes, seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Usd, UsdSkel
from usd_test_heads import au_head

from diviseme.console import main as diviseme
from diviseme.generator import generate
from diviseme.measure.mouth import measure_stage
from diviseme.measure.skinning import SkelPoser
from diviseme.motion.combine import animate
from diviseme.motion.parameters import default_motion_parameters
from diviseme.usd.shot import write_shot
from diviseme.utterance import Utterance

LINE = [("_", 0.3), ("p", 0.08), ("A:", 0.2), ("b", 0.07), ("i:", 0.18), ("m", 0.08),
        ("@", 0.12), ("p", 0.09), ("u:", 0.22), ("m", 0.08), ("_", 0.6), ("b", 0.07),
        ("{", 0.16), ("m", 0.09), ("O:", 0.2), ("p", 0.1), ("_", 0.3)]
ANIM = "/World/Head/Skel/SpeechAnim"


@pytest.fixture(scope="module")
def sample_head(repo_root):
    head = repo_root / "sample_stages" / "head" / "head.usdc"
    if not head.is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    return head


@pytest.fixture(scope="module")
def speech():
    return generate(Utterance.from_items(LINE))


@pytest.fixture
def line_file(tmp_path):
    path = tmp_path / "line.json"
    path.write_text(json.dumps({"schema": "diviseme.Utterance.1", "text": "pa bee",
                                "phonemes": [{"symbol": s, "duration": d} for s, d in LINE]}))
    return path


def _anim(path):
    stage = Usd.Stage.Open(str(path))
    return stage, UsdSkel.Animation(stage.GetPrimAtPath(ANIM))


def test_when_the_seed_is_the_same_then_the_layer_is_the_same_byte_for_byte(tmp_path, speech,
                                                                           sample_head):
    layers = []
    for name, seed in (("a", 4), ("b", 4), ("c", 5)):
        paths = write_shot(animate(speech, emotion="happy:0.5", seed=seed),
                           tmp_path / name / "shot.usda", head=sample_head, camera=False)
        layers.append(paths.anim.read_bytes())
    assert layers[0] == layers[1]
    assert layers[0] != layers[2]


def test_when_the_head_moves_then_the_layer_rotates_its_neck_and_head_joints(tmp_path, speech,
                                                                            sample_head):
    tracks = animate(speech, seed=1)
    paths = write_shot(tracks, tmp_path / "shot.usda", head=sample_head, camera=False)
    stage, anim = _anim(paths.shot)
    assert list(anim.GetJointsAttr().Get()) == ["root/neck", "root/neck/head"]
    assert anim.GetRotationsAttr().GetNumTimeSamples() == len(tracks.times)
    assert "blinkLeft" in anim.GetBlendShapesAttr().Get()
    frame = tracks.start_frame + int(np.argmax(np.linalg.norm(tracks.joints.angles, axis=1)))
    got = np.array([[*q.GetImaginary(), q.GetReal()] for q in anim.GetRotationsAttr().Get(frame)])
    np.testing.assert_allclose(got, tracks.joints.rotations[frame - tracks.start_frame], atol=1e-6)
    # the posed face follows: the nose tip swings by the rotation about the neck, no more
    still = write_shot(animate(speech, seed=1, head_motion=False), tmp_path / "still.usda",
                       head=sample_head, camera=False)
    face = "/World/Head/Geom/Face"
    moved = SkelPoser(stage).world_points(face, frame)
    rest = SkelPoser(Usd.Stage.Open(str(still.shot))).world_points(face, frame)
    shift = np.linalg.norm(moved - rest, axis=1)
    reach = np.linalg.norm(rest - np.array([0.0, 3.0, -1.5]), axis=1).max()  # from the neck joint
    limit = 2 * reach * np.sin(np.radians(default_motion_parameters()["head_motion"]["max_angle"] / 2))
    assert 0.05 < shift.max() <= limit + 1e-3


def test_when_smiling_fully_then_the_measured_lips_still_close_on_bilabials(tmp_path, speech,
                                                                          sample_head):
    measured = {}
    for emotion in ("neutral", "happy:1", "sad:1"):
        tracks = animate(speech, emotion=emotion, blinks=False, head_motion=False)
        paths = write_shot(tracks, tmp_path / emotion.replace(":", "") / "shot.usda",
                           head=sample_head, camera=False)
        measured[emotion] = measure_stage(paths.shot)
    closure = np.maximum(speech.weight("au02_lipsPressed"), speech.weight("au12_lipsPressedRounded"))
    neutral = measured["neutral"]
    for phone in speech.utterance.phones:
        if phone.symbol not in ("p", "b", "m"):
            continue
        inside = np.flatnonzero((speech.times >= phone.start) & (speech.times <= phone.end))
        peak = inside[np.argmax(closure[inside])]
        for emotion in ("happy:1", "sad:1"):  # the same lips as without the emotion
            for key in ("aperture_mm", "width_mm", "protrusion_mm"):
                assert measured[emotion].column(key)[peak] == pytest.approx(
                    neutral.column(key)[peak], abs=1e-3), (phone, emotion, key)
    # and away from the lips' work the smile does show: the mouth is wider in silence
    silent = speech.weights.max(axis=1) < 0.05
    wider = measured["happy:1"].column("width_mm") - neutral.column("width_mm")
    assert silent.any() and wider[silent].min() > 3.0


def test_when_the_head_lacks_the_motion_joints_and_shapes_then_it_still_speaks(tmp_path, speech):
    head = au_head(tmp_path / "head.usda")  # joints root and root/jaw, mouth AUs only
    paths = write_shot(animate(speech), tmp_path / "shot.usda", head=head, camera=False)
    _, anim = _anim(paths.shot)
    assert len(anim.GetBlendShapesAttr().Get()) == 13
    assert not anim.GetJointsAttr().HasAuthoredValue()


def test_when_generate_gets_motion_options_then_they_reach_the_layer(tmp_path, line_file,
                                                                     sample_head):
    marks = tmp_path / "marks.json"
    marks.write_text(json.dumps([{"start": 0.5, "end": 1.5, "emotion": "surprised"}]))
    out = tmp_path / "shot.usda"
    argv = ["generate", str(line_file), "--head", str(sample_head), "-o", str(out), "-q",
            "--emotion", "happy:0.5", "--emotion-marks", str(marks), "--seed", "3",
            "--expressiveness", "1.5", "--no-blinks"]
    assert diviseme(argv) == 0
    _, anim = _anim(out)
    names = list(anim.GetBlendShapesAttr().Get())
    weights = np.array([anim.GetBlendShapeWeightsAttr().Get(t) for t in
                        anim.GetBlendShapeWeightsAttr().GetTimeSamples()])
    assert weights[:, names.index("blinkLeft")].max() == 0.0
    assert weights[:, names.index("browRaise")].max() == pytest.approx(0.9)  # the mark's
    assert weights[0, names.index("smile")] == pytest.approx(0.4)
    assert anim.GetRotationsAttr().GetNumTimeSamples() > 0
    plain = tmp_path / "plain.usda"
    assert diviseme(["generate", str(line_file), "--head", str(sample_head), "-o", str(plain),
                     "-q", "--no-motion"]) == 0
    _, anim = _anim(plain)
    assert len(anim.GetBlendShapesAttr().Get()) == 13
    assert not anim.GetRotationsAttr().HasAuthoredValue()


@pytest.mark.parametrize(("options", "expected"), [
    (["--emotion", "joyful"], "unknown emotion 'joyful'; known: neutral, happy"),
    (["--expressiveness", "3"], "expressiveness 3.0 must be in [0.0, 2.0]"),
    (["--emotion-marks", "missing.json"], "missing.json"),
])
def test_when_a_motion_option_is_bad_then_one_line_and_nothing_written(tmp_path, line_file, capsys,
                                                                      options, expected):
    head = au_head(tmp_path / "head.usda")
    out = tmp_path / "out" / "shot.usda"
    out.parent.mkdir()
    assert diviseme(["generate", str(line_file), "--head", str(head), "-o", str(out),
                     *options]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("diviseme generate: error: "), err
    assert expected in err[0]
    assert list(out.parent.iterdir()) == []


def _joint_findings(stage):
    from diviseme.usd.validate.rules import validate_stage

    return [f for f in validate_stage(stage, usd=False) if f.validator == "diviseme:JointMotion"
            or f.code.startswith("Rotation")]


def test_when_the_shot_moves_its_head_then_the_joint_validator_passes(tmp_path, speech,
                                                                      sample_head):
    paths = write_shot(animate(speech, expressiveness=2.0), tmp_path / "shot.usda",
                       head=sample_head, camera=False)
    assert _joint_findings(Usd.Stage.Open(str(paths.shot))) == []


def test_when_rotations_are_broken_then_the_joint_validator_reports_them(tmp_path, speech,
                                                                         sample_head):
    from pxr import Gf, Vt

    paths = write_shot(animate(speech), tmp_path / "shot.usda", head=sample_head, camera=False)
    stage, anim = _anim(paths.shot)
    rotations = anim.GetRotationsAttr()
    times = rotations.GetTimeSamples()
    for t in times:  # the shot layer is stronger: its samples must cover every frame
        rotations.Set(rotations.Get(t), t)
    big = Gf.Quatf(Gf.Rotation(Gf.Vec3d(1, 0, 0), 12.0).GetQuat())
    rotations.Set(Vt.QuatfArray([big, Gf.Quatf(1, 0, 0, 0)]), times[5])
    codes = {f.code for f in _joint_findings(stage)}
    assert {"RotationTooLarge", "RotationJump"} <= codes
    rotations.Set(Vt.QuatfArray([Gf.Quatf(2, 0, 0, 0), Gf.Quatf(1, 0, 0, 0)]), times[5])
    found = _joint_findings(stage)
    assert [f.code for f in found if f.severity == "error"] == ["RotationNotUnit"]
    assert "root/neck" in found[0].message
