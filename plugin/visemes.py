"""Viseme groups: Table 1 of the paper plus the rules for phonemes it does not place."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .datafiles import bundled, load_json
from .errors import DatabaseError
from .phonemes import PhonemeSet, default_phoneme_set

CONSONANT_GROUPS = ("C1", "C2", "C3", "C4", "C5", "C6")
VOWEL_GROUPS = ("V1", "V2", "V3", "Both")
CONTEXT = "context"  # takes the shape of the vowel context (k g N h)
REST = "rest"


@dataclass(frozen=True)
class VisemeGroup:
    id: str
    label: str
    role: str  # consonant, vowel or both
    paper: tuple[str, ...]
    members: tuple[str, ...]


class VisemeTable:
    """Maps each SAMPA phoneme to its group, or to a rule (context, parts, rest)."""

    def __init__(self, data: dict, phonemes: PhonemeSet | None = None, where: str = "visemes.json"):
        self.phonemes = phonemes or default_phoneme_set()
        self.groups: dict[str, VisemeGroup] = {}
        self._group_of: dict[str, str] = {}
        for entry in data["table1"]:
            group = VisemeGroup(
                entry["id"], entry["label"], entry["role"],
                tuple(entry["paper"]), tuple(entry["members"]),
            )
            self.groups[group.id] = group
            for symbol in group.members:
                self._assign(symbol, group.id, where)
        self.rules = list(data.get("rules", []))
        #: phonemes that make a consonant group's gesture only in part (a bilabial
        #: approximant narrows the lips without closing them): the fraction of its degree
        self.partial: dict[str, float] = {}
        for rule in self.rules:
            degree = rule.get("degree")
            if degree is not None and (isinstance(degree, bool) or not isinstance(
                    degree, (int, float)) or not 0.0 < degree < 1.0
                    or rule["group"] not in CONSONANT_GROUPS):
                raise DatabaseError("a rule's degree is a fraction above 0 and below 1 of a "
                                    f"consonant group's gesture, not {degree!r}", where)
            for symbol in rule["members"]:
                self._assign(symbol, rule["group"], where)
                if degree is not None:
                    self.partial[symbol] = float(degree)
        missing = [s for s in self.phonemes.symbols if s not in self._group_of]
        if missing:
            raise DatabaseError(f"no viseme group or rule for phonemes {missing}", where)

    def _assign(self, symbol: str, group: str, where: str) -> None:
        if symbol not in self.phonemes:
            raise DatabaseError(self.phonemes.unknown_message(symbol), where)
        if symbol in self._group_of:
            raise DatabaseError(f"phoneme {symbol!r} is placed twice", where)
        self._group_of[symbol] = group

    def group_of(self, symbol: str) -> str:
        """C1..C6, V1..V3, Both, 'context', 'parts' or 'rest'."""
        return self._group_of[symbol]

    def degree(self, symbol: str) -> float:
        """The fraction of its group's gesture a phoneme makes (1 but for partial ones)."""
        return self.partial.get(symbol, 1.0)

    def label(self, symbol: str) -> str:
        """A readable viseme name for exports: the group label or the rule name."""
        gid = self._group_of[symbol]
        return self.groups[gid].label if gid in self.groups else gid

    def is_target(self, symbol: str) -> bool:
        """Vowel-capable segments (vowels, diphthongs, the glides w and j) are targets."""
        gid = self._group_of[symbol]
        return gid in VOWEL_GROUPS or gid == "parts"

    def target_groups(self, symbol: str) -> tuple[str, ...]:
        """The vowel groups a target segment passes through (two for a diphthong)."""
        gid = self._group_of[symbol]
        if gid == "parts":
            return tuple(self._group_of[p] for p in self.phonemes.info(symbol).parts)
        return (gid,)


@lru_cache(maxsize=1)
def default_viseme_table() -> VisemeTable:
    return VisemeTable(bundled("visemes.json", "diviseme.VisemeTable"))


def load_viseme_table(path: str) -> VisemeTable:
    return VisemeTable(load_json(path, "diviseme.VisemeTable"), where=str(path))
