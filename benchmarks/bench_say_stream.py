"""`diviseme say --stream` of a minute of speech: time to the first audio message and the
first frame as eSpeak NG speaks, against speaking the whole line first (as before)."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TRANSCRIPT = REPO.parent / "shared" / "data" / "audio" / "harvard-sentences-list30.txt"
FALLBACK = ("The mute muffled the high tones of the horn. The gold ring fits only a pierced "
            "ear. The old pan was covered with hard fudge. Watch the log float in the wide "
            "river. The node on the stalk of wheat grew daily. The heap of fallen leaves was "
            "set on fire. Write fast, if you want to finish early. His shirt was clean but one "
            "button was gone. The barrel of beer was a brew of malt and hops. Tin cans are "
            "absent from store shelves.")
REPEATS = 7


def paragraph() -> str:
    """Harvard sentence list 30, read two and a half times: about a minute of speech."""
    text = " ".join(TRANSCRIPT.read_text("utf-8").split()) if TRANSCRIPT.is_file() else FALLBACK
    sentences = text.split(". ")
    return " ".join([text, text, ". ".join(sentences[:5]) + "."])


def _firsts(messages, start: float) -> tuple[float, float, float]:
    audio = frame = None
    for m in messages:
        if audio is None and m["type"] == "audio":
            audio = time.perf_counter() - start
        if frame is None and m["type"] == "frame":
            frame = time.perf_counter() - start
    return audio, frame, time.perf_counter() - start


def in_process(text: str) -> dict[str, float]:
    from diviseme.speech.synthesis import LiveSpeech, speak
    from diviseme.stream.protocol import Session

    Session().handle({"type": "text", "text": "Thank you, that will be all."})  # loads all
    live, whole = [], []
    for _ in range(REPEATS):
        start = time.perf_counter()
        live.append(_firsts(Session().speak_live(LiveSpeech(text)), start))
        start = time.perf_counter()
        whole.append(_firsts(Session().speak(speak(text)), start))
    med = [statistics.median(x) for x in zip(*live)] + [statistics.median(x) for x in zip(*whole)]
    return dict(zip(("live_first_audio_s", "live_first_frame_s", "live_all_s",
                     "whole_first_audio_s", "whole_first_frame_s", "whole_all_s"), med))


def from_process(text: str) -> dict[str, float]:
    """Process start to the first audio and frame lines of `diviseme say --stream`."""
    exe = Path(sys.executable).with_name("diviseme")
    runs = []
    for _ in range(3):
        start = time.perf_counter()
        proc = subprocess.Popen([str(exe), "say", text, "--stream"], stdout=subprocess.PIPE,
                                text=True)
        runs.append(_firsts((json.loads(line) for line in proc.stdout), start))
        proc.wait()
    med = [statistics.median(x) for x in zip(*runs)]
    return dict(zip(("process_first_audio_s", "process_first_frame_s", "process_all_s"), med))


def main() -> dict:
    from diviseme.speech.synthesis import speak

    text = paragraph()
    seconds = speak(text).audio.duration
    figures = {"speech_s": seconds, **in_process(text), **from_process(text)}
    f = figures
    print(f"say --stream, {seconds:.1f} s of speech, in process: first audio "
          f"{f['live_first_audio_s'] * 1000:.1f} ms, first frame "
          f"{f['live_first_frame_s'] * 1000:.1f} ms, all {f['live_all_s']:.2f} s; whole line "
          f"first: first audio {f['whole_first_audio_s'] * 1000:.1f} ms, first frame "
          f"{f['whole_first_frame_s'] * 1000:.1f} ms, all {f['whole_all_s']:.2f} s "
          f"(medians of {REPEATS})")
    print(f"say --stream, process start: first audio {f['process_first_audio_s']:.2f} s, first "
          f"frame {f['process_first_frame_s']:.2f} s, all {f['process_all_s']:.2f} s")
    return figures


if __name__ == "__main__":
    main()
