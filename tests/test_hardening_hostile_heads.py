"""Hostile heads: arrays that disagree are refused in one line by every head tool and reported by head check."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, Vt

from diviseme.console import main as cli
from diviseme.database import default_database
from diviseme.heads.landmarks import MAX_POINTS

ROOT = Path(__file__).resolve().parents[1]
HEAD = ROOT / "sample_stages" / "head" / "head.usdc"
LINE = ROOT / "sample_stages" / "shots" / "affluence" / "input.json"
FACE = "/Head/Geom/Face"
SHAPE = FACE + "/au01_roundedTeethClose"
FACE_POINTS = 14063
FACE_INDICES = 56298


def over_head(path: Path) -> Path:
    """A layer over the sample head, the asset untouched, in which a test breaks one thing."""
    layer = Sdf.Layer.CreateNew(str(path))
    layer.subLayerPaths.append(str(HEAD))
    source = Sdf.Layer.FindOrOpen(str(HEAD))
    for key in ("metersPerUnit", "upAxis", "defaultPrim"):
        layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    layer.Save()
    return path


def _attr(stage, path, name):
    return stage.GetPrimAtPath(path).GetAttribute(name)


def nan_point(stage):
    attr = _attr(stage, FACE, "points")
    points = list(attr.Get())
    points[5] = Gf.Vec3f(math.nan, 0, 0)
    attr.Set(Vt.Vec3fArray(points))


def all_nan(stage):
    attr = _attr(stage, FACE, "points")
    attr.Set(Vt.Vec3fArray.FromNumpy(np.full((FACE_POINTS, 3), np.nan, dtype=np.float32)))


def cleared_points(stage):
    _attr(stage, FACE, "points").Set(Vt.Vec3fArray())


def face_index_out_of_range(stage):
    attr = _attr(stage, FACE, "faceVertexIndices")
    indices = np.asarray(attr.Get()).copy()
    indices[7] = 1_000_000
    attr.Set(Vt.IntArray.FromNumpy(indices))


def counts_that_do_not_sum(stage):
    attr = _attr(stage, FACE, "faceVertexCounts")
    counts = np.asarray(attr.Get()).copy()
    counts[0] += 5
    attr.Set(Vt.IntArray.FromNumpy(counts))


def offsets_too_short(stage):
    attr = _attr(stage, SHAPE, "offsets")
    attr.Set(Vt.Vec3fArray(list(attr.Get())[:-3]))


def point_index_out_of_range(stage):
    attr = _attr(stage, SHAPE, "pointIndices")
    indices = np.asarray(attr.Get()).copy()
    indices[0] = 1_000_000
    attr.Set(Vt.IntArray.FromNumpy(indices))


def landmark_out_of_range(stage):
    attr = _attr(stage, FACE, "diviseme:landmarks:indices")
    indices = list(attr.Get())
    indices[0] = 1_000_000
    attr.Set(Vt.IntArray(indices))


def skin_too_short(stage):
    attr = _attr(stage, FACE, "primvars:skel:jointIndices")
    attr.Set(Vt.IntArray(list(attr.Get())[:-30]))


#: case -> (how to break the head, the prim named, what the line says, validator.code)
HOSTILE = {
    "a NaN point": (nan_point, FACE, "points has 1 NaN or infinite entries, at 5",
                    "diviseme:FiniteGeometry.NonFinitePoints"),
    "every point NaN": (all_nan, FACE, f"points has {FACE_POINTS} NaN or infinite entries, at "
                        "0, 1, 2, 3, 4, 5 and", "diviseme:FiniteGeometry.NonFinitePoints"),
    "the points cleared": (cleared_points, FACE, "points is empty or unauthored, but the mesh "
                           f"needs them for its {FACE_INDICES} face vertex indices",
                           "diviseme:MeshArrays.MissingPoints"),
    "a face index out of range": (face_index_out_of_range, FACE, "faceVertexIndices[7] is "
                                  f"1000000, but the mesh has {FACE_POINTS} points (0..14062)",
                                  "diviseme:MeshArrays.FaceIndexRange"),
    "face counts that do not sum": (counts_that_do_not_sum, FACE, "faceVertexCounts add up to "
                                    f"{FACE_INDICES + 5} but faceVertexIndices has "
                                    f"{FACE_INDICES} entries: face 14086 (count 3) runs past "
                                    "the last index", "diviseme:MeshArrays.FaceCountsMismatch"),
    "offsets of the wrong length": (offsets_too_short, SHAPE, "blend shape "
                                    "'au01_roundedTeethClose' has 11331 offsets for 11334 "
                                    "pointIndices", "diviseme:BlendShapeTargets.ShapeIndicesMismatch"),
    "a point index out of range": (point_index_out_of_range, SHAPE, "blend shape "
                                   "'au01_roundedTeethClose' moves points 1000000, but the mesh "
                                   f"has {FACE_POINTS} points (first out of range: "
                                   "pointIndices[0])", "diviseme:BlendShapeTargets.PointIndexRange"),
    "a landmark index out of range": (landmark_out_of_range, FACE, "landmarks "
                                      "upperLipCenter=1000000 index no vertex; the mesh has "
                                      f"{FACE_POINTS} points", "diviseme:FaceLandmarks.IndexRange"),
    "skin influences too few": (skin_too_short, FACE, "skel:jointIndices has 42159 entries, but "
                                f"{FACE_POINTS} points x elementSize 3 need 42189",
                                "diviseme:JointInfluences.JointInfluenceCount"),
}


def hostile_head(folder: Path, case: str) -> Path:
    path = over_head(folder / "head.usda")
    stage = Usd.Stage.Open(str(path))
    HOSTILE[case][0](stage)
    stage.GetRootLayer().Save()
    return path


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """case -> its hostile head, built once for the module (the tools only read it)."""
    made: dict[str, Path] = {}

    def get(case: str) -> Path:
        if case not in made:
            made[case] = hostile_head(tmp_path_factory.mktemp("hostile"), case)
        return made[case]

    return get


def identity_mapping(folder: Path) -> Path:
    """A mapping that drives each of the sample head's shapes by its own name."""
    names = default_database().au_names + ["blinkLeft", "blinkRight", "browLower", "browRaise",
                                           "frown", "smile"]
    path = folder / "identity.json"
    path.write_text(json.dumps({"schema": "diviseme.Mapping.1", "name": "identity",
                                "action_units": {n: {"shapes": {n: 1.0}} for n in names}}))
    return path


def _commands(head: Path, out: Path, mapping: Path) -> dict[str, tuple[list[str], list[Path]]]:
    """command -> (argv, the files it would write)."""
    return {
        "head landmarks": (["head", "landmarks", str(head), "-o", str(out / "lm.usda")],
                           [out / "lm.usda", out / "lm.png"]),
        "head calibrate": (["head", "calibrate", str(head), "--mapping", str(mapping), "-o",
                            str(out / "mapping.json")], [out / "mapping.json"]),
        "head bake": (["head", "bake", str(head), "--mapping", str(mapping), "-o",
                       str(out / "baked.usda")], [out / "baked.usda"]),
        "generate": (["generate", str(LINE), "--head", str(head), "-o",
                      str(out / "shot" / "shot.usda"), "-q"], [out / "shot"]),
    }


@pytest.mark.parametrize("command", ["head landmarks", "head calibrate", "head bake", "generate"])
@pytest.mark.parametrize("case", list(HOSTILE))
def test_when_a_head_is_hostile_then_each_tool_refuses_it_in_one_line_writing_nothing(
        tmp_path, capsys, hostile, case, command):
    head = hostile(case)
    out = tmp_path / "out"
    argv, written = _commands(head, out, identity_mapping(tmp_path))[command]
    assert cli(argv) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    _, prim, says, _ = HOSTILE[case]
    assert len(err) == 1, err
    assert err[0].startswith(f"diviseme {command}: error: {head}: the head cannot be posed: "
                             f"{prim}: {says}"), err[0]
    assert "Traceback" not in captured.err + captured.out
    assert not any(p.exists() for p in written)


@pytest.mark.parametrize("case", list(HOSTILE))
def test_when_a_head_is_hostile_then_head_check_reports_it_and_fails(capsys, hostile, case):
    head = hostile(case)
    assert cli(["head", "check", str(head), "-q"]) == 1
    _, prim, says, tag = HOSTILE[case]
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith(f"error: {prim}: {says}") and line.endswith(f"[{tag}]")
               for line in lines), lines


@pytest.mark.parametrize("case", ["a face index out of range", "offsets of the wrong length"])
def test_when_the_head_under_a_shot_turns_hostile_then_render_refuses_it_writing_nothing(
        tmp_path, capsys, case):
    head = over_head(tmp_path / "head.usda")
    shot = tmp_path / "shot" / "shot.usda"
    assert cli(["generate", str(LINE), "--head", str(head), "-o", str(shot), "-q"]) == 0
    stage = Usd.Stage.Open(str(head))
    HOSTILE[case][0](stage)
    stage.GetRootLayer().Save()
    out = tmp_path / "renders"
    assert cli(["render", str(shot), "-o", str(out), "--frames", "1001", "--resolution",
                "32x24", "--spp", "1", "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    _, prim, says, _ = HOSTILE[case]
    assert len(err) == 1
    assert err[0].startswith(f"diviseme render: error: {shot}: the head cannot be posed: "
                             f"/World{prim}: {says}"), err[0]
    assert not out.exists()


def test_when_a_hostile_head_was_refused_then_a_good_head_still_works(tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    head = hostile_head(bad, "a face index out of range")
    assert cli(["head", "landmarks", str(head), "-o", str(bad / "lm.usda"), "-q"]) == 1
    good = over_head(tmp_path / "good.usda")
    out = tmp_path / "lm.usda"
    assert cli(["head", "landmarks", str(good), "-o", str(out), "-q"]) == 0
    written = Usd.Stage.Open(str(out))
    marks = written.GetPrimAtPath(FACE).GetAttribute("diviseme:landmarks:indices").Get()
    assert list(marks)[:2] == [5533, 5517]  # the sample head's own lip centres
    assert cli(["head", "check", str(good), "-q"]) == 0


DENSE_SAYS = {
    "landmarks": "head landmarks takes meshes of at most {limit} (its search grows with the "
                 "square of the density): decimate it, or pick the landmarks by hand with "
                 "DivisemeFaceLandmarksAPI",
    "calibrate": "head calibrate takes meshes of at most {limit} (it poses every point for "
                 "every shape): decimate it",
}


@pytest.mark.parametrize("tool", list(DENSE_SAYS))
def test_when_a_face_is_denser_than_the_limit_then_the_tool_refuses_it_naming_the_limit(
        tmp_path, capsys, tool):
    head = over_head(tmp_path / "dense.usdc")
    stage = Usd.Stage.Open(str(head))
    face = stage.GetPrimAtPath(FACE)
    count = MAX_POINTS + 1
    points = np.asarray(face.GetAttribute("points").Get())
    face.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(
        np.resize(points, (count, 3)).astype(np.float32)))
    stage.GetRootLayer().Save()
    out = tmp_path / ("lm.usda" if tool == "landmarks" else "mapping.json")
    argv = ["head", tool, str(head), "-o", str(out)]
    if tool == "calibrate":
        argv += ["--mapping", str(identity_mapping(tmp_path))]
    assert cli(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    says = DENSE_SAYS[tool].format(limit=f"{MAX_POINTS:,}")
    assert err == [f"diviseme head {tool}: error: {FACE}: the mesh has {count:,} points; {says}"]
    assert not out.exists() and not out.with_suffix(".png").exists()
