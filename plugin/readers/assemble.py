"""From timed labels as a file wrote them to a checked Utterance in SAMPA."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from ..alphabets import ALPHABETS, explain_detection, get_alphabet, to_sampa
from ..bounds import strict_float
from ..errors import InputError, UnknownPhonemeError
from ..phonemes import default_phoneme_set
from ..utterance import Phone, Utterance, build


@dataclass(frozen=True)
class Label:
    """One interval of a source file, before alphabet mapping."""

    text: str
    start: float
    end: float
    where: str
    word: int | None = None
    stress: int | None = None  # when the file states it apart from the symbol


def number(text, what: str, where: str) -> float:
    """A finite float from a file field; InputError naming the field otherwise."""
    if isinstance(text, str):
        return strict_float(text, what, where)
    if isinstance(text, bool) or not isinstance(text, int | float):
        raise InputError(f"{what} {text!r} is not a number", where)
    try:
        value = float(text)
    except OverflowError:
        raise InputError(f"{what} {text!r} is too large to be a number", where) from None
    if not math.isfinite(value):
        raise InputError(f"{what} {text!r} is not a finite number", where)
    return value


def resolve_alphabet(requested: str, labels: Sequence[str], source: str | None = None
                     ) -> tuple[str, str]:
    """The alphabet to use and how it was chosen (for ``meta`` and the CLI's status line)."""
    if requested in (None, "", "auto"):
        name, reason = explain_detection(labels)
        return name, f"detected {name} ({reason})"
    if requested not in ALPHABETS:
        raise InputError(f"unknown alphabet {requested!r}; use auto or one of "
                         f"{', '.join(ALPHABETS)}", source)
    return requested, f"{requested} (as requested)"


def assemble(
    labels: Sequence[Label],
    *,
    source: str,
    fmt: str,
    alphabet: str = "auto",
    unknown: str = "error",
    words: Sequence[str] = (),
    text: str = "",
    meta: dict | None = None,
    alphabet_reason: str | None = None,
) -> Utterance:
    """Map labels to SAMPA, split multi-phone labels evenly, and check the result.

    A label that maps to nothing (eSpeak's linking ``;``) gives its time to the phone
    before it when the two touch; otherwise it is dropped and the gap becomes a pause.
    """
    if not labels:
        raise InputError("the utterance is empty: no phonemes found", source)
    name, reason = resolve_alphabet(alphabet, [lab.text for lab in labels], source)
    if alphabet_reason:
        reason = alphabet_reason
    phones: list[Phone] = []
    for lab in labels:
        parts = to_sampa(lab.text, name)
        if not parts:
            if phones and abs(phones[-1].end - lab.start) < 1e-9 and lab.end > phones[-1].end:
                phones[-1] = replace(phones[-1], end=lab.end)
            continue
        step = (lab.end - lab.start) / len(parts)
        for i, (symbol, stress) in enumerate(parts):
            if i == 0 and lab.stress is not None:
                stress = lab.stress
            end = lab.end if i == len(parts) - 1 else lab.start + (i + 1) * step
            phones.append(Phone(symbol, lab.start + i * step, end, stress, lab.word,
                                lab.text, lab.where))
    info = {"format": fmt, "alphabet": name, "alphabet_reason": reason}
    info.update(meta or {})
    if not phones:
        raise InputError("the utterance is empty: its labels are all zero-length markers", source)
    try:
        return build(phones, words=words, text=text, source=source, alphabet=name,
                     unknown=unknown, meta=info)
    except UnknownPhonemeError as exc:
        hint = _other_alphabets(phones, name)
        if not hint:
            raise
        raise UnknownPhonemeError(f"{exc.message}; {hint}", exc.where) from None


def _other_alphabets(phones: Sequence[Phone], used: str) -> str:
    """A hint naming the alphabets that do know the first unknown label."""
    inventory = default_phoneme_set()
    label = next((p.label or p.symbol for p in phones if p.symbol not in inventory), None)
    if label is None:
        return ""
    readings = []
    for other in ALPHABETS:
        table = get_alphabet(other)
        if other != used and table.knows(label):
            readings.append(f"{other} reads it as {' '.join(s for s, _ in table.lookup(label))}")
    if not readings:
        return ""
    return f"{'; '.join(readings)} (--alphabet {readings[0].split()[0]})"
