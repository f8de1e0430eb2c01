"""Words looked up in PocketSphinx's CMU dictionary by bisection of the file, not loaded whole."""

from __future__ import annotations

import mmap
import os
import re
from functools import cache

#: An entry's alternate pronunciations are named word(2), word(3), ... after the word itself.
_ALTERNATE = re.compile(rb"\(\d+\)$")

__all__ = ["dictionary_path", "entries"]


@cache
def dictionary_path() -> str:
    """The decoder's US English dictionary file as installed with PocketSphinx."""
    import pocketsphinx

    return os.path.join(pocketsphinx.get_model_path(), "en-us", "cmudict-en-us.dict")


def _base(line: bytes) -> bytes:
    return _ALTERNATE.sub(b"", line.split(b" ", 1)[0])


def _line_at(data, offset: int) -> tuple[int, int]:
    """(start, end) of the line holding byte ``offset`` of ``data``."""
    start = data.rfind(b"\n", 0, offset) + 1
    end = data.find(b"\n", offset)
    return start, len(data) if end < 0 else end


def _lookup(data, word: bytes) -> list[tuple[str, str]]:
    """Every (name, phones) line of ``word`` in ``data``, in file order.

    The file is sorted by byte value of the word without its (n) suffix (a test checks
    this of the installed dictionary), so the first line of the word is found by
    bisection over byte offsets, and its alternates follow it.
    """
    low, high = 0, len(data)
    while low < high:  # the first line whose word is >= ``word``
        middle = (low + high) // 2
        start, end = _line_at(data, middle)
        if _base(data[start:end]) < word:
            low = end + 1
        else:
            high = start
    out = []
    start = low
    while start < len(data):
        end = data.find(b"\n", start)
        end = len(data) if end < 0 else end
        line = data[start:end]
        if _base(line) != word:
            break
        name, _, phones = line.decode("utf-8").partition(" ")
        out.append((name, phones.strip()))
        start = end + 1
    return out


def entries(words, path: str | None = None) -> dict[str, list[tuple[str, str]]]:
    """word -> its dictionary lines (name, phones), main pronunciation first; absent words left out."""
    path = path or dictionary_path()
    found: dict[str, list[tuple[str, str]]] = {}
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        for word in dict.fromkeys(words):
            lines = _lookup(data, word.encode("utf-8"))
            if lines:
                found[word] = lines
    return found
