"""Any eSpeak NG phoneme, in any of its languages, to internal SAMPA by articulatory features.

eSpeak NG's own tables (data/espeak_phonemes.json) give each mnemonic its IPA, kind and
place; data/phone_features.json gives the IPA's features (height, backness, rounding of a
vowel; place, manner, voicing of a consonant) and the rule that picks the nearest English
SAMPA phoneme for them, so the phoneme takes that phoneme's viseme of Table 1 and its
di-viseme transitions. English voices keep the hand-made table of alphabets/espeak.json.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

from .datafiles import bundled
from .errors import DatabaseError

Parts = tuple[tuple[str, int | None], ...]

__all__ = ["Features", "FeatureRules", "feature_rules", "voice_table", "mnemonic_mapper",
           "table_phonemes"]


@dataclass(frozen=True)
class Features:
    """One IPA segment: a vowel (height, backness, rounded) or a consonant (place, manner,
    voiced)."""

    symbol: str
    vowel: bool
    height: int = 0
    backness: int = 0
    rounded: bool = False
    place: str = ""
    manner: str = ""
    voiced: bool = False


class FeatureRules:
    """The chart and the nearest-English rule of data/phone_features.json."""

    def __init__(self, data: dict, where: str = "phone_features.json"):
        from .phonemes import default_phoneme_set

        inventory = default_phoneme_set()
        try:
            self.vowels = {k: (int(h), int(b), bool(r)) for k, (h, b, r) in data["vowels"].items()}
            self.consonants = {k: (str(p), str(m), bool(v))
                               for k, (p, m, v) in data["consonants"].items()}
            self.modifiers = dict(data["modifiers"])
            self.ascii = dict(data["ascii"])
            self.kinds = dict(data["kinds"])
            rules = data["rules"]
            self.consonant_rules = list(rules["consonants"])
            weights = rules["vowels"]["weights"]
            self.weights = (float(weights["height"]), float(weights["backness"]),
                            float(weights["rounded"]))
            self.english = {k: (int(h), int(b), bool(r))
                            for k, (h, b, r) in rules["vowels"]["english"].items()}
            self.sequences = {tuple(k.split()): v for k, v in rules["sequences"].items()}
        except (KeyError, TypeError, ValueError) as exc:
            raise DatabaseError(f"phone features incomplete or malformed ({exc})", where) from None
        named = [r["sampa"] if isinstance(r["sampa"], list) else [r["sampa"]]
                 for r in self.consonant_rules]
        named += [[s] for s in self.english] + [[s] for s in self.sequences.values()]
        for symbols in named:
            for s in symbols:
                if s not in inventory:
                    raise DatabaseError(inventory.unknown_message(s), where)

    def segments(self, ipa: str) -> list[Features]:
        """The IPA string's segments with their features (modifiers applied)."""
        out: list[Features] = []
        for ch in unicodedata.normalize("NFC", ipa):
            for piece in self._pieces(ch):
                if piece in self.vowels or piece in self.consonants:
                    out.append(self._base(piece))
                elif piece in self.modifiers and out:
                    if self.modifiers[piece] == "compressed" and out[-1].vowel:
                        f = out[-1]
                        out[-1] = Features(f.symbol, True, f.height, f.backness, True)
        return out

    def _pieces(self, ch: str) -> str:
        if ch in self.vowels or ch in self.consonants or ch in self.modifiers:
            return ch
        if ch in self.ascii:
            return self.ascii[ch]
        decomposed = unicodedata.normalize("NFD", ch)  # ã: a and a combining tilde
        return decomposed if len(decomposed) > 1 else ""

    def _base(self, symbol: str) -> Features:
        if symbol in self.vowels:
            h, b, r = self.vowels[symbol]
            return Features(symbol, True, h, b, r)
        place, manner, voiced = self.consonants[symbol]
        return Features(symbol, False, place=place, manner=manner, voiced=voiced)

    def nearest(self, f: Features) -> tuple[str, ...]:
        """The English SAMPA phoneme (or phonemes) nearest to one segment."""
        if f.vowel:
            wh, wb, wr = self.weights
            best = min(self.english.items(), key=lambda item: (
                wh * abs(item[1][0] - f.height) + wb * abs(item[1][1] - f.backness)
                + wr * (item[1][2] != f.rounded)))
            return (best[0],)
        for rule in self.consonant_rules:
            if f.place not in rule.get("place", [f.place]):
                continue
            if f.manner not in rule.get("manner", [f.manner]):
                continue
            if "voiced" in rule and rule["voiced"] != f.voiced:
                continue
            sampa = rule["sampa"]
            return tuple(sampa) if isinstance(sampa, list) else (sampa,)
        raise DatabaseError(f"no rule places a {f.place} {f.manner} ({f.symbol!r})",
                            "phone_features.json")

    def to_sampa(self, ipa: str, kind: str = "", place: str = "",
                 mnemonic: str = "") -> tuple[str, ...]:
        """SAMPA phones for one eSpeak phoneme given its IPA; where the IPA names nothing the
        chart holds, a consonant is placed by eSpeak's kind and place and a vowel read from
        its mnemonic's letters (else the neutral ə). () when it makes no sound."""
        phones: list[str] = []
        for seg in self.segments(ipa):
            phones.extend(self.nearest(seg))
        if not phones and kind == "vowel":
            phones = [s for seg in self.segments(mnemonic) for s in self.nearest(seg)] or ["@"]
        elif not phones and kind:
            if kind in self.kinds and place:
                manner = self.kinds[kind]
                voiced = kind.startswith("voiced") or kind in ("nasal", "liquid")
                phones = list(self.nearest(Features("", False, place=place, manner=manner,
                                                    voiced=voiced)))
        return tuple(_joined(phones, self.sequences))


def _joined(phones: list[str], sequences: dict) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(phones):
        pair = tuple(phones[i:i + 2])
        if len(pair) == 2 and pair in sequences:
            out.append(sequences[pair])
            i += 2
        elif out and out[-1] == phones[i]:
            i += 1  # a doubled symbol (geminate or a long mark read twice) is one phone
        else:
            out.append(phones[i])
            i += 1
    return out


@cache
def feature_rules() -> FeatureRules:
    return FeatureRules(bundled("phone_features.json", "diviseme.PhoneFeatures"))


@cache
def _inventory() -> dict:
    return bundled("espeak_phonemes.json", "diviseme.EspeakPhonemes")


def voice_table(identifier: str) -> str | None:
    """The eSpeak NG phoneme table a voice (``roa/fr``) speaks with, None if not listed."""
    return _inventory()["voices"].get(identifier)


def _chain(table: str) -> list[str]:
    tables = _inventory()["tables"]
    chain = []
    while table and table in tables and table not in chain:
        chain.append(table)
        table = tables[table]["includes"]
    return chain


@cache
def table_phonemes(table: str) -> dict[str, tuple[str, ...]]:
    """Every sounding mnemonic of ``table`` (its own and inherited) -> its SAMPA phones."""
    rules = feature_rules()
    tables = _inventory()["tables"]
    out: dict[str, tuple[str, ...]] = {}
    for name in reversed(_chain(table)):
        for mnemonic, entry in tables[name]["phonemes"].items():
            out[mnemonic] = rules.to_sampa(entry["ipa"], entry["kind"], entry.get("place", ""),
                                           mnemonic)
    return out


def is_english(table: str | None) -> bool:
    return table is not None and "en" in _chain(table)


@cache
def mnemonic_mapper(identifier: str | None) -> Callable[[str], list[tuple[str, int | None]]]:
    """A function from one eSpeak NG phoneme label (stress prefix and all) to SAMPA phones
    with stress, for the voice ``identifier``: an English voice reads alphabets/espeak.json
    first, any other voice its own table's features first; each falls back to the other,
    and a label neither knows is returned as it is (``build`` reports it)."""
    from .alphabets import get_alphabet

    english = get_alphabet("espeak")
    table = voice_table(identifier) if identifier else None
    own = table_phonemes(table) if table else {}
    english_first = table is None or is_english(table)

    def featured(text: str) -> Parts | None:
        stress, bare = english._split_stress(text.strip())
        found = own.get(bare)
        if found is None:
            return None
        return tuple((s, stress if k == 0 else None) for k, s in enumerate(found))

    def convert(label: str) -> list[tuple[str, int | None]]:
        text = label.strip()
        if english.is_pause(text):
            return list(english.lookup(text) or ())
        first, second = (english.lookup, featured) if english_first else (featured, english.lookup)
        parts = first(text)
        if parts is None:
            parts = second(text)
        return list(parts) if parts is not None else [(text, None)]

    return convert
