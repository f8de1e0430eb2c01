"""Binding AUs to a head: by name, by DivisemeActionUnitAPI, or through a mapping file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel
from usd_test_heads import ARKIT_SHAPES, arkit_head, au_head, au_offsets, build_head

from diviseme.database import default_database
from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.usd.binding import bind_head, mappable_names, used_action_units
from diviseme.usd.mapping import bundled_mappings, load_mapping
from diviseme.usd.shot import write_shot
from diviseme.utterance import Utterance

DB = default_database()
PIP = [("_", 0.2), ("p", 0.09), ("i:", 0.16), ("p", 0.09), ("_", 0.2)]


@pytest.fixture(scope="module")
def tracks():
    return generate(Utterance.from_items(PIP))


def _mapping(tmp_path, targets: dict, name="test") -> str:
    data = {"schema": "diviseme.Mapping.1", "name": name,
            "action_units": {au: {"shapes": shapes} for au, shapes in targets.items()}}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return str(path)


def _anim_weights(shot, frame, skeleton="/World/Head/Skel"):
    """The blendshape weights UsdSkel resolves for ``skeleton`` at ``frame``."""
    stage = Usd.Stage.Open(str(shot))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton))
    root = UsdSkel.Root.Find(skel.GetPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    anim = cache.GetSkelQuery(skel).GetAnimQuery()
    assert anim, f"no animation bound to {skeleton}"
    return dict(zip(anim.GetBlendShapeOrder(), anim.ComputeBlendShapeWeights(frame)))


def test_the_arkit_mapping_maps_every_au_onto_arkit_shapes():
    assert "arkit" in bundled_mappings()
    mapping = load_mapping("arkit", mappable_names(DB.au_names))
    assert set(mapping.targets) == set(mappable_names(DB.au_names))
    assert set(mapping.shapes()) <= set(ARKIT_SHAPES)
    # bilabials press without opening the jaw; the open vowel's AU opens it most
    assert "jawOpen" not in dict(mapping.targets["au02_lipsPressed"])
    jaw = {au: dict(pairs).get("jawOpen", 0.0) for au, pairs in mapping.targets.items()}
    # calibration keeps au09 the widest opening on ICT-FaceKit (test_heads_calibrate.py)
    assert jaw["au09_jawOpenWide"] >= max(jaw.values()) - 0.05
    assert "mouthPucker" in dict(mapping.targets["au07_roundedOpen"])


def test_when_a_head_names_shapes_after_the_aus_then_they_bind_by_name(tmp_path):
    binding, shape_map = bind_head(au_head(tmp_path / "h.usda"), DB.au_names)
    assert shape_map.source == "names" and list(shape_map.shape_names) == DB.au_names
    np.testing.assert_array_equal(shape_map.gains, np.eye(len(DB.au_names)))
    assert str(binding.skeleton) == "/Head/Skel"


def test_when_an_arkit_head_uses_the_arkit_mapping_then_weights_are_the_mapped_sums(tmp_path,
                                                                                    tracks):
    head = arkit_head(tmp_path / "arkit.usda")
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head, mapping="arkit")
    assert paths.mapping == "mapping arkit"
    mapping = load_mapping("arkit", DB.au_names)
    frame = 1010  # inside the vowel
    expected = {}
    for au, weight in zip(tracks.au_names, tracks.weights[frame - 1001]):
        for shape, gain in mapping.targets[au]:
            expected[shape] = expected.get(shape, 0.0) + weight * gain
    got = _anim_weights(paths.shot, frame)
    assert set(got) == set(expected) <= set(ARKIT_SHAPES)
    for shape, value in expected.items():
        assert got[shape] == pytest.approx(min(value, 1.0), abs=2e-6)
    assert got["jawOpen"] > 0


def test_when_an_arkit_head_has_no_mapping_then_refused_listing_the_missing_aus(tmp_path):
    with pytest.raises(StageError) as caught:
        bind_head(arkit_head(tmp_path / "arkit.usda"), DB.au_names, used_action_units(DB))
    text = str(caught.value)
    assert "missing 13 of the 13" in text and "--mapping arkit" in text
    assert all(au in text for au in DB.au_names)


def test_when_a_head_misses_two_aus_then_exactly_those_are_listed(tmp_path):
    shapes = {k: v for k, v in au_offsets().items()
              if k not in ("au05_teethCloseSpread", "au09_jawOpenWide")}
    with pytest.raises(StageError) as caught:
        bind_head(build_head(tmp_path / "h.usda", shapes), DB.au_names, used_action_units(DB))
    message = caught.value.message
    assert "missing 2 of the 13" in message
    listed = message.split(": ", 1)[1].split(". ")[0].split(", ")
    assert listed == ["au05_teethCloseSpread", "au09_jawOpenWide"]
    assert caught.value.where.endswith("<" + "/Head>")


def test_when_shapes_carry_the_action_unit_api_then_they_bind_by_it(tmp_path, tracks):
    offsets = au_offsets()
    renamed = {f"shape{i:02d}": offsets[au] for i, au in enumerate(DB.au_names)}
    api = {f"shape{i:02d}": au for i, au in enumerate(DB.au_names)}
    head = build_head(tmp_path / "h.usda", renamed, au_api=api)
    binding, shape_map = bind_head(head, DB.au_names)
    assert shape_map.source == "DivisemeActionUnitAPI"
    assert list(shape_map.shape_names) == list(renamed)
    paths = write_shot(tracks, tmp_path / "shot.usda", head=head)
    got = _anim_weights(paths.shot, 1006)
    au02 = tracks.weights[5, DB.au_index("au02_lipsPressed")]
    assert au02 > 0.5 and got["shape01"] == pytest.approx(au02, abs=1e-6)


def test_when_a_mapping_names_absent_shapes_then_refused_listing_them(tmp_path):
    mapping = _mapping(tmp_path, {au: {"jawOpen": 0.5, "mouthWobble": 0.2, "lipZap": 1}
                                  for au in DB.au_names})
    with pytest.raises(StageError) as caught:
        bind_head(arkit_head(tmp_path / "arkit.usda"), DB.au_names, mapping=mapping)
    assert "does not have: mouthWobble, lipZap" in caught.value.message
    assert caught.value.where == mapping


def test_when_a_mapping_leaves_aus_out_then_refused_listing_them(tmp_path):
    mapping = _mapping(tmp_path, {au: {"jawOpen": 0.5} for au in DB.au_names[:-2]})
    with pytest.raises(StageError, match="au12_lipsPressedRounded, au13_labiodentalRounded"):
        bind_head(arkit_head(tmp_path / "arkit.usda"), DB.au_names, used_action_units(DB),
                  mapping=mapping)


@pytest.mark.parametrize("targets, complaint", [
    ({"au99_nothing": {"jawOpen": 0.5}}, "action_units.au99_nothing: not an AU"),
    ({"au01_roundedTeethClose": {"jawOpen": 1.5}}, "gain 1.5 must be a number in (0, 1]"),
    ({"au01_roundedTeethClose": {"jawOpen": "a lot"}}, "gain 'a lot'"),
    ({"au01_roundedTeethClose": {}}, 'needs "shapes"'),
])
def test_when_a_mapping_entry_is_bad_then_the_error_names_it(tmp_path, targets, complaint):
    with pytest.raises(StageError) as caught:
        load_mapping(_mapping(tmp_path, targets), DB.au_names)
    assert complaint in caught.value.message


def test_when_a_mapping_file_is_missing_then_the_bundled_names_are_offered(tmp_path):
    with pytest.raises(StageError, match="bundled names: arkit"):
        load_mapping(tmp_path / "nope.json")


def test_when_the_shared_blendshape_file_is_mapped_then_its_skinned_rig_is_driven(
        tmp_path, shared_data, tracks):
    source = shared_data / "usd" / "blendshape-full-001.usda"
    openers = {"au04_tongueBetweenTeeth", "au06_alveolarRelaxed", "au07_roundedOpen",
               "au08_alveolarOpen", "au09_jawOpenWide", "au11_midOpenRelaxed"}
    mapping = _mapping(tmp_path, {au: {"open": 1.0} if au in openers else {"smile": 0.5}
                                  for au in DB.au_names})
    # the first SkelRoot has no Skeleton: the one with the skinned "Mouth" mesh is chosen
    paths = write_shot(tracks, tmp_path / "shot.usda", head=source, mapping=mapping)
    assert paths.skeleton == "/World/BlendShapeTests/AnimatedBlendShapeRoot/Skeleton"
    stage = Usd.Stage.Open(str(paths.shot))
    assert stage.GetDefaultPrim().GetName() == "World"
    assert stage.GetPrimAtPath("/World/BlendShapeTests").HasAuthoredReferences()
    weights = _anim_weights(paths.shot, 1001 + 6, paths.skeleton)
    assert set(weights) == {"open", "smile"}
    vowel = tracks.weights[6]
    expected_smile = 0.5 * sum(w for au, w in zip(DB.au_names, vowel) if au not in openers)
    assert weights["smile"] == pytest.approx(expected_smile, abs=1e-5)
    assert not any(p.startswith("/") for p in Usd.Stage.Open(str(paths.shot)).GetRootLayer()
                   .subLayerPaths)


def test_when_the_shared_file_is_given_without_a_mapping_then_missing_aus_are_listed(
        shared_data):
    with pytest.raises(StageError) as caught:
        bind_head(shared_data / "usd" / "blendshape-full-001.usda", DB.au_names,
                  used_action_units(DB))
    assert "missing 13 of the 13" in caught.value.message
    assert "Its blendshapes: open (MouthOpen), smile (MouthSmile)" in caught.value.message


def test_when_a_z_up_blender_export_is_mapped_then_the_shot_keeps_its_units(tmp_path,
                                                                           shared_data, tracks):
    source = shared_data / "usd" / "blendshape-and-animation-test-001.usda"
    mapping = _mapping(tmp_path, {au: {"Key_1": 1.0} for au in DB.au_names})
    paths = write_shot(tracks, tmp_path / "shot.usda", head=source, mapping=mapping)
    stage = Usd.Stage.Open(str(paths.shot))
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert paths.skeleton.startswith("/World/root/Cube")
    key = _anim_weights(paths.shot, 1006, paths.skeleton)["Key_1"]
    assert key == pytest.approx(min(1.0, float(np.sum(tracks.weights[5]))), abs=1e-5)
