"""Gentle forced-alignment JSON: words with start times and phones with durations."""

from __future__ import annotations

from pathlib import Path

from ..utterance import Utterance
from .assemble import Label, assemble, number
from .jsonfile import expect, loads
from .textfile import read_text

NAME = "gentle"


def looks_like(path: str | Path) -> bool:
    """Gentle's JSON: an object with "words" and no "schema"."""
    data = loads(read_text(path), str(path))
    return isinstance(data, dict) and "words" in data and "schema" not in data


def parse(data, source: str) -> tuple[list[Label], list[str], str]:
    expect(data, dict, "the top level", source)
    words_in = expect(data.get("words", []), list, "'words'", source)
    transcript = data.get("transcript", "")
    transcript = transcript if isinstance(transcript, str) else ""
    labels: list[Label] = []
    words: list[str] = []
    for i, word in enumerate(words_in):
        where = f"{source}: words[{i}]"
        expect(word, dict, "a word", where)
        # Words Gentle could not find in the audio have no times; skip them.
        if word.get("case", "success") != "success" or "start" not in word:
            continue
        clock = number(word["start"], "word start", where)
        text = word.get("word", word.get("alignedWord", ""))
        index = len(words)
        words.append(text if isinstance(text, str) else str(text))
        for j, phone in enumerate(expect(word.get("phones", []), list, "'phones'", where)):
            pwhere = f"{where}.phones[{j}]"
            expect(phone, dict, "a phone", pwhere)
            label = expect(phone.get("phone"), str, "'phone'", pwhere)
            duration = number(phone.get("duration"), "duration", pwhere)
            labels.append(Label(label, clock, clock + duration, pwhere, index))
            clock += duration
    return labels, words, transcript


def read(path: str | Path, *, alphabet: str = "auto", unknown: str = "error", data=None,
         **_) -> Utterance:
    source = str(path)
    if data is None:
        data = loads(read_text(path), source)
    labels, words, transcript = parse(data, source)
    return assemble(labels, source=source, fmt=NAME, alphabet=alphabet, unknown=unknown,
                    words=words, text=transcript.strip())
