"""Long takes: sync aligns them in chunks with the same result, and refuses the too long up front."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from diviseme.console import main as cli
from diviseme.speech import alignment
from diviseme.speech.audio import read_audio, wav_seconds


@pytest.fixture(scope="module")
def harvard(shared_data):
    audio = read_audio(shared_data / "audio" / "harvard-sentences-list30.16k.wav")
    text = (shared_data / "audio" / "harvard-sentences-list30.txt").read_text()
    return audio, text


def test_when_a_take_is_aligned_in_chunks_then_its_phones_match_the_whole_take_pass(harvard,
                                                                                 monkeypatch):
    audio, text = harvard
    whole = alignment.align(audio, text)
    monkeypatch.setattr(alignment, "LONG_TAKE_SECONDS", 10.0)
    monkeypatch.setattr(alignment, "CHUNK_SECONDS", 10.0)
    chunks = alignment._chunks(alignment._aligner().word_segments(
        audio.mono().resampled(alignment.DECODER_RATE).int16(),
        alignment.transcript_words(text)))
    assert len(chunks) >= 4  # 54 s cut in pauses about every 10 s
    chunked = alignment.align(audio, text)
    speech = [p for p in whole.utterance.phones if p.symbol != "_"]
    again = [p for p in chunked.utterance.phones if p.symbol != "_"]
    assert [p.symbol for p in again] == [p.symbol for p in speech]
    starts = np.array([p.start for p in again])
    near = [np.min(np.abs(starts - p.start)) for p in speech]
    assert np.mean(np.array(near) <= 0.0101) >= 0.95
    assert max(near) <= 0.1
    assert chunked.confidence > 0.8


def long_silent_wav(path, minutes: float):
    """An 8 kHz 8-bit mono WAV of ``minutes`` (small on disk)."""
    frames = int(minutes * 60 * 8000)
    header = (b"RIFF" + struct.pack("<I", 36 + frames) + b"WAVE" + b"fmt "
              + struct.pack("<IHHIIHH", 16, 1, 1, 8000, 8000, 1, 8) + b"data"
              + struct.pack("<I", frames))
    with open(path, "wb") as f:
        f.write(header)
        f.write(b"\x80" * frames)
    return path


def test_when_a_take_is_over_fifteen_minutes_then_sync_refuses_it_from_its_header(tmp_path, capsys,
                                                                                monkeypatch):
    import diviseme.speech.audio as audio

    wav = long_silent_wav(tmp_path / "long.wav", 16)
    assert wav_seconds(wav) == pytest.approx(960.0)

    def never(*_):
        raise AssertionError("the samples of a take refused by its header were read")

    monkeypatch.setattr(audio, "read_wav", never)
    out = tmp_path / "shot" / "shot.usda"
    assert cli(["sync", str(wav), "--transcript", "hello there", "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"diviseme sync: error: {wav}: the take is 16.0 minutes long; at most 15 "
                   "minutes are aligned at once (split it at a pause and sync the parts)"]
    assert not out.parent.exists()
