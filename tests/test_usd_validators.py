"""Each diviseme validator: a stage broken in exactly its way is caught; clean ones pass."""

from __future__ import annotations

import math

import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdValidation, Vt
from usd_test_stages import clean_stage, prim

from diviseme.usd import schema as s
from diviseme.usd.validate import rules as v
from diviseme.usd.validate.findings import Finding


def _found(stage, validator: str | None = None, errors_only: bool = True) -> list[Finding]:
    found = v.validate_stage(stage, usd=False)
    return [f for f in found if (validator is None or f.validator == validator)
            and (f.is_error or not errors_only)]


def _codes(stage, validator) -> set[tuple[str, str]]:
    return {(f.code, f.path) for f in _found(stage, validator)}


@pytest.fixture
def stage():
    return clean_stage()


def test_when_the_head_is_clean_then_no_validator_finds_anything(stage):
    assert v.validate_stage(stage) == []


def test_the_validators_are_registered_under_diviseme_names():
    v.register()
    registry = UsdValidation.ValidationRegistry()
    for name in v.NAMES:
        assert name.startswith("diviseme:") and registry.HasValidator(name)
    by_keyword = {m.name for m in registry.GetValidatorMetadataForKeyword(v.KEYWORD)}
    assert set(v.NAMES) <= by_keyword
    suite = registry.GetOrLoadValidatorSuiteByName(v.SUITE)
    assert len(suite.GetContainedValidators()) == len(v.NAMES)
    assert "usdSkelValidators:SkelBindingApiValidator" in v.usd_validator_names()


# --- diviseme:ActionUnitAPI ------------------------------------------------------------

SHAPE = "/Head/Face/au02_lipsPressed"


@pytest.mark.parametrize("attr,value,code", [
    (s.AU_NAME, "", "NoName"),
    (s.AU_GROUP, "jaw", "BadGroup"),
    (s.AU_INDEX, 0, "NoIndex"),
])
def test_when_an_au_attribute_is_broken_then_action_unit_api_catches_it(stage, attr, value, code):
    prim(stage, SHAPE).GetAttribute(attr).Set(value)
    assert (code, SHAPE) in _codes(stage, "diviseme:ActionUnitAPI")


def test_when_the_au_api_sits_on_a_non_blendshape_then_it_is_caught(stage):
    xf = stage.DefinePrim("/Head/Odd", "Xform")
    xf.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[s.ACTION_UNIT_API]))
    assert ("NotABlendShape", "/Head/Odd") in _codes(stage, "diviseme:ActionUnitAPI")


def test_when_an_au_shape_has_no_offsets_or_unpaired_indices_then_it_is_caught(stage):
    prim(stage, SHAPE).GetAttribute("offsets").Set([])
    other = "/Head/Face/au09_jawOpenWide"
    prim(stage, other).GetAttribute("pointIndices").Set([1, 2])
    found = _codes(stage, "diviseme:ActionUnitAPI")
    assert ("NoOffsets", SHAPE) in found and ("OffsetsMismatch", other) in found


# --- diviseme:BlendShapeTargets --------------------------------------------------------

def _targets(stage):
    return prim(stage, "/Head/Face").GetRelationship("skel:blendShapeTargets")


def test_when_a_target_is_dropped_then_the_counts_disagree(stage):
    rel = _targets(stage)
    rel.SetTargets(rel.GetTargets()[:-1])
    assert ("TargetCount", "/Head/Face") in _codes(stage, "diviseme:BlendShapeTargets")


def test_when_a_target_does_not_resolve_then_it_is_caught(stage):
    rel = _targets(stage)
    paths = rel.GetTargets()
    paths[4] = Sdf.Path("/Head/Face/gone")
    rel.SetTargets(paths)
    found = _found(stage, "diviseme:BlendShapeTargets")
    assert [f.code for f in found] == ["UnresolvedTarget"]
    assert "au05_teethCloseSpread" in found[0].message and "/Head/Face/gone" in found[0].message


def test_when_an_au_shape_lacks_the_api_then_it_is_caught(stage):
    prim(stage, SHAPE).RemoveAPI(s.ACTION_UNIT_API)
    assert ("MissingActionUnitAPI", SHAPE) in _codes(stage, "diviseme:BlendShapeTargets")


def test_when_a_shape_moves_a_point_the_mesh_lacks_then_it_is_caught(stage):
    prim(stage, SHAPE).GetAttribute("pointIndices").Set([99])
    assert ("PointIndexRange", SHAPE) in _codes(stage, "diviseme:BlendShapeTargets")


def test_when_two_shapes_claim_one_au_then_it_is_caught(stage):
    prim(stage, "/Head/Face/au09_jawOpenWide").GetAttribute(s.AU_NAME).Set("au02_lipsPressed")
    found = _codes(stage, "diviseme:BlendShapeTargets")
    assert ("DuplicateActionUnit", "/Head/Face") in found
    assert ("ActionUnitNameMismatch", "/Head/Face/au09_jawOpenWide") in found


# --- diviseme:WeightsInRange -----------------------------------------------------------

def _set_weight(stage, frame, column, value):
    attr = prim(stage, "/Head/Speech").GetAttribute("blendShapeWeights")
    row = list(attr.Get(frame))
    row[column] = value
    attr.Set(Vt.FloatArray(row), frame)


@pytest.mark.parametrize("value,code", [(math.nan, "NotFinite"), (math.inf, "NotFinite"),
                                        (1.5, "OutOfRange"), (-0.25, "OutOfRange")])
def test_when_a_weight_is_bad_then_weights_in_range_catches_it(stage, value, code):
    _set_weight(stage, 1005, 8, value)
    found = _found(stage, "diviseme:WeightsInRange")
    assert [(f.code, f.path) for f in found] == [(code, "/Head/Speech")]
    assert "'au09_jawOpenWide' at time 1005" in found[0].message


def test_when_a_sample_has_the_wrong_length_then_it_is_caught(stage):
    prim(stage, "/Head/Speech").GetAttribute("blendShapeWeights").Set(Vt.FloatArray([0.5]), 1003)
    found = _found(stage, "diviseme:WeightsInRange")
    assert [f.code for f in found] == ["WeightCount"]
    assert "1 values at time 1003" in found[0].message


def test_when_a_foreign_animation_leaves_0_1_then_it_is_only_a_warning():
    stage = Usd.Stage.CreateInMemory()
    anim = stage.DefinePrim("/Anim", "SkelAnimation")
    anim.CreateAttribute("blendShapes", Sdf.ValueTypeNames.TokenArray).Set(["smile"])
    anim.CreateAttribute("blendShapeWeights", Sdf.ValueTypeNames.FloatArray).Set([1.2], 1)
    found = _found(stage, "diviseme:WeightsInRange", errors_only=False)
    assert [(f.severity, f.code) for f in found] == [("warning", "OutOfRange")]


# --- diviseme:AnimatedShapesBound ------------------------------------------------------

def test_when_the_animation_names_a_shape_no_mesh_has_then_it_is_caught(stage):
    attr = prim(stage, "/Head/Speech").GetAttribute("blendShapes")
    names = list(attr.Get())
    names[12] = "au13_notOnTheFace"
    attr.Set(names)
    found = _found(stage, "diviseme:AnimatedShapesBound")
    assert [(f.code, f.path) for f in found] == [("ShapeNotOnMesh", "/Head/Speech")]
    assert "au13_notOnTheFace" in found[0].message and "/Head/Face" in found[0].message


def test_when_the_animation_source_is_not_an_animation_then_it_is_caught(stage):
    rel = prim(stage, "/Head/Skel").GetRelationship("skel:animationSource")
    rel.SetTargets(["/Head/Face"])
    assert ("BadAnimationSource", "/Head/Skel") in _codes(stage, "diviseme:AnimatedShapesBound")


# --- diviseme:SpeechTiming -------------------------------------------------------------

def test_when_a_frame_has_no_sample_then_speech_timing_catches_it(stage):
    prim(stage, "/Head/Speech").GetAttribute("blendShapeWeights").ClearAtTime(1007)
    found = _found(stage, "diviseme:SpeechTiming")
    assert [(f.code, f.path) for f in found] == [("MissingFrames", "/Head/Speech")]
    assert "1 of the 13 frames the speech covers (1001-1013): 1007" in found[0].message


@pytest.mark.parametrize("fps", ["23.976", "25", "29.97"])
def test_when_the_generators_last_frame_is_dropped_then_speech_timing_catches_it(fps):
    odd = [("_", 0.1), ("m", 0.083), ("u:", 0.211), ("_", 0.117)]
    stage = clean_stage(odd, fps=fps)
    assert _found(stage, "diviseme:SpeechTiming", errors_only=False) == []
    attr = prim(stage, "/Head/Speech").GetAttribute("blendShapeWeights")
    last = max(attr.GetTimeSamples())
    attr.ClearAtTime(last)
    found = _found(stage, "diviseme:SpeechTiming")
    assert [f.code for f in found] == ["MissingFrames"] and f"{int(last)}" in found[0].message


def test_when_time_codes_are_not_frames_then_speech_timing_catches_it(stage):
    stage.SetTimeCodesPerSecond(30)
    assert ("TimeCodesPerSecond", "/Head/Speech") in _codes(stage, "diviseme:SpeechTiming")


def test_when_samples_fall_between_frames_then_it_is_a_warning(stage):
    attr = prim(stage, "/Head/Speech").GetAttribute("blendShapeWeights")
    attr.Set(attr.Get(1003), 1003.5)
    found = _found(stage, "diviseme:SpeechTiming", errors_only=False)
    assert [(f.severity, f.code) for f in found] == [("warning", "OffFrameSamples")]


# --- diviseme:SpeechArrays -------------------------------------------------------------

ANIM = "/Head/Speech"


@pytest.mark.parametrize("attr,value,code", [
    (s.SPEECH_ENDS, [0.1, 0.2, 0.4], "ArrayLength"),
    (s.SPEECH_STARTS, [0.0, 0.1, 0.05, 0.4], "Unsorted"),
    (s.SPEECH_ENDS, [0.1, 0.1, 0.4, 0.5], "NonPositiveDuration"),
    (s.SPEECH_PHONEMES, ["_", "xx", "A:", "_"], "UnknownPhoneme"),
    (s.SPEECH_VISEMES, ["rest", "C9", "V1", "rest"], "UnknownViseme"),
    (s.SPEECH_WORDS, [-1, 3, 3, -1], "BadWordIndex"),
    (s.SPEECH_STRESS, [-1, 5, 1, -1], "BadStress"),
])
def test_when_a_speech_array_is_broken_then_speech_arrays_catches_it(stage, attr, value, code):
    prim(stage, ANIM).GetAttribute(attr).Set(value)
    assert (code, ANIM) in _codes(stage, "diviseme:SpeechArrays")


def test_when_the_speech_database_target_is_not_a_database_then_it_is_caught(stage):
    prim(stage, ANIM).GetRelationship(s.SPEECH_DATABASE).SetTargets(["/Head/Face"])
    assert ("WrongTargetType", ANIM) in _codes(stage, "diviseme:SpeechArrays")


# --- diviseme:DatabaseComplete ---------------------------------------------------------

def test_when_the_database_loses_a_transition_then_it_is_caught(stage):
    db = prim(stage, "/Database")
    from diviseme.usd.database import FAMILIES

    for name in FAMILIES["transitions"]:
        attr = db.GetAttribute(name)
        attr.Set(list(attr.Get())[:-1])
    found = _found(stage, "diviseme:DatabaseComplete")
    assert [(f.code, f.path) for f in found] == [("Incomplete", "/Database")]
    assert "missing VC transition Both->C6" in found[0].message


def test_when_a_database_degree_leaves_0_1_then_it_is_caught(stage):
    attr = prim(stage, "/Database").GetAttribute(s.DB_VOWEL_DEGREES)
    attr.Set([0.85, 1.2, 0.6, 0.85])
    found = _found(stage, "diviseme:DatabaseComplete")
    assert len(found) == 1 and "degree 1.2" in found[0].message


def test_when_a_viseme_group_has_a_bad_phoneme_then_it_is_caught(stage):
    attr = prim(stage, "/Database").GetAttribute(s.DB_VISEME_MEMBERS)
    members = list(attr.Get())
    members[0] = "p b m qq"
    attr.Set(members)
    assert ("UnknownPhoneme", "/Database") in _codes(stage, "diviseme:DatabaseComplete")


# --- diviseme:FaceLandmarks ------------------------------------------------------------

def test_when_a_landmark_indexes_no_vertex_then_it_is_caught(stage):
    prim(stage, "/Head/Face").GetAttribute(s.LANDMARK_INDICES).Set([5, 9, 4, 7, 1, 16])
    found = _found(stage, "diviseme:FaceLandmarks")
    assert [(f.code, f.path) for f in found] == [("IndexRange", "/Head/Face")]
    assert "noseTip=16" in found[0].message and "16 points" in found[0].message


def test_when_a_required_landmark_is_missing_then_it_is_caught(stage):
    face = prim(stage, "/Head/Face")
    names = [n if n != "chin" else "jaw" for n in s.REQUIRED_LANDMARKS]
    face.GetAttribute(s.LANDMARK_NAMES).Set(names)
    found = _found(stage, "diviseme:FaceLandmarks")
    assert [f.code for f in found] == ["MissingLandmark"] and "chin" in found[0].message


def test_when_landmark_arrays_differ_in_length_then_it_is_caught(stage):
    prim(stage, "/Head/Face").GetAttribute(s.LANDMARK_INDICES).Set([5, 9])
    assert ("ArrayLength", "/Head/Face") in _codes(stage, "diviseme:FaceLandmarks")


# --- tolerance and robustness ----------------------------------------------------------

def test_when_a_stage_has_no_diviseme_data_then_the_diviseme_validators_are_silent():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Xform.Define(stage, "/World")
    cube = UsdGeom.Cube.Define(stage, "/World/Cube")
    cube.CreateExtentAttr([Gf.Vec3f(-1), Gf.Vec3f(1)])
    assert _found(stage, errors_only=False) == []


def test_the_real_usdskel_files_give_no_diviseme_errors(shared_data):
    for path in sorted((shared_data / "usd").glob("*.usda")):
        assert _found(Usd.Stage.Open(str(path))) == [], path.name


def test_when_a_check_raises_then_it_becomes_an_error_finding(stage):
    rule = v.Rule("diviseme:Test", "raises", lambda p: 1 / 0)
    found = v._guarded(rule, prim(stage, "/Head"))
    assert [(f.code, f.path) for f in found] == [("InternalError", "/Head")]
    assert "ZeroDivisionError" in found[0].message


def test_the_sample_database_validates_clean_with_usds_validators_too(repo_root):
    assert v.validate_file(repo_root / "sample_stages" / "database.usda") == []
