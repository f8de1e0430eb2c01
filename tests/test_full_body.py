"""A full-body character (tests/full_body_head.py): checked, spoken, framed head and shoulders
from its posed points, and the heads that cannot speak refused in one line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from full_body_head import BODY, FACE, build_full_body
from ict_heads import HAND_LANDMARKS, PARTS, ict_path
from pxr import Usd, UsdGeom

from diviseme.console import main as diviseme
from diviseme.datafiles import data_path
from diviseme.measure.skinning import SkelPoser
from diviseme.render.camera import project, usd_view
from diviseme.render.scene import render_space

W, H = 320, 240
CHARACTER = "/World/Character"


@pytest.fixture(scope="module")
def ict(shared_data) -> Path:
    return ict_path(shared_data, PARTS)


@pytest.fixture(scope="module")
def full_body(tmp_path_factory, ict) -> Path:
    return build_full_body(tmp_path_factory.mktemp("full-body"), ict, landmarks=True)


@pytest.fixture(scope="module")
def shot(tmp_path_factory, full_body) -> Path:
    out = tmp_path_factory.mktemp("full-body-shot") / "shot.usda"
    assert diviseme(["say", "Hello there.", "--head", str(full_body), "--mapping", "arkit",
                     "--seed", "1", "-o", str(out), "-q"]) == 0
    return out


def _one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"diviseme {command}: error: "), err[0]
    assert "Traceback" not in err[0]
    return err[0]


def _face_pixels(shot: Path) -> tuple[np.ndarray, np.ndarray]:
    """The face mesh's and the body's posed points as the shot camera sees them (pixels)."""
    stage = Usd.Stage.Open(str(shot))
    to_render = render_space(stage)
    time = Usd.TimeCode(stage.GetStartTimeCode())
    view = usd_view(UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")), time, to_render, W / H)
    poser = SkelPoser(stage)
    out = []
    for mesh in (FACE, BODY):
        world = poser.world_points(CHARACTER + mesh[len("/Character"):], time)
        out.append(project(view, world @ to_render[:3, :3] + to_render[3, :3], W, H))
    return out[0], out[1]


def test_the_built_character_stands_on_its_skeleton_far_from_its_authored_points(full_body):
    stage = Usd.Stage.Open(str(full_body))
    face = UsdGeom.Mesh(stage.GetPrimAtPath(FACE))
    authored = np.array(face.GetPointsAttr().Get())
    m = np.array(face.ComputeLocalToWorldTransform(0)).reshape(4, 4)
    authored = authored @ m[:3, :3] + m[3, :3]
    posed = SkelPoser(stage).world_points(FACE, Usd.TimeCode.EarliestTime())
    chin = HAND_LANDMARKS["chin"]
    assert posed[chin][1] - authored[chin][1] == pytest.approx(160.0, abs=0.01)  # cm, Y up
    body = SkelPoser(stage).world_points(BODY, Usd.TimeCode.EarliestTime())
    assert body[:, 1].min() == pytest.approx(0.0, abs=0.01)  # the feet on the floor


def test_head_check_passes_the_full_body_character(full_body, capsys):
    assert diviseme(["head", "check", str(full_body), "--mapping", "arkit"]) == 0
    assert ": 0 error(s)" in capsys.readouterr().err


def test_the_shot_camera_frames_head_and_shoulders_from_the_posed_points(shot):
    face, body = _face_pixels(shot)
    lo, hi = face.min(0), face.max(0)
    assert (lo >= 0).all() and hi[0] <= W and hi[1] <= H, (lo, hi)  # all the head in frame
    share = (hi[1] - lo[1]) / H
    assert 0.45 <= share <= 0.8, share  # the head with its neck, not a speck on a body
    assert abs((lo[0] + hi[0]) / 2 - W / 2) < 0.15 * W  # the head near the middle
    shoulders = body[(body[:, 1] > hi[1]) & (body[:, 1] < H)]  # body below the head, in frame
    assert len(shoulders) and np.ptp(shoulders[:, 0]) > 0.5 * W  # the shoulders' width shows
    assert body[:, 1].max() > H  # the legs are out of frame


def test_the_shot_of_the_full_body_character_is_spoken_through_its_mapping(shot):
    stage = Usd.Stage.Open(str(shot))
    anim = stage.GetPrimAtPath(CHARACTER + "/Armature/Armature/SpeechAnim")
    assert anim, [str(p.GetPath()) for p in stage.Traverse()][:20]
    names = list(anim.GetAttribute("blendShapes").Get())
    weights = np.array([anim.GetAttribute("blendShapeWeights").Get(t)
                        for t in anim.GetAttribute("blendShapeWeights").GetTimeSamples()])
    assert weights[:, names.index("jawOpen")].max() > 0.2  # the jaw opens for the vowels


@pytest.mark.slow
def test_a_review_frame_shows_the_lit_face_of_the_full_body_character(shot, tmp_path, capsys):
    import OpenImageIO as oiio

    out = tmp_path / "frames"
    assert diviseme(["render", str(shot), "-o", str(out), "-f", "1005", "--quality", "review",
                     "--resolution", f"{W}x{H}", "-q"]) == 0
    pixels = np.asarray(oiio.ImageBuf(str(next(out.glob("*.1005.exr")))).get_pixels(oiio.FLOAT))
    face, _ = _face_pixels(shot)
    lo, hi = np.floor(face.min(0)).astype(int), np.ceil(face.max(0)).astype(int)
    assert (hi[1] - lo[1]) / H >= 0.45
    centre = face[HAND_LANDMARKS["noseTip"]].astype(int)
    patch = pixels[centre[1] - 20:centre[1] + 5, centre[0] - 12:centre[0] + 12, :3]
    assert patch.mean() > 0.05, patch.mean()  # lit skin where the face is, not black
    assert pixels[centre[1] - 20:centre[1] + 5, centre[0] - 12:centre[0] + 12, 3].min() > 0.99


@pytest.mark.slow
def test_without_a_camera_the_render_frames_the_body_by_its_head_and_shoulders(full_body,
                                                                              tmp_path):
    from diviseme.render.scene import ShotScene
    from diviseme.render.variants import activate, choose

    activate(choose())
    out = tmp_path / "shot.usda"
    assert diviseme(["say", "Hello.", "--head", str(full_body), "--mapping", "arkit",
                     "--no-camera", "-o", str(out), "-q"]) == 0
    scene = ShotScene(out, W, H, 1)
    assert scene.view.source == "framing camera"
    stage = scene.stage
    to_render = render_space(stage)
    time = Usd.TimeCode(stage.GetStartTimeCode())
    world = SkelPoser(stage).world_points(CHARACTER + FACE[len("/Character"):], time)
    face = project(scene.view, world @ to_render[:3, :3] + to_render[3, :3], W, H)
    share = np.ptp(face[:, 1]) / H
    assert 0.3 <= share <= 0.9, share  # the whole body would leave the head a fifth of this


# ---- what cannot speak: one line, exit 1, nothing written ---------------------------------

def _no_jaw_mapping(folder: Path) -> Path:
    """The bundled arkit mapping with jawOpen's gains moved onto the lower lip: it binds a
    head without jawOpen, and drives no jaw."""
    mapping = json.loads(data_path("mappings/arkit.json").read_text())
    mapping["name"] = "arkit-lips-only"
    for unit in mapping["action_units"].values():
        gain = unit["shapes"].pop("jawOpen", 0.0)
        for side in ("mouthLowerDownLeft", "mouthLowerDownRight"):
            if gain:
                unit["shapes"][side] = round(unit["shapes"].get(side, 0.0) + gain / 2, 3)
    path = folder / "lips-only.json"
    path.write_text(json.dumps(mapping))
    return path


@pytest.fixture(scope="module")
def broken(tmp_path_factory, ict) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("cannot-speak")
    return {variant: build_full_body(folder / variant, ict, variant, landmarks=True)
            for variant in ("no_jaw", "missing_jaw_joint", "unbound_face")}


NO_JAW = ("/Character/Armature: the head cannot open its jaw: no joint of "
          "</Character/Armature/Armature> named like a jaw skins a point, and ")
REFUSALS = {
    "no_jaw": NO_JAW,
    "missing_jaw_joint": "/Character/Armature/Teeth/Teeth: skel:joints names "
                         "root/spine/neck/head/jaw, which /Character/Armature/Armature does not "
                         "have",
    "unbound_face": "/Character/Armature/Face/Face: the mesh has blendshapes but no "
                    "skel:skeleton (on it or an ancestor)",
}


@pytest.mark.parametrize("variant", sorted(REFUSALS))
def test_generate_refuses_a_head_that_cannot_speak_and_writes_nothing(broken, variant, tmp_path,
                                                                      capsys):
    mapping = str(_no_jaw_mapping(tmp_path)) if variant == "no_jaw" else "arkit"
    out = tmp_path / "shot" / "shot.usda"
    assert diviseme(["say", "Hello there.", "--head", str(broken[variant]), "--mapping", mapping,
                     "-o", str(out), "-q"]) == 1
    line = _one_error_line(capsys, "say")
    assert REFUSALS[variant] in line, line
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_the_jawless_head_is_refused_naming_the_shapes_its_mapping_drives(broken, tmp_path,
                                                                         capsys):
    mapping = _no_jaw_mapping(tmp_path)
    assert diviseme(["head", "check", str(broken["no_jaw"]), "--mapping", str(mapping)]) == 1
    err = capsys.readouterr().out  # the findings; the summary goes to stderr
    assert ("error: " + NO_JAW + "of the shapes mapping arkit-lips-only drives for "
            "au09_jawOpenWide (mouthLowerDownLeft, mouthLowerDownRight, mouthLowerDownRight2) "
            "none lowers the chin more than 1.8 mm") in err, err
    assert "[diviseme:HeadJaw.NoJawMotion]" in err


@pytest.mark.parametrize("variant", sorted(REFUSALS))
def test_validate_and_head_check_fail_a_head_that_cannot_speak(broken, variant, tmp_path,
                                                               capsys):
    assert diviseme(["validate", str(broken[variant])]) == 1
    seen = capsys.readouterr()
    assert REFUSALS[variant] in seen.out + seen.err, seen
    mapping = str(_no_jaw_mapping(tmp_path)) if variant == "no_jaw" else "arkit"
    assert diviseme(["head", "check", str(broken[variant]), "--mapping", mapping]) == 1
    assert REFUSALS[variant] in capsys.readouterr().out


@pytest.mark.parametrize("variant", sorted(REFUSALS))
def test_render_refuses_a_shot_whose_head_cannot_speak(broken, shot, variant, tmp_path, capsys):
    # the shot made on the full head, copied, its reference then pointed at one that cannot speak
    copy = tmp_path / "shot"
    shutil.copytree(shot.parent, copy)
    layer = (copy / "shot.usda").read_text()
    referenced = next(part for part in layer.split("@") if part.endswith("full_body.usdc"))
    (copy / "shot.usda").write_text(layer.replace(f"@{referenced}@", f"@{broken[variant]}@"))
    out = tmp_path / "frames"
    assert diviseme(["render", str(copy / "shot.usda"), "-o", str(out), "-f", "1005",
                     "--quality", "draft", "-q"]) == 1
    line = _one_error_line(capsys, "render")
    assert REFUSALS[variant].replace("/Character", CHARACTER) in line, line
    assert not out.exists() or not any(out.iterdir())
