"""Praat TextGrid (long and short text forms, UTF-8 or UTF-16): reading and writing."""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass
from pathlib import Path

from ..atomic import atomic_path
from ..errors import InputError
from ..phonemes import PAUSE
from ..utterance import Utterance
from .assemble import Label, assemble, number
from .textfile import read_text

NAME = "textgrid"

#: Tier names taken for the phone tier, in order of preference (case does not matter).
PHONE_TIERS = ("phones", "phone", "phonemes", "phoneme", "segments", "segment", "phn", "ph",
               "sampa", "ipa", "arpabet")
WORD_TIERS = ("words", "word", "wrd", "orthography", "ortho")

# Both text forms are the same sequence of strings, numbers and <flags>; the long form adds
# 'name =' keys and '[n]' indices, which Praat itself skips, and so do we.
_TOKEN = re.compile(
    r'"(?P<str>(?:[^"]|"")*)"'
    r"|(?P<flag><[A-Za-z]+>)"
    r"|\[[^\]\n]*\]"
    r"|!(?P<comment>[^\n]*)"
    r"|(?P<num>(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.]))"
    r"|(?P<unclosed>\")"
)


@dataclass
class Tier:
    name: str
    kind: str  # IntervalTier or TextTier
    items: list[tuple[float, float, str, int]]  # start, end, text, line (points: t, t, mark)


class _Tokens:
    def __init__(self, text: str, source: str):
        self.source = source
        self._lines = [m.start() for m in re.finditer("\n", text)]
        self._items: list[tuple[str, object, int]] = []
        for match in _TOKEN.finditer(text):
            kind = match.lastgroup
            if kind in (None, "comment"):
                continue
            line = bisect.bisect_left(self._lines, match.start()) + 1
            if kind == "unclosed":
                raise InputError("a string is not closed (missing '\"')", f"{source}:{line}")
            value = match.group(kind)
            if kind == "str":
                value = value.replace('""', '"')
            self._items.append((kind, value, line))
        self._at = 0

    def line(self) -> int:
        if self._at < len(self._items):
            return self._items[self._at][2]
        return len(self._lines) + 1

    def next(self, kind: str, what: str):
        if self._at >= len(self._items):
            raise InputError(f"the file ends where {what} was expected; is it cut short?",
                             f"{self.source}:{self.line()}")
        got, value, line = self._items[self._at]
        if got != kind:
            shown = f'"{value}"' if got == "str" else value
            raise InputError(f"expected {what}, found {shown}", f"{self.source}:{line}")
        self._at += 1
        return value

    def number(self, what: str) -> float:
        line = self.line()
        return number(self.next("num", what), what, f"{self.source}:{line}")

    def count(self, what: str) -> int:
        line = self.line()
        value = self.number(what)
        if value < 0 or value != int(value) or value > 10_000_000:
            raise InputError(f"{what} {value:g} is not a count", f"{self.source}:{line}")
        return int(value)


def parse(text: str, source: str) -> list[Tier]:
    """All tiers of a TextGrid in either text form."""
    tokens = _Tokens(text, source)
    file_type = tokens.next("str", 'File type = "ooTextFile"')
    if not file_type.startswith("ooTextFile"):
        raise InputError(f'not a Praat text file: File type is "{file_type}", not "ooTextFile"',
                         f"{source}:1")
    object_class = tokens.next("str", 'Object class = "TextGrid"')
    if object_class != "TextGrid":
        raise InputError(f'not a TextGrid: Object class is "{object_class}"', source)
    tokens.number("xmin")
    tokens.number("xmax")
    if tokens.next("flag", "<exists> or <absent>") != "<exists>":
        return []
    tiers = []
    for _ in range(tokens.count("number of tiers")):
        kind = tokens.next("str", 'a tier class ("IntervalTier" or "TextTier")')
        if kind not in ("IntervalTier", "TextTier"):
            raise InputError(f'unknown tier class "{kind}"', f"{source}:{tokens.line()}")
        name = tokens.next("str", "a tier name")
        tokens.number("tier xmin")
        tokens.number("tier xmax")
        items = []
        for _ in range(tokens.count(f"number of items in tier {name!r}")):
            line = tokens.line()
            if kind == "IntervalTier":
                start = tokens.number("interval xmin")
                end = tokens.number("interval xmax")
                items.append((start, end, tokens.next("str", "interval text"), line))
            else:
                time = tokens.number("point time")
                items.append((time, time, tokens.next("str", "point mark"), line))
        tiers.append(Tier(name, kind, items))
    return tiers


def _find(tiers: list[Tier], names: tuple[str, ...]) -> Tier | None:
    intervals = [t for t in tiers if t.kind == "IntervalTier"]
    for wanted in names:
        for tier in intervals:
            if tier.name.strip().lower() == wanted:
                return tier
    # MFA names multi-speaker tiers 'speaker - phones'.
    for wanted in names[:2]:
        for tier in intervals:
            if tier.name.strip().lower().endswith(f" - {wanted}"):
                return tier
    return None


def _describe(tiers: list[Tier]) -> str:
    return ", ".join(f"{t.name!r} ({t.kind})" for t in tiers) or "none"


def phone_tier(tiers: list[Tier], tier: str | None, source: str) -> Tier:
    if tier is not None:
        found = [t for t in tiers if t.name == tier] or [
            t for t in tiers if t.name.lower() == tier.lower()]
        if not found:
            raise InputError(f"no tier named {tier!r}; the tiers are {_describe(tiers)}", source)
        if found[0].kind != "IntervalTier":
            raise InputError(f"tier {tier!r} is a point tier; phones need an interval tier", source)
        return found[0]
    found = _find(tiers, PHONE_TIERS)
    intervals = [t for t in tiers if t.kind == "IntervalTier"]
    if found is None and len(intervals) == 1:
        found = intervals[0]
    if found is None:
        raise InputError(f"no phone tier (named {', '.join(PHONE_TIERS[:6])}, ...); the tiers are "
                         f"{_describe(tiers)}; choose one with --tier", source)
    return found


def read(path: str | Path, *, alphabet: str = "auto", unknown: str = "error",
         tier: str | None = None, **_) -> Utterance:
    source = str(path)
    tiers = parse(read_text(path), source)
    phones = phone_tier(tiers, tier, source)
    words_tier = _find([t for t in tiers if t is not phones], WORD_TIERS)
    words: list[str] = []
    spans: list[tuple[float, float]] = []
    if words_tier is not None:
        for start, end, text, _line in words_tier.items:
            if text.strip():
                words.append(text.strip())
                spans.append((start, end))
    starts = [s for s, _ in spans]
    labels = []
    for n, (start, end, text, line) in enumerate(phones.items, 1):
        where = f"{source}:{line} (tier {phones.name!r} interval {n})"
        mid = 0.5 * (start + end)
        k = bisect.bisect_right(starts, mid) - 1
        word = k if k >= 0 and spans[k][0] <= mid <= spans[k][1] else None
        labels.append(Label(text, start, end, where, word))
    return assemble(labels, source=source, fmt=NAME, alphabet=alphabet, unknown=unknown,
                    words=words, text=" ".join(words),
                    meta={"tier": phones.name, "tiers": [t.name for t in tiers]})


def _quote(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def _tier_lines(n: int, name: str, xmax: float, items: list[tuple[float, float, str]]) -> list[str]:
    out = [f"    item [{n}]:", '        class = "IntervalTier"', f"        name = {_quote(name)}",
           "        xmin = 0", f"        xmax = {xmax!r}", f"        intervals: size = {len(items)}"]
    for i, (start, end, text) in enumerate(items, 1):
        out += [f"        intervals [{i}]:", f"            xmin = {start!r}",
                f"            xmax = {end!r}", f"            text = {_quote(text)}"]
    return out


def _word_items(utterance: Utterance) -> list[tuple[float, float, str]]:
    spans: dict[int, list[float]] = {}
    for p in utterance.phones:
        if p.word is not None and 0 <= p.word < len(utterance.words):
            span = spans.setdefault(p.word, [p.start, p.end])
            span[0], span[1] = min(span[0], p.start), max(span[1], p.end)
    items, clock = [], 0.0
    for index in sorted(spans):
        start, end = spans[index]
        if start < clock:  # a word's phones interleaved with another's: keep the tier valid
            continue
        if start > clock:
            items.append((clock, start, ""))
        items.append((start, end, utterance.words[index]))
        clock = end
    if clock < utterance.end:
        items.append((clock, utterance.end, ""))
    return items


def write_textgrid(utterance: Utterance, path: str | Path) -> Path:
    """Write a long-form UTF-8 TextGrid: a 'phones' tier in SAMPA (pauses empty) and a
    'words' tier when the utterance has words. Written atomically."""
    xmax = float(utterance.end)
    phones = [(p.start, p.end, "" if p.symbol == PAUSE else p.symbol) for p in utterance.phones]
    if phones[0][0] > 0:
        phones.insert(0, (0.0, phones[0][0], ""))
    tiers = [("phones", phones)]
    if utterance.words:
        tiers.append(("words", _word_items(utterance)))
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0",
             f"xmax = {xmax!r}", "tiers? <exists>", f"size = {len(tiers)}", "item []:"]
    for n, (name, items) in enumerate(tiers, 1):
        lines += _tier_lines(n, name, xmax, items)
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8", newline="\n")
    return Path(path)
