"""The articulation table: what a posed mouth must measure for each class of phoneme.

``data/articulation.json`` lists phoneme classes (bilabials, labiodentals, rounded and
open vowels, ...) with the ranges their measurements must lie in at the frame that shows
the phone: lip aperture and lip protrusion over rest in millimetres, mouth width as a
ratio of the rest width, and the distance from the lower lip to the upper incisors' edge.
Each range carries its source or reason. ``ArticulationTable.check`` compares one
measured frame with the classes of its phoneme and returns what leaves the table.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .datafiles import data_path, load_json
from .errors import DatabaseError

SCHEMA = "diviseme.Articulation"
QUANTITIES = ("aperture_mm", "width_ratio", "protrusion_mm", "lip_teeth_mm")
WHEN = ("any", "stressed")

__all__ = ["ArticulationClass", "ArticulationTable", "Departure", "QUANTITIES", "Range",
           "load_articulation"]


@dataclass(frozen=True)
class Range:
    """Closed interval [low, high]; either end may be open (None)."""

    low: float | None
    high: float | None
    source: str

    def contains(self, value: float) -> bool:
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def describe(self) -> str:
        if self.low is None:
            return f"<= {self.high:g}"
        if self.high is None:
            return f">= {self.low:g}"
        return f"{self.low:g}..{self.high:g}"


@dataclass(frozen=True)
class ArticulationClass:
    name: str
    phonemes: tuple[str, ...]
    ranges: dict[str, Range]
    when: str = "any"  # "stressed": only for phones of stressed syllables
    reason: str = ""
    at: float = 0.5  # where in the phone it is judged, a fraction of its duration

    def applies(self, phoneme: str, stressed: bool | None) -> bool:
        return phoneme in self.phonemes and (self.when == "any" or stressed is True)


@dataclass(frozen=True)
class Departure:
    """One measured value outside its class's range."""

    phoneme: str
    class_name: str
    quantity: str
    value: float
    range: Range

    def describe(self) -> str:
        return (f"/{self.phoneme}/ ({self.class_name}) {self.quantity} {self.value:.2f} "
                f"outside {self.range.describe()}")


class ArticulationTable:
    """The checked table; ``check(phoneme, values, stressed=...)`` judges one frame."""

    def __init__(self, classes: list[ArticulationClass], where: str = "articulation.json"):
        self.classes = tuple(classes)
        self.where = where

    def classes_of(self, phoneme: str, stressed: bool | None = None) -> list[ArticulationClass]:
        return [c for c in self.classes if c.applies(phoneme, stressed)]

    @property
    def phonemes(self) -> frozenset[str]:
        return frozenset(p for c in self.classes for p in c.phonemes)

    def check(self, phoneme: str, values: dict[str, float],
              stressed: bool | None = None) -> list[Departure]:
        """Every range of the phoneme's classes that ``values`` leaves (missing values are
        not judged)."""
        out = []
        for cls in self.classes_of(phoneme, stressed):
            for quantity, rng in cls.ranges.items():
                value = values.get(quantity)
                if value is not None and not rng.contains(float(value)):
                    out.append(Departure(phoneme, cls.name, quantity, float(value), rng))
        return out


def _line_of(text: str, needle: str) -> int:
    at = text.find(needle)
    return text.count("\n", 0, at) + 1 if at >= 0 else 1


def parse_articulation(data: dict, text: str = "", where: str = "articulation.json",
                       known_phonemes=None) -> ArticulationTable:
    """Check and build a table from the parsed JSON (``text`` locates the bad line)."""
    raw_classes = data.get("classes")
    if not isinstance(raw_classes, list) or not raw_classes:
        raise DatabaseError("'classes' must be a non-empty list of phoneme classes", where)
    if known_phonemes is None:
        from .phonemes import default_phoneme_set

        known_phonemes = set(default_phoneme_set().symbols)
    classes, names = [], set()
    for n, raw in enumerate(raw_classes):
        name = raw.get("name") if isinstance(raw, dict) else None
        at = f"{where}:{_line_of(text, json.dumps(name))}" if name else f"{where} classes[{n}]"
        if not isinstance(name, str) or not name:
            raise DatabaseError("a phoneme class needs a 'name'", at)
        if name in names:
            raise DatabaseError(f"phoneme class {name!r} is defined twice", at)
        names.add(name)
        phonemes = raw.get("phonemes")
        if not isinstance(phonemes, list) or not phonemes:
            raise DatabaseError(f"class {name!r}: 'phonemes' must be a non-empty list", at)
        unknown = [p for p in phonemes if p not in known_phonemes]
        if unknown:
            raise DatabaseError(f"class {name!r}: unknown phonemes {unknown} (SAMPA as in "
                                "data/phonemes.json)", at)
        when = raw.get("when", "any")
        if when not in WHEN:
            raise DatabaseError(f"class {name!r}: 'when' is {when!r}; use one of {', '.join(WHEN)}", at)
        frac = raw.get("at", 0.5)
        if isinstance(frac, bool) or not isinstance(frac, (int, float)) or not 0.0 <= frac <= 1.0:
            raise DatabaseError(f"class {name!r}: 'at' must be a fraction from 0 to 1, not {frac!r}",
                                at)
        ranges = raw.get("ranges")
        if not isinstance(ranges, dict) or not ranges:
            raise DatabaseError(f"class {name!r}: 'ranges' must name at least one of "
                                f"{', '.join(QUANTITIES)}", at)
        checked = {}
        for quantity, spec in ranges.items():
            if quantity not in QUANTITIES:
                raise DatabaseError(f"class {name!r}: unknown quantity {quantity!r}; use "
                                    f"{', '.join(QUANTITIES)}", at)
            checked[quantity] = _range(spec, f"class {name!r} {quantity}", at)
        classes.append(ArticulationClass(name, tuple(str(p) for p in phonemes), checked, when,
                                         str(raw.get("reason", "")), float(frac)))
    return ArticulationTable(classes, where)


def _range(spec, label: str, at: str) -> Range:
    if not isinstance(spec, dict):
        raise DatabaseError(f"{label}: a range is an object with 'min' and/or 'max' and a "
                            "'source'", at)
    bounds = []
    for key in ("min", "max"):
        value = spec.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not math.isfinite(value)):
            raise DatabaseError(f"{label}: '{key}' must be a finite number, not {value!r}", at)
        bounds.append(None if value is None else float(value))
    low, high = bounds
    if low is None and high is None:
        raise DatabaseError(f"{label}: empty range (give 'min', 'max' or both)", at)
    if low is not None and high is not None and low > high:
        raise DatabaseError(f"{label}: empty range (min {low:g} > max {high:g})", at)
    source = spec.get("source")
    if not isinstance(source, str) or not source.strip():
        raise DatabaseError(f"{label}: every range needs a 'source' (a citation or reason)", at)
    return Range(low, high, source)


def load_articulation(path: str | Path | None = None) -> ArticulationTable:
    """The bundled table (``path`` None) or one from a JSON file, checked."""
    if path is None:
        return default_articulation()
    data = load_json(path, SCHEMA)
    return parse_articulation(data, Path(path).read_text(encoding="utf-8"), str(path))


@lru_cache(maxsize=1)
def default_articulation() -> ArticulationTable:
    path = data_path("articulation.json")
    return parse_articulation(load_json(path, SCHEMA), path.read_text(encoding="utf-8"),
                              "articulation.json")
