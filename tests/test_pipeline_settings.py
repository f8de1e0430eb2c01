"""diviseme.pipeline.ShotSettings: one typed, serialisable description of a shot."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from diviseme.errors import InputError
from diviseme.pipeline import LivingHead, ShotSettings, Source, flat_fields

EVERY_LIVING_HEAD = LivingHead(enabled=True, emotion="happy:0.5", emotion_marks=None,
                               blinks=False, brows=False, head_motion=False,
                               expressiveness=1.5, seed=7)


def test_when_settings_go_through_json_then_they_come_back_equal_with_an_exact_rate():
    settings = ShotSettings(Source("phonemes", "line.TextGrid", tier="phones"), method="cohen-massaro",
                            fps="50/3", start_frame=1, mapping="arkit", living_head=EVERY_LIVING_HEAD)
    doc = json.loads(settings.to_json())
    assert doc["schema"] == "diviseme.ShotSettings.1"
    assert doc["fps"] == "50/3"
    back = ShotSettings.from_dict(doc)
    assert back == settings
    assert back.fps == Fraction(50, 3)


def test_when_written_without_defaults_then_only_the_changed_fields_remain():
    settings = ShotSettings(Source("phonemes", "a.json"), living_head=LivingHead(seed=3))
    doc = settings.to_dict(defaults=False)
    assert doc == {"schema": "diviseme.ShotSettings.1", "source": {"path": "a.json"},
                   "living_head": {"seed": 3}}
    assert ShotSettings.from_dict(doc) == settings


def test_when_23_976_is_given_then_the_rate_is_24000_over_1001():
    assert ShotSettings(Source("text", text="Hi."), fps="23.976").fps == Fraction(24000, 1001)


@pytest.mark.parametrize("doc, message", [
    ({"source": {"path": "a.json"}, "speed": 2}, "unknown setting speed"),
    ({"source": {"path": "a.json", "voices": "en"}}, "unknown setting source.voices"),
    ({"source": {"path": "a.json"}, "start_frame": "ten"}, "start_frame 'ten' is not a whole number"),
    ({"source": {"path": "a.json"}, "living_head": {"blinks": "maybe"}}, "use true or false"),
    ({"source": {"kind": "phonemes"}}, "needs a path"),
    ({"source": {"path": "a.json"}, "method": "magic"}, "use one of diviseme, cohen-massaro"),
    ({"source": {"path": "a.json"}, "living_head": {"seed": -1}}, "must be 0 or more"),
    ({"schema": "diviseme.ShotSettings.9", "source": {"path": "a.json"}},
     "this version reads diviseme.ShotSettings.1"),
])
def test_when_a_setting_is_bad_then_one_message_names_it(doc, message):
    with pytest.raises(InputError) as caught:
        ShotSettings.from_dict(doc, "shot.json")
    assert message in str(caught.value)
    assert str(caught.value).startswith("shot.json: ")


def test_when_flat_names_are_given_then_they_reach_their_sections():
    settings = ShotSettings.from_flat({"source": Source("phonemes", "a.json"), "seed": "4",
                                       "blinks": "no", "motion": "yes", "fps": "25",
                                       "camera": "false"})
    assert settings.living_head.seed == 4 and settings.living_head.blinks is False
    assert settings.fps == 25 and settings.camera is False
    assert settings.flat()["seed"] == 4
    assert {"seed", "emotion", "blinks", "brows", "head_motion", "expressiveness", "motion",
            "emotion_marks", "emotion_set", "motion_parameters"} <= set(flat_fields())


def test_when_a_flat_name_is_unknown_then_the_known_ones_are_listed():
    with pytest.raises(InputError, match="unknown setting 'sed'; known: .*seed"):
        ShotSettings.from_flat({"sed": "1"})


@pytest.mark.parametrize("loader, schema", [
    ("diviseme.motion.emotion:load_emotion_set", "diviseme.EmotionSet"),
    ("diviseme.visemes:load_viseme_table", "diviseme.VisemeTable"),
    ("diviseme.database_file:load_database", "diviseme.Database"),
])
def test_when_a_data_file_has_an_unknown_version_then_it_is_refused_naming_the_supported_one(
        tmp_path, loader, schema):
    import importlib

    from diviseme.errors import DivisemeError

    module, name = loader.split(":")
    path = tmp_path / "data.json"
    path.write_text(json.dumps({"schema": f"{schema}.9"}))
    with pytest.raises(DivisemeError) as caught:
        getattr(importlib.import_module(module), name)(path)
    assert str(caught.value) == (f"{path}: schema '{schema}.9' is not a version this diviseme "
                                 f"reads; it reads {schema}.1")


def test_when_a_sample_is_of_the_old_version_then_it_is_refused_naming_version_2(tmp_path):
    from diviseme.console.samples import load_sample

    (tmp_path / "sample.json").write_text('{"schema": "diviseme.Sample.1", "input": "a.json"}')
    with pytest.raises(InputError, match="it reads diviseme.Sample.2"):
        load_sample(tmp_path)


def test_every_public_function_and_class_of_the_api_has_a_docstring():
    import importlib
    import inspect

    missing = []
    for name in ("diviseme.pipeline", "diviseme.pipeline.settings", "diviseme.pipeline.shot",
                 "diviseme.pipeline.render", "diviseme.registry", "diviseme.exporters",
                 "diviseme.readers"):
        module = importlib.import_module(name)
        assert module.__doc__, name
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                if not inspect.getdoc(obj):
                    missing.append(f"{name}.{attr}")
                for meth, member in vars(obj).items() if inspect.isclass(obj) else ():
                    if inspect.isfunction(member) and not meth.startswith("_") \
                            and not inspect.getdoc(member):
                        missing.append(f"{name}.{attr}.{meth}")
    assert missing == []


def test_every_top_level_setting_is_a_manifest_column():
    from diviseme.batch.manifest import COLUMNS

    assert {n for n, section in flat_fields().items() if section != "source"} - set(COLUMNS) \
        == set()


@pytest.mark.parametrize("command", ["generate", "say", "sync"])
def test_every_option_of_a_shot_command_is_a_setting_or_says_where_its_output_goes(command):
    import importlib

    parser = importlib.import_module(f"diviseme.console.{command}").build_parser()
    outputs = {"help", "debug", "quiet", "output", "add_to", "layer", "wav", "save_alignment",
               "list_voices", "input", "line", "recording", "text_file", "transcript",
               "transcript_file", "stream", "realtime"}
    names = set(flat_fields())
    unmapped = [a.dest for a in parser._actions if a.dest not in outputs
                and a.dest not in names and a.dest.removeprefix("no_") not in names]
    assert unmapped == []


@pytest.mark.parametrize("fps", ["24", "23.976", "50/3", "30000/1001"])
def test_when_only_the_source_is_read_then_the_frame_range_is_the_generators(repo_root, fps):
    from diviseme.pipeline import frame_range, make_tracks, read_source

    for line in sorted((repo_root / "sample_stages" / "batch" / "lines").glob("*.[jp]*")):
        settings = ShotSettings(Source("phonemes", str(line)), fps=fps, start_frame=7)
        tracks = make_tracks(settings, read_source(settings).utterance)
        assert frame_range(settings) == (tracks.start_frame, tracks.end_frame) == \
            (7, 7 + len(tracks.times) - 1), line.name
