"""The sample head: UsdSkel structure, AU blendshapes that do what their descriptions say."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from diviseme.database import default_database
from diviseme.heads.asset import export_stage
from diviseme.heads.sample import build_head_stage

EXTRA = ["blinkLeft", "blinkRight", "browRaise", "browLower", "smile", "frown"]


@pytest.fixture(scope="module")
def head() -> Usd.Stage:
    stage, _ = build_head_stage()
    return stage


def _face(stage):
    return stage.GetPrimAtPath("/Head/Geom/Face")


def _landmarks(stage) -> dict[str, int]:
    face = _face(stage)
    names = face.GetAttribute("diviseme:landmarks:names").Get()
    indices = face.GetAttribute("diviseme:landmarks:indices").Get()
    return dict(zip(names, indices))


def _posed(stage, mesh="Face", **weights) -> np.ndarray:
    prim = stage.GetPrimAtPath(f"/Head/Geom/{mesh}")
    pts = np.array(prim.GetAttribute("points").Get(), dtype=np.float64)
    for name, w in weights.items():
        shape = prim.GetChild(name)
        idx = np.array(shape.GetAttribute("pointIndices").Get())
        pts[idx] += w * np.array(shape.GetAttribute("offsets").Get(), dtype=np.float64)
    return pts


def _mouth_mm(stage, pts) -> tuple[float, float]:
    lm = _landmarks(stage)
    aperture = np.linalg.norm(pts[lm["upperLipCenter"]] - pts[lm["lowerLipCenter"]]) * 10
    width = np.linalg.norm(pts[lm["mouthCornerLeft"]] - pts[lm["mouthCornerRight"]]) * 10
    return float(aperture), float(width)


def test_when_built_then_stage_metadata_follows_the_contract(head):
    assert UsdGeom.GetStageUpAxis(head) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(head) == pytest.approx(0.01)
    root = head.GetDefaultPrim()
    assert root.GetPath() == Sdf.Path("/Head") and root.IsA(UsdSkel.Root)
    assert Usd.ModelAPI(root).GetKind() == "component"
    lo, hi = UsdGeom.ModelAPI(root).GetExtentsHint()
    assert 22.0 < hi[1] - lo[1] < 40.0  # a real head and neck, in centimetres
    skel = UsdSkel.Skeleton(head.GetPrimAtPath("/Head/Skel"))
    joints = list(skel.GetJointsAttr().Get())
    assert joints[:4] == ["root", "root/neck", "root/neck/head", "root/neck/head/jaw"]
    assert len(skel.GetBindTransformsAttr().Get()) == len(skel.GetRestTransformsAttr().Get()) == 4
    assert not any(p.IsA(UsdSkel.Animation) for p in head.Traverse())


def test_when_built_then_every_part_is_bound_and_the_face_is_dense(head):
    for name in (
        "Face",
        "UpperTeeth",
        "LowerTeeth",
        "Tongue",
        "EyeLeft",
        "EyeRight",
        "MouthCavity",
    ):
        prim = head.GetPrimAtPath(f"/Head/Geom/{name}")
        assert prim.IsA(UsdGeom.Mesh), name
        assert UsdSkel.BindingAPI(prim).GetSkeletonRel().GetTargets() == [Sdf.Path("/Head/Skel")]
    face = UsdGeom.Mesh(_face(head))
    n = len(face.GetPointsAttr().Get())
    assert 5000 <= n <= 15000
    assert len(face.GetNormalsAttr().Get()) == n
    st = UsdGeom.PrimvarsAPI(face).GetPrimvar("st")
    assert st and len(st.Get()) == n
    assert max(face.GetFaceVertexIndicesAttr().Get()) == n - 1


def test_when_built_then_every_database_au_is_a_face_blendshape_with_the_api(head):
    face = _face(head)
    binding = UsdSkel.BindingAPI(face)
    names = list(binding.GetBlendShapesAttr().Get())
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    assert len(names) == len(targets)
    n = len(face.GetAttribute("points").Get())
    for name in default_database().au_names + EXTRA:
        assert name in names, name
        shape = head.GetPrimAtPath(targets[names.index(name)])
        assert shape.IsA(UsdSkel.BlendShape)
        assert "DivisemeActionUnitAPI" in shape.GetAppliedSchemas()
        assert shape.GetAttribute("diviseme:au:name").Get() == name
        offsets = np.array(shape.GetAttribute("offsets").Get())
        indices = np.array(shape.GetAttribute("pointIndices").Get())
        assert len(offsets) == len(indices) > 0
        assert np.isfinite(offsets).all()
        assert indices.min() >= 0 and indices.max() < n and len(set(indices)) == len(indices)
    db = {au.name: au for au in default_database().action_units}
    au9 = face.GetChild("au09_jawOpenWide")
    assert au9.GetAttribute("diviseme:au:index").Get() == db["au09_jawOpenWide"].index
    assert au9.GetAttribute("diviseme:au:group").Get() == "mouth"
    assert face.GetChild("blinkLeft").GetAttribute("diviseme:au:group").Get() == "eyes"


def test_when_built_then_lower_teeth_and_tongue_share_the_jaw_au_names(head):
    for part in ("LowerTeeth", "Tongue"):
        prim = head.GetPrimAtPath(f"/Head/Geom/{part}")
        names = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get()
        assert "au09_jawOpenWide" in names
        rest = _posed(head, part)
        drop = rest[:, 1].mean() - _posed(head, part, au09_jawOpenWide=1.0)[:, 1].mean()
        assert drop > 0.8  # cm: the lower teeth go down with the jaw


def test_landmarks_index_real_vertices_on_the_midline(head):
    lm = _landmarks(head)
    assert set(lm) >= {
        "upperLipCenter",
        "lowerLipCenter",
        "mouthCornerLeft",
        "mouthCornerRight",
        "chin",
        "noseTip",
    }
    pts = _posed(head)
    assert all(0 <= i < len(pts) for i in lm.values())
    for name in ("upperLipCenter", "lowerLipCenter", "chin", "noseTip"):
        assert abs(pts[lm[name], 0]) < 1e-3, name
    assert pts[lm["mouthCornerLeft"], 0] > 1.5 > -1.5 > pts[lm["mouthCornerRight"], 0]
    assert pts[lm["noseTip"], 2] > pts[lm["upperLipCenter"], 2] > pts[lm["chin"], 2] - 2.0


def test_when_rest_then_lips_are_parted_a_little(head):
    aperture, width = _mouth_mm(head, _posed(head))
    assert 0.5 < aperture < 6.0
    assert 40.0 < width < 60.0


def test_when_lips_pressed_then_the_inner_lips_meet(head):
    aperture, _ = _mouth_mm(head, _posed(head, au02_lipsPressed=1.0))
    assert aperture < 0.5
    aperture, _ = _mouth_mm(head, _posed(head, au12_lipsPressedRounded=1.0))
    assert aperture < 0.5


def test_when_jaw_open_wide_then_the_mouth_opens_more_than_a_centimetre(head):
    aperture, _ = _mouth_mm(head, _posed(head, au09_jawOpenWide=1.0))
    assert aperture > 10.0


def test_when_rounded_then_lips_protrude_and_the_mouth_narrows(head):
    lm = _landmarks(head)
    rest = _posed(head)
    _, rest_width = _mouth_mm(head, rest)
    for au in ("au07_roundedOpen", "au01_roundedTeethClose"):
        pts = _posed(head, **{au: 1.0})
        forward = min(pts[lm[k], 2] - rest[lm[k], 2] for k in ("upperLipCenter", "lowerLipCenter"))
        if au == "au07_roundedOpen":
            assert forward * 10 > 3.0
        assert _mouth_mm(head, pts)[1] < rest_width - 5.0, au


def test_when_spread_then_the_mouth_widens(head):
    _, rest_width = _mouth_mm(head, _posed(head))
    _, width = _mouth_mm(head, _posed(head, au10_spreadClose=1.0))
    assert width > rest_width + 3.0


def test_when_lower_lip_tucked_then_it_sits_behind_the_upper_lip(head):
    lm = _landmarks(head)
    rest = _posed(head)
    pts = _posed(head, au03_lowerLipTucked=1.0)
    lower, upper = pts[lm["lowerLipCenter"]], pts[lm["upperLipCenter"]]
    assert lower[2] < rest[lm["lowerLipCenter"], 2] - 0.3  # drawn back by more than 3 mm
    assert lower[2] < upper[2]


def test_when_blinking_then_the_lid_covers_the_eye(head):
    face = _face(head)
    shape = face.GetChild("blinkLeft")
    idx = np.array(shape.GetAttribute("pointIndices").Get())
    rest = _posed(head)[idx]
    closed = _posed(head, blinkLeft=1.0)[idx]
    centre = np.array(head.GetPrimAtPath("/Head/Geom/EyeLeft").GetAttribute("points").Get()).mean(0)
    radius = 1.2
    assert (np.linalg.norm(rest - centre, axis=1) < radius).any()  # open: skin tucked behind
    assert (np.linalg.norm(closed - centre, axis=1) > radius).all()  # closed: skin over it


@pytest.mark.slow
def test_numpy_blendshapes_agree_with_usdskel_bake_skinning(head):
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(head.GetRootLayer())
    stage = Usd.Stage.Open(layer)
    anim = UsdSkel.Animation.Define(stage, "/Head/Skel/Anim")
    names = ["au09_jawOpenWide", "au07_roundedOpen", "blinkLeft"]
    anim.CreateBlendShapesAttr(Vt.TokenArray(names))
    anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray([0.7, 0.4, 1.0]), 1.0)
    UsdSkel.BindingAPI(stage.GetPrimAtPath("/Head/Skel")).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()]
    )
    expected = {
        m: _posed(head, m, **dict(zip(names, [0.7, 0.4, 1.0])))
        if m == "Face"
        else _posed(head, m, au09_jawOpenWide=0.7, au07_roundedOpen=0.4)
        for m in ("Face", "LowerTeeth")
    }
    assert UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(1.0, 1.0))
    for mesh, want in expected.items():
        got = np.array(stage.GetPrimAtPath(f"/Head/Geom/{mesh}").GetAttribute("points").Get(1.0))
        assert np.abs(got - want).max() < 1e-4, mesh


def test_the_procedural_test_head_is_written_the_same_twice(head, tmp_path):
    first = export_stage(head, tmp_path / "a" / "head.usda").read_bytes()
    again, _ = build_head_stage()
    assert export_stage(again, tmp_path / "b" / "head.usda").read_bytes() == first
