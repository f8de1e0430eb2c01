"""Brow raises on the stressed syllables the input marks, and the accents nods share."""

from __future__ import annotations

import numpy as np

from ..utterance import Phone, Utterance

__all__ = ["accents", "brow_weights", "pick_accents", "raise_weights"]


def accents(utterance: Utterance | None, stress: int, min_gap: float) -> list[Phone]:
    """Phones carrying ``stress`` (1 primary, 2 secondary), at least ``min_gap`` s apart.

    Readers put a syllable's stress on its vowel (eSpeak NG's marks, ARPAbet's digits);
    unmarked input has none, and then nothing is accented. Kept greedily in time order,
    so a quick run of stressed words gets one raise rather than a flutter.
    """
    if utterance is None:
        return []
    return pick_accents(utterance.phones, stress, min_gap, [])


def pick_accents(phones, stress: int, min_gap: float, kept: list[Phone]) -> list[Phone]:
    """``kept`` with the accents among ``phones`` (which follow its phones) appended."""
    for phone in phones:
        if phone.stress == stress and (not kept or phone.mid - kept[-1].mid >= min_gap):
            kept.append(phone)
    return kept


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def brow_weights(times: np.ndarray, utterance: Utterance | None, params: dict,
                 expressiveness: float) -> np.ndarray:
    """The brow-raise weight a frame: up ``lead`` s before each accented vowel, held
    through it, down over ``release`` s after; degree x expressiveness, clipped to 1."""
    return raise_weights(times, {stress: accents(utterance, stress, params["min_gap"])
                                 for stress in (1, 2)}, params, expressiveness)


def raise_weights(times: np.ndarray, accented: dict[int, list[Phone]], params: dict,
                  expressiveness: float) -> np.ndarray:
    """brow_weights from the accents of each stress level (1, 2); an accent more than
    ``lead`` s after the last time or ``release`` s before the first adds nothing."""
    out = np.zeros(len(times))
    lead, release = params["lead"], params["release"]
    for stress, degree in ((1, params["degree"]), (2, params["secondary_degree"])):
        amount = min(degree * expressiveness, 1.0)
        if amount <= 0:
            continue
        for phone in accented.get(stress, ()):
            rise = _smoothstep((times - (phone.start - lead)) / lead)
            fall = _smoothstep(((phone.end + release) - times) / release)
            np.maximum(out, amount * rise * fall, out=out)
    return out
