"""Binding per mesh: a head of several meshes on one skeleton, with DCC-suffixed shape names."""

from __future__ import annotations

import json

import numpy as np
import pytest
from ict_heads import PARTS, PARTS_FACE, PARTS_TEETH, PARTS_TONGUE, ict_path, marked_head
from pxr import Gf, Usd, UsdGeom, UsdSkel

from diviseme.database import default_database
from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.measure.mouth import measure_stage
from diviseme.usd.binding import bind_head, used_action_units
from diviseme.usd.shot import write_shot
from diviseme.utterance import Utterance

DB = default_database()
# /p/, /b/ and /m/ each between open vowels /A:/
PABAMA = [("_", 0.2), ("p", 0.1), ("A:", 0.24), ("b", 0.1), ("A:", 0.24), ("m", 0.1),
          ("A:", 0.24), ("_", 0.2)]


def _mid_frame(tracks, index: int) -> int:
    start = sum(d for _, d in PABAMA[:index])
    return tracks.start_frame + round((start + PABAMA[index][1] / 2) * float(tracks.fps))


@pytest.fixture(scope="module")
def shot(tmp_path_factory, shared_data):
    folder = tmp_path_factory.mktemp("parts")
    head = marked_head(ict_path(shared_data, PARTS), folder / "ict-parts-marked.usda")
    tracks = generate(Utterance.from_items(PABAMA))
    paths = write_shot(tracks, folder / "shot.usda", head=head, mapping="arkit")
    return tracks, paths


def _baked_points(shot_path, frame: int, mesh: str) -> np.ndarray:
    """World points of the head's ``mesh`` at ``frame`` as UsdSkel.BakeSkinning poses them in
    the shot, which places the head at /World/root."""
    stage = Usd.Stage.Open(str(shot_path))
    stage.SetEditTarget(stage.GetSessionLayer())
    root = UsdSkel.Root(stage.GetPrimAtPath("/World/root/Armature"))
    mesh = "/World" + mesh
    assert UsdSkel.BakeSkinning(root, Gf.Interval(frame, frame))
    prim = stage.GetPrimAtPath(mesh)
    points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(frame), dtype=np.float64)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(frame)).reshape(4, 4)
    return points @ m[:3, :3] + m[3, :3]


def test_when_a_mapping_names_a_shape_then_every_mesh_with_that_shape_gets_its_token(
        shared_data):
    binding, shape_map = bind_head(ict_path(shared_data, PARTS), DB.au_names,
                                   used_action_units(DB), mapping="arkit")
    names = list(shape_map.shape_names)
    # the face's plain name, the tongue's "2" and the teeth's "3", all for one shape
    assert {"jawOpen", "jawOpen2", "jawOpen3"} <= set(names)
    jaw = DB.au_index("au09_jawOpenWide")
    gains = {n: shape_map.gains[jaw, names.index(n)] for n in ("jawOpen", "jawOpen2", "jawOpen3")}
    assert len(set(gains.values())) == 1 and gains["jawOpen"] > 0.2
    received = binding.received(shape_map, used_action_units(DB))
    assert len(received[PARTS_FACE]) == 13
    assert "au09_jawOpenWide" in received[PARTS_TEETH]
    assert "au09_jawOpenWide" in received[PARTS_TONGUE]
    assert "/root/Armature/EyeLeft/EyeLeft" not in received  # no blendshapes, nothing to drive
    assert str(binding.face_mesh.mesh) == PARTS_FACE


def test_when_a_mapping_names_a_suffixed_token_then_only_that_mesh_is_driven(shared_data,
                                                                             tmp_path):
    mapping = {"schema": "diviseme.Mapping.1", "name": "teeth-only-jaw",
               "action_units": {au: {"shapes": {"mouthPressLeft": 0.5, "jawOpen3": 0.5}}
                                for au in DB.au_names}}
    (tmp_path / "m.json").write_text(json.dumps(mapping))
    _, shape_map = bind_head(ict_path(shared_data, PARTS), DB.au_names, used_action_units(DB),
                             mapping=tmp_path / "m.json")
    assert "jawOpen3" in shape_map.shape_names
    assert "jawOpen" not in shape_map.shape_names and "jawOpen2" not in shape_map.shape_names


def test_when_the_face_mesh_gets_no_mouth_au_then_refused_naming_each_mesh(shared_data,
                                                                          tmp_path):
    # every AU on the teeth's jaw and the tongue's gum shape: the face receives nothing
    mapping = {"schema": "diviseme.Mapping.1", "name": "no-face",
               "action_units": {au: {"shapes": {"jawOpen3": 0.5, "mouthPressRight2": 0.5}}
                                for au in DB.au_names}}
    (tmp_path / "m.json").write_text(json.dumps(mapping))
    with pytest.raises(StageError) as caught:
        bind_head(ict_path(shared_data, PARTS), DB.au_names, used_action_units(DB),
                  mapping=tmp_path / "m.json")
    text = caught.value.message
    assert f"the face mesh <{PARTS_FACE}> gets none of the 13 mouth action units" in text
    assert f"<{PARTS_TEETH}> 13" in text and f"<{PARTS_FACE}> 0 (none)" in text
    assert caught.value.where.endswith("</root/Armature>")


def test_when_the_parts_head_speaks_then_lips_close_on_bilabials_and_open_on_the_vowel(shot):
    tracks, paths = shot
    measured = {f.frame: f for f in measure_stage(paths.shot).frames}
    closed = [measured[_mid_frame(tracks, i)].aperture_mm for i in (1, 3, 5)]
    opened = [measured[_mid_frame(tracks, i)].aperture_mm for i in (2, 4, 6)]
    assert max(closed) < 1.0, closed
    assert min(opened) > 8.0, opened
    assert measured[tracks.start_frame].aperture_mm == pytest.approx(0.81, abs=0.05)


def test_when_the_parts_head_speaks_then_teeth_and_tongue_move_with_the_jaw(shot):
    tracks, paths = shot
    vowel = _mid_frame(tracks, 2)
    for mesh in (PARTS_TEETH, PARTS_TONGUE, PARTS_FACE):
        rest = _baked_points(paths.shot, tracks.start_frame, mesh)
        posed = _baked_points(paths.shot, vowel, mesh)
        travel = np.linalg.norm(posed - rest, axis=1).max()
        assert travel > 1.0, f"{mesh} moved {travel:.3f} cm at the open vowel"
    # the lower teeth drop with the jaw: the lowest tooth point goes down by centimetres
    rest, posed = (_baked_points(paths.shot, f, PARTS_TEETH) for f in (tracks.start_frame, vowel))
    assert posed[:, 1].min() < rest[:, 1].min() - 0.5


def test_when_the_rig_names_its_neck_and_head_as_a_dcc_does_then_head_motion_finds_them(
        shared_data, tmp_path):
    from pxr import Sdf

    from diviseme.motion.combine import animate
    from diviseme.usd.validate.head import check_head

    layer = Sdf.Layer.CreateNew(str(tmp_path / "maya-names.usda"))
    layer.subLayerPaths.append(str(ict_path(shared_data, PARTS)))
    layer.pseudoRoot.SetInfo("metersPerUnit", 0.01)
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/root/Armature/Armature"))
    skel.GetJointsAttr().Set(["Hips", "Hips/Neck", "Hips/Neck/Head", "Hips/Neck/Head/Jaw"])
    layer.Save()
    head = tmp_path / "maya-names.usda"
    assert not [f for f in check_head(Usd.Stage.Open(str(head)), "arkit")
                if f.code == "HeadMotionJointsMissing"]
    tracks = animate(generate(Utterance.from_items(PABAMA)), seed=3)
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head, mapping="arkit")
    written = Usd.Stage.Open(str(paths.anim))
    anim = UsdSkel.Animation(written.GetPrimAtPath("/World/root/Armature/Armature/SpeechAnim"))
    assert list(anim.GetJointsAttr().Get()) == ["Hips/Neck", "Hips/Neck/Head"]
    assert anim.GetRotationsAttr().GetNumTimeSamples() == len(tracks.times)
