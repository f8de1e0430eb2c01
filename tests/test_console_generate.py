"""`diviseme generate` end to end, and one clear error for each kind of bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from pxr import Usd
from usd_test_heads import arkit_head, au_head, au_offsets, build_head

from diviseme.console import main as diviseme
from diviseme.usd import shot as shot_module

AFFLUENCE = [("_", 0.15), ("{", 0.13), ("f", 0.10), ("l", 0.07), ("u:", 0.14), ("@", 0.06),
             ("n", 0.07), ("s", 0.13), ("_", 0.15)]


@pytest.fixture
def utterance(tmp_path):
    path = tmp_path / "affluence.json"
    path.write_text(json.dumps({"schema": "diviseme.Utterance.1", "text": "affluence",
                                "phonemes": [{"symbol": s, "duration": d} for s, d in AFFLUENCE]}))
    return path


def _files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def _one_error(capsys, *expected):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("diviseme generate: error: ") and "Traceback" not in err[0]
    for text in expected:
        assert text in err[0], err[0]
    return err[0]


def test_when_generating_then_the_shot_and_its_layer_are_written(tmp_path, utterance, capsys):
    head = au_head(tmp_path / "head.usda")
    out = tmp_path / "shots" / "aff" / "shot.usda"
    assert diviseme(["generate", str(utterance), "--head", str(head), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "AUs bound by names" in err and "frames 1001-1025" in err
    stage = Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim").GetAttribute(
        "blendShapeWeights").GetNumTimeSamples() == 25
    assert (out.parent / "shot.anim.usdc").is_file()


def test_when_usda_is_asked_then_every_layer_written_is_text_and_the_weights_agree(
        tmp_path, utterance):
    head = au_head(tmp_path / "head.usda")
    text, crate = tmp_path / "text" / "shot.usda", tmp_path / "crate" / "shot.usda"
    assert diviseme(["generate", str(utterance), "--head", str(head), "-o", str(text),
                     "--layer-format", "usda", "-q"]) == 0
    assert diviseme(["generate", str(utterance), "--head", str(head), "-o", str(crate), "-q"]) == 0
    assert _files(text.parent) == ["shot.anim.usda", "shot.usda"]
    assert (text.parent / "shot.anim.usda").read_bytes().startswith(b"#usda 1.0")
    assert (crate.parent / "shot.anim.usdc").read_bytes().startswith(b"PXR-USDC")
    stages = [Usd.Stage.Open(str(s)) for s in (text, crate)]
    weights = [s.GetPrimAtPath("/World/Head/Skel/SpeechAnim").GetAttribute("blendShapeWeights")
               for s in stages]
    assert weights[0].GetTimeSamples() == weights[1].GetTimeSamples()
    assert list(weights[0].Get(1010)) == list(weights[1].Get(1010))
    assert max(weights[0].Get(1010)) > 0.1  # a frame where the mouth moves


def test_when_the_layer_format_is_unknown_then_refused_naming_the_choices(utterance, capsys):
    with pytest.raises(SystemExit) as exit_:
        diviseme(["generate", str(utterance), "-o", "shot.usda", "--layer-format", "abc"])
    assert exit_.value.code == 2
    assert "--layer-format: invalid choice: 'abc' (choose from 'usdc', 'usda')" in \
        capsys.readouterr().err


def test_when_options_are_given_then_they_reach_the_layers(tmp_path, utterance, capsys):
    head = arkit_head(tmp_path / "head.usda")
    out = tmp_path / "shot.usdc"
    argv = ["generate", str(utterance), "--head", str(head), "--mapping", "arkit", "-o", str(out),
            "--layer", str(tmp_path / "anim.usda"), "--fps", "25", "--start-frame", "1",
            "--no-camera", "--text", "a fluent line", "-q"]
    assert diviseme(argv) == 0
    assert capsys.readouterr().err == ""
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == 25 and stage.GetStartTimeCode() == 1
    assert not stage.GetPrimAtPath("/World/Camera")
    anim = stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")
    assert "jawOpen" in anim.GetAttribute("blendShapes").Get()
    assert anim.GetAttribute("diviseme:speech:text").Get() == "a fluent line"


def test_when_cohen_massaro_is_asked_then_the_method_is_recorded(tmp_path, utterance):
    pytest.importorskip("diviseme.methods.cohen_massaro")
    head = au_head(tmp_path / "head.usda")
    out = tmp_path / "cm.usda"
    assert diviseme(["generate", str(utterance), "--head", str(head), "-o", str(out),
                     "--method", "cohen-massaro", "-q"]) == 0
    stage = Usd.Stage.Open(str(out))
    anim = stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")
    assert anim.GetAttribute("diviseme:speech:method").Get() == "cohen-massaro"


def test_when_no_head_is_given_then_the_sample_head_is_used(tmp_path, utterance, monkeypatch):
    monkeypatch.setenv(shot_module.HEAD_ENV, str(au_head(tmp_path / "sample.usda")))
    out = tmp_path / "shot.usda"
    assert diviseme(["generate", str(utterance), "-o", str(out), "-q"]) == 0
    assert "../sample.usda" not in out.read_text() and "./sample.usda" in out.read_text()


def test_when_the_head_cannot_be_opened_then_one_line_and_nothing_written(tmp_path, utterance,
                                                                          capsys):
    head = tmp_path / "broken.usda"
    head.write_text("#usda 1.0\ndef Xform \"Head\" {{{ not usd\n")
    out = tmp_path / "out" / "shot.usda"
    assert diviseme(["generate", str(utterance), "--head", str(head), "-o", str(out)]) == 1
    _one_error(capsys, "broken.usda", "cannot open as a USD stage")
    assert not (tmp_path / "out").exists()


def test_when_the_head_file_is_missing_then_it_is_named(tmp_path, utterance, capsys):
    assert diviseme(["generate", str(utterance), "--head", str(tmp_path / "nope.usda"),
                     "-o", str(tmp_path / "shot.usda")]) == 1
    _one_error(capsys, "nope.usda", "no such file")


def test_when_the_old_text_name_of_the_bundled_head_is_given_then_the_crate_beside_is_named(
        repo_root, tmp_path, utterance, capsys):
    old = repo_root / "sample_stages" / "head" / "head.usda"  # the bundled head is head.usdc
    assert diviseme(["generate", str(utterance), "--head", str(old),
                     "-o", str(tmp_path / "shot.usda")]) == 1
    line = _one_error(capsys, f"{old}: no such file; head.usdc is beside it")
    assert line.endswith("head.usdc is beside it")
    assert not (tmp_path / "shot.usda").exists()


def test_when_the_head_has_no_skelroot_then_refused(tmp_path, utterance, capsys):
    head = build_head(tmp_path / "head.usda", au_offsets(), skel_root=False)
    assert diviseme(["generate", str(utterance), "--head", str(head),
                     "-o", str(tmp_path / "o" / "shot.usda")]) == 1
    _one_error(capsys, "head.usda", "no SkelRoot found")
    assert _files(tmp_path) == ["affluence.json", "head.usda"]


def test_when_the_mesh_has_no_blendshapes_then_refused_naming_the_skelroot(tmp_path, utterance,
                                                                           capsys):
    head = build_head(tmp_path / "head.usda", au_offsets(), blendshapes=False)
    assert diviseme(["generate", str(utterance), "--head", str(head),
                     "-o", str(tmp_path / "o" / "shot.usda")]) == 1
    _one_error(capsys, "head.usda </Head>", "no mesh under this SkelRoot has AU blendshapes")
    assert _files(tmp_path) == ["affluence.json", "head.usda"]


def test_when_the_head_misses_aus_then_they_are_listed(tmp_path, utterance, capsys):
    shapes = {k: v for k, v in au_offsets().items() if k != "au07_roundedOpen"}
    head = build_head(tmp_path / "head.usda", shapes)
    assert diviseme(["generate", str(utterance), "--head", str(head),
                     "-o", str(tmp_path / "o" / "shot.usda")]) == 1
    _one_error(capsys, "missing 1 of the 13", "au07_roundedOpen")
    assert not (tmp_path / "o").exists()


def test_when_the_mapping_names_absent_shapes_then_they_are_listed(tmp_path, utterance, capsys):
    mapping = tmp_path / "rig.json"
    mapping.write_text(json.dumps({"schema": "diviseme.Mapping.1", "action_units": {
        "au01_roundedTeethClose": {"shapes": {"lipsForward": 1.0}},
        "au09_jawOpenWide": {"shapes": {"jawOpen": 1.0, "jawDrop": 0.5}}}}))
    head = arkit_head(tmp_path / "head.usda")
    assert diviseme(["generate", str(utterance), "--head", str(head), "--mapping", str(mapping),
                     "-o", str(tmp_path / "o" / "shot.usda")]) == 1
    _one_error(capsys, "rig.json", "does not have: lipsForward, jawDrop")
    assert not (tmp_path / "o").exists()


def test_when_the_output_cannot_be_written_then_refused_and_nothing_left(tmp_path, utterance,
                                                                         capsys):
    head = au_head(tmp_path / "head.usda")
    (tmp_path / "blocked").write_text("a file, not a folder")
    assert diviseme(["generate", str(utterance), "--head", str(head),
                     "-o", str(tmp_path / "blocked" / "sub" / "shot.usda")]) == 1
    _one_error(capsys, "blocked", "cannot")
    assert _files(tmp_path) == ["affluence.json", "blocked", "head.usda"]


def test_when_the_output_is_not_usd_then_refused(tmp_path, utterance, capsys):
    head = au_head(tmp_path / "head.usda")
    assert diviseme(["generate", str(utterance), "--head", str(head),
                     "-o", str(tmp_path / "shot.abc")]) == 1
    _one_error(capsys, "shot.abc", "must end in")


def test_when_the_audio_is_missing_then_refused(tmp_path, utterance, capsys):
    head = au_head(tmp_path / "head.usda")
    assert diviseme(["generate", str(utterance), "--head", str(head), "--audio",
                     str(tmp_path / "gone.wav"), "-o", str(tmp_path / "shot.usda")]) == 1
    _one_error(capsys, "gone.wav", "no such audio file")
    assert not (tmp_path / "shot.usda").exists()


def test_when_measure_is_given_a_broken_stage_then_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.usda"
    bad.write_text("not usd at all")
    assert diviseme(["measure", str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("diviseme measure: error: ") and "bad.usda" in err[0]


def test_the_installed_command_exits_non_zero_without_a_traceback(tmp_path, utterance):
    head = build_head(tmp_path / "head.usda", au_offsets(), skel_root=False)
    entry = "import sys; from diviseme.console import main; sys.exit(main())"
    run = subprocess.run([sys.executable, "-c", entry, "generate", str(utterance),
                          "--head", str(head), "-o", str(tmp_path / "shot.usda")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1 and "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1 and "no SkelRoot" in run.stderr
