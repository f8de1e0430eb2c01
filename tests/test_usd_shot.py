"""The shot stage: head + animation (+ audio, camera) composed by relative paths."""

from __future__ import annotations

import shutil
import wave

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdMedia, UsdSkel
from usd_test_heads import CHIN, CL, NOSE, POINTS, arkit_head, au_head

from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.usd import shot as shot_module
from diviseme.usd.schema import read_speech
from diviseme.usd.shot import anim_path_for, default_head, relative_asset, write_shot
from diviseme.utterance import Utterance

AFFLUENCE = [("_", 0.15), ("{", 0.13), ("f", 0.10), ("l", 0.07), ("u:", 0.14), ("@", 0.06),
             ("n", 0.07), ("s", 0.13), ("_", 0.15)]


@pytest.fixture(scope="module")
def tracks():
    return generate(Utterance.from_items(AFFLUENCE, text="affluence"))


@pytest.fixture
def head(tmp_path):
    (tmp_path / "assets").mkdir()
    return au_head(tmp_path / "assets" / "head.usda")


def _wav(path, seconds=1.0):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(b"\0\0" * int(16000 * seconds))
    return path


def _posed_weights(stage_path, frame):
    stage = Usd.Stage.Open(str(stage_path))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/World/Head"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skel = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Head/Skel")))
    anim = skel.GetAnimQuery()
    return list(anim.GetBlendShapeOrder()), np.array(anim.ComputeBlendShapeWeights(frame))


def test_when_a_shot_is_written_then_usdskel_sees_the_weights_at_each_frame(tmp_path, head, tracks):
    paths = write_shot(tracks, tmp_path / "shots" / "a" / "shot.usda", head=head)
    assert paths.anim == tmp_path / "shots" / "a" / "shot.anim.usdc" and paths.anim.is_file()
    assert paths.mapping == "names"
    order, weights = _posed_weights(paths.shot, 1010)
    assert order == tracks.au_names
    np.testing.assert_allclose(weights, tracks.weights[9], atol=1e-6)


def test_when_a_shot_is_written_then_stage_metadata_gives_timing_and_units(tmp_path, head, tracks):
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head)
    stage = Usd.Stage.Open(str(paths.shot))
    assert stage.GetTimeCodesPerSecond() == 24 and stage.GetFramesPerSecond() == 24
    assert stage.GetStartTimeCode() == 1001 and stage.GetEndTimeCode() == tracks.end_frame
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    layer = stage.GetRootLayer()
    assert layer.pseudoRoot.GetInfo("upAxis") == "Y"
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == pytest.approx(0.01)


def test_when_a_shot_is_written_then_every_asset_path_is_relative(tmp_path, head, tracks):
    audio = _wav(tmp_path / "assets" / "line.wav")
    paths = write_shot(tracks, tmp_path / "shots" / "a" / "shot.usda", head=head, audio=audio)
    layer = Sdf.Layer.FindOrOpen(str(paths.shot))
    assert list(layer.subLayerPaths) == ["./shot.anim.usdc"]
    refs = layer.GetPrimAtPath("/World/Head").referenceList.prependedItems
    assert [r.assetPath for r in refs] == ["../../assets/head.usda"]
    audio_path = layer.GetAttributeAtPath("/World/Audio.filePath").default.path
    assert audio_path == "../../assets/line.wav"
    text = paths.shot.read_bytes() + paths.anim.read_bytes()  # a crate keeps strings whole
    assert str(tmp_path).encode() not in text


def test_when_the_shot_folder_moves_then_it_still_composes(tmp_path, head, tracks):
    audio = _wav(tmp_path / "assets" / "line.wav")
    write_shot(tracks, tmp_path / "shots" / "a" / "shot.usda", head=head, audio=audio)
    moved = tmp_path.parent / f"{tmp_path.name}-moved"
    shutil.move(str(tmp_path), str(moved))
    try:
        stage = Usd.Stage.Open(str(moved / "shots" / "a" / "shot.usda"))
        assert stage.GetPrimAtPath("/World/Head/Geom/Face").IsDefined()  # from the head
        assert stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim").IsDefined()  # from the animation
        resolved = UsdMedia.SpatialAudio(stage.GetPrimAtPath("/World/Audio")).GetFilePathAttr().Get()
        assert resolved.resolvedPath == str(moved / "assets" / "line.wav")
    finally:
        shutil.rmtree(moved, ignore_errors=True)


def test_when_audio_is_given_then_it_starts_on_the_first_frame(tmp_path, head, tracks):
    audio = _wav(tmp_path / "line.wav")
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head, audio=audio)
    stage = Usd.Stage.Open(str(paths.shot))
    prim = UsdMedia.SpatialAudio(stage.GetPrimAtPath("/World/Audio"))
    assert prim.GetStartTimeAttr().Get() == Sdf.TimeCode(1001)
    assert prim.GetAuralModeAttr().Get() == "nonSpatial"
    assert prim.GetFilePathAttr().Get().path == "./line.wav"
    assert read_speech(stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")).audio == "/World/Audio"


def test_when_no_audio_then_no_audio_prim(tmp_path, head, tracks):
    stage = Usd.Stage.Open(str(write_shot(tracks, tmp_path / "shot.usda", head=head).shot))
    assert not stage.GetPrimAtPath("/World/Audio")
    assert read_speech(stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")).audio is None


def test_when_a_camera_is_added_then_it_frames_the_face_in_three_quarter(tmp_path, head, tracks):
    stage = Usd.Stage.Open(str(write_shot(tracks, tmp_path / "shot.usda", head=head).shot))
    camera = stage.GetPrimAtPath("/World/Camera")
    assert camera.GetTypeName() == "Camera"
    matrix = camera.GetAttribute("xformOp:transform").Get()
    assert matrix[3][2] > 12  # in front of the face (+Z), beyond its nose
    back = np.array(tuple(matrix[2])[:3])  # the camera looks along -back
    yaw = np.degrees(np.arctan2(back[0], back[2]))
    assert 15.0 <= abs(yaw) <= 25.0 and abs(back[1]) < 0.1  # three-quarter, near eye level
    focal = camera.GetAttribute("focalLength").Get()
    assert 50.0 <= focal <= 85.0  # a portrait lens
    # brows (a third above the nose) to chin fill 60-90 % of the frame height at the face
    nose, chin = np.array(POINTS[NOSE]), np.array(POINTS[CHIN])
    face = 2 * (nose[1] - chin[1])
    target = np.array([0.0, nose[1], POINTS[CL][2]])
    distance = float(np.linalg.norm(np.array(tuple(matrix[3])[:3]) - target))
    frame = distance * camera.GetAttribute("verticalAperture").Get() / focal
    assert 0.6 < face / frame < 0.9, (face, frame)


def test_when_the_head_has_no_landmarks_then_the_camera_frames_it_whole_from_the_front(
        tmp_path, tracks):
    head = au_head(tmp_path / "head.usda", landmarks=False)
    stage = Usd.Stage.Open(str(write_shot(tracks, tmp_path / "shot.usda", head=head).shot))
    matrix = stage.GetPrimAtPath("/World/Camera").GetAttribute("xformOp:transform").Get()
    assert tuple(matrix[2])[:3] == pytest.approx((0, 0, 1))  # looking back along -Z
    assert stage.GetPrimAtPath("/World/Camera").GetAttribute("focalLength").Get() == 50.0


def test_when_layer_is_named_then_it_is_written_there_and_referenced_relatively(tmp_path, head,
                                                                               tracks):
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head,
                       layer=tmp_path / "anim" / "take1.usdc")
    assert paths.anim.read_bytes().startswith(b"PXR-USDC")
    layer = Sdf.Layer.FindOrOpen(str(paths.shot))
    assert list(layer.subLayerPaths)[0] == "./anim/take1.usdc"


def test_when_the_head_lacks_aus_then_nothing_is_written(tmp_path, tracks):
    head = arkit_head(tmp_path / "arkit.usda")
    with pytest.raises(StageError, match="missing 13"):
        write_shot(tracks, tmp_path / "out" / "shot.usda", head=head)
    assert not (tmp_path / "out").exists()


def test_when_the_shot_cannot_be_renamed_then_no_animation_layer_is_left(tmp_path, head, tracks):
    (tmp_path / "shot.usda").mkdir()  # a folder where the shot file should go
    with pytest.raises(StageError, match=r"a folder stands where a file is wanted \(EISDIR\)"):
        write_shot(tracks, tmp_path / "shot.usda", head=head)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["assets", "shot.usda"]
    assert list((tmp_path / "shot.usda").iterdir()) == []


def test_when_the_folder_is_a_file_then_stage_error(tmp_path, head, tracks):
    (tmp_path / "blocked").write_text("x")
    with pytest.raises(StageError, match="cannot"):
        write_shot(tracks, tmp_path / "blocked" / "shot.usda", head=head)


def test_when_the_shots_are_written_then_usd_validators_find_nothing(tmp_path, tracks):
    from pxr import UsdValidation

    head = arkit_head(tmp_path / "arkit.usda")  # its Skeleton lacks SkelBindingAPI
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head, mapping="arkit")
    validators = UsdValidation.ValidationRegistry().GetOrLoadValidatorsByName(
        ["usdSkelValidators:SkelBindingApiAppliedValidator",
         "usdSkelValidators:SkelBindingApiValidator", "usdValidation:CompositionErrorTest",
         "usdGeomValidators:StageMetadataChecker"])
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(paths.shot)))
    assert [e.GetMessage() for e in errors] == []


def test_when_no_format_is_asked_then_the_animation_layer_beside_the_shot_is_a_crate():
    assert anim_path_for("a/b/shot.usda").as_posix() == "a/b/shot.anim.usdc"
    assert anim_path_for("shot.usdc").as_posix() == "shot.anim.usdc"
    assert anim_path_for("a/shot.usda", "usda").as_posix() == "a/shot.anim.usda"
    assert anim_path_for("a/shot.usda", "usda", "bob").as_posix() == "a/shot.bob.anim.usda"


def test_relative_asset_is_dot_anchored(tmp_path):
    assert relative_asset(tmp_path / "x" / "h.usda", tmp_path / "x") == "./h.usda"
    assert relative_asset(tmp_path / "h.usda", tmp_path / "x" / "y") == "../../h.usda"


def test_when_diviseme_head_is_set_then_it_is_the_default_head(tmp_path, head, monkeypatch):
    monkeypatch.setenv(shot_module.HEAD_ENV, str(head))
    assert default_head() == head


def test_the_default_head_is_found_next_to_the_package_in_a_checkout(repo_root, monkeypatch):
    monkeypatch.delenv(shot_module.HEAD_ENV, raising=False)
    expected = repo_root / "sample_stages" / "head" / "head.usdc"
    if not expected.is_file():
        with pytest.raises(StageError, match="--head"):
            default_head()
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    assert default_head() == expected
