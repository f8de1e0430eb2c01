"""Timed phonemes: the Utterance every reader produces and every method consumes."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

from .bounds import check_time
from .errors import InputError, UnknownPhonemeError
from .phonemes import PAUSE, PhonemeSet, default_phoneme_set

#: Gaps between intervals shorter than this are closed rather than filled with a pause.
GAP_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Phone:
    """One phoneme in SAMPA with its interval in seconds."""

    symbol: str
    start: float
    end: float
    stress: int | None = None  # 0 unstressed, 1 primary, 2 secondary; None when not marked
    word: int | None = None  # index into Utterance.words
    label: str | None = None  # the symbol as the source wrote it
    where: str | None = None  # file:line or interval of the source

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def mid(self) -> float:
        return 0.5 * (self.start + self.end)


@dataclass(frozen=True)
class Utterance:
    """A sorted, gap-free, non-overlapping run of phones starting at time 0 or later."""

    phones: tuple[Phone, ...]
    words: tuple[str, ...] = ()
    text: str = ""
    source: str = ""
    alphabet: str = "sampa"
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def start(self) -> float:
        return self.phones[0].start

    @property
    def end(self) -> float:
        return self.phones[-1].end

    @property
    def duration(self) -> float:
        return self.end

    def __len__(self) -> int:
        return len(self.phones)

    def symbols(self) -> list[str]:
        return [p.symbol for p in self.phones]

    @classmethod
    def from_items(
        cls,
        items: Iterable[Sequence],
        *,
        text: str = "",
        source: str = "",
        unknown: str = "error",
        phonemes: PhonemeSet | None = None,
    ) -> Utterance:
        """Build from ``(phoneme, duration)`` or ``(phoneme, start, end)`` items (SAMPA)."""
        phones: list[Phone] = []
        clock = 0.0
        for n, item in enumerate(items, 1):
            where = f"{source or 'utterance'} item {n}"
            if isinstance(item, Phone):
                phones.append(item)
                clock = item.end
                continue
            if len(item) == 2:
                symbol, duration = item
                start, end = clock, clock + _number(duration, "duration", where)
            elif len(item) == 3:
                symbol, start, end = item
                start, end = _number(start, "start", where), _number(end, "end", where)
            else:
                raise InputError("expected (phoneme, duration) or (phoneme, start, end)", where)
            phones.append(Phone(str(symbol), start, end, where=where))
            clock = end
        return build(phones, text=text, source=source, unknown=unknown, phonemes=phonemes)


def _number(value, what: str, where: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} {value!r} is not a number", where) from None
    if not math.isfinite(number):
        raise InputError(f"{what} {value!r} is not finite", where)
    return number


def build(
    phones: Sequence[Phone],
    *,
    words: Sequence[str] = (),
    text: str = "",
    source: str = "",
    alphabet: str = "sampa",
    unknown: str = "error",
    phonemes: PhonemeSet | None = None,
    meta: dict | None = None,
) -> Utterance:
    """Check and normalise phones into an Utterance.

    Checks: at least one non-pause phone, positive durations, sorted and not overlapping,
    known SAMPA symbols. Gaps become pauses; adjacent pauses merge.
    ``unknown='rest'`` turns unknown symbols into pauses instead of failing.
    """
    if unknown not in ("error", "rest"):
        raise InputError(f"--unknown must be 'error' or 'rest', not {unknown!r}")
    inventory = phonemes or default_phoneme_set()
    if not phones:
        raise InputError("the utterance is empty: no phonemes found", source or None)
    out: list[Phone] = []
    previous_end = 0.0
    for phone in phones:
        where = phone.where or source or None
        if not (math.isfinite(phone.start) and math.isfinite(phone.end)):
            raise InputError(f"phoneme {phone.label or phone.symbol!r} has a non-finite time", where)
        check_time(phone.end, f"phoneme {phone.label or phone.symbol!r} ends at", where)
        if phone.start < 0:
            raise InputError(f"phoneme {phone.label or phone.symbol!r} starts before 0 s ({phone.start:g})", where)
        if phone.end - phone.start <= 0:
            raise InputError(
                f"phoneme {phone.label or phone.symbol!r} has duration {phone.end - phone.start:g} s; "
                "durations must be positive",
                where,
            )
        if phone.start < previous_end - GAP_TOLERANCE:
            raise InputError(
                f"phoneme {phone.label or phone.symbol!r} starts at {phone.start:g} s, before the "
                f"previous one ends ({previous_end:g} s): intervals must be sorted and not overlap",
                where,
            )
        if phone.symbol not in inventory:
            if unknown == "rest":
                phone = replace(phone, symbol=PAUSE)
            else:
                label = phone.label if phone.label and phone.label != phone.symbol else None
                shown = f"{label!r} (read as {phone.symbol!r})" if label else repr(phone.symbol)
                near = ", ".join(inventory.suggest(phone.symbol))
                raise UnknownPhonemeError(
                    f"unknown phoneme {shown}; nearest known SAMPA: {near} "
                    "(use --unknown rest to treat unknown symbols as rest)",
                    where,
                )
        if phone.start > previous_end + GAP_TOLERANCE:
            out.append(Phone(PAUSE, previous_end, phone.start))
        elif out and phone.start != previous_end:
            phone = replace(phone, start=previous_end)
        if out and phone.symbol == PAUSE and out[-1].symbol == PAUSE:
            out[-1] = replace(out[-1], end=phone.end)
        else:
            out.append(phone)
        previous_end = phone.end
    if all(p.symbol == PAUSE for p in out):
        raise InputError("the utterance holds only silence: no phonemes to animate", source or None)
    return Utterance(tuple(out), tuple(words), text, source, alphabet, dict(meta or {}))
