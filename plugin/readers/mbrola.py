"""MBROLA .pho: one phoneme a line with its duration in ms and optional pitch pairs."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..utterance import Utterance
from .assemble import Label, assemble, number
from .textfile import read_text

NAME = "pho"


def parse(text: str, source: str) -> tuple[list[Label], list[tuple[float, float]]]:
    """Labels and the pitch targets as (time in s, Hz)."""
    labels: list[Label] = []
    pitch: list[tuple[float, float]] = []
    clock = 0.0
    for n, line in enumerate(text.split("\n"), 1):
        body = line.split(";", 1)[0].strip()
        # '#' alone is MBROLA's flush command: it carries no phoneme.
        if not body or body == "#":
            continue
        where = f"{source}:{n}"
        fields = body.split()
        if len(fields) < 2:
            raise InputError(f"expected 'phoneme duration_ms [position% pitch_Hz ...]', "
                             f"found {body!r}", where)
        symbol = fields[0]
        duration = number(fields[1], "duration", where) / 1000.0
        rest = fields[2:]
        if len(rest) % 2:
            raise InputError(f"pitch values must come in pairs (position% pitch_Hz); "
                             f"found {len(rest)} values", where)
        for i in range(0, len(rest), 2):
            position = number(rest[i], "pitch position", where)
            hz = number(rest[i + 1], "pitch", where)
            if not 0.0 <= position <= 100.0:
                raise InputError(f"pitch position {rest[i]} is outside 0..100 %", where)
            if hz <= 0:
                raise InputError(f"pitch {rest[i + 1]} Hz is not positive", where)
            pitch.append((clock + duration * position / 100.0, hz))
        labels.append(Label(symbol, clock, clock + duration, where))
        clock += duration
    return labels, pitch


def read(path: str | Path, *, alphabet: str = "auto", unknown: str = "error", **_) -> Utterance:
    source = str(path)
    labels, pitch = parse(read_text(path), source)
    return assemble(labels, source=source, fmt=NAME, alphabet=alphabet, unknown=unknown,
                    meta={"pitch": pitch})
