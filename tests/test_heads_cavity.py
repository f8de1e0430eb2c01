"""The mouth's cavity: baked from the geometry by rays, dark with depth inside, 1 on the face."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from diviseme.console import main as cli
from diviseme.database import default_database
from diviseme.heads.cavity import PRIMVAR, bake_cavity, read_cavity
from diviseme.usd.binding import bind_head
from diviseme.usd.schema import read_landmarks

REPO = Path(__file__).resolve().parent.parent
SAMPLE_HEAD = REPO / "sample_stages" / "head" / "head.usdc"
MOUTH_MESHES = ("/Head/Geom/Face", "/Head/Geom/GumsTongue", "/Head/Geom/UpperTeeth",
                "/Head/Geom/LowerTeeth")


def _cavities(stage) -> dict[str, np.ndarray]:
    out = {}
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            values = read_cavity(prim, len(UsdGeom.Mesh(prim).GetPointsAttr().Get()))
            if values is not None:
                out[str(prim.GetPath())] = values
    return out


def _depth_behind_lips(stage, paths, face_path="/Head/Geom/Face") -> dict[str, np.ndarray]:
    """Each point's distance behind the upper lip's centre along the face's forward axis,
    in mouth widths (world points at rest, posed by UsdSkel; Y up)."""
    from diviseme.heads.calibrate import pose_points

    face = stage.GetPrimAtPath(face_path)
    marks = read_landmarks(face)
    points = pose_points(stage, face, [{}])[0]
    lip = points[marks["upperLipCenter"]]
    width = np.linalg.norm(points[marks["mouthCornerLeft"]] - points[marks["mouthCornerRight"]])
    forward = lip - points.mean(axis=0)
    forward[1] = 0.0
    forward /= np.linalg.norm(forward)
    out = {}
    for path in paths:
        p = pose_points(stage, stage.GetPrimAtPath(path), [{}])[0]
        out[path] = ((lip - p) @ forward) / width
    return out


def _assert_dark_with_depth(stage, cavity: dict[str, np.ndarray],
                            face_path: str = "/Head/Geom/Face") -> None:
    """Teeth, tongue and the mouth's walls (the meshes beside the face) darken with depth:
    their lightest tenth just behind the lips is far lighter than deep in the mouth."""
    paths = [p for p in cavity if p != face_path and np.any(cavity[p] < 0.99)]
    depth = _depth_behind_lips(stage, paths, face_path)
    shaded = np.concatenate([cavity[p][cavity[p] < 0.99] for p in paths])
    deep = np.concatenate([depth[p][cavity[p] < 0.99] for p in paths])
    front = shaded[(deep > 0.05) & (deep < 0.25)]
    back = shaded[deep > 0.5]
    assert len(front) > 20 and len(back) > 20, (len(front), len(back))
    lit_front, lit_back = np.percentile(front, 90), np.percentile(back, 90)
    assert lit_back < 0.3, lit_back
    assert lit_front > 2 * lit_back + 0.05, (lit_front, lit_back)


def test_when_the_sample_head_is_read_then_its_mouth_darkens_with_depth_and_its_face_does_not():
    stage = Usd.Stage.Open(str(SAMPLE_HEAD))
    cavity = _cavities(stage)
    assert set(MOUTH_MESHES) <= set(cavity)
    for path, values in cavity.items():
        assert values.min() >= 0.0 and values.max() <= 1.0, path
    face = cavity["/Head/Geom/Face"]
    marks = read_landmarks(stage.GetPrimAtPath("/Head/Geom/Face"))
    assert face[marks["noseTip"]] == 1.0 and face[marks["chin"]] == 1.0
    assert np.mean(face < 0.99) < 0.25  # the face outside the mouth is left as it is
    for eye in ("/Head/Geom/EyeLeft", "/Head/Geom/EyeRight"):
        assert eye not in cavity or np.all(cavity[eye] == 1.0)
    assert np.median(cavity["/Head/Geom/GumsTongue"]) < 0.2
    _assert_dark_with_depth(stage, cavity)


@pytest.fixture(scope="module")
def procedural(tmp_path_factory):
    """The procedural test head and its cavity layer, written by the commands."""
    folder = tmp_path_factory.mktemp("cavity")
    head = folder / "head.usda"
    assert cli(["head", "-o", str(head), "-q"]) == 0
    before = head.read_bytes()
    out = folder / "head.cavity.usda"
    assert cli(["head", "cavity", str(head), "-o", str(out), "-q"]) == 0
    return head, out, before


def test_when_a_head_is_baked_then_the_layer_holds_the_cavity_and_the_asset_is_untouched(
        procedural):
    head, out, before = procedural
    assert head.read_bytes() == before
    assert not _cavities(Usd.Stage.Open(str(head)))
    stage = Usd.Stage.Open(str(out))
    cavity = _cavities(stage)
    prim = stage.GetPrimAtPath("/Head/Geom/Face")
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(PRIMVAR)
    assert primvar.GetInterpolation() == UsdGeom.Tokens.vertex
    assert {"/Head/Geom/Face", "/Head/Geom/Tongue", "/Head/Geom/UpperTeeth"} <= set(cavity)
    assert np.median(cavity["/Head/Geom/Tongue"]) < 0.3
    marks = read_landmarks(prim)
    assert cavity["/Head/Geom/Face"][marks["noseTip"]] == 1.0
    _assert_dark_with_depth(stage, cavity)


def test_when_a_head_is_baked_twice_then_the_cavity_is_the_same(procedural):
    head, out, _ = procedural
    stage = Usd.Stage.Open(str(head))
    binding, shape_map = bind_head(head, default_database().au_names, stage=stage)
    again = bake_cavity(stage, binding, shape_map).values
    written = _cavities(Usd.Stage.Open(str(out)))
    assert set(again) == set(written)
    for path, values in again.items():
        assert np.abs(np.round(values, 3) - written[path]).max() < 1e-6, path


def test_when_the_head_has_no_landmarks_then_the_cavity_is_refused_in_one_line(
        procedural, tmp_path, capsys):
    from pxr import Sdf

    head, _, _ = procedural
    layer = Sdf.Layer.CreateNew(str(tmp_path / "bare.usda"))
    layer.subLayerPaths.append(str(head))
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    stage.GetPrimAtPath("/Head/Geom/Face").RemoveAPI("DivisemeFaceLandmarksAPI")
    layer.Save()
    out = tmp_path / "bare.cavity.usda"
    assert cli(["head", "cavity", str(tmp_path / "bare.usda"), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("diviseme head cavity: error: ")
    assert "DivisemeFaceLandmarksAPI" in err[0] and "/Head/Geom/Face" in err[0]
    assert not out.exists()
    assert cli(["head", "cavity", str(head), "-o", str(tmp_path / "cavity.json")]) == 1
    assert "-o must end in" in capsys.readouterr().err
    assert not (tmp_path / "cavity.json").exists()


@pytest.mark.slow
def test_the_sample_heads_cavity_is_the_bake_of_its_geometry():
    """The committed head's primvar is what `diviseme head cavity` gives it now: a change to
    its shapes or landmarks without a new bake fails here (rebuild it with diviseme head
    --from-ict, or bake it with diviseme head cavity)."""
    stage = Usd.Stage.Open(str(SAMPLE_HEAD))
    binding, shape_map = bind_head(SAMPLE_HEAD, default_database().au_names, stage=stage)
    fresh = bake_cavity(stage, binding, shape_map).values
    committed = _cavities(stage)
    assert set(fresh) == set(committed)
    for path, values in fresh.items():
        assert np.abs(np.round(values, 3) - committed[path]).max() < 1e-6, path


@pytest.mark.slow
def test_when_a_studios_head_is_baked_through_its_mapping_then_its_mouth_darkens_too(
        shared_data, tmp_path):
    """ICT-FaceKit's five-mesh Blender export, ARKit-named: landmarks, then the cavity
    through the arkit mapping, as a studio would run them."""
    from ict_heads import PARTS, PARTS_FACE, PARTS_TONGUE, ict_path

    head = ict_path(shared_data, PARTS)
    landmarks, out = tmp_path / "ict.landmarks.usda", tmp_path / "ict.cavity.usda"
    assert cli(["head", "landmarks", str(head), "--mapping", "arkit", "-o", str(landmarks),
                "-q"]) == 0
    assert cli(["head", "cavity", str(landmarks), "--mapping", "arkit", "-o", str(out),
                "-q"]) == 0
    stage = Usd.Stage.Open(str(out))
    cavity = _cavities(stage)
    assert PARTS_FACE in cavity and PARTS_TONGUE in cavity
    marks = read_landmarks(stage.GetPrimAtPath(PARTS_FACE))
    assert cavity[PARTS_FACE][marks["noseTip"]] == 1.0
    assert np.mean(cavity[PARTS_FACE] < 0.99) < 0.3
    assert np.median(cavity[PARTS_TONGUE]) < 0.2
    _assert_dark_with_depth(stage, cavity, PARTS_FACE)
