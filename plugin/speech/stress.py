"""Lexical stress for vowels that have none, from eSpeak NG's pronunciation of their words."""

from __future__ import annotations

import re
from dataclasses import replace

from ..alphabets import to_sampa
from ..errors import DivisemeError
from ..phonemes import default_phoneme_set
from ..utterance import Utterance

__all__ = ["has_stress", "mark_stress", "word_stresses"]

_VOWEL_KINDS = ("vowel", "diphthong")


def has_stress(utterance: Utterance) -> bool:
    return any(p.stress is not None for p in utterance.phones)


def word_stresses(word: str, voice: str = "en-us") -> list[int]:
    """Stress (1 primary, 2 secondary, 0 none) of each vowel eSpeak NG reads in ``word``."""
    from . import espeak

    phonemes = default_phoneme_set()
    out = []
    for mnemonic in espeak.phonemes(word, voice):
        try:
            parts = to_sampa(mnemonic, "espeak")
        except DivisemeError:
            continue
        for k, (symbol, stress) in enumerate(parts):
            if symbol in phonemes and phonemes.kind(symbol) in _VOWEL_KINDS:
                out.append((stress or 0) if k == 0 else 0)
    return out


def mark_stress(utterance: Utterance, voice: str = "en-us") -> Utterance:
    """``utterance`` with stress on every vowel of a known word that has none: the word's
    vowels take eSpeak NG's stresses in order (by relative position when the counts
    differ). Vowels already marked, and phones outside words, are left as they are."""
    phonemes = default_phoneme_set()
    vowels: dict[int, list[int]] = {}
    for i, p in enumerate(utterance.phones):
        if p.word is not None and p.symbol in phonemes and \
                phonemes.kind(p.symbol) in _VOWEL_KINDS:
            vowels.setdefault(p.word, []).append(i)
    phones = list(utterance.phones)
    cache: dict[str, list[int]] = {}
    for w, members in vowels.items():
        if all(phones[i].stress is not None for i in members) or w >= len(utterance.words):
            continue
        text = re.sub(r"[^\w']", "", utterance.words[w])
        if not text:
            continue
        if text.lower() not in cache:
            cache[text.lower()] = word_stresses(text, voice)
        found = cache[text.lower()]
        if not found:
            continue
        for k, i in enumerate(members):
            if phones[i].stress is None:
                at = k if len(found) == len(members) else round(k * (len(found) - 1) /
                                                                  max(len(members) - 1, 1))
                phones[i] = replace(phones[i], stress=found[at])
    return replace(utterance, phones=tuple(phones))
