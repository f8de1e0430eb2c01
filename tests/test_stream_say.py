"""`diviseme say --stream`: the spoken line as protocol messages, equal to the offline shot's frames."""

from __future__ import annotations

import base64
import json
import subprocess
import sys

import numpy as np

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
