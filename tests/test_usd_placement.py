"""Characters placed in a shot: /World, prim paths, head references, moves and provenance."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdSkel
from usd_test_heads import au_head

from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.pipeline import LivingHead, ShotSettings, Source, make_shot
from diviseme.usd.placement import SAMPLE_HEAD_ID, sample_head_folder
from diviseme.usd.shot import write_shot
from diviseme.utterance import Utterance

AFFLUENCE = [("_", 0.15), ("{", 0.13), ("f", 0.10), ("l", 0.07), ("u:", 0.14), ("@", 0.06),
             ("n", 0.07), ("s", 0.13), ("_", 0.15)]
HELLO = [("_", 0.1), ("h", 0.08), ("@", 0.07), ("l", 0.08), ("@U", 0.2), ("_", 0.12)]
INPUT = Path(__file__).resolve().parents[1] / "sample_stages" / "shots" / "affluence" / "input.json"


@pytest.fixture(scope="module")
def tracks():
    return generate(Utterance.from_items(AFFLUENCE, text="affluence"))


def _weights(stage, skeleton, frame):
    """Blendshape weights UsdSkel computes for ``skeleton`` at ``frame``."""
    cache = UsdSkel.Cache()
    root = UsdSkel.Root.Find(stage.GetPrimAtPath(skeleton))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    anim = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton))).GetAnimQuery()
    return np.array(anim.ComputeBlendShapeWeights(frame))


def test_when_no_prim_path_is_given_then_the_head_is_referenced_at_world_and_its_name(
        tmp_path, tracks):
    paths = write_shot(tracks, tmp_path / "shot.usda")
    layer = Sdf.Layer.FindOrOpen(str(paths.shot))
    assert layer.defaultPrim == "World"
    assert list(layer.subLayerPaths) == ["./shot.anim.usdc"]  # the head is not a sublayer
    refs = layer.GetPrimAtPath("/World/Head").referenceList.prependedItems
    assert [(r.assetPath, r.primPath) for r in refs] == [(SAMPLE_HEAD_ID, Sdf.Path("/Head"))]
    stage = Usd.Stage.Open(str(paths.shot))
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    assert stage.GetPrimAtPath("/World/Camera").GetTypeName() == "Camera"
    assert stage.GetPrimAtPath("/World/Head").GetTypeName() == "SkelRoot"
    assert paths.character == "/World/Head" and paths.skeleton == "/World/Head/Skel"
    np.testing.assert_allclose(_weights(stage, "/World/Head/Skel", 1010), tracks.weights[9],
                               atol=1e-6)
    assert not stage.GetPrimAtPath("/Head")


def test_when_two_characters_share_a_shot_then_each_speaks_its_own_line(tmp_path, tracks):
    other = generate(Utterance.from_items(HELLO, text="hello"))
    shot = tmp_path / "shot.usda"
    write_shot(tracks, shot, prim_path="/World/chars/ann")
    added = write_shot(other, shot, prim_path="/World/chars/bob", add_to=True)
    assert added.anim == tmp_path / "shot.bob.anim.usdc"
    stage = Usd.Stage.Open(str(shot))
    assert stage.GetPrimAtPath("/World/chars").GetTypeName() == "Xform"
    end = max(tracks.end_frame, other.end_frame)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1001, end)
    ann = _weights(stage, "/World/chars/ann/Skel", 1005)
    bob = _weights(stage, "/World/chars/bob/Skel", 1005)
    np.testing.assert_allclose(ann, tracks.weights[4], atol=1e-6)
    np.testing.assert_allclose(bob, other.weights[4], atol=1e-6)
    assert np.abs(ann - bob).max() > 0.01  # two lines, not one copied


@pytest.mark.parametrize("prim_path, hint", [
    ("chars/bob", "absolute prim path under /World"),
    ("/Other/bob", "absolute prim path under /World"),
    ("/World", "absolute prim path under /World"),
    ("/World/bad name", "absolute prim path under /World"),
])
def test_when_a_prim_path_is_not_under_world_then_it_is_refused_and_nothing_is_written(
        tmp_path, tracks, prim_path, hint):
    with pytest.raises(StageError) as err:
        write_shot(tracks, tmp_path / "shot.usda", prim_path=prim_path)
    assert repr(prim_path) in str(err.value) and hint in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_when_a_prim_path_collides_with_a_character_then_it_is_refused_and_the_shot_is_kept(
        tmp_path, tracks):
    shot = tmp_path / "shot.usda"
    write_shot(tracks, shot, prim_path="/World/chars/ann")
    before = shot.read_bytes()
    for clash in ("/World/chars/ann", "/World/chars/ann/hat", "/World/chars"):
        with pytest.raises(StageError, match="collides with /World/chars/ann"):
            write_shot(tracks, shot, prim_path=clash, add_to=True)
    assert shot.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot.anim.usdc", "shot.usda"]


def test_when_adding_to_a_file_that_is_no_shot_then_it_is_refused(tmp_path, tracks):
    with pytest.raises(StageError, match="--add-to needs an existing shot"):
        write_shot(tracks, tmp_path / "none.usda", add_to=True)


def _open_elsewhere(shot: Path, env: dict) -> dict:
    """Compose ``shot`` in a fresh Python that never imports diviseme, from another folder."""
    script = ("import json, sys\nfrom pxr import Usd\n"
              "s = Usd.Stage.Open(sys.argv[1])\n"
              "print(json.dumps({'face': bool(s.GetPrimAtPath('/World/Head/Geom/Face')),"
              " 'errors': [str(e) for e in s.GetCompositionErrors()]}))\n")
    done = subprocess.run([sys.executable, "-c", script, str(shot)], capture_output=True,
                          text=True, timeout=120, env=env, cwd="/")
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_when_a_shot_with_the_bundled_head_moves_then_diviseme_env_makes_it_compose(tmp_path,
                                                                                     tracks):
    write_shot(tracks, tmp_path / "made" / "shot.usda")
    moved = tmp_path / "elsewhere" / "deeper"
    shutil.copytree(tmp_path / "made", moved)
    shutil.rmtree(tmp_path / "made")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PXR_")}
    bare = _open_elsewhere(moved / "shot.usda", env)
    assert bare["face"] is False and SAMPLE_HEAD_ID in " ".join(bare["errors"])
    env["PXR_AR_DEFAULT_SEARCH_PATH"] = str(sample_head_folder())  # what `diviseme env` exports
    assert _open_elsewhere(moved / "shot.usda", env) == {"face": True, "errors": []}


def test_when_the_head_is_copied_then_the_moved_shot_folder_composes_on_its_own(tmp_path,
                                                                                tracks):
    (tmp_path / "assets").mkdir()
    head = au_head(tmp_path / "assets" / "head.usda")
    paths = write_shot(tracks, tmp_path / "made" / "shot.usda", head=head, copy=True)
    layer = Sdf.Layer.FindOrOpen(str(paths.shot))
    refs = layer.GetPrimAtPath(paths.character).referenceList.prependedItems
    assert refs[0].assetPath == "./head/head.usda"
    del layer
    shutil.rmtree(tmp_path / "assets")
    shutil.copytree(tmp_path / "made", tmp_path / "moved")
    shutil.rmtree(tmp_path / "made")
    stage = Usd.Stage.Open(str(tmp_path / "moved" / "shot.usda"))
    assert stage.GetCompositionErrors() == []
    np.testing.assert_allclose(_weights(stage, paths.skeleton, 1010), tracks.weights[9],
                               atol=1e-6)


def test_when_a_head_folder_is_already_beside_the_shot_then_copy_head_is_refused(tmp_path,
                                                                                 tracks):
    (tmp_path / "head").mkdir()
    with pytest.raises(StageError, match="already has a head/ folder"):
        write_shot(tracks, tmp_path / "shot.usda", copy=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["head"]


def test_when_a_shot_is_made_then_its_layers_say_what_made_them(tmp_path):
    settings = ShotSettings(Source("phonemes", str(INPUT)), prim_path="/World/chars/ann")
    made = make_shot(settings, tmp_path / "shot.usda")
    digest = "sha256:" + hashlib.sha256(INPUT.read_bytes()).hexdigest()
    layers = [Sdf.Layer.FindOrOpen(str(p)) for p in (made.paths.shot, made.paths.anim)]
    shot_data, anim_data = (layer.customLayerData["diviseme"] for layer in layers)
    assert shot_data["/World/chars/ann"] == anim_data
    from diviseme import __version__

    assert anim_data["version"] == __version__
    relative = INPUT.name
    assert anim_data["inputs"]["source"] == {"path": relative, "hash": digest}
    recorded = ShotSettings.from_dict(json.loads(anim_data["settings"]))
    assert recorded.source.path == relative and recorded.prim_path == "/World/chars/ann"


ICT = Path(__file__).resolve().parents[2] / "shared" / "data" / "heads" / "ict-facekit"


def test_when_two_characters_one_a_copied_real_head_move_then_both_compose_elsewhere(tmp_path):
    """The sample head and the ICT-FaceKit head (copied beside the shot) at /World/chars/*:
    the folder moves, and a Python that never imports diviseme opens it with the search
    path `diviseme env` exports."""
    if not (ICT / "ict-arkit.usdc").is_file():
        pytest.skip("the ICT-FaceKit head is not in ../shared/data/heads/ict-facekit")
    mapping = "arkit"  # its tongueOut, which the ICT head lacks, is optional
    shot = tmp_path / "made" / "shot.usda"
    make_shot(ShotSettings(Source("phonemes", str(INPUT)), prim_path="/World/chars/ann",
                           living_head=LivingHead(enabled=False)), shot)
    make_shot(ShotSettings(Source("phonemes", str(INPUT)), prim_path="/World/chars/ict",
                           head=str(ICT / "ict-arkit.usdc"), mapping=str(mapping),
                           copy_head=True, living_head=LivingHead(enabled=False)),
              shot, add_to=True)
    assert (tmp_path / "made" / "ict" / "head" / "ict-arkit.usdc").is_file()
    moved = tmp_path / "moved"
    shutil.move(str(tmp_path / "made"), str(moved))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PXR_")}
    env["PXR_AR_DEFAULT_SEARCH_PATH"] = str(sample_head_folder())
    script = ("import json, sys\nfrom pxr import Usd, UsdSkel\n"
              "s = Usd.Stage.Open(sys.argv[1])\n"
              "out = {'errors': [str(e) for e in s.GetCompositionErrors()]}\n"
              "for c in ('ann', 'ict'):\n"
              "    a = [p for p in Usd.PrimRange(s.GetPrimAtPath('/World/chars/' + c))"
              " if p.IsA(UsdSkel.Animation) and p.GetName() == 'SpeechAnim']\n"
              "    w = a[0].GetAttribute('blendShapeWeights').Get(1010) if a else None\n"
              "    out[c] = float(max(w)) if w else None\n"
              "print(json.dumps(out))\n")
    done = subprocess.run([sys.executable, "-c", script, str(moved / "shot.usda")],
                          capture_output=True, text=True, timeout=120, env=env, cwd="/")
    assert done.returncode == 0, done.stderr
    opened = json.loads(done.stdout)
    assert opened["errors"] == []
    assert opened["ann"] > 0.1 and opened["ict"] > 0.1


def test_when_a_characters_head_does_not_resolve_then_the_renderer_says_so(tmp_path, tracks):
    from diviseme.render.scene import open_stage

    (tmp_path / "assets").mkdir()
    head = au_head(tmp_path / "assets" / "head.usda")
    paths = write_shot(tracks, tmp_path / "shot" / "shot.usda", head=head)
    shutil.rmtree(tmp_path / "assets")  # the head moved away
    with pytest.raises(StageError) as err:
        open_stage(paths.shot)
    assert "a character's head does not compose" in str(err.value)
    assert "assets/head.usda@ for reference" in str(err.value)
    assert err.value.where == str(paths.shot)


def test_when_a_manifest_row_names_a_prim_path_then_the_batch_places_the_head_there(tmp_path):
    from diviseme.batch.manifest import read_manifest
    from diviseme.batch.runner import run_batch

    manifest = tmp_path / "manifest.csv"
    manifest.write_text(f"id,phonemes,prim_path,motion\nann,{INPUT},/World/chars/ann,false\n"
                        f"bad,{INPUT},chars/bob,false\n")
    report = run_batch(read_manifest(manifest), tmp_path / "out", jobs=1)
    assert report.failed == 1
    stage = Usd.Stage.Open(str(tmp_path / "out" / "ann" / "shot.usda"))
    assert stage.GetPrimAtPath("/World/chars/ann/Skel/SpeechAnim").IsValid()
    assert not (tmp_path / "out" / "bad").exists()
    failed = [r for r in report.rows if r.get("status") == "failed"]
    assert "prim path 'chars/bob' is not valid" in failed[0]["error"]
