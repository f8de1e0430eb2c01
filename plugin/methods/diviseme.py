"""Section 4 of Breen, Bowers & Welsh: vowel targets and di-viseme transition landmarks.

Where the paper leaves timing open, the positions come from data/generator.json:
vowel targets at mid-duration (the paper), the two parts of a diphthong at 30% and 70%,
a consonant's single transition landmark at its centre and a pair (VC then CV) at 30%
and 70% of it, and pauses reaching rest ``pause_ramp_s`` after they start and holding
it until ``pause_ramp_s`` before they end.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from ..database import Database
from ..datafiles import bundled, load_json
from ..errors import DatabaseError
from ..phonemes import PAUSE
from ..tracks import Landmark
from ..utterance import Utterance
from ..visemes import CONSONANT_GROUPS, CONTEXT, VisemeTable


@dataclass(frozen=True)
class Parameters:
    vowel_target_at: float = 0.5
    diphthong_targets_at: tuple[float, float] = (0.3, 0.7)
    consonant_single_at: float = 0.5
    consonant_pair_at: tuple[float, float] = (0.3, 0.7)
    pause_ramp_s: float = 0.12
    neutral_vowel_group: str = "V3"

    @classmethod
    def from_dict(cls, data: dict, where: str = "generator.json") -> Parameters:
        try:
            params = cls(
                float(data["vowel_target_at"]),
                tuple(float(x) for x in data["diphthong_targets_at"]),
                float(data["consonant_single_at"]),
                tuple(float(x) for x in data["consonant_pair_at"]),
                float(data["pause_ramp_s"]),
                str(data["neutral_vowel_group"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DatabaseError(f"generator parameters incomplete or malformed ({exc})", where) from None
        fractions = (params.vowel_target_at, *params.diphthong_targets_at,
                     params.consonant_single_at, *params.consonant_pair_at)
        if len(params.diphthong_targets_at) != 2 or len(params.consonant_pair_at) != 2 or not all(
            0.0 < f < 1.0 for f in fractions
        ):
            raise DatabaseError("landmark positions must be fractions strictly between 0 and 1 "
                                "(pairs have two values)", where)
        if params.pause_ramp_s < 0:
            raise DatabaseError("pause_ramp_s must not be negative", where)
        return params


@lru_cache(maxsize=1)
def default_parameters() -> Parameters:
    return Parameters.from_dict(bundled("generator.json", "diviseme.GeneratorParameters"))


def load_parameters(path: str) -> Parameters:
    return Parameters.from_dict(load_json(path, "diviseme.GeneratorParameters"), str(path))


def landmarks(utterance: Utterance, db: Database, table: VisemeTable,
              params: Parameters | None = None) -> list[Landmark]:
    """All landmarks of an utterance, sorted by time."""
    params = params or default_parameters()
    phones = utterance.phones
    groups = [None if p.symbol == PAUSE else table.group_of(p.symbol) for p in phones]
    is_target = [g is not None and table.is_target(p.symbol) for p, g in zip(phones, groups)]
    out: list[Landmark] = [Landmark(0.0, None, 0.0, "rest")]

    # Step 1 (the paper: vowels first): every vowel-capable segment is a target.
    for i, phone in enumerate(phones):
        if not is_target[i]:
            continue
        parts = table.target_groups(phone.symbol)
        where = (params.vowel_target_at,) if len(parts) == 1 else params.diphthong_targets_at
        for group, frac in zip(parts, where):
            centre = db.vowel_centres[group]
            out.append(Landmark(phone.start + frac * phone.duration, centre.action_unit,
                                centre.degree, "vowel", i))

    # Step 2: consonants get the di-viseme of their transitions with the vowels around them.
    left = _nearest_targets(is_target, groups, direction=-1)
    right = _nearest_targets(is_target, groups, direction=+1)
    for i, phone in enumerate(phones):
        group = groups[i]
        if group is None or is_target[i]:
            continue
        vl, vr = left[i], right[i]
        vl_group = table.target_groups(phones[vl].symbol)[-1] if vl is not None else None
        vr_group = table.target_groups(phones[vr].symbol)[0] if vr is not None else None
        if group == CONTEXT:
            # k g N h keep the mouth shape of their vowel context.
            if vr_group is not None:
                e, kind = db.vowel_centres[vr_group], "CV"
            elif vl_group is not None:
                e, kind = db.vowel_centres[vl_group], "VC"
            else:
                continue
            out.append(Landmark(phone.start + params.consonant_single_at * phone.duration,
                                e.action_unit, e.degree, kind, i))
            continue
        if group not in CONSONANT_GROUPS:  # pragma: no cover - table guarantees this
            raise DatabaseError(f"phoneme {phone.symbol!r} has no consonant group")
        marks = []
        # VC from the previous vowel: for the consonant right after it, or for every
        # consonant of a cluster with no following vowel (the paper's /ns/ -> /@s/).
        if vl_group is not None and (is_target[i - 1] or vr_group is None):
            marks.append(("VC", db.transition("VC", group, vl_group)))
        # CV into the next vowel: direct, or borrowed by a cluster (/fl/ -> /fu/).
        if vr_group is not None:
            marks.append(("CV", db.transition("CV", group, vr_group)))
        if not marks:
            marks.append(("CV", db.transition("CV", group, params.neutral_vowel_group)))
        fracs = (params.consonant_single_at,) if len(marks) == 1 else params.consonant_pair_at
        for (kind, e), frac in zip(marks, fracs):
            out.append(Landmark(phone.start + frac * phone.duration, e.action_unit, e.degree, kind, i))

    # Pauses (leading, inner, trailing) go to rest.
    for i, phone in enumerate(phones):
        if groups[i] is not None:
            continue
        ramp = min(params.pause_ramp_s, 0.5 * phone.duration)
        out.append(Landmark(phone.start + ramp, None, 0.0, "rest", i))
        if phone.duration > 2 * ramp:
            out.append(Landmark(phone.end - ramp, None, 0.0, "rest", i))
    out.append(Landmark(utterance.end, None, 0.0, "rest"))
    out.sort(key=lambda lm: lm.time)
    return out


def _nearest_targets(is_target: list[bool], groups: list, direction: int) -> list[int | None]:
    """For each phone, the index of the nearest target in ``direction`` within its phrase."""
    n = len(is_target)
    found: list[int | None] = [None] * n
    current = None
    order = range(n) if direction < 0 else range(n - 1, -1, -1)
    for i in order:
        found[i] = current
        if groups[i] is None:  # a pause ends the phrase
            current = None
        elif is_target[i]:
            current = i
    return found
