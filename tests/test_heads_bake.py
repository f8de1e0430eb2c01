"""Baking a mapping into a head: the baked AUs move the head exactly as the mapping did."""

from __future__ import annotations

import numpy as np
import pytest
from ict_heads import PARTS, PARTS_FACE, PARTS_TEETH, PARTS_TONGUE, ict_path, marked_head
from pxr import Sdf, Usd, UsdSkel

from diviseme.console import main as cli
from diviseme.database import default_database
from diviseme.generator import generate
from diviseme.measure.mouth import measure_stage
from diviseme.usd import schema
from diviseme.usd.shot import write_shot
from diviseme.usd.validate.head import check_head
from diviseme.utterance import Utterance

PAMA = [("_", 0.2), ("p", 0.1), ("A:", 0.24), ("f", 0.1), ("u:", 0.24), ("m", 0.1),
        ("i:", 0.24), ("_", 0.2)]


@pytest.fixture(scope="module")
def heads(tmp_path_factory, shared_data):
    folder = tmp_path_factory.mktemp("bake")
    marked = marked_head(ict_path(shared_data, PARTS), folder / "ict.usda", incisor=True)
    baked, flat = folder / "ict.aus.usda", folder / "ict-aus.usdc"
    assert cli(["head", "bake", str(marked), "--mapping", "arkit", "-o", str(baked), "-q"]) == 0
    assert cli(["head", "bake", str(marked), "--mapping", "arkit", "-o", str(flat), "--flatten",
                "-q"]) == 0
    return folder, marked, baked, flat


def test_when_the_baked_head_speaks_without_a_mapping_then_it_measures_as_the_mapped_one(
        heads):
    folder, marked, baked, _ = heads
    tracks = generate(Utterance.from_items(PAMA))
    mapped = write_shot(tracks, folder / "mapped" / "shot.usda", head=marked, mapping="arkit")
    own = write_shot(tracks, folder / "baked" / "shot.usda", head=baked)
    assert own.mapping == "DivisemeActionUnitAPI, baked from mapping arkit"
    a, b = measure_stage(mapped.shot), measure_stage(own.shot)
    for key in ("aperture_mm", "width_mm", "protrusion_mm", "lip_teeth_mm"):
        np.testing.assert_allclose(b.column(key), a.column(key), atol=1e-3)
    assert a.column("aperture_mm").max() > 8.0  # the comparison is of a moving mouth


def test_when_baked_then_teeth_and_tongue_carry_the_jaw_aus_with_the_api(heads):
    _, _, baked, _ = heads
    stage = Usd.Stage.Open(str(baked))
    for mesh in (PARTS_FACE, PARTS_TEETH, PARTS_TONGUE):
        tokens = list(UsdSkel.BindingAPI(stage.GetPrimAtPath(mesh)).GetBlendShapesAttr().Get())
        assert "au09_jawOpenWide" in tokens, mesh
        unit = schema.read_action_unit(stage.GetPrimAtPath(f"{mesh}/au09_jawOpenWide"))
        assert (unit.name, unit.index, unit.group) == ("au09_jawOpenWide", 9, "mouth")
    face = list(UsdSkel.BindingAPI(stage.GetPrimAtPath(PARTS_FACE)).GetBlendShapesAttr().Get())
    assert {"blinkLeft", "browRaise", "smile", "frown"} <= set(face)
    assert "jawOpen" in face  # the asset's own shapes stay
    assert "blinkLeft" not in list(UsdSkel.BindingAPI(stage.GetPrimAtPath(PARTS_TEETH))
                                   .GetBlendShapesAttr().Get())  # blinks do not move teeth


def test_when_flattened_then_one_asset_with_no_sublayers_checks_clean(heads):
    _, _, _, flat = heads
    layer = Sdf.Layer.FindOrOpen(str(flat))
    assert list(layer.subLayerPaths) == []
    assert check_head(Usd.Stage.Open(str(flat))) == []


def test_when_the_head_already_names_its_shapes_as_aus_then_baking_is_refused(repo_root,
                                                                             tmp_path, capsys):
    out = tmp_path / "b.usda"
    mapping = tmp_path / "m.json"
    mapping.write_text('{"schema": "diviseme.Mapping.1", "name": "m", "action_units": {'
                       + ", ".join(f'"{au}": {{"shapes": {{"{au}": 1.0}}}}'
                                   for au in default_database().au_names) + "}}")
    assert cli(["head", "bake", str(repo_root / "sample_stages/head/head.usdc"), "--mapping",
                str(mapping), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs no baking" in err[0] and not out.exists()


def _skeleton(stage):
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    return (skel.GetPath(), list(skel.GetJointsAttr().Get()),
            np.array(skel.GetBindTransformsAttr().Get()), np.array(skel.GetRestTransformsAttr().Get()))


def _looks(stage) -> dict[str, str]:
    """Every prim with a material bound -> the material's path."""
    from pxr import UsdShade

    return {str(p.GetPath()): str(UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial()[0]
                                  .GetPath())
            for p in stage.Traverse() if p.HasAPI(UsdShade.MaterialBindingAPI)}


@pytest.mark.parametrize("which", ["layer", "flattened"])
def test_when_baked_then_joints_bind_transforms_materials_and_points_are_the_heads_own(
        heads, which):
    from pxr import UsdGeom

    _, marked, baked, flat = heads
    before, after = Usd.Stage.Open(str(marked)), Usd.Stage.Open(str(baked if which == "layer"
                                                                      else flat))
    (path_a, joints_a, bind_a, rest_a), (path_b, joints_b, bind_b, rest_b) = \
        _skeleton(before), _skeleton(after)
    assert (path_b, joints_b) == (path_a, joints_a)
    assert joints_b == ["root", "root/neck", "root/neck/head", "root/neck/head/jaw"]
    np.testing.assert_array_equal(bind_b, bind_a)
    np.testing.assert_array_equal(rest_b, rest_a)
    assert abs(bind_b[2][3][1] - bind_a[2][3][1]) == 0 and bind_a[2][3][1] != 0  # head joint up
    looks = _looks(after)
    assert looks == _looks(before)
    assert looks[PARTS_FACE] == "/root/_materials/M_Face" and len(looks) == 17
    for mesh in (PARTS_FACE, PARTS_TEETH, PARTS_TONGUE):
        a = np.array(UsdGeom.Mesh(before.GetPrimAtPath(mesh)).GetPointsAttr().Get())
        b = np.array(UsdGeom.Mesh(after.GetPrimAtPath(mesh)).GetPointsAttr().Get())
        np.testing.assert_array_equal(b, a)
        indices = UsdSkel.BindingAPI(after.GetPrimAtPath(mesh)).GetJointIndicesAttr().Get()
        assert list(indices) == list(UsdSkel.BindingAPI(before.GetPrimAtPath(mesh))
                                     .GetJointIndicesAttr().Get())


def test_when_baked_then_the_head_keeps_its_mappings_name_and_joint_names(heads):
    from diviseme.usd.baked_mapping import baked_from
    from diviseme.usd.mapping import load_mapping

    _, _, baked, flat = heads
    arkit = load_mapping("arkit", default_database().au_names)
    for path in (baked, flat):
        stage = Usd.Stage.Open(str(path))
        name, joints = baked_from(stage.GetPrimAtPath("/root/Armature"))
        assert name == "arkit" and joints == arkit.joints
        assert "mixamorig:Head" in joints["root/neck/head"]


def test_when_a_baked_heads_joints_have_a_riggers_names_then_its_shot_moves_them_as_mapped(
        heads, tmp_path):
    from diviseme.motion.combine import animate

    folder, marked, _, _ = heads
    # the same head with the joints named as a Blender rig names them (Neck, Head)
    renamed = tmp_path / "rig.usda"
    layer = Sdf.Layer.CreateNew(str(renamed))
    layer.subLayerPaths.append(str(marked))
    for key in ("upAxis", "metersPerUnit", "defaultPrim"):
        source = Sdf.Layer.FindOrOpen(str(marked))
        if source.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    stage = Usd.Stage.Open(layer)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/root/Armature/Armature"))
    skel.GetJointsAttr().Set(["root", "root/Neck", "root/Neck/Head", "root/Neck/Head/jaw"])
    layer.Save()
    baked = tmp_path / "rig-aus.usdc"
    assert cli(["head", "bake", str(renamed), "--mapping", "arkit", "-o", str(baked),
                "--flatten", "-q"]) == 0
    tracks = animate(generate(Utterance.from_items(PAMA)), seed=3)
    mapped = write_shot(tracks, tmp_path / "mapped" / "shot.usda", head=renamed,
                        mapping="arkit", camera=False)
    own = write_shot(tracks, tmp_path / "own" / "shot.usda", head=baked, camera=False)
    assert own.mapping == "DivisemeActionUnitAPI, baked from mapping arkit"
    assert own.warnings == mapped.warnings == ()
    stages = [Usd.Stage.Open(str(p.shot)) for p in (mapped, own)]
    anims = [UsdSkel.Animation(s.GetPrimAtPath("/World/root/Armature/Armature/SpeechAnim"))
             for s in stages]
    assert list(anims[1].GetJointsAttr().Get()) == ["root/Neck", "root/Neck/Head"]
    assert list(anims[1].GetJointsAttr().Get()) == list(anims[0].GetJointsAttr().Get())
    frame = tracks.start_frame + int(np.argmax(np.linalg.norm(tracks.joints.angles, axis=1)))
    a, b = (np.array(x.GetRotationsAttr().Get(frame)) for x in anims)
    np.testing.assert_array_equal(b, a)
    assert abs(b[1][3]) < 1 - 1e-6  # (x, y, z, w): the head does turn at that frame
