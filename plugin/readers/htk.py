"""HTK / HTS .lab: 'start end label' lines in 100 ns units; full-context labels too."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import InputError
from ..utterance import Utterance
from .assemble import Label, assemble, number
from .textfile import read_text

NAME = "htk"

UNITS_PER_SECOND = 10_000_000
# In an HTS label p1^p2-p3+p4=p5@... the current phone p3 sits between '-' and '+'.
_FULL_CONTEXT = re.compile(r"^[^\^\s]*\^[^-\s]*-([^+\s]+)\+")
_STATE = re.compile(r"\[\d+\]$")


def current_phone(label: str) -> str:
    """The phone a label names: p3 of an HTS full-context label, else the label itself."""
    match = _FULL_CONTEXT.match(label)
    return match.group(1) if match else label


def looks_like(path: str | Path) -> bool:
    """HTK rather than Festival: a first line 'start end label' with whole-number times."""
    lines = [line.split() for line in read_text(path).split("\n") if line.strip()]
    return bool(lines) and len(lines[0]) >= 3 and all(
        f.lstrip("-").isdigit() for f in lines[0][:2])


def parse(text: str, source: str) -> list[Label]:
    labels: list[Label] = []
    previous_full = None
    for n, line in enumerate(text.split("\n"), 1):
        body = line.strip()
        if not body:
            continue
        if body == "///" or body == ".":
            break  # HTK: a second level/alternative follows; the first one is the phone level
        where = f"{source}:{n}"
        fields = body.split()
        if len(fields) < 3:
            raise InputError(f"expected 'start end label' (times in 100 ns units), found {body!r}",
                             where)
        start = number(fields[0], "start time", where) / UNITS_PER_SECOND
        end = number(fields[1], "end time", where) / UNITS_PER_SECOND
        full = fields[2]
        # State-level HTS labels repeat one phone's label with [2]..[6]: merge them.
        if _STATE.search(full):
            full = _STATE.sub("", full)
            if labels and full == previous_full and abs(labels[-1].end - start) < 1e-9:
                labels[-1] = Label(labels[-1].text, labels[-1].start, end, labels[-1].where)
                continue
        previous_full = full
        labels.append(Label(current_phone(full), start, end, where))
    return labels


def read(path: str | Path, *, alphabet: str = "auto", unknown: str = "error", **_) -> Utterance:
    source = str(path)
    return assemble(parse(read_text(path), source), source=source, fmt=NAME,
                    alphabet=alphabet, unknown=unknown)
