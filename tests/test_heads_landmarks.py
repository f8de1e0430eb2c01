"""Automatic landmarks: found from the geometry and shapes, near the points picked by hand."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from ict_heads import (
    HAND_INCISOR,
    HAND_LANDMARKS,
    PARTS,
    PARTS_FACE,
    SINGLE,
    SINGLE_FACE,
    TEETH_OFFSET,
    ict_path,
)
from pxr import Sdf, Usd, UsdGeom, Vt

from diviseme.console import main as cli
from diviseme.database import default_database
from diviseme.errors import StageError
from diviseme.heads.landmarks import find_landmarks
from diviseme.measure.mouth import measure_stage
from diviseme.usd.binding import bind_head
from diviseme.usd.schema import read_landmarks

DB = default_database()


def _found(path, mapping="arkit"):
    stage = Usd.Stage.Open(str(path))
    binding, shape_map = bind_head(path, DB.au_names, mapping=mapping, stage=stage)
    return stage, find_landmarks(stage, binding, shape_map)


def _world(stage, mesh, index):
    prim = stage.GetPrimAtPath(mesh)
    p = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get()[index], dtype=np.float64)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0)).reshape(4, 4)
    return p @ m[:3, :3] + m[3, :3]


@pytest.mark.parametrize("which, face, teeth", [
    (PARTS, PARTS_FACE, (HAND_INCISOR["mesh"], HAND_INCISOR["point"])),
    (SINGLE, SINGLE_FACE, (SINGLE_FACE, HAND_INCISOR["point"] + TEETH_OFFSET)),
])
def test_when_ict_facekit_is_searched_then_every_landmark_is_within_2_mm_of_the_hand_pick(
        shared_data, which, face, teeth):
    stage, found = _found(ict_path(shared_data, which))
    hand = {n: (face, i) for n, i in HAND_LANDMARKS.items()}
    hand["upperIncisorEdge"] = teeth
    # tongueTip, found on the parts head's GumsTongue only, is tested in test_measure_tongue.py
    assert set(found.marks) - {"tongueTip"} == set(hand)
    assert ("tongueTip" in found.marks) == (which == PARTS)
    for name, (mesh, index) in hand.items():
        got = found.positions[name]
        want = _world(stage, mesh, index)
        error_mm = float(np.linalg.norm(got - want)) * 10.0
        assert error_mm <= 2.0, f"{name}: {error_mm:.2f} mm from the hand-picked point"
    # the lips are exactly the hand-picked inner contour; the corners sit on the seam's ends
    assert found.marks["upperLipCenter"] == (face, HAND_LANDMARKS["upperLipCenter"])
    assert found.marks["lowerLipCenter"] == (face, HAND_LANDMARKS["lowerLipCenter"])


def test_when_the_sample_head_is_searched_then_its_own_mouth_landmarks_are_found(repo_root):
    stage, found = _found(repo_root / "sample_stages/head/head.usdc", mapping=None)
    own = read_landmarks(stage.GetPrimAtPath("/Head/Geom/Face"))
    for name in ("upperLipCenter", "lowerLipCenter", "mouthCornerLeft", "mouthCornerRight",
                 "noseTip"):
        assert found.marks[name] == ("/Head/Geom/Face", own[name]), name
    assert found.marks["upperIncisorEdge"][0] == "/Head/Geom/UpperTeeth"


def test_when_landmarks_are_written_then_the_asset_is_untouched_and_the_layer_measures(
        shared_data, tmp_path, capsys):
    asset = ict_path(shared_data, PARTS)
    digest = hashlib.sha256(asset.read_bytes()).hexdigest()
    out = tmp_path / "heads" / "ict.landmarks.usda"
    assert cli(["head", "landmarks", str(asset), "--mapping", "arkit", "-o", str(out)]) == 0
    assert hashlib.sha256(asset.read_bytes()).hexdigest() == digest
    layer = Sdf.Layer.FindOrOpen(str(out))
    sub = list(layer.subLayerPaths)
    assert len(sub) == 1 and not sub[0].startswith("/")  # relative: the folder can move
    assert (out.parent / sub[0]).resolve() == asset.resolve()
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == 0.01
    stage = Usd.Stage.Open(str(out))
    assert read_landmarks(stage.GetPrimAtPath(PARTS_FACE)) == {
        **HAND_LANDMARKS, "mouthCornerLeft": 6423, "mouthCornerRight": 5918}
    picture = out.with_suffix(".png")
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and picture.stat().st_size > 20000
    printed = capsys.readouterr().out
    assert "upperIncisorEdge  /root/Armature/Teeth/Teeth point   1036" in printed
    # the layer is a head: generate over it and measure through UsdSkel
    assert cli(["generate", str(repo_root_input()), "-o", str(tmp_path / "s" / "shot.usda"),
                "--head", str(out), "--mapping", "arkit", "-q"]) == 0
    measured = measure_stage(tmp_path / "s" / "shot.usda")
    assert measured.rest["aperture_mm"] == pytest.approx(0.81, abs=0.05)
    assert measured.rest["lip_teeth_mm"] == pytest.approx(6.3, abs=0.2)


def test_when_the_shapes_move_nothing_then_landmarks_are_refused_and_nothing_written(
        shared_data, tmp_path, capsys):
    layer = Sdf.Layer.CreateNew(str(tmp_path / "flat.usda"))
    layer.subLayerPaths.append(str(ict_path(shared_data, PARTS)))
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    for prim in stage.GetPrimAtPath(PARTS_FACE).GetChildren():
        if prim.GetTypeName() == "BlendShape":
            n = len(prim.GetAttribute("offsets").Get())
            prim.GetAttribute("offsets").Set(Vt.Vec3fArray(n))
    layer.Save()
    with pytest.raises(StageError, match="moves the face mesh 0.00 mm at most"):
        _found(tmp_path / "flat.usda")
    out = tmp_path / "flat.landmarks.usda"
    assert cli(["head", "landmarks", str(tmp_path / "flat.usda"), "--mapping", "arkit",
                "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "its shapes move nothing" in err[0] and PARTS_FACE in err[0]
    assert not out.exists() and not out.with_suffix(".png").exists()


def test_when_the_head_is_not_usdskel_then_landmarks_say_what_a_head_is(tmp_path, capsys):
    stage = Usd.Stage.CreateNew(str(tmp_path / "mesh.usda"))
    UsdGeom.Mesh.Define(stage, "/Face").CreatePointsAttr([(0, 0, 0)])
    stage.Save()
    assert cli(["head", "landmarks", str(tmp_path / "mesh.usda"), "-o",
                str(tmp_path / "lm.usda")]) == 1
    err = capsys.readouterr().err
    assert "no SkelRoot found: a head is a UsdSkel SkelRoot" in err
    assert not (tmp_path / "lm.usda").exists()


def repo_root_input():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent / "sample_stages/shots/affluence/input.json"


def test_when_the_output_is_relative_to_another_folder_then_the_layer_still_finds_the_head(
        shared_data, tmp_path, monkeypatch):
    asset = ict_path(shared_data, PARTS)
    monkeypatch.chdir(tmp_path)
    assert cli(["head", "landmarks", str(asset), "--mapping", "arkit", "-o",
                "deep/down/lm.usda", "-q"]) == 0
    stage = Usd.Stage.Open(str(tmp_path / "deep/down/lm.usda"))
    assert read_landmarks(stage.GetPrimAtPath(PARTS_FACE))["chin"] == HAND_LANDMARKS["chin"]
