"""The di-viseme database: 13 mouth action units, vowel-centre targets, 48 transitions."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .datafiles import data_path, load_json
from .errors import DatabaseError
from .visemes import CONSONANT_GROUPS, VOWEL_GROUPS

SCHEMA = "diviseme.Database"


@dataclass(frozen=True)
class ActionUnit:
    index: int
    name: str
    description: str
    group: str = "mouth"


@dataclass(frozen=True)
class Entry:
    """One action unit applied with a degree, and why."""

    action_unit: str
    degree: float
    reason: str = ""


class Database:
    """A checked di-viseme database; ``transition(kind, consonant, vowel)`` looks entries up."""

    def __init__(self, data: dict, where: str = "database"):
        self.where = where
        self.name = str(data.get("name", ""))
        self.schema = str(data.get("schema", f"{SCHEMA}.1"))
        problems: list[str] = []
        self.action_units: list[ActionUnit] = []
        for n, au in enumerate(data.get("action_units") or []):
            try:
                self.action_units.append(
                    ActionUnit(int(au["index"]), str(au["name"]), str(au.get("description", "")),
                               str(au.get("group", "mouth")))
                )
            except (KeyError, TypeError, ValueError):
                problems.append(f"action_units[{n}]: needs 'index' (integer) and 'name'")
        names = [au.name for au in self.action_units]
        if not names:
            problems.append("action_units: the database defines no action units")
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            problems.append(f"action_units: names used twice: {dupes}")
        known = set(names)

        def entry(raw: dict, label: str) -> Entry | None:
            au = raw.get("action_unit")
            deg = raw.get("degree")
            if au not in known:
                problems.append(f"{label}: action unit {au!r} is not defined; known: {', '.join(names)}")
                return None
            if isinstance(deg, bool) or not isinstance(deg, (int, float)) or not math.isfinite(deg) or not 0.0 <= deg <= 1.0:
                problems.append(f"{label}: degree {deg!r} must be a number in [0, 1]")
                return None
            return Entry(au, float(deg), str(raw.get("reason", "")))

        self.vowel_centres: dict[str, Entry] = {}
        for n, raw in enumerate(data.get("vowel_centres") or []):
            group = raw.get("group")
            label = f"vowel_centres[{n}] (group {group})"
            if group not in VOWEL_GROUPS:
                problems.append(f"{label}: group must be one of {', '.join(VOWEL_GROUPS)}")
                continue
            if group in self.vowel_centres:
                problems.append(f"{label}: group given twice")
            found = entry(raw, label)
            if found:
                self.vowel_centres[group] = found
        for group in VOWEL_GROUPS:
            if group not in self.vowel_centres and not any(f"group {group})" in p for p in problems):
                problems.append(f"vowel_centres: no entry for group {group}")

        self.transitions: dict[tuple[str, str, str], Entry] = {}
        for n, raw in enumerate(data.get("transitions") or []):
            kind, src, dst = raw.get("kind"), raw.get("from"), raw.get("to")
            label = f"transitions[{n}] ({src}->{dst}, {kind})"
            if kind == "CV":
                consonant, vowel = src, dst
            elif kind == "VC":
                vowel, consonant = src, dst
            else:
                problems.append(f"{label}: kind must be 'CV' or 'VC'")
                continue
            if consonant not in CONSONANT_GROUPS or vowel not in VOWEL_GROUPS:
                problems.append(
                    f"{label}: a {kind} transition goes between a consonant group "
                    f"({', '.join(CONSONANT_GROUPS)}) and a vowel group ({', '.join(VOWEL_GROUPS)})"
                )
                continue
            key = (kind, consonant, vowel)
            if key in self.transitions:
                problems.append(f"{label}: transition given twice")
            found = entry(raw, label)
            if found:
                self.transitions[key] = found
        for kind in ("CV", "VC"):
            for c in CONSONANT_GROUPS:
                for v in VOWEL_GROUPS:
                    if (kind, c, v) not in self.transitions:
                        pair = f"{c}->{v}" if kind == "CV" else f"{v}->{c}"
                        if not any(f"({pair}, {kind})" in p for p in problems):
                            problems.append(f"transitions: missing {kind} transition {pair}")
        if problems:
            raise DatabaseError(
                f"{len(problems)} problem(s) in the di-viseme database:\n  " + "\n  ".join(problems),
                where,
            )

    @property
    def au_names(self) -> list[str]:
        return [au.name for au in self.action_units]

    def au_index(self, name: str) -> int:
        return self.au_names.index(name)

    def transition(self, kind: str, consonant: str, vowel: str) -> Entry:
        return self.transitions[(kind, consonant, vowel)]

    def to_dict(self) -> dict:
        """The database in its JSON data-file form."""
        out_t = []
        for (kind, c, v), e in self.transitions.items():
            src, dst = (c, v) if kind == "CV" else (v, c)
            out_t.append({"from": src, "to": dst, "kind": kind, "action_unit": e.action_unit,
                          "degree": e.degree, "reason": e.reason})
        return {
            "schema": self.schema,
            "name": self.name,
            "action_units": [{"index": a.index, "name": a.name, "group": a.group,
                              "description": a.description} for a in self.action_units],
            "vowel_centres": [{"group": g, "action_unit": e.action_unit, "degree": e.degree,
                               "reason": e.reason} for g, e in self.vowel_centres.items()],
            "transitions": out_t,
        }


def read_json_database(path: str | Path) -> Database:
    """A database from its JSON data file (diviseme.database_file reads USD ones too)."""
    return Database(load_json(path, SCHEMA), where=str(path))


@lru_cache(maxsize=1)
def default_database() -> Database:
    """The bundled database (plugin/data/database.json), read once."""
    return read_json_database(data_path("database.json"))
