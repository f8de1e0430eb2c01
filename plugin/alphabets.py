"""Phoneme alphabets (X-SAMPA, IPA, ARPAbet, eSpeak NG) mapped to the internal SAMPA."""

from __future__ import annotations

import unicodedata
from collections import Counter
from dataclasses import dataclass, field
from functools import cache

from .datafiles import load_json
from .errors import DatabaseError, InputError
from .phonemes import PAUSE, default_phoneme_set
from .registry import registry

__all__ = ["ALPHABETS", "Alphabet", "get_alphabet", "detect_alphabet", "explain_detection",
           "to_sampa"]

#: Names accepted by ``--alphabet``, from the plugin registry (the built-ins: sampa, xsampa,
#: ipa, arpabet, espeak); ``auto`` is resolved by :func:`detect_alphabet`.
ALPHABETS = tuple(registry().names("alphabets"))

#: When two alphabets know equally many symbols, the earlier one wins (SAMPA is the
#: internal alphabet, so a file that is valid SAMPA is read unchanged); the built-in
#: tables come before those a plugin registers.
_PRIORITY = tuple(sorted(ALPHABETS, key=lambda n: not registry().get("alphabets", n).builtin))

Parts = tuple[tuple[str, int | None], ...]


@dataclass
class Alphabet:
    """One mapping table, loaded from data/alphabets/<name>.json."""

    name: str
    title: str
    table: dict[str, object]  # symbol -> SAMPA, a tuple of SAMPA, or {"0": ..., "default": ...}
    pauses: frozenset[str]
    stress_prefix: dict[str, int] = field(default_factory=dict)
    stress_digits: bool = False
    upper: bool = False
    suffixes: tuple[str, ...] = ()
    strip: tuple[str, ...] = ()
    segment: bool = False
    _memo: dict = field(default_factory=dict, repr=False)

    def lookup(self, symbol: str) -> Parts | None:
        """SAMPA parts for ``symbol``, or None when this table does not know it."""
        # Files repeat a few dozen labels thousands of times.
        try:
            return self._memo[symbol]
        except KeyError:
            found = self._memo[symbol] = self._lookup(symbol, allow_segment=True)
            return found

    def knows(self, symbol: str) -> bool:
        """Known without splitting into pieces (the test used by auto-detection)."""
        return self._lookup(symbol, allow_segment=False) is not None

    def _lookup(self, symbol: str, allow_segment: bool) -> Parts | None:
        text = unicodedata.normalize("NFC", symbol.strip())
        if self.upper:
            text = text.upper()
        for suffix in self.suffixes:
            if len(text) > len(suffix) and text.endswith(suffix):
                text = text[: -len(suffix)]
                break
        if self.is_pause(text):
            return ((PAUSE, None),)
        stress, text = self._split_stress(text)
        if not text:
            return None
        found = self._entry(text, stress)
        if found is None and self.strip:
            found = self._entry(self._stripped(text), stress)
        if found is None and allow_segment and self.segment:
            found = self._pieces(text, stress)
        return found

    def is_pause(self, text: str) -> bool:
        return text in self.pauses or text.lower() in self.pauses

    def _split_stress(self, text: str) -> tuple[int | None, str]:
        stress = None
        while text and text[0] in self.stress_prefix:
            stress = self.stress_prefix[text[0]]
            text = text[1:]
        if self.stress_digits and len(text) > 1 and text[-1] in "012" and text[:-1] in self.table:
            stress, text = int(text[-1]), text[:-1]
        return stress, text

    def _entry(self, text: str, stress: int | None) -> Parts | None:
        entry = self.table.get(text)
        if entry is None:
            return None
        if isinstance(entry, dict):
            entry = entry.get(str(stress), entry["default"])
        return _with_stress(entry, stress)

    def _stripped(self, text: str) -> str:
        # Diacritics first, the length mark last: tʲː should find tː's entry if there is one,
        # and eː (no entry) falls back to e.
        for mark in self.strip:
            if mark not in ("ː", ":"):
                text = text.replace(mark, "")
        text = "".join(c for c in unicodedata.normalize("NFD", text) if not unicodedata.combining(c))
        text = unicodedata.normalize("NFC", text)
        if text in self.table:
            return text
        for mark in ("ː", ":"):
            if mark in self.strip:
                text = text.replace(mark, "")
        return text

    def _pieces(self, text: str, stress: int | None) -> Parts | None:
        """Greedy longest-match split (aɪə -> aɪ ə); stress marks inside are honoured."""
        parts: list[tuple[str, int | None]] = []
        i, longest = 0, max(map(len, self.table), default=1)
        pending = stress
        while i < len(text):
            if text[i] in self.stress_prefix:
                pending = self.stress_prefix[text[i]]
                i += 1
                continue
            for size in range(min(longest, len(text) - i), 0, -1):
                piece = self._entry(text[i:i + size], pending)
                if piece is None and self.strip and size == 1 and text[i] in self.strip:
                    piece = ()
                if piece is not None:
                    parts.extend(piece)
                    pending = None if piece else pending
                    i += size
                    break
            else:
                return None
        return tuple(parts) if parts else None


def _with_stress(entry, stress: int | None) -> Parts:
    symbols = (entry,) if isinstance(entry, str) else tuple(entry)
    return tuple((s, stress if n == 0 else None) for n, s in enumerate(symbols))


def _check_entry(name: str, symbol: str, value, inventory) -> object:
    where = f"alphabets/{name}.json: map[{symbol!r}]"
    if isinstance(value, dict):
        if "default" not in value or not set(value) <= {"0", "1", "2", "default"}:
            raise DatabaseError("a stress-dependent entry needs keys '0'/'1'/'2' and 'default'", where)
        return {k: _check_entry(name, symbol, v, inventory) for k, v in value.items()}
    symbols = [value] if isinstance(value, str) else value
    if not isinstance(symbols, list) or not all(isinstance(s, str) for s in symbols):
        raise DatabaseError("expected a SAMPA symbol or a list of them", where)
    for s in symbols:
        if s not in inventory:
            raise DatabaseError(inventory.unknown_message(s), where)
    return value if isinstance(value, str) else tuple(symbols)


@cache
def get_alphabet(name: str) -> Alphabet:
    """The registered table ``name`` (a diviseme.Alphabet file), validated on first use."""
    if name not in ALPHABETS:
        raise InputError(f"unknown alphabet {name!r}; use auto or one of {', '.join(ALPHABETS)}")
    data = load_json(registry().get("alphabets", name).table, "diviseme.Alphabet")
    inventory = default_phoneme_set()
    raw = dict(data.get("map", {}))
    if data.get("identity"):
        raw.update({s: s for s in inventory.symbols if s != inventory.pause})
    table = {sym: _check_entry(name, sym, value, inventory) for sym, value in raw.items()}
    prefix = {k: int(v) for k, v in data.get("stress_prefix", {}).items()}
    return Alphabet(
        name=name,
        title=data.get("title", name),
        table=table,
        pauses=frozenset(p if data.get("case") != "upper" else p.upper() for p in data["pauses"])
        | frozenset(p.lower() for p in data["pauses"]),
        stress_prefix=prefix,
        stress_digits=bool(data.get("stress_digits")),
        upper=data.get("case") == "upper",
        suffixes=tuple(data.get("suffixes", ())),
        strip=tuple(data.get("strip", ())),
        segment=bool(data.get("segment")),
    )


def to_sampa(symbol: str, alphabet: str) -> list[tuple[str, int | None]]:
    """SAMPA symbols (with stress 0/1/2 or None) for one label of ``alphabet``.

    A pause label gives ``[('_', None)]``; a zero-length marker (eSpeak's ``;``) gives ``[]``.
    An unknown symbol is returned as it is, so that :func:`diviseme.utterance.build` reports
    it with suggestions (or turns it into rest).
    """
    parts = get_alphabet(alphabet).lookup(symbol)
    if parts is None:
        return [(symbol.strip(), None)]
    return list(parts)


def _pause_anywhere(label: str) -> bool:
    text = label.strip()
    return any(get_alphabet(name).is_pause(text) for name in ALPHABETS)


def explain_detection(symbols) -> tuple[str, str]:
    """The alphabet that knows the most labels (pauses aside), and a line saying why.

    Rule: count, for each alphabet, how many labels its table knows directly (after its own
    stress marks, digits, suffixes and diacritics, but without splitting labels into
    pieces). The highest count wins; ties go to the earlier of sampa, xsampa, ipa,
    arpabet, espeak. With no labels known by any table, sampa is used.
    """
    counts = Counter(symbols)
    distinct = [s for s in counts if not _pause_anywhere(s)]
    if not distinct:
        return "sampa", "no phoneme labels to judge by; using sampa"
    scores = {name: sum(counts[s] for s in distinct if get_alphabet(name).knows(s))
              for name in _PRIORITY}
    ranked = sorted(_PRIORITY, key=lambda n: (-scores[n], _PRIORITY.index(n)))
    best, runner = ranked[0], ranked[1]
    if scores[best] == 0:
        return "sampa", f"no alphabet knows these labels (e.g. {distinct[0]!r}); using sampa"
    total = sum(counts[s] for s in distinct)
    return best, (f"{best} knows {scores[best]} of {total} phone labels; "
                  f"next best {runner} knows {scores[runner]}")


def detect_alphabet(symbols) -> str:
    """The alphabet ``--alphabet auto`` picks for these labels (see :func:`explain_detection`)."""
    return explain_detection(symbols)[0]
