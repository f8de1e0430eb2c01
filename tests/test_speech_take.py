"""A recording read block by block for alignment gives the very bytes and levels of reading it whole."""

from __future__ import annotations

import numpy as np
import pytest

from diviseme.errors import InputError
from diviseme.speech import polyphase
from diviseme.speech import take as take_module
from diviseme.speech.audio import read_audio, resample, write_wav
from diviseme.speech.polyphase import kaiser_lowpass, resample_pieces, upfirdn
from diviseme.speech.take import Take, read_take


@pytest.fixture(scope="module")
def harvard(shared_data):
    return read_audio(shared_data / "audio" / "harvard-sentences-list30.16k.wav")


def _same(path):
    streamed, whole = read_take(path), Take.of(read_audio(path))
    assert (streamed.frames, streamed.rate) == (whole.frames, whole.rate)
    assert streamed.rms() == whole.rms()
    assert streamed.pcm == whole.pcm
    assert np.array_equal(streamed.levels, whole.levels)
    return streamed


@pytest.mark.parametrize("rate", [48000, 44100, 22050, 8000, 11025, 32000])
def test_when_a_take_is_resampled_in_pieces_then_every_sample_equals_resample_poly(
        harvard, rate, monkeypatch):
    monkeypatch.setattr(polyphase, "PIECE", 997)  # many pieces, none aligned to anything
    x = resample(harvard.samples[:16000 * 6], 16000, rate)
    whole = resample(x, rate, 16000)
    pieces = np.concatenate(list(resample_pieces(lambda a, b: x[a:b], len(x), rate, 16000)))
    assert pieces.dtype == np.float32 and len(pieces) == len(whole) == 96000
    assert np.array_equal(pieces, whole)


@pytest.mark.parametrize("up,down", [(1, 3), (160, 441), (2, 1), (1, 2), (2, 3), (441, 160)])
def test_the_numpy_filter_and_upfirdn_are_scipys_to_the_last_bit(up, down):
    from scipy.signal import firwin
    from scipy.signal import upfirdn as scipy_upfirdn

    taps = 2 * 10 * max(up, down) + 1
    h = kaiser_lowpass(taps, 1.0 / max(up, down))
    assert np.array_equal(h, firwin(taps, 1.0 / max(up, down), window=("kaiser", 5.0)))
    x = np.random.default_rng(25).standard_normal(5000)
    ours, theirs = upfirdn(h * up, x, up, down), scipy_upfirdn(h * up, x, up, down)
    assert ours.shape == theirs.shape and np.array_equal(ours, theirs)


def test_when_a_16k_mono_take_is_streamed_then_pcm_levels_and_rms_are_those_of_the_whole(
        shared_data):
    streamed = _same(shared_data / "audio" / "arctic_a0009.wav")
    assert len(streamed.levels) == 309 and len(streamed.pcm) == 2 * streamed.frames


def test_when_a_48k_24bit_take_longer_than_a_block_is_streamed_then_nothing_differs(
        tmp_path, harvard):
    samples = resample(np.tile(harvard.samples, 2), 16000, 48000)  # 107 s: five blocks
    path = write_wav(tmp_path / "long.wav", samples, 48000, bits=24)
    streamed = _same(path)
    assert streamed.frames > 4 * take_module.BLOCK
    assert len(streamed.pcm) == 2 * -(-len(samples) // 3)  # 16-bit samples at a third the rate


def test_when_a_44k1_stereo_take_is_streamed_then_its_mono_mix_is_the_same(tmp_path, harvard):
    x = resample(harvard.samples[:16000 * 20], 16000, 44100)
    path = write_wav(tmp_path / "stereo.wav", np.stack([x, 0.5 * x], axis=1), 44100, bits=16)
    streamed = _same(path)
    assert streamed.rate == 44100 and len(streamed.levels) == 2000


def test_when_a_take_is_kept_light_then_only_its_length_and_level_remain(shared_data):
    full = read_take(shared_data / "audio" / "arctic_a0009.wav")
    light = full.light()
    assert (light.frames, light.rate, light.rms()) == (full.frames, full.rate, full.rms())
    assert light.duration == pytest.approx(3.095)
    assert "pcm" not in light.__dict__


def test_when_the_file_is_not_audio_then_read_take_says_so_like_read_audio(tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"not a riff header at all")
    with pytest.raises(InputError) as streamed:
        read_take(bad)
    with pytest.raises(InputError) as whole:
        read_audio(bad)
    assert str(streamed.value) == str(whole.value)
    assert "not a WAV file" in str(streamed.value)
