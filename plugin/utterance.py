"""Timed phonemes: the Utterance every reader produces and every method consumes."""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

from .bounds import MAX_UTTERANCE_SECONDS, check_time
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
    if not phones:
        raise InputError("the utterance is empty: no phonemes found", source or None)
    checker = PhoneChecker(unknown=unknown, phonemes=phonemes, source=source)
    for phone in phones:
        checker.add(phone)
    out = checker.phones
    if all(p.symbol == PAUSE for p in out):
        raise InputError("the utterance holds only silence: no phonemes to animate", source or None)
    return Utterance(tuple(out), tuple(words), text, source, alphabet, dict(meta or {}))


class PhoneChecker:
    """build's checks and normalisation one phone at a time (a stream's phones as they
    come): ``phones`` holds the normalised run so far; its last phone, when a pause,
    may still grow into the next."""

    def __init__(self, *, unknown: str = "error", phonemes: PhonemeSet | None = None,
                 source: str = ""):
        if unknown not in ("error", "rest"):
            raise InputError(f"--unknown must be 'error' or 'rest', not {unknown!r}")
        self.unknown = unknown
        self.inventory = phonemes or default_phoneme_set()
        self.source = source
        self.phones: list[Phone] = []
        self.previous_end = 0.0

    def check(self, phone: Phone) -> Phone:
        """``phone`` checked against the run so far (the symbol made a pause for
        ``unknown='rest'``); raises InputError naming it, and changes nothing."""
        if (0 <= phone.start and phone.start < phone.end <= MAX_UTTERANCE_SECONDS
                and phone.start >= self.previous_end - GAP_TOLERANCE
                and phone.symbol in self.inventory):
            return phone  # the common case, checked at once
        where = phone.where or self.source or None
        name = repr(phone.label or phone.symbol)
        if not (math.isfinite(phone.start) and math.isfinite(phone.end)):
            raise InputError(f"phoneme {name} has a non-finite time", where)
        check_time(phone.end, f"phoneme {name} ends at", where)
        if phone.start < 0:
            raise InputError(f"phoneme {name} starts before 0 s ({phone.start:g})", where)
        if phone.end - phone.start <= 0:
            raise InputError(
                f"phoneme {name} has duration {phone.end - phone.start:g} s; "
                "durations must be positive",
                where,
            )
        if phone.start < self.previous_end - GAP_TOLERANCE:
            raise InputError(
                f"phoneme {name} starts at {phone.start:g} s, before the "
                f"previous one ends ({self.previous_end:g} s): intervals must be sorted and not overlap",
                where,
            )
        if phone.symbol not in self.inventory:
            if self.unknown == "rest":
                return replace(phone, symbol=PAUSE)
            label = phone.label if phone.label and phone.label != phone.symbol else None
            shown = f"{label!r} (read as {phone.symbol!r})" if label else repr(phone.symbol)
            near = ", ".join(self.inventory.suggest(phone.symbol))
            raise UnknownPhonemeError(
                f"unknown phoneme {shown}; nearest known SAMPA: {near} "
                "(use --unknown rest to treat unknown symbols as rest)",
                where,
            )
        return phone

    def add_run(self, phones: Sequence[Phone], starts: list[float], ends: list[float]) -> bool:
        """Append ``phones`` (their ``starts`` and ``ends``) at once where each is the common
        case: known, of positive duration, starting where the one before ends, and no pause
        after a pause; False, with nothing appended, where one is not."""
        if not phones:
            return True
        out = self.phones
        if (starts[0] != self.previous_end or starts[0] < 0
                or not ends[-1] <= MAX_UTTERANCE_SECONDS
                or starts[1:] != ends[:-1]
                or not all(map(operator.lt, starts, ends))):
            return False
        symbols = [p.symbol for p in phones]
        inventory = self.inventory
        if not all(map(inventory.__contains__, symbols)):
            return False
        if PAUSE in symbols:
            pause = [s == PAUSE for s in symbols]
            if (out and pause[0] and out[-1].symbol == PAUSE) or any(map(bool.__and__, pause[1:],
                                                                         pause[:-1])):
                return False
        out.extend(phones)
        self.previous_end = ends[-1]
        return True

    def add(self, phone: Phone) -> None:
        """Check ``phone`` and append it: a gap becomes a pause, adjacent pauses merge."""
        phone = self.check(phone)
        out = self.phones
        if phone.start > self.previous_end + GAP_TOLERANCE:
            out.append(Phone(PAUSE, self.previous_end, phone.start))
        elif out and phone.start != self.previous_end:
            phone = replace(phone, start=self.previous_end)
        if out and phone.symbol == PAUSE and out[-1].symbol == PAUSE:
            out[-1] = replace(out[-1], end=phone.end)
        else:
            out.append(phone)
        self.previous_end = phone.end
