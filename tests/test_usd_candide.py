"""CANDIDE-3 (shared data) as a UsdSkel head: units as blendshapes, the mapped AUs work."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from diviseme.console.head import main as head_main
from diviseme.database import default_database
from diviseme.errors import InputError
from diviseme.heads.candide import candide_stage, read_wfm


@pytest.fixture(scope="module")
def wfm(shared_data):
    path = shared_data / "candide" / "candide3.wfm"
    if not path.is_file():
        pytest.skip(f"CANDIDE-3 model not found at {path}")
    return path


@pytest.fixture(scope="module")
def candide(wfm) -> Usd.Stage:
    return candide_stage(read_wfm(wfm), shape_units=True)


def _posed(stage, **weights):
    face = stage.GetPrimAtPath("/Head/Geom/Face")
    pts = np.array(face.GetAttribute("points").Get(), dtype=np.float64)
    for name, w in weights.items():
        shape = face.GetChild(name)
        idx = np.array(shape.GetAttribute("pointIndices").Get())
        pts[idx] += w * np.array(shape.GetAttribute("offsets").Get(), dtype=np.float64)
    return pts


def _aperture_mm(stage, pts) -> float:
    face = stage.GetPrimAtPath("/Head/Geom/Face")
    lm = dict(
        zip(
            face.GetAttribute("diviseme:landmarks:names").Get(),
            face.GetAttribute("diviseme:landmarks:indices").Get(),
        )
    )
    return float(np.linalg.norm(pts[lm["upperLipCenter"]] - pts[lm["lowerLipCenter"]]) * 10)


def test_when_reading_candide3_then_mesh_and_units_are_complete(wfm):
    model = read_wfm(wfm)
    assert model.vertices.shape == (113, 3)
    assert model.triangles.shape == (184, 3)
    assert len(model.animation_units) == 65
    assert len(model.shape_units) == 14
    jaw = next(u for u in model.animation_units if u.label.startswith("AUV11"))
    assert len(jaw.indices) == 12 and jaw.deltas[0, 1] == pytest.approx(-0.26)


def test_when_converted_then_it_is_a_skel_head_in_centimetres(candide):
    assert UsdGeom.GetStageUpAxis(candide) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(candide) == pytest.approx(0.01)
    root = candide.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root) and Usd.ModelAPI(root).GetKind() == "component"
    joints = UsdSkel.Skeleton(candide.GetPrimAtPath("/Head/Skel")).GetJointsAttr().Get()
    assert list(joints) == ["root", "root/neck", "root/neck/head", "root/neck/head/jaw"]
    pts = _posed(candide)
    assert len(pts) == 113
    assert 15.0 < np.ptp(pts[:, 1]) < 22.0  # forehead to chin, a real face
    face = candide.GetPrimAtPath("/Head/Geom/Face")
    lm = dict(
        zip(
            face.GetAttribute("diviseme:landmarks:names").Get(),
            face.GetAttribute("diviseme:landmarks:indices").Get(),
        )
    )
    assert pts[lm["noseTip"], 2] == pytest.approx(pts[:, 2].max())  # facing +Z
    assert pts[lm["mouthCornerLeft"], 0] > 0 > pts[lm["mouthCornerRight"], 0]


def test_when_converted_then_units_are_blendshapes_with_valid_names(candide):
    face = candide.GetPrimAtPath("/Head/Geom/Face")
    names = list(UsdSkel.BindingAPI(face).GetBlendShapesAttr().Get())
    assert len(names) == 13 + 65 + 14
    assert all(Sdf.Path.IsValidIdentifier(n) for n in names)
    for n in (
        "auv11_jawDrop",
        "auv09_lipPresser",
        "fap03_open_jaw",
        "fap17_push_t_lip",
        "su00_headHeight",
        *default_database().au_names,
    ):
        assert n in names, n
        assert "DivisemeActionUnitAPI" in face.GetChild(n).GetAppliedSchemas()
    desc = face.GetChild("auv11_jawDrop").GetAttribute("diviseme:au:description").Get()
    assert "Jaw drop (AU26/27)" in desc


def test_when_mapped_p_then_lips_close_and_mapped_open_vowel_opens_them(candide):
    assert _aperture_mm(candide, _posed(candide, au02_lipsPressed=1.0)) < 0.5
    assert _aperture_mm(candide, _posed(candide, au12_lipsPressedRounded=1.0)) < 0.5
    assert _aperture_mm(candide, _posed(candide, au09_jawOpenWide=1.0)) > 10.0


def test_when_mapping_is_not_baked_then_only_candide_units_are_there(wfm):
    stage = candide_stage(read_wfm(wfm), bake_mapping=False)
    names = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Head/Geom/Face")).GetBlendShapesAttr().Get()
    assert len(names) == 65 and "au02_lipsPressed" not in names


def test_when_the_file_is_truncated_then_the_error_names_the_line(tmp_path):
    bad = tmp_path / "broken.wfm"
    bad.write_text("# VERTEX LIST:\n3\n0 0 0\n1 0 x\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"broken\.wfm:4"):
        read_wfm(bad)


def test_when_the_cli_gets_a_missing_file_then_one_line_and_no_output(tmp_path, capsys):
    out = tmp_path / "candide.usda"
    assert head_main(["--from-candide", str(tmp_path / "nope.wfm"), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("diviseme head: error:")
    assert not out.exists()


def test_when_the_cli_converts_then_the_file_opens(wfm, tmp_path):
    out = tmp_path / "candide.usda"
    assert head_main(["--from-candide", str(wfm), "-o", str(out), "--quiet"]) == 0
    stage = Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath("/Head/Geom/Face/au09_jawOpenWide").IsA(UsdSkel.BlendShape)
