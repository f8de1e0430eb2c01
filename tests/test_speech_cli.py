"""diviseme say and diviseme sync end to end: files written, messages, nothing half-written."""

from __future__ import annotations

import wave

import pytest
from pxr import Usd, UsdMedia
from usd_test_heads import au_head

from diviseme.console import say, sync
from diviseme.speech import espeak


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    return au_head(tmp_path_factory.mktemp("head") / "head.usda")


@pytest.fixture(scope="module")
def said(tmp_path_factory, head):
    out = tmp_path_factory.mktemp("say")
    shot = out / "shot.usda"
    code = say.main(["Affluence, and the mute muffled the horn.", "-o", str(shot), "--head",
                     str(head), "-q"])
    assert code == 0
    return shot


def test_when_say_runs_then_the_shot_lists_espeaks_phonemes_and_plays_its_audio(said):
    wav = said.with_suffix(".wav")
    with wave.open(str(wav)) as w:
        rate, width, frames = w.getframerate(), w.getsampwidth(), w.getnframes()
    assert (rate, width) == (48000, 3)
    expected = espeak.synthesise("Affluence, and the mute muffled the horn.", voice="en")
    assert abs(frames / rate - expected.duration) < 1e-3
    stage = Usd.Stage.Open(str(said))
    audio = UsdMedia.SpatialAudio(stage.GetPrimAtPath("/World/Audio"))
    assert audio.GetFilePathAttr().Get().path == "./shot.wav"
    fps = stage.GetFramesPerSecond()
    assert stage.GetStartTimeCode() == 1001
    assert (stage.GetEndTimeCode() - 1001) / fps >= expected.duration - 1.0 / fps
    anim = [p for p in stage.Traverse() if p.GetTypeName() == "SkelAnimation"][0]
    phonemes = list(anim.GetAttribute("diviseme:speech:phonemes").Get())
    assert phonemes[:7] == ["{", "f", "l", "u:", "@", "n", "s"]
    spoken = [e.text for e in expected.events if e.kind == "phoneme" and not e.text.startswith("_")]
    assert len([p for p in phonemes if p != "_"]) == len(spoken)


def test_when_sync_runs_on_say_audio_then_it_writes_a_shot_and_a_textgrid(said, head, tmp_path):
    shot, grid = tmp_path / "sync.usda", tmp_path / "sync.TextGrid"
    code = sync.main([str(said.with_suffix(".wav")), "--transcript",
                      "Affluence, and the mute muffled the horn.", "-o", str(shot), "--head",
                      str(head), "--save-alignment", str(grid), "--fps", "25", "-q"])
    assert code == 0
    stage = Usd.Stage.Open(str(shot))
    assert stage.GetFramesPerSecond() == 25
    from diviseme.readers import read_utterance

    back = read_utterance(grid)
    assert back.words[:3] == ("affluence", "and", "the")
    assert "m" in back.symbols()


@pytest.mark.parametrize("argv, message", [
    (["   "], "the text is empty"),
    (["hello", "--voice", "xx-nope"], "unknown voice 'xx-nope'"),
    (["hello", "--audio-rate", "loud"], "--audio-rate"),
])
def test_when_say_gets_bad_input_then_one_line_says_why_and_nothing_is_written(
        tmp_path, capsys, head, argv, message):
    code = say.main([*argv, "-o", str(tmp_path / "s.usda"), "--head", str(head)])
    err = capsys.readouterr().err
    assert code == 1 and message in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_when_the_shot_cannot_be_written_then_say_leaves_no_wav(tmp_path, capsys):
    code = say.main(["hello", "-o", str(tmp_path / "s.usda"), "--head", str(tmp_path / "none.usda")])
    assert code == 1 and "error" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_when_sync_gets_bad_audio_or_transcript_then_one_line_says_why(tmp_path, capsys, head,
                                                                       shared_data):
    corrupt = tmp_path / "corrupt.wav"
    corrupt.write_bytes(b"RIFF\x00\x00\x00\x00WAVEjunkjunk")
    silent = tmp_path / "silent.wav"
    with wave.open(str(silent), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(b"\0\0" * 16000)
    arctic = str(shared_data / "audio" / "arctic_a0009.wav")
    cases = [
        ([str(corrupt), "--transcript", "hello"], "corrupt WAV"),
        ([str(silent), "--transcript", "hello"], "the audio is silent"),
        ([arctic, "--transcript", "The quick brown fox jumps over the lazy dog."],
         "does not match the transcript"),
        ([arctic, "--transcript", "  "], "the transcript is empty"),
    ]
    out = tmp_path / "out"
    for argv, message in cases:
        code = sync.main([*argv, "-o", str(out / "s.usda"), "--head", str(head),
                          "--save-alignment", str(out / "s.TextGrid")])
        err = capsys.readouterr().err
        assert code == 1 and message in err, err
        assert len(err.strip().splitlines()) == 1
        assert not out.exists() or list(out.iterdir()) == []
