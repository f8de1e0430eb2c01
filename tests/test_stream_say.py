"""`diviseme say --stream`: the spoken line as protocol messages, equal to the offline shot's frames."""

from __future__ import annotations

import base64
import json
import subprocess
import sys

import numpy as np
import pytest

from diviseme.pipeline.settings import LivingHead, ShotSettings, Source
from diviseme.pipeline.shot import make_tracks
from diviseme.speech.synthesis import speak
from diviseme.stream import offline_frames

LINE = "Philip thought she was too happy to leave."


def test_when_say_streams_a_line_then_its_audio_and_frames_are_the_offline_ones():
    run = subprocess.run([sys.executable, "-m", "diviseme", "say", LINE, "--stream", "--seed", "3",
                          "--fps", "25"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    out = [json.loads(x) for x in run.stdout.splitlines()]
    assert out[0]["type"] == "ready" and out[-1]["type"] == "end"
    speech = speak(LINE)
    settings = ShotSettings(source=Source(kind="text", text=LINE), fps=25,
                            living_head=LivingHead(seed=3))
    frames = [m for m in out if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(settings, speech.utterance))]
    pcm = np.frombuffer(b"".join(base64.b64decode(m["data"]) for m in out if m["type"] == "audio"),
                        "<i2")
    assert len(pcm) == len(speech.audio.samples) and np.abs(pcm).max() > 1000
    kinds = [m["type"] for m in out]
    assert kinds.index("frame") < len(kinds) - 1 - kinds[::-1].index("audio")  # interleaved


def test_when_realtime_is_asked_without_stream_then_say_refuses_in_one_line():
    run = subprocess.run([sys.executable, "-m", "diviseme", "say", "Hi", "--realtime", "-o",
                          "never.usda"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and "give --stream too" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


LINES = [
    "affluence",  # the sample shots' lines (sample_stages/shots/*/input.json)
    "Hi, father thought she was very smooth.",
    "pip fif sis SiS TiT kik tit wiw",
    "On 12 March 2024, at 3:45 p.m., Dr. Smith paid $1,250.50 (plus 7% tax)!",
    "The fire was hot, and our tower stood by the choir.",
]


def _live_and_offline(line: str, settings: ShotSettings):
    from diviseme.speech.synthesis import LiveSpeech
    from diviseme.stream.protocol import Session

    live = list(Session(settings).speak_live(LiveSpeech(line, source="text argument")))
    speech = speak(line, source="text argument")
    whole = list(Session(settings).speak(speech))
    return live, whole, speech


@pytest.mark.parametrize("line", LINES)
@pytest.mark.parametrize("method", ["diviseme", "cohen-massaro"])
def test_when_a_line_is_streamed_as_espeak_speaks_then_frames_and_audio_are_the_offline_ones(
        line, method):
    settings = ShotSettings(source=Source(kind="text", text=line), method=method, fps=25,
                            living_head=LivingHead(seed=3))
    live, whole, speech = _live_and_offline(line, settings)
    frames = [m for m in live if m["type"] == "frame"]
    assert frames == [f.to_message() for f in offline_frames(make_tracks(settings,
                                                                          speech.utterance))]
    pcm = np.frombuffer(b"".join(base64.b64decode(m["data"]) for m in live
                                 if m["type"] == "audio"), "<i2")
    expected = np.round(speech.audio.samples.astype(np.float64) * 32768).astype("<i2")
    assert np.array_equal(pcm, expected)
    assert live == whole  # the same messages in the same order as the whole line's


def test_when_a_paragraph_is_streamed_then_its_first_audio_comes_while_espeak_still_speaks(
        shared_data):
    from diviseme.speech import espeak
    from diviseme.speech.synthesis import LiveSpeech
    from diviseme.stream.protocol import Session

    text = " ".join((shared_data / "audio" / "harvard-sentences-list30.txt").read_text().split())
    paragraph = f"{text} {text}"
    total = sum(1 for _ in espeak.synthesise_chunks(paragraph))
    settings = ShotSettings(source=Source(kind="text"), living_head=LivingHead(seed=1))
    messages = Session(settings).speak_live(LiveSpeech(paragraph))
    seen = []
    for m in messages:
        seen.append(m)
        if m["type"] == "frame":
            break
    assert seen[0]["type"] == "audio" and seen[0]["start"] == 0
    made = espeak.synthesis_progress()
    assert made is not None and made < total // 4  # eSpeak NG has a long way still to go
    rest = list(messages)
    assert rest[-2]["type"] == "end" and seen + rest == list(Session(settings).speak(
        speak(paragraph)))
    assert espeak.synthesis_progress() is None


def test_when_say_streams_text_with_nothing_to_speak_then_it_writes_nothing_and_says_why():
    run = subprocess.run([sys.executable, "-m", "diviseme", "say", "\u200b\u200b", "--stream"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and run.stdout == ""
    assert "nothing to speak" in run.stderr and len(run.stderr.strip().splitlines()) == 1


# French's table as a data file made for an older eSpeak NG might hold it: without /u/
# (which the English table lacks too), so the mnemonic 'u reaches the stream unknown
_WITHOUT_FRENCH_U = """
import sys
from diviseme import phone_features
real = phone_features.table_phonemes
phone_features.table_phonemes = lambda t: {k: v for k, v in real(t).items() if k != "u"}
from diviseme.console.say import main
sys.exit(main(sys.argv[1:]))
"""


def test_when_say_streams_a_line_with_an_unknown_phoneme_then_the_stream_stops_with_one_error():
    run = subprocess.run([sys.executable, "-c", _WITHOUT_FRENCH_U, "Bonjour, je suis là.",
                          "--voice", "fr", "--stream"], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 1 and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "unknown phoneme \"'u\"" in run.stderr
    sent = [json.loads(x) for x in run.stdout.splitlines()]
    assert sent[0]["type"] == "ready" and "end" not in [m["type"] for m in sent]
