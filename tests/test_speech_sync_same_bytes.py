"""`sync` on its fast path writes the very bytes of the old way: whole file, scipy, whole dictionary."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from diviseme.console import main as cli
from diviseme.speech import alignment
from diviseme.speech import audio as audio_module
from diviseme.speech.audio import read_audio, write_wav
from diviseme.speech.take import Take

ARCTIC_TEXT = "He turned sharply, and faced Gregson across the table."


def _scipy_resample(samples, rate_in, rate_out):
    """The resampler as it was: scipy.signal.resample_poly over the whole signal."""
    from scipy.signal import resample_poly

    if rate_in == rate_out or len(samples) == 0:
        return samples.astype(np.float32, copy=False)
    ratio = Fraction(int(rate_out), int(rate_in))
    return resample_poly(samples.astype(np.float64), ratio.numerator, ratio.denominator,
                         axis=0).astype(np.float32)


@pytest.fixture
def take_48k(tmp_path, shared_data):
    arctic = read_audio(shared_data / "audio" / "arctic_a0009.wav")
    return write_wav(tmp_path / "line.wav", _scipy_resample(arctic.samples, 16000, 48000),
                     48000, bits=24)


def test_when_a_48k_line_is_synced_then_the_shot_has_the_bytes_of_the_old_way(
        tmp_path, take_48k, monkeypatch):
    argv = ["sync", str(take_48k), "--transcript", ARCTIC_TEXT, "-q", "-o"]
    assert cli([*argv, str(tmp_path / "fast" / "shot.usda")]) == 0

    from test_speech_cmudict import _whole_dictionary_aligner

    import diviseme.speech.take as take_module

    old = _whole_dictionary_aligner()
    monkeypatch.setattr(alignment, "_aligner", lambda: old)
    monkeypatch.setattr(alignment, "release", lambda: None)
    monkeypatch.setattr(audio_module, "resample", _scipy_resample)
    monkeypatch.setattr(take_module, "read_take", lambda path: Take.of(read_audio(path)))
    assert cli([*argv, str(tmp_path / "old" / "shot.usda")]) == 0
    names = sorted(p.name for p in (tmp_path / "fast").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "old").iterdir())
    assert "shot.usda" in names and any(n.startswith("shot.anim.") for n in names)
    for name in names:
        fast = (tmp_path / "fast" / name).read_bytes()
        assert fast == (tmp_path / "old" / name).read_bytes(), name
    from pxr import Sdf

    anim = Sdf.Layer.FindOrOpen(str(tmp_path / "fast" / next(n for n in names
                                                          if n.startswith("shot.anim."))))
    weights = []
    anim.Traverse(anim.pseudoRoot.path, lambda path: weights.append(path)
                  if path.name == "blendShapeWeights" else None)
    assert len(weights) == 1 and anim.GetNumTimeSamplesForPath(weights[0]) > 20
