"""Stress and reduction: a factor per phone on the vowel-target degrees (data/reduction.json).

A vowel of a stressed syllable keeps the database's degree; secondary stress, unstressed
syllables and function words open the jaw and lips less; a vowel's own height within its
Table 1 group scales it too (/I/ opens less than /{/). Contacts are not touched: the
factor applies to vowel targets only.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .datafiles import bundled, load_json
from .errors import DatabaseError
from .utterance import Utterance

SCHEMA = "diviseme.Reduction"

__all__ = ["Reduction", "default_reduction", "load_reduction"]


@dataclass(frozen=True)
class Reduction:
    primary: float
    secondary: float
    unstressed: float
    function_word: float
    function_words: frozenset[str]
    phoneme_scale: dict[str, float]

    @classmethod
    def from_dict(cls, data: dict, where: str = "reduction.json") -> Reduction:
        def factor(value, name):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and 0.0 < value <= 1.0):
                raise DatabaseError(f"{name} must be a number above 0 and at most 1, not {value!r}",
                                    where)
            return float(value)

        for key in ("stress_scale", "function_word_scale", "function_words", "phoneme_scale"):
            if key not in data:
                raise DatabaseError(f"reduction data missing: {key}", where)
        stress = data["stress_scale"]
        if not isinstance(stress, dict):
            raise DatabaseError("stress_scale must be an object", where)
        levels = []
        for level in ("primary", "secondary", "unstressed"):
            if level not in stress:
                raise DatabaseError(f"reduction data missing: stress_scale.{level}", where)
            levels.append(factor(stress[level], f"stress_scale.{level}"))
        words = data["function_words"]
        if not isinstance(words, list) or not all(isinstance(w, str) and w for w in words):
            raise DatabaseError("function_words must be a list of words", where)
        scale = data["phoneme_scale"]
        if not isinstance(scale, dict):
            raise DatabaseError("phoneme_scale must be an object of phoneme -> factor", where)
        from .phonemes import default_phoneme_set

        known = default_phoneme_set()
        unknown = [p for p in scale if p not in known]
        if unknown:
            raise DatabaseError(f"phoneme_scale: unknown phonemes {unknown}", where)
        return cls(*levels, factor(data["function_word_scale"], "function_word_scale"),
                   frozenset(w.lower() for w in words),
                   {p: factor(v, f"phoneme_scale[{p!r}]") for p, v in scale.items()})

    def stress_factor(self, stress: int | None) -> float:
        if stress == 0:
            return self.unstressed
        if stress == 2:
            return self.secondary
        return self.primary  # stressed, or unknown: the paper's full degree

    def phone_scales(self, utterance: Utterance) -> np.ndarray:
        """The factor for each phone's vowel targets (1 where nothing reduces it)."""
        phones = utterance.phones
        n = len(phones)
        function = np.array([_bare(w) in self.function_words for w in utterance.words] + [False])
        word = np.fromiter((-1 if p.word is None else p.word for p in phones), np.int64, n)
        word = np.where((word >= 0) & (word < len(function) - 1), word, -1)
        stress = np.fromiter((-1 if p.stress is None else p.stress for p in phones), np.int64, n)
        levels = np.array([self.unstressed, self.primary, self.secondary, self.primary])
        factor = np.where(function[word], self.function_word, levels[stress])
        scale = self.phoneme_scale
        own = np.fromiter((scale.get(p.symbol, 1.0) for p in phones), np.float64, n)
        # the glides w and j are vowel targets in Table 1 but consonants: never reduced
        vowel = np.fromiter((_is_vowel(p.symbol) for p in phones), bool, n)
        return np.where(vowel, factor * own, 1.0)


@lru_cache(maxsize=256)
def _is_vowel(symbol: str) -> bool:
    from .phonemes import PAUSE, default_phoneme_set

    return symbol != PAUSE and default_phoneme_set().kind(symbol) in ("vowel", "diphthong")


def _bare(word: str) -> str:
    return re.sub(r"[^\w']", "", word.lower()).strip("'")


@lru_cache(maxsize=1)
def default_reduction() -> Reduction:
    return Reduction.from_dict(bundled("reduction.json", SCHEMA))


def load_reduction(path: str | Path) -> Reduction:
    return Reduction.from_dict(load_json(path, SCHEMA), str(path))
