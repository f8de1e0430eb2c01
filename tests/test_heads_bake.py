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
    assert own.mapping == "DivisemeActionUnitAPI"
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
