"""The codeless diviseme schema: generated files, registration, documentation, helpers."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel

import diviseme
from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.usd import schema as s
from diviseme.usd import schema_gen
from diviseme.usd.registration import schema_dir
from diviseme.utterance import Utterance

APIS = (s.ACTION_UNIT_API, s.SPEECH_API, s.LANDMARKS_API)


def _definition(name):
    reg = Usd.SchemaRegistry()
    return reg.FindAppliedAPIPrimDefinition(name) if name.endswith("API") else \
        reg.FindConcretePrimDefinition(name)


def _schema_constants() -> dict[str, set[str]]:
    """The property-name constants of diviseme.usd.schema, by the schema they belong to."""
    prefixes = {"diviseme:au:": s.ACTION_UNIT_API, "diviseme:speech:": s.SPEECH_API,
                "diviseme:landmarks:": s.LANDMARKS_API, "diviseme:database:": s.DATABASE_TYPE}
    out: dict[str, set[str]] = {v: set() for v in prefixes.values()}
    for value in vars(s).values():
        if isinstance(value, str):
            for prefix, schema in prefixes.items():
                if value.startswith(prefix):
                    out[schema].add(value)
    return out


def test_when_the_schema_is_regenerated_then_the_committed_files_match():
    assert schema_gen.outdated() == []
    text, plug = schema_gen.generate()
    assert (schema_dir() / "generatedSchema.usda").read_text(encoding="utf-8") == text
    assert json.loads("".join(line for line in plug.splitlines(True)
                              if not line.startswith("#")))["Plugins"][0]["Type"] == "resource"


def test_when_schema_usda_changes_then_check_reports_both_files(tmp_path):
    for name in ("schema.usda", "generatedSchema.usda", "plugInfo.json"):
        shutil.copy(schema_dir() / name, tmp_path / name)
    assert schema_gen.main([str(tmp_path), "--check"]) == 0
    source = (tmp_path / "schema.usda").read_text(encoding="utf-8")
    (tmp_path / "schema.usda").write_text(
        source.replace('class "DivisemeFaceLandmarksAPI"', 'class "DivisemeFaceMarksAPI"'),
        encoding="utf-8")
    assert schema_gen.outdated(tmp_path) == ["generatedSchema.usda", "plugInfo.json"]
    assert schema_gen.main([str(tmp_path), "--check"]) == 1
    schema_gen.write(tmp_path)
    assert schema_gen.outdated(tmp_path) == []
    assert "DivisemeFaceMarksAPI" in (tmp_path / "plugInfo.json").read_text(encoding="utf-8")


def test_when_a_property_has_no_doc_then_generation_refuses(tmp_path):
    source = (schema_dir() / "schema.usda").read_text(encoding="utf-8")
    broken = source.replace(
        'doc = "The index into the mesh\'s points of each landmark, parallel to names."', "")
    assert broken != source
    (tmp_path / "schema.usda").write_text(broken, encoding="utf-8")
    with pytest.raises(StageError, match="needs a doc string"):
        schema_gen.generate(tmp_path / "schema.usda")


@pytest.mark.parametrize("name", [*APIS, s.DATABASE_TYPE])
def test_every_schema_and_property_is_registered_and_documented(name):
    definition = _definition(name)
    assert definition is not None, f"{name} is not registered"
    assert len(definition.GetDocumentation()) > 40
    props = set(definition.GetPropertyNames())
    assert props == _schema_constants()[name]
    for prop in props:
        doc = definition.GetPropertyDefinition(prop).GetDocumentation()
        assert len(doc) > 15, f"{prop} has no documentation"


def test_when_the_speech_api_is_applied_then_fallbacks_and_docs_come_from_the_schema():
    stage = Usd.Stage.CreateInMemory()
    prim = UsdSkel.Animation.Define(stage, "/Anim").GetPrim()
    assert not prim.HasAPI(s.SPEECH_API)
    assert prim.ApplyAPI(s.SPEECH_API)
    assert prim.HasAPI(s.SPEECH_API)
    fps = prim.GetAttribute(s.SPEECH_FPS)
    assert fps.Get() == 24.0 and not fps.HasAuthoredValue()
    assert fps.GetVariability() == Sdf.VariabilityUniform
    assert "frame rate" in fps.GetDocumentation()
    assert prim.GetAttribute(s.SPEECH_START_FRAME).Get() == 1001
    assert list(prim.GetAttribute(s.SPEECH_METHOD).GetMetadata("allowedTokens")) == list(s.METHODS)
    assert prim.GetRelationship(s.SPEECH_AUDIO)


def test_when_an_api_is_applied_to_the_wrong_prim_type_then_usd_refuses_it():
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/Mesh").GetPrim()
    assert not mesh.CanApplyAPI(s.ACTION_UNIT_API)[0]
    assert not mesh.CanApplyAPI(s.SPEECH_API)[0]
    assert mesh.CanApplyAPI(s.LANDMARKS_API)[0]
    with pytest.raises(StageError, match="/Mesh"):
        s.apply_action_unit(mesh, 1, "au01_roundedTeethClose")


def test_the_database_prim_type_is_concrete_with_its_fallbacks():
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/Db", s.DATABASE_TYPE)
    assert prim.IsA(s.DATABASE_TYPE)
    assert prim.GetAttribute(s.DB_SCHEMA_VERSION).Get() == "diviseme.Database.1"
    assert prim.GetAttribute(s.DB_TRANSITION_KINDS).GetMetadata("allowedTokens") == ["CV", "VC"]


def _run_python(code: str, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=60)


def test_when_pxr_pluginpath_name_is_set_then_usd_finds_the_schema_without_diviseme():
    from diviseme.console.env import plugin_path_value

    value = plugin_path_value(str(schema_dir()), None)
    code = ("import sys; from pxr import Usd; "
            "d = Usd.SchemaRegistry().FindConcretePrimDefinition('DivisemeDatabase'); "
            "a = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition('DivisemeSpeechAPI'); "
            "print(d is not None, a is not None, 'diviseme' in sys.modules)")
    assert _run_python(code).stdout.split() == ["False", "False", "False"]
    done = _run_python(code, {"PXR_PLUGINPATH_NAME": value})
    assert done.stdout.split() == ["True", "True", "False"], done.stderr


def test_when_usd_is_used_before_import_diviseme_then_helpers_say_how_to_fix_it():
    code = ("from pxr import Usd; Usd.SchemaRegistry(); import diviseme; "
            "from diviseme.usd.schema import ensure_registered\n"
            "try:\n    ensure_registered()\nexcept Exception as e:\n    print(e)")
    out = _run_python(code).stdout
    assert "not registered" in out and "PXR_PLUGINPATH_NAME=" in out


def test_action_unit_helpers_round_trip():
    stage = Usd.Stage.CreateInMemory()
    shape = UsdSkel.BlendShape.Define(stage, "/Face/au02").GetPrim()
    assert s.read_action_unit(shape) is None
    s.apply_action_unit(shape, 2, "au02_lipsPressed", "lips pressed", "mouth")
    au = s.read_action_unit(shape)
    assert (au.index, au.name, au.description, au.group) == (2, "au02_lipsPressed",
                                                             "lips pressed", "mouth")
    with pytest.raises(StageError, match="jaw"):
        s.apply_action_unit(shape, 2, "au02_lipsPressed", group="jaw")


def _tracks():
    items = [("_", 0.1), ("p", 0.1), ("A:", 0.2), ("_", 0.1)]
    return generate(Utterance.from_items(items, text="pa"), fps="23.976", start_frame=1001)


def test_speech_helpers_round_trip_the_tracks():
    tracks = _tracks()
    stage = Usd.Stage.CreateInMemory()
    anim = UsdSkel.Animation.Define(stage, "/Anim").GetPrim()
    stage.DefinePrim("/Db", s.DATABASE_TYPE)
    s.apply_speech(anim, tracks, database=stage.GetPrimAtPath("/Db"), audio="/Audio")
    speech = s.read_speech(anim)
    assert speech.phonemes == ["_", "p", "A:", "_"]
    assert speech.visemes == ["rest", "C1", "V1", "rest"]
    assert speech.starts == pytest.approx([0.0, 0.1, 0.2, 0.4])
    assert speech.ends == pytest.approx([0.1, 0.2, 0.4, 0.5])
    assert speech.stress == [-1] * 4 and speech.words == [-1] * 4
    assert speech.text == "pa" and speech.method == "diviseme"
    assert speech.fps == pytest.approx(24000 / 1001) and speech.start_frame == 1001
    assert (speech.database, speech.audio) == ("/Db", "/Audio")
    assert speech.phoneme_at(0.15) == "p" and speech.phoneme_at(0.05) is None
    assert speech.phoneme_at(0.7) is None
    assert speech.frame_seconds(1001 + 24000 / 1001) == pytest.approx(1.0)


def test_the_sdf_speech_writer_authors_what_the_usd_one_does():
    tracks = _tracks()
    layer = Sdf.Layer.CreateAnonymous(".usda")
    with Sdf.ChangeBlock():
        spec = Sdf.CreatePrimInLayer(layer, "/Anim")
        spec.specifier, spec.typeName = Sdf.SpecifierDef, "SkelAnimation"
        s.apply_speech_spec(spec, tracks, text="pa", database="/Db")
    opened = Usd.Stage.Open(layer)
    prim = opened.GetPrimAtPath("/Anim")
    assert prim.HasAPI(s.SPEECH_API)
    via_sdf = s.read_speech(prim)
    stage = Usd.Stage.CreateInMemory()
    other = UsdSkel.Animation.Define(stage, "/Anim").GetPrim()
    s.apply_speech(other, tracks, text="pa", database="/Db")
    assert via_sdf == s.read_speech(other)


def test_landmark_helpers_round_trip_and_refuse_mismatched_arrays():
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/Face").GetPrim()
    with pytest.raises(StageError, match="no DivisemeFaceLandmarksAPI"):
        s.read_landmarks(mesh)
    s.apply_landmarks(mesh, s.REQUIRED_LANDMARKS, range(6))
    assert s.read_landmarks(mesh) == {n: i for i, n in enumerate(s.REQUIRED_LANDMARKS)}
    with pytest.raises(StageError, match="6 landmark names but 5 indices"):
        s.apply_landmarks(mesh, s.REQUIRED_LANDMARKS, range(5))


def test_import_diviseme_registered_the_schema():
    assert diviseme.usd.registration.is_available()
