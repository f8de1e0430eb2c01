"""The stream protocol: its schema, the Session's answers and `diviseme stream` on JSON lines."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from diviseme.pipeline.settings import LivingHead, ShotSettings, Source
from diviseme.pipeline.shot import make_tracks
from diviseme.readers import read_utterance
from diviseme.stream import offline_frames
from diviseme.stream.protocol import PROTOCOL, Session, check_client, schema

REPO = Path(__file__).resolve().parent.parent
LINE = REPO / "sample_stages" / "shots" / "living-head" / "input.json"


def _phones(utterance) -> list[dict]:
    out = []
    for p in utterance.phones:
        item = {"phone": p.symbol, "start": p.start, "end": p.end}
        if p.stress is not None:
            item["stress"] = p.stress
        if p.word is not None:
            item["word"], item["word_index"] = utterance.words[p.word], p.word
        out.append(item)
    return out


def _validator():
    return jsonschema.Draft202012Validator(schema())


def test_when_the_schema_is_loaded_then_it_is_valid_json_schema_with_its_tag():
    doc = schema()
    assert doc["schema"] == PROTOCOL == "diviseme.StreamProtocol.1"
    jsonschema.Draft202012Validator.check_schema(doc)


def test_when_a_line_streams_as_messages_then_the_frames_equal_the_offline_tracks():
    u = read_utterance(LINE)
    settings = ShotSettings(source=Source(kind="text"),
                            living_head=LivingHead(emotion="happy:0.5", seed=1))
    session = Session(settings)
    phones = _phones(u)
    sent = [session.ready()]
    for i in range(0, len(phones), 3):
        sent += session.handle(json.dumps({"type": "phonemes", "phones": phones[i:i + 3]}))
    sent += session.handle('{"type": "end"}')
    validator = _validator()
    for m in sent:
        validator.validate(m)
    frames = [m for m in sent if m["type"] == "frame"]
    expected = [f.to_message() for f in offline_frames(make_tracks(settings, u))]
    assert frames == expected
    end = [m for m in sent if m["type"] == "end"][0]
    assert (end["frames"], end["first_frame"], end["last_frame"]) == (
        len(expected), 1001, 1000 + len(expected))
    assert sent[0]["joint_names"] == ["root/neck", "root/neck/head"]
    assert "blinkLeft" in sent[0]["au_names"] and sent[-1]["type"] == "ready"


@pytest.mark.parametrize("line, field, words", [
    ("{not json", None, "not valid JSON"),
    ('[1, 2]', None, "JSON object"),
    ('{"type": "dance"}', "type", "use one of text, phonemes, listen, pcm, end, reset"),
    ('{"type": "phonemes"}', "phones", "required"),
    ('{"type": "phonemes", "phones": [{"phone": "m", "start": "0", "end": 1}]}',
     "phones[0].start", "not of type 'number'"),
    ('{"type": "phonemes", "phones": [{"phone": "m", "start": 0, "end": 1, "pitch": 3}]}',
     "phones[0].pitch", "not allowed"),
    ('{"type": "phonemes", "phones": [{"phone": "qq", "start": 0, "end": 1}]}',
     "phones[0].phone", "unknown phoneme 'qq'"),
    ('{"type": "phonemes", "phones": [{"phone": "m", "start": 0.5, "end": 0.5}]}',
     "phones[0].end", "not after its start"),
    ('{"type": "phonemes", "phones": [{"phone": "m", "start": 0, "end": 0.2},'
     ' {"phone": "A:", "start": 0.1, "end": 0.3}]}', "phones[1].start", "not overlap"),
    ('{"type": "end"}', "type", "nothing to end"),
])
def test_when_a_message_is_bad_then_the_error_names_its_field_and_the_session_goes_on(
        line, field, words):
    session = Session(ShotSettings(source=Source(kind="text")), living_head=False)
    answer = session.handle(line)
    errors = [m for m in answer if m["type"] == "error"]
    assert len(errors) == 1 and errors[0]["field"] == field and words in errors[0]["message"]
    _validator().validate(errors[0])
    good = session.handle('{"type": "phonemes", "phones": [{"phone": "A:", "start": 1.0, '
                          '"end": 1.3}]}')
    assert not [m for m in good if m["type"] == "error"]
    assert session.handle('{"type": "end"}')[-2]["type"] == "end"


def test_when_phones_run_ahead_of_the_wall_clock_then_the_session_refuses_them():
    now = [100.0]
    session = Session(ShotSettings(source=Source(kind="text")), living_head=False,
                      max_ahead_s=1.0, clock=lambda: now[0])
    ok = session.handle({"type": "phonemes", "phones": [{"phone": "m", "start": 0, "end": 0.9}]})
    assert not [m for m in ok if m["type"] == "error"]
    late = session.handle({"type": "phonemes", "phones": [{"phone": "A:", "start": 0.9, "end": 2.5}]})
    assert late[-1]["field"] == "phones[0].end" and "ahead of real time" in late[-1]["message"]
    now[0] += 2.0  # two seconds later the same phone is in time
    assert not [m for m in session.handle(
        {"type": "phonemes", "phones": [{"phone": "A:", "start": 0.9, "end": 2.5}]})
        if m["type"] == "error"]


def test_when_too_many_phones_wait_for_their_frames_then_the_utterance_is_dropped():
    session = Session(ShotSettings(source=Source(kind="text")), living_head=False, max_pending=8)
    consonants = [{"phone": "s", "start": 0.1 * i, "end": 0.1 * (i + 1)} for i in range(12)]
    answer = session.handle({"type": "phonemes", "phones": consonants})  # no vowel to end them
    error = [m for m in answer if m["type"] == "error"][0]
    assert error["field"] == "phones" and "at most 8" in error["message"]
    assert answer[-1]["type"] == "ready" and not session.open


def test_when_messages_are_piped_through_diviseme_stream_then_frames_come_as_json_lines():
    u = read_utterance(LINE)
    lines = [json.dumps({"type": "phonemes", "phones": _phones(u)[:6]}),
             "this is not json",
             json.dumps({"type": "phonemes", "phones": _phones(u)[6:]})]
    run = subprocess.run([sys.executable, "-m", "diviseme", "stream", "--no-motion",
                          "--fps", "30"], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    out = [json.loads(x) for x in run.stdout.splitlines()]
    validator = _validator()
    for m in out:
        validator.validate(m)
    assert out[0]["type"] == "ready" and out[0]["fps"] == "30/1"
    assert [m["type"] for m in out if m["type"] == "error"] == ["error"]
    frames = [m for m in out if m["type"] == "frame"]
    settings = ShotSettings(source=Source(kind="text"), fps=30,
                            living_head=LivingHead(enabled=False))
    assert frames == [f.to_message() for f in offline_frames(make_tracks(settings, u))]
    assert out[-2]["type"] == "end"  # the open utterance ended at the end of the input


def test_when_check_client_reads_a_good_message_then_it_returns_the_object():
    assert check_client('{"type": "reset"}') == {"type": "reset"}


def test_when_a_text_message_comes_then_the_spoken_audio_and_its_frames_follow():
    import base64

    import numpy as np

    from diviseme.speech.synthesis import speak

    settings = ShotSettings(source=Source(kind="text"), living_head=LivingHead(seed=2))
    answer = Session(settings).handle({"type": "text", "text": "Hello, world."})
    speech = speak("Hello, world.", source="text message")
    audio = [m for m in answer if m["type"] == "audio"]
    pcm = np.frombuffer(b"".join(base64.b64decode(m["data"]) for m in audio), "<i2")
    expected = np.clip(np.round(speech.audio.samples.astype(np.float64) * 32768), -32768, 32767)
    assert audio[0]["rate"] == speech.audio.rate and np.array_equal(pcm, expected)
    assert [m["start"] for m in audio] == [i * 2205 / 22050 for i in range(len(audio))]
    frames = [m for m in answer if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(settings, speech.utterance))]
    first_frame = next(i for i, m in enumerate(answer) if m["type"] == "frame")
    assert first_frame < len(answer) // 2  # frames come between the audio chunks, not after all


def test_when_text_lines_are_piped_through_diviseme_stream_then_each_is_spoken_and_errors_named():
    lines = [json.dumps({"type": "text", "text": "Watch the log float in the wide river."}),
             json.dumps({"type": "text", "text": "\u200b\u200b"}),
             json.dumps({"type": "text", "text": "Hello.", "voice": "xx-nope"}),
             json.dumps({"type": "text", "text": "The fire was hot."})]
    run = subprocess.run([sys.executable, "-m", "diviseme", "stream", "--fps", "30"],
                         input="\n".join(lines) + "\n", capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    out = [json.loads(x) for x in run.stdout.splitlines()]
    settings = ShotSettings(source=Source(kind="text"), fps=30)
    session = Session(settings)
    expected = [session.ready()] + [m for line in lines for m in session.handle(line)]
    assert out == expected
    errors = [(m["field"], m["message"][:30]) for m in out if m["type"] == "error"]
    assert errors == [("text", "eSpeak NG found nothing to spe"),
                      ("voice", "unknown voice 'xx-nope'; Engli")]
    assert [m["type"] for m in out].count("end") == 2


def test_when_a_text_line_holds_a_phoneme_the_table_lacks_then_unknown_rest_makes_it_rest(
        monkeypatch):
    """French eSpeak NG gives /'u/, here missing from its table (espeak_table_gap.py): an
    error by default, as for every input; a rest with the session's ``--unknown rest``,
    and the line is spoken."""
    from espeak_table_gap import without_french_u

    without_french_u(monkeypatch)
    line = {"type": "text", "text": "Bonjour à tous, je suis très content.", "voice": "fr"}
    strict = Session(ShotSettings(source=Source(kind="text")))
    out = strict.handle(line)
    assert [m["type"] for m in out][-2:] == ["error", "ready"]  # where it is spoken
    assert "end" not in [m["type"] for m in out]
    assert "unknown phoneme" in out[-2]["message"] and "--unknown rest" in out[-2]["message"]
    lenient = Session(ShotSettings(source=Source(kind="text", unknown="rest")))
    out = lenient.handle(line)
    kinds = [m["type"] for m in out]
    assert "error" not in kinds and kinds[-2:] == ["end", "ready"]
    assert sum(k == "frame" for k in kinds) == out[-2]["frames"] > 30
