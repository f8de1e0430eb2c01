"""Festival / CMU ARCTIC .lab: a header up to '#', then 'end_time colour label' lines."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..utterance import Utterance
from .assemble import Label, assemble, number
from .textfile import read_text

NAME = "festival"


def looks_like(path: str | Path) -> bool:
    """Festival rather than HTK: a '#' header end, or a first line 'seconds integer label'.

    HTK times are whole numbers of 100 ns, so a first field with a decimal point
    followed by an integer colour field is Festival's end time.
    """
    lines = [line.strip() for line in read_text(path).split("\n") if line.strip()]
    if "#" in lines[:50]:
        return True
    if not lines:
        return False
    fields = lines[0].split()
    return (len(fields) >= 3 and "." in fields[0] and fields[1].lstrip("-").isdigit()
            and _is_number(fields[0]))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse(text: str, source: str) -> list[Label]:
    lines = text.split("\n")
    stripped = [line.strip() for line in lines]
    first = stripped.index("#") + 1 if "#" in stripped else 0
    labels: list[Label] = []
    clock = 0.0
    for n in range(first, len(lines)):
        body = lines[n].split(";", 1)[0].strip()
        if not body:
            continue
        where = f"{source}:{n + 1}"
        fields = body.split()
        if len(fields) < 3:
            raise InputError(f"expected 'end_time colour label', found {body!r}", where)
        end = number(fields[0], "end time", where)
        labels.append(Label(fields[2], clock, end, where))
        clock = end
    return labels


def read(path: str | Path, *, alphabet: str = "auto", unknown: str = "error", **_) -> Utterance:
    source = str(path)
    return assemble(parse(read_text(path), source), source=source, fmt=NAME,
                    alphabet=alphabet, unknown=unknown)
