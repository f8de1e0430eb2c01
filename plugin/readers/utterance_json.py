"""The diviseme JSON form of an utterance ("schema": "diviseme.Utterance.1")."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..utterance import Utterance
from .assemble import Label, assemble, number
from .jsonfile import expect, loads
from .textfile import read_text

NAME = "json"
SCHEMA = "diviseme.Utterance"
VERSION = 1


def looks_like(path: str | Path) -> bool:
    """diviseme's JSON: an object whose "schema" is diviseme.Utterance.<N>."""
    data = loads(read_text(path), str(path))
    return isinstance(data, dict) and str(data.get("schema", "")).startswith(SCHEMA + ".")


def _check_schema(data: dict, source: str) -> None:
    tag = data.get("schema")
    name, _, version = str(tag).rpartition(".")
    if name != SCHEMA or not version.isdigit():
        raise InputError(f"schema is {tag!r}; expected '{SCHEMA}.{VERSION}'", source)
    if int(version) > VERSION:
        raise InputError(f"schema {tag!r} is newer than this reader ({SCHEMA}.{VERSION}); "
                         "update diviseme", source)


def parse(data, source: str) -> tuple[list[Label], list[str], str, str | None]:
    expect(data, dict, "the top level", source)
    _check_schema(data, source)
    items = expect(data.get("phonemes"), list, "'phonemes'", source)
    words = [expect(w, str, "a word", f"{source}: words[{i}]")
             for i, w in enumerate(expect(data.get("words", []), list, "'words'", source))]
    text = expect(data.get("text", ""), str, "'text'", source)
    alphabet = data.get("alphabet")
    if alphabet is not None:
        expect(alphabet, str, "'alphabet'", source)
    labels = []
    clock = 0.0
    for i, item in enumerate(items):
        where = f"{source}: phonemes[{i}]"
        expect(item, dict, "a phoneme", where)
        symbol = expect(item.get("symbol"), str, "'symbol'", where)
        if "duration" in item and "start" not in item:
            start = clock
            end = clock + number(item["duration"], "duration", where)
        elif "start" in item and "end" in item:
            start = number(item["start"], "start", where)
            end = number(item["end"], "end", where)
        else:
            raise InputError('a phoneme needs "start" and "end", or "duration"', where)
        word = item.get("word")
        if word is not None:
            expect(word, int, "'word'", where)
            if not 0 <= word < len(words):
                raise InputError(f"word {word} is not an index into 'words' "
                                 f"(0..{len(words) - 1})", where)
        stress = item.get("stress")
        if stress is not None and (type(stress) is not int or stress not in (0, 1, 2)):
            raise InputError(f"stress {stress!r} must be 0, 1 or 2", where)
        labels.append(Label(symbol, start, end, where, word, stress))
        clock = end
    return labels, words, text, alphabet


def read(path: str | Path, *, alphabet: str = "auto", unknown: str = "error", data=None,
         **_) -> Utterance:
    source = str(path)
    if data is None:
        data = loads(read_text(path), source)
    labels, words, text, declared = parse(data, source)
    reason = None
    if alphabet in (None, "", "auto") and declared:
        alphabet, reason = declared, f"{declared} (declared in the file)"
    return assemble(labels, source=source, fmt=NAME, alphabet=alphabet, unknown=unknown,
                    words=words, text=text, alphabet_reason=reason)
