"""Broken heads and shots that do not compose: each caught by its validator and refused by the commands."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from pxr import Gf, Sdf, Usd, UsdSkel, UsdValidation, Vt

from diviseme.console import main as cli
from diviseme.usd.validate import rules

ROOT = Path(__file__).resolve().parents[1]
HEAD = ROOT / "sample_stages" / "head" / "head.usdc"
LINE = ROOT / "sample_stages" / "shots" / "affluence" / "input.json"
FACE = "/Head/Geom/Face"
SHOT_FACE = "/World" + FACE  # where the shot places the head


def over_head(path: Path) -> Path:
    """A layer over the sample head, in which a test breaks one thing."""
    layer = Sdf.Layer.CreateNew(str(path))
    layer.subLayerPaths.append(str(HEAD))
    source = Sdf.Layer.FindOrOpen(str(HEAD))
    for key in ("metersPerUnit", "upAxis", "defaultPrim"):
        layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    layer.Save()
    return path


def index_past_the_skeleton(stage):
    """The face's first influence names joint 4 of a skeleton of 4 (0..3)."""
    attr = stage.GetPrimAtPath(FACE).GetAttribute("primvars:skel:jointIndices")
    indices = list(attr.Get())
    indices[0] = len(UsdSkel.Skeleton(stage.GetPrimAtPath("/Head/Skel")).GetJointsAttr().Get())
    attr.Set(Vt.IntArray(indices))


def face_targets(stage):
    return stage.GetPrimAtPath(FACE).GetRelationship("skel:blendShapeTargets").GetTargets()


def deactivate_two_shapes(stage):
    for target in face_targets(stage)[:2]:
        stage.GetPrimAtPath(target).SetActive(False)


def nan_point(stage):
    attr = stage.GetPrimAtPath(FACE).GetAttribute("points")
    points = list(attr.Get())
    points[5] = Gf.Vec3f(float("nan"), 0, 0)
    attr.Set(Vt.Vec3fArray(points))


def inf_offset(stage):
    attr = stage.GetPrimAtPath(face_targets(stage)[0]).GetAttribute("offsets")
    offsets = list(attr.Get())
    offsets[0] = Gf.Vec3f(float("inf"), 0, 0)
    attr.Set(Vt.Vec3fArray(offsets))


def unlist_shapes(stage):
    for prim in stage.Traverse():
        if prim.HasAttribute("skel:blendShapes"):
            prim.GetAttribute("skel:blendShapes").Set(Vt.TokenArray([]))
            prim.GetRelationship("skel:blendShapeTargets").SetTargets([])


BROKEN = {
    "a joint index past the skeleton": (
        index_past_the_skeleton, "diviseme:JointInfluences", "JointIndexRange", FACE,
        "skel:jointIndices holds 4, but the mesh's joint order has 4 joints (0..3)"),
    "deleted blend shapes": (deactivate_two_shapes, "diviseme:ShapeTargetsPresent",
                             "MissingShapePrims", FACE,
                             "2 blend shapes listed in skel:blendShapes are missing or deactivated"),
    "a NaN point": (nan_point, "diviseme:FiniteGeometry", "NonFinitePoints", FACE,
                    "points has 1 NaN or infinite entries, at 5"),
    "an infinite offset": (inf_offset, "diviseme:FiniteGeometry", "NonFinitePoints",
                           FACE + "/au01_roundedTeethClose",
                           "offsets has 1 NaN or infinite entries, at 0"),
    "no mesh listing the shapes": (unlist_shapes, "diviseme:ShapesListed", "UnlistedActionUnits",
                                   "/Head", "46 AU blend shapes are listed by no mesh"),
}


def broken_head(folder: Path, case: str) -> Path:
    path = over_head(folder / "head.usda")
    stage = Usd.Stage.Open(str(path))
    BROKEN[case][0](stage)
    stage.GetRootLayer().Save()
    return path


def validator_errors(stage, name: str) -> list[tuple[str, str, str]]:
    rules.register()
    validator = UsdValidation.ValidationRegistry().GetOrLoadValidatorByName(name)
    context = UsdValidation.ValidationContext([validator])
    return sorted((str(e.GetName()), str(e.GetSites()[0].GetPrim().GetPath())
                   if e.GetSites()[0].IsPrim() else "/", str(e.GetMessage()))
                  for e in context.Validate(stage))


@pytest.mark.parametrize("case", list(BROKEN))
def test_when_a_head_is_broken_then_its_own_validator_names_the_prim(tmp_path, case):
    _, name, code, path, message = BROKEN[case]
    stage = Usd.Stage.Open(str(broken_head(tmp_path, case)))
    found = validator_errors(stage, name)
    assert found and found[0][0] == code and found[0][1] == path
    assert message in found[0][2]


@pytest.mark.parametrize("name", ["diviseme:JointInfluences", "diviseme:ShapeTargetsPresent",
                                  "diviseme:FiniteGeometry", "diviseme:ShapesListed",
                                  "diviseme:LayersCompose"])
def test_when_the_sample_head_is_whole_then_the_new_validators_find_nothing(name):
    assert validator_errors(Usd.Stage.Open(str(HEAD)), name) == []


@pytest.mark.parametrize("case", list(BROKEN))
def test_when_a_head_is_broken_then_generate_refuses_it_before_writing(tmp_path, case, capsys):
    head = broken_head(tmp_path, case)
    out = tmp_path / "shot" / "shot.usda"
    assert cli(["generate", str(LINE), "--head", str(head), "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"diviseme generate: error: {head}: the head cannot be posed: ")
    assert BROKEN[case][4] in err[0]
    assert not (tmp_path / "shot").exists()


@pytest.fixture
def shot(tmp_path):
    """A shot over a layer over the sample head, written by generate."""
    head = over_head(tmp_path / "head.usda")
    out = tmp_path / "shot" / "shot.usda"
    assert cli(["generate", str(LINE), "--head", str(head), "-o", str(out), "-q"]) == 0
    return out


@pytest.mark.parametrize("case", ["a joint index past the skeleton", "a NaN point"])
def test_when_the_head_under_a_shot_breaks_then_measure_refuses_the_shot(shot, case, capsys):
    stage = Usd.Stage.Open(str(shot.parent.parent / "head.usda"))
    BROKEN[case][0](stage)
    stage.GetRootLayer().Save()
    assert cli(["measure", str(shot), "--json"]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"diviseme measure: error: {shot}: the head cannot be posed: {SHOT_FACE}: ")
    assert BROKEN[case][4] in err[0]


@pytest.mark.parametrize("command", [["measure"], ["render", "--frames", "1001"]])
def test_when_the_animation_layer_is_missing_then_the_shot_is_refused_naming_it(shot, command, capsys):
    (shot.parent / "shot.anim.usdc").unlink()
    argv = [command[0], str(shot), *command[1:]]
    if command[0] == "render":
        argv += ["-o", str(shot.parent / "renders")]
    assert cli(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    said = {"measure": f"the stage does not compose: cannot open {shot.parent / 'shot.anim.usdc'} "
                       "(InvalidSublayerPath); without it the animation or the head is missing",
            "render": "cannot load its sublayer ./shot.anim.usdc; the shot is incomplete without it"}
    assert err == [f"diviseme {command[0]}: error: {shot}: {said[command[0]]}"]
    assert not (shot.parent / "renders").exists()


def test_when_the_head_asset_is_missing_then_measure_names_the_layer_not_landmarks(shot, capsys):
    shutil.move(shot.parent.parent / "head.usda", shot.parent.parent / "moved.usda")
    assert cli(["measure", str(shot)]) == 1
    err = capsys.readouterr().err
    assert f"cannot open {shot.parent.parent / 'head.usda'} (InvalidAssetPath)" in err
    assert "landmark" not in err


def test_when_a_layer_is_missing_then_layers_compose_reports_it(shot):
    (shot.parent / "shot.anim.usdc").unlink()
    found = validator_errors(Usd.Stage.Open(str(shot)), "diviseme:LayersCompose")
    assert [f[0] for f in found] == ["DoesNotCompose"]
    assert f"cannot open {shot.parent / 'shot.anim.usdc'} (InvalidSublayerPath)" in found[0][2]


def test_when_a_joint_index_breaks_under_a_shot_then_render_refuses_it_writing_nothing(shot, capsys):
    stage = Usd.Stage.Open(str(shot.parent.parent / "head.usda"))
    index_past_the_skeleton(stage)
    stage.GetRootLayer().Save()
    out = shot.parent / "renders"
    assert cli(["render", str(shot), "-o", str(out), "--frames", "1001", "--resolution", "32x24",
                "--spp", "1", "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"diviseme render: error: {shot}: the head cannot be posed: {SHOT_FACE}: "
                             "skel:jointIndices holds 4")
    assert not out.exists()
