"""The bundled sample head, built from ICT-FaceKit: reproducible, closed, textured, speaking."""

from __future__ import annotations

import numpy as np
import pytest
from ict_heads import ICT, ict_path
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdSkel

from diviseme.console import main as cli
from diviseme.database import default_database
from diviseme.measure.skinning import SkelPoser

LIVING = ["blinkLeft", "blinkRight", "browRaise", "browLower", "smile", "frown"]
MESHES = ["Face", "UpperTeeth", "LowerTeeth", "GumsTongue", "EyeLeft", "EyeRight",
          "IrisLeft", "IrisRight"]


@pytest.fixture(scope="module")
def committed(repo_root):
    return repo_root / "sample_stages" / "head"


@pytest.fixture(scope="module")
def head(committed) -> Usd.Stage:
    return Usd.Stage.Open(str(committed / "head.usdc"))


def _border_edges(mesh: UsdGeom.Mesh) -> int:
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    starts = np.cumsum(counts) - counts
    nxt = np.arange(len(idx)) + 1
    nxt[np.cumsum(counts) - 1] = starts
    _, n = np.unique(np.sort(np.stack([idx, idx[nxt]], 1), 1), axis=0, return_counts=True)
    return int((n == 1).sum())


def _specs(layer: Sdf.Layer) -> dict:
    out = {}

    def visit(path):
        spec = layer.GetObjectAtPath(path)
        if isinstance(spec, Sdf.AttributeSpec):
            out[str(path)] = spec.default
        elif isinstance(spec, Sdf.RelationshipSpec):
            out[str(path)] = list(spec.targetPathList.explicitItems)
        elif isinstance(spec, Sdf.PrimSpec):
            out[str(path)] = (
                spec.typeName,
                list(spec.GetInfo("apiSchemas").prependedItems)
                if spec.HasInfo("apiSchemas")
                else [],
            )

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return out


def _same_within_rounding(fresh, committed) -> None:
    """Equal layers: the same prims and properties, numbers within 0.02 mm (a different libm
    may flip a last digit)."""
    a, b = _specs(Sdf.Layer.FindOrOpen(str(fresh))), _specs(Sdf.Layer.FindOrOpen(str(committed)))
    assert sorted(a) == sorted(b), "prims or properties changed: rebuild the sample head"
    for key, value in a.items():
        try:
            x, y = np.asarray(value, dtype=np.float64), np.asarray(b[key], dtype=np.float64)
        except (TypeError, ValueError):
            assert value == b[key], key
            continue
        assert x.shape == y.shape and np.allclose(x, y, atol=2e-3), key


def test_when_the_head_is_rebuilt_from_ict_then_it_equals_the_committed_one(
        shared_data, committed, tmp_path):
    ict = ict_path(shared_data, ICT / "ict-arkit-parts.usdc").parent
    assert cli(["head", "--from-ict", str(ict), "-o", str(tmp_path / "head.usdc"), "-q"]) == 0
    built = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert [str(p) for p in built] == ["LICENSE.ICT-FaceKit.txt", "head.usdc",
                                       "textures/ict_iris.png", "textures/ict_mouth.jpg",
                                       "textures/ict_skin.jpg"]
    if (tmp_path / "head.usdc").read_bytes() != (committed / "head.usdc").read_bytes():
        _same_within_rounding(tmp_path / "head.usdc", committed / "head.usdc")
    for rel in built[:1] + built[2:]:
        assert (tmp_path / rel).read_bytes() == (committed / rel).read_bytes(), rel


def test_when_ict_is_not_in_the_folder_then_one_line_names_it_and_nothing_is_written(
        tmp_path, capsys):
    out = tmp_path / "out" / "head.usda"
    assert cli(["head", "--from-ict", str(tmp_path), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ict-arkit-parts.usdc" in err[0] and str(tmp_path) in err[0]
    assert not out.parent.exists()


def test_when_committed_then_the_licence_sits_beside_the_head_and_in_the_wheel(
        committed, repo_root):
    text = (committed / "LICENSE.ICT-FaceKit.txt").read_text()
    assert text.startswith("MIT License") and "USC Institute for Creative Technologies" in text
    spec = (repo_root / "pyproject.toml").read_text()
    assert '"LICENSE.ICT-FaceKit.txt"' in spec and '"textures/*.jpg"' in spec
    size = sum(p.stat().st_size for p in committed.rglob("*") if p.is_file())
    assert size < 15e6


def test_when_opened_then_each_mesh_has_its_own_preview_surface_and_textures_resolve(head,
                                                                                    committed):
    for name in MESHES:
        prim = head.GetPrimAtPath(f"/Head/Geom/{name}")
        assert prim.IsA(UsdGeom.Mesh), name
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        shader = material.ComputeSurfaceSource()[0]
        assert shader.GetIdAttr().Get() == "UsdPreviewSurface", name
    textures = [p for p in head.Traverse() if p.GetAttribute("info:id").Get() == "UsdUVTexture"]
    assert len(textures) == 3
    for tex in textures:
        asset = tex.GetAttribute("inputs:file").Get()
        assert (committed / asset.path).is_file(), asset.path
    face = UsdGeom.Mesh(head.GetPrimAtPath("/Head/Geom/Face"))
    st = UsdGeom.PrimvarsAPI(face).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying
    values = np.asarray(st.ComputeFlattened())
    assert 0.0 <= values.min() and values.max() <= 1.0  # ICT's tiles 0..2 in one atlas


def test_when_opened_then_the_skin_is_closed_and_only_the_aus_and_living_shapes_remain(head):
    face = UsdGeom.Mesh(head.GetPrimAtPath("/Head/Geom/Face"))
    assert _border_edges(face) == 0  # the neck's open bottom is capped
    names = list(UsdSkel.BindingAPI(face.GetPrim()).GetBlendShapesAttr().Get())
    assert names == default_database().au_names + ["smile", "frown", "browRaise", "browLower",
                                                   "blinkLeft", "blinkRight"]
    assert not [p for p in head.Traverse() if p.GetName().startswith(("jaw", "mouth", "eye"))]
    teeth = {n: len(head.GetPrimAtPath(f"/Head/Geom/{n}").GetAttribute("points").Get())
             for n in ("UpperTeeth", "LowerTeeth")}
    assert teeth["UpperTeeth"] + teeth["LowerTeeth"] == 4412  # ICT's 32 teeth, in two rows
    lower = UsdSkel.BindingAPI(head.GetPrimAtPath("/Head/Geom/LowerTeeth")).GetBlendShapesAttr()
    assert "au09_jawOpenWide" in lower.Get()
    assert not UsdSkel.BindingAPI(head.GetPrimAtPath("/Head/Geom/UpperTeeth")
                                  ).GetBlendShapesAttr().HasAuthoredValue()


def test_when_the_head_nods_then_the_neck_bends_and_the_skull_turns_whole(committed, tmp_path):
    from pxr import Gf, Vt

    layer = Sdf.Layer.CreateNew(str(tmp_path / "nod.usda"))
    layer.subLayerPaths.append(str(committed / "head.usdc"))
    stage = Usd.Stage.Open(layer)
    anim = UsdSkel.Animation.Define(stage, "/Head/Nod")
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Head/Skel"))
    joints = skel.GetJointsAttr().Get()
    rest = skel.GetRestTransformsAttr().Get()
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(m.ExtractTranslation()) for m in rest]))
    rot = [Gf.Quatf(1)] * len(joints)
    rot[2] = Gf.Quatf(Gf.Rotation(Gf.Vec3d(1, 0, 0), 10).GetQuat())  # the head joint
    anim.CreateRotationsAttr(Vt.QuatfArray(rot))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1)] * len(joints)))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [anim.GetPath()])
    poser = SkelPoser(stage)
    face = "/Head/Geom/Face"
    moved = np.linalg.norm(poser.world_points(face, Usd.TimeCode(0))
                           - np.asarray(stage.GetPrimAtPath(face).GetAttribute("points").Get()),
                           axis=1)
    pts = np.asarray(stage.GetPrimAtPath(face).GetAttribute("points").Get())
    nose = np.argmax(pts[:, 2])
    assert moved[nose] > 1.0  # cm: the face turns with the head
    assert moved[pts[:, 1] < -17.5].max() < 0.05  # the base of the neck stays on the body


def test_when_the_sample_head_speaks_then_bilabials_close_and_open_vowels_open(tmp_path,
                                                                             repo_root):
    from diviseme.measure.check import judge
    from diviseme.measure.mouth import measure_stage

    shot = tmp_path / "shot.usda"
    source = repo_root / "sample_stages/shots/all-visemes/input.json"
    assert cli(["generate", str(source), "-o", str(shot), "-q"]) == 0
    judged = judge(measure_stage(shot))
    bilabial = [j for j in judged if j.class_name == "bilabial"]
    opened = [j for j in judged if j.class_name == "open"]
    assert bilabial and all(j.ok for j in bilabial)
    assert opened and all(j.ok for j in opened)
    assert max(j.value for j in bilabial) <= 1.0 and min(j.value for j in opened) >= 8.0
