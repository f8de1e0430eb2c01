"""PocketSphinx's US English phone loop as audio-only sync and live audio both decode with it, and its settings (data/recognition.json)."""

from __future__ import annotations

import os

from ..datafiles import bundled, data_path
from ..errors import SpeechError
from .alignment import DECODER_RATE

__all__ = ["parameters", "phone_loop"]


def parameters() -> dict:
    """The recogniser's settings and speech checks (data/recognition.json)."""
    return bundled("recognition.json", "diviseme.Recognition")


def phone_loop():
    """A fresh PocketSphinx decoder of the US English model's phone loop, weighted by the
    phone bigram (recognition.json's language model and weight), for 16 kHz audio."""
    try:
        import pocketsphinx
    except ImportError:
        raise SpeechError("PocketSphinx is not installed: pip install pocketsphinx") from None
    p = parameters()
    model = pocketsphinx.get_model_path()
    return pocketsphinx.Decoder(
        hmm=os.path.join(model, "en-us", "en-us"),
        allphone=str(data_path(p["language_model"])), lw=float(p["language_weight"]),
        samprate=DECODER_RATE, loglevel="FATAL")
