"""Weights as keys at the landmark times: UsdSkel gives the frames exactly, and they re-time."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdSkel

from diviseme.console import main as diviseme
from diviseme.errors import InputError, StageError
from diviseme.pipeline import LivingHead, ShotSettings, Source, make_shot
from diviseme.usd.keys import TOLERANCE
from diviseme.usd.retime import retime_shot
from diviseme.usd.validate.rules import validate_file

SHOTS = Path(__file__).resolve().parents[1] / "sample_stages" / "shots"
SKEL = "/World/Head/Skel"


def _posed(shot: Path) -> tuple[list[int], np.ndarray, int]:
    """Frames, UsdSkel's blendshape weights at each (frames x shapes), and the sample count."""
    stage = Usd.Stage.Open(str(shot))
    cache = UsdSkel.Cache()
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(SKEL))
    cache.Populate(UsdSkel.Root.Find(skel.GetPrim()), Usd.PrimDefaultPredicate)
    anim = cache.GetSkelQuery(skel).GetAnimQuery()
    frames = list(range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1))
    weights = np.array([anim.ComputeBlendShapeWeights(f) for f in frames], dtype=np.float64)
    count = anim.GetPrim().GetAttribute("blendShapeWeights").GetNumTimeSamples()
    return frames, weights, count


def _make(folder: Path, sample: str, keys: str, fps="24", **extra) -> Path:
    extra.setdefault("dynamics", False)  # keys stand for the paper's linear cross-fade
    settings = ShotSettings(Source("phonemes", str(SHOTS / sample / "input.json")), fps=fps,
                            keys=keys, living_head=LivingHead(enabled=False), **extra)
    return make_shot(settings, folder / keys / sample / "shot.usda").paths.shot


@pytest.mark.parametrize("sample", ["affluence", "all-visemes", "table2-syllables"])
def test_when_keyed_at_landmarks_then_usdskel_gives_the_frame_keyed_weights_at_every_frame(
        tmp_path, sample):
    frames_a, keyed, key_count = _posed(_make(tmp_path, sample, "landmarks"))
    frames_b, framed, frame_count = _posed(_make(tmp_path, sample, "frames"))
    assert frames_a == frames_b and frame_count == len(frames_b)
    assert key_count < frame_count  # keys an animator can edit, not a sample a frame
    assert np.abs(keyed - framed).max() <= TOLERANCE
    assert framed.max() > 0.5  # the line moves the mouth: the comparison is not of zeros


def test_when_keyed_then_the_key_times_are_the_tracks_landmarks(tmp_path):
    made = make_shot(ShotSettings(Source("phonemes", str(SHOTS / "affluence" / "input.json")),
                                  keys="landmarks", living_head=LivingHead(enabled=False),
                                  dynamics=False),
                     tmp_path / "shot.usda")
    tracks = made.tracks
    stage = Usd.Stage.Open(str(made.paths.shot))
    codes = stage.GetPrimAtPath(f"{SKEL}/SpeechAnim").GetAttribute(
        "blendShapeWeights").GetTimeSamples()
    last = float(tracks.times[-1])
    expected = {round(tracks.start_frame + t * float(tracks.fps), 6)
                for t in [0.0, last, *(lm.time for lm in tracks.landmarks if 0 < lm.time < last)]}
    assert {round(c, 6) for c in codes} == expected
    assert [f for f in validate_file(made.paths.shot) if f.is_error] == []


@pytest.mark.parametrize("fps", ["25", "30000/1001"])
def test_when_a_keyed_shot_is_retimed_then_its_curves_are_resampled_not_regenerated(
        tmp_path, fps):
    """Re-timing moves the keys to the new rate: at each new frame UsdSkel gives what the
    24 fps keys give at that instant. A shot generated afresh at the new rate differs where
    contacts are held, since the generator places contact plateaus on that rate's frames."""
    shot = _make(tmp_path / "a", "all-visemes", "landmarks")
    frames = _posed(_make(tmp_path / "b", "all-visemes", "frames", fps=fps))[0]
    before = Usd.Stage.Open(str(shot))
    weights = UsdSkel.Animation(before.GetPrimAtPath(f"{SKEL}/SpeechAnim")).GetBlendShapeWeightsAttr()
    start, old_rate = int(before.GetStartTimeCode()), Fraction(before.GetTimeCodesPerSecond())
    # the 24 fps keys at each new frame's instant, read before the layer changes
    expected = np.array([weights.Get(float(start + Fraction(f - start) / Fraction(fps) * old_rate))
                         for f in frames], dtype=np.float64)
    del before, weights
    retime_shot(shot, fps)
    retimed_frames, retimed, _ = _posed(shot)
    assert retimed_frames == frames
    assert np.abs(retimed - expected).max() <= TOLERANCE
    assert retimed.max() > 0.5  # the line moves the mouth: the comparison is not of zeros
    stage = Usd.Stage.Open(str(shot))
    assert Fraction(stage.GetTimeCodesPerSecond()).limit_denominator(1001) == Fraction(fps)
    assert [f for f in validate_file(shot) if f.is_error] == []


def test_when_retime_meets_a_sample_a_frame_then_it_is_refused_and_the_layers_are_kept(
        tmp_path, capsys):
    shot = _make(tmp_path, "affluence", "frames")
    before = [p.read_bytes() for p in (shot, shot.with_name("shot.anim.usdc"))]
    assert diviseme(["retime", str(shot), "--fps", "25"]) == 1
    assert "only keys re-time exactly: make the shot with --keys landmarks" in \
        capsys.readouterr().err
    assert [p.read_bytes() for p in (shot, shot.with_name("shot.anim.usdc"))] == before


@pytest.mark.parametrize("extra, reason", [
    ({"living_head": LivingHead(emotion="happy:0.5", seed=1)}, "the living head adds"),
    ({"method": "cohen-massaro"}, "gives no landmarks to key"),
])
def test_when_landmark_keys_cannot_hold_the_weights_then_the_shot_is_refused(
        tmp_path, extra, reason):
    settings = ShotSettings(Source("phonemes", str(SHOTS / "all-visemes" / "input.json")),
                            keys="landmarks", **{"living_head": LivingHead(enabled=False),
                                                 "dynamics": False, **extra})
    with pytest.raises(StageError, match=reason) as err:
        make_shot(settings, tmp_path / "shot.usda")
    assert "--keys frames" in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_when_landmark_keys_are_asked_with_the_dynamics_on_then_the_settings_say_to_turn_them_off():
    with pytest.raises(InputError, match="--no-dynamics") as err:
        ShotSettings(Source("phonemes", str(SHOTS / "all-visemes" / "input.json")),
                     keys="landmarks")
    assert "linear cross-fade" in str(err.value)
    settings = ShotSettings(Source("phonemes", str(SHOTS / "all-visemes" / "input.json")),
                            keys="landmarks", dynamics=False)
    assert settings.keys == "landmarks" and not settings.dynamics


ICT = Path(__file__).resolve().parents[2] / "shared" / "data" / "heads" / "ict-facekit"


@pytest.fixture
def ict_mapping():
    """The bundled arkit mapping: tongueOut, which the ICT-FaceKit head lacks, is optional."""
    if not (ICT / "ict-arkit.usdc").is_file():
        pytest.skip("the ICT-FaceKit head is not in ../shared/data/heads/ict-facekit")
    return "arkit"


def test_when_a_real_head_is_keyed_at_landmarks_then_usdskel_gives_its_frames(tmp_path,
                                                                              ict_mapping):
    """On the ICT-FaceKit head through the ARKit mapping: the keys are mapped shape weights."""
    shots = {}
    for keys in ("landmarks", "frames"):
        settings = ShotSettings(Source("phonemes", str(SHOTS / "all-visemes" / "input.json")),
                                keys=keys, head=str(ICT / "ict-arkit.usdc"),
                                mapping=str(ict_mapping), living_head=LivingHead(enabled=False),
                                dynamics=False)
        shots[keys] = make_shot(settings, tmp_path / keys / "shot.usda").paths
    posed = {}
    for keys, paths in shots.items():
        stage = Usd.Stage.Open(str(paths.shot))
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(paths.skeleton))
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root.Find(skel.GetPrim()), Usd.PrimDefaultPredicate)
        anim = cache.GetSkelQuery(skel).GetAnimQuery()
        frames = range(paths.start_frame, paths.end_frame + 1)
        posed[keys] = np.array([anim.ComputeBlendShapeWeights(f) for f in frames])
        posed[keys + " samples"] = anim.GetPrim().GetAttribute(
            "blendShapeWeights").GetNumTimeSamples()
    assert posed["landmarks samples"] < posed["frames samples"] == len(posed["frames"])
    assert np.abs(posed["landmarks"] - posed["frames"]).max() <= TOLERANCE
    assert posed["frames"].max() > 0.3
