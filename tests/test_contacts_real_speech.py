"""Real recorded speech synced with its transcript: every bilabial Gentle aligns is closed."""

from __future__ import annotations

import json
import math

import pytest

from diviseme.generator import generate
from diviseme.measure.mouth import measure_stage
from diviseme.speech.alignment import align
from diviseme.speech.audio import read_audio
from diviseme.speech.closures import frame_levels, move_to_closures
from diviseme.usd.shot import write_shot


def _gentle_phones(shared_data):
    gentle = json.loads((shared_data / "alignments" / "gentle" /
                         "forced-harvard-sentences-list30.json").read_text())
    out = []
    for word in gentle["words"]:
        if word.get("case") != "success":
            continue
        clock = word["start"]
        for phone in word["phones"]:
            out.append((word["word"], phone["phone"].split("_")[0], clock,
                        clock + phone["duration"]))
            clock += phone["duration"]
    return out


@pytest.fixture(scope="module")
def harvard(shared_data, repo_root, tmp_path_factory):
    head = repo_root / "sample_stages" / "head" / "head.usdc"
    if not head.is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    audio = read_audio(shared_data / "audio" / "harvard-sentences-list30.16k.wav")
    text = (shared_data / "audio" / "harvard-sentences-list30.txt").read_text()
    result = align(audio, text)
    tracks = generate(result.utterance, fps=24)
    shot = write_shot(tracks, tmp_path_factory.mktemp("harvard") / "shot.usda", head=head).shot
    return audio, result, measure_stage(shot)


def test_on_the_harvard_recording_every_gentle_bilabial_centre_is_closed(shared_data, harvard):
    _, _, m = harvard
    by_frame = {f.frame: f for f in m.frames}
    bilabials = [(w, p, a, b) for w, p, a, b in _gentle_phones(shared_data) if p in ("p", "b", "m")]
    assert len(bilabials) == 14
    open_at = []
    for word, phone, start, end in bilabials:
        frame = m.speech.start_frame + math.floor(0.5 * (start + end) * m.speech.fps + 0.5)
        if by_frame[frame].aperture_mm > 2.0:
            open_at.append((word, phone, frame, round(by_frame[frame].aperture_mm, 2)))
    assert open_at == []  # 9 of 14 closed before the contacts were held


def test_the_stop_of_heap_starts_where_its_closure_silences_the_vowel(harvard):
    _, result, _ = harvard
    heap = result.utterance.words.index("heap")
    p = next(ph for ph in result.utterance.phones if ph.word == heap and ph.symbol == "p")
    # PocketSphinx fits the burst at 28.26 s; the closure silence starts at 28.20 s
    assert p.start == pytest.approx(28.20, abs=0.005)


def test_a_stop_is_not_moved_over_sound_or_after_a_pause():
    import numpy as np

    levels = np.full(100, -20.0)
    levels[40:46] = -50.0  # a closure of 60 ms before the stop aligned at 0.46 s
    segments = [("AH", 0.0, 0.46), ("P", 0.46, 0.55), ("SIL", 0.55, 0.7), ("T", 0.7, 0.8),
                ("IY", 0.8, 1.0)]
    moved = move_to_closures(segments, levels, stops={"P", "T"})
    assert moved[0] == ("AH", 0.0, 0.40) and moved[1] == ("P", 0.40, 0.55)
    assert moved[3:] == segments[3:]  # after a pause the stop stays where it is
    loud = move_to_closures(segments, np.full(100, -20.0), stops={"P", "T"})
    assert loud == segments


def test_frame_levels_are_ten_millisecond_decibels(shared_data):
    audio = read_audio(shared_data / "audio" / "harvard-sentences-list30.16k.wav")
    levels = frame_levels(audio)
    assert len(levels) == int(audio.duration / 0.01)
    assert levels[2820] < levels[2810] - 15  # the closure of "heap" against its vowel
