"""Audio in and out: WAV widths and rates, mixdown, resampling, 24-bit writing."""

from __future__ import annotations

import struct
import wave

import numpy as np
import pytest

from diviseme.errors import InputError
from diviseme.speech.audio import Audio, read_audio, read_wav, resample, write_wav


def _tone(rate: int, seconds: float = 0.5, hz: float = 440.0) -> np.ndarray:
    t = np.arange(int(rate * seconds)) / rate
    return (0.5 * np.sin(2 * np.pi * hz * t)).astype(np.float32)


@pytest.mark.parametrize("bits", [16, 24])
def test_when_a_wav_is_written_then_it_reads_back_at_its_rate_and_width(tmp_path, bits):
    x = _tone(48000)
    path = write_wav(tmp_path / "t.wav", x, 48000, bits=bits)
    with wave.open(str(path)) as w:
        assert (w.getframerate(), w.getsampwidth(), w.getnchannels()) == (48000, bits // 8, 1)
        assert w.getnframes() == len(x)
    back = read_wav(path)
    assert back.rate == 48000
    assert np.max(np.abs(back.samples - x)) < 2.0 ** -(bits - 2)


def test_when_stereo_8bit_and_float_wavs_are_read_then_they_mix_down_to_mono(tmp_path):
    left, right = _tone(8000), -0.5 * _tone(8000)
    pcm8 = np.round(np.stack([left, right], 1) * 127 + 128).astype(np.uint8).tobytes()
    p8 = tmp_path / "s8.wav"
    with wave.open(str(p8), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(1)
        w.setframerate(8000)
        w.writeframes(pcm8)
    a = read_wav(p8)
    assert a.channels == 2 and a.rate == 8000
    assert np.allclose(a.mono().samples, 0.25 * left, atol=0.02)
    data = np.stack([left, right], 1).astype("<f4").tobytes()
    fmt = struct.pack("<HHIIHH", 3, 2, 8000, 8000 * 8, 8, 32)
    body = b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt + b"data" + struct.pack("<I", len(data)) + data
    pf = tmp_path / "f32.wav"
    pf.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    f = read_wav(pf)
    assert np.allclose(f.mono().samples, 0.25 * left, atol=1e-6)


def test_when_resampled_22050_to_48000_then_a_tone_keeps_its_frequency_and_length():
    x = _tone(22050, 1.0, 1000.0)
    y = resample(x, 22050, 48000)
    assert len(y) == 48000
    spectrum = np.abs(np.fft.rfft(y))
    assert abs(np.argmax(spectrum) * 48000 / len(y) - 1000.0) <= 1.0
    # a polyphase filter leaves no images: energy above the old Nyquist stays tiny
    high = spectrum[int(11025 * len(y) / 48000):]
    assert high.max() < 1e-3 * spectrum.max()


def test_when_a_file_is_not_a_wav_then_reading_says_so(tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"this is not audio at all")
    with pytest.raises(InputError, match="not a WAV file"):
        read_audio(bad)
    truncated = tmp_path / "cut.wav"
    truncated.write_bytes(b"RIFF\x24\x00\x00\x00WAVEfmt \x10\x00\x00\x00\x01\x00")
    with pytest.raises(InputError, match="corrupt WAV"):
        read_audio(truncated)
    with pytest.raises(InputError, match="not found"):
        read_audio(tmp_path / "missing.wav")


def test_when_the_real_arctic_recording_is_read_then_its_length_is_right(shared_data):
    a = read_audio(shared_data / "audio" / "arctic_a0009.wav")
    assert (a.rate, a.channels, a.frames) == (16000, 1, 49520)
    assert isinstance(a, Audio) and a.rms() > 0.01


@pytest.mark.parametrize("fmt, suffix", [("FLAC", ".flac"), ("AIFF", ".aiff")])
def test_when_a_studio_delivers_flac_or_aiff_then_it_reads_as_the_wav_it_was_made_from(
        tmp_path, shared_data, fmt, suffix):
    """The real ARCTIC take, written by soundfile itself as 16-bit FLAC and AIFF: lossless,
    so read_audio gives the WAV's samples exactly, at its rate."""
    import soundfile

    wav = shared_data / "audio" / "arctic_a0009.wav"
    pcm, rate = soundfile.read(str(wav), dtype="int16")
    other = tmp_path / f"arctic{suffix}"
    soundfile.write(str(other), pcm, rate, format=fmt, subtype="PCM_16")
    assert soundfile.info(str(other)).format == fmt
    got, want = read_audio(other), read_audio(wav)
    assert (got.rate, got.frames, got.channels) == (16000, 49520, 1)
    np.testing.assert_array_equal(got.samples, want.samples)


def test_when_an_mp3_is_read_then_it_keeps_its_own_rate_and_length(shared_data):
    import soundfile

    mp3 = shared_data / "audio" / "harvard-sentences-list30.mp3"
    info = soundfile.info(str(mp3))
    got = read_audio(mp3, max_seconds=None)
    assert got.rate == info.samplerate and got.frames == info.frames
    assert got.rms() > 0.01


def test_when_a_wav_is_written_then_libsndfile_reads_it_as_24_bit_pcm_at_48k(tmp_path):
    import soundfile

    path = write_wav(tmp_path / "out.wav", _tone(48000), 48000)
    info = soundfile.info(str(path))
    assert (info.format, info.subtype, info.samplerate) == ("WAV", "PCM_24", 48000)
