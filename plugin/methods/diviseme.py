"""Section 4 of Breen, Bowers & Welsh: vowel targets and di-viseme transition landmarks.

Where the paper leaves timing open, the positions come from data/generator.json:
vowel targets at mid-duration (the paper), the two parts of a diphthong at 30% and 70%,
a consonant's single transition landmark at its centre and a pair (VC then CV) at 30%
and 70% of it, and pauses reaching rest ``pause_ramp_s`` after they start and holding
it until ``pause_ramp_s`` before they end (``closure_approach_s`` before a contact).
Contact consonants are then held over plateaus (contacts.py). The rules run on arrays of
phones, so an hour of speech takes a fraction of a second.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import numpy as np

from ..database import Database
from ..datafiles import bundled, load_json
from ..errors import DatabaseError
from ..landmark_set import LandmarkSet
from ..phonemes import PAUSE
from ..tracks import LANDMARK_KINDS
from ..utterance import Utterance
from ..visemes import CONSONANT_GROUPS, CONTEXT, VOWEL_GROUPS, VisemeTable
from .contacts import ContactMarks, hold_contacts


@dataclass(frozen=True)
class Parameters:
    vowel_target_at: float = 0.5
    diphthong_targets_at: tuple[float, float] = (0.3, 0.7)
    consonant_single_at: float = 0.5
    consonant_pair_at: tuple[float, float] = (0.3, 0.7)
    pause_ramp_s: float = 0.12
    neutral_vowel_group: str = "V3"
    contact_groups: tuple[str, ...] = ("C1", "C2", "C3")
    contact_degree: float = 1.0
    contact_edge_fraction: float = 0.25
    contact_edge_max_s: float = 0.03
    closure_approach_s: float = 0.12
    contact_min_frames: int = 2

    @classmethod
    def from_dict(cls, data: dict, where: str = "generator.json") -> Parameters:
        missing = [k for k in _KEYS if k not in data]
        if missing:
            raise DatabaseError(f"generator parameters missing: {', '.join(missing)}", where)
        try:
            params = cls(
                float(data["vowel_target_at"]),
                tuple(float(x) for x in data["diphthong_targets_at"]),
                float(data["consonant_single_at"]),
                tuple(float(x) for x in data["consonant_pair_at"]),
                float(data["pause_ramp_s"]),
                str(data["neutral_vowel_group"]),
                tuple(str(g) for g in data["contact_groups"]),
                float(data["contact_degree"]),
                float(data["contact_edge_fraction"]),
                float(data["contact_edge_max_s"]),
                float(data["closure_approach_s"]),
                data["contact_min_frames"],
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
        for name in ("pause_ramp_s", "contact_edge_max_s", "closure_approach_s"):
            if not getattr(params, name) >= 0:
                raise DatabaseError(f"{name} must not be negative", where)
        bad_groups = [g for g in params.contact_groups if g not in CONSONANT_GROUPS]
        if bad_groups:
            raise DatabaseError(f"contact_groups: {bad_groups} are not consonant groups "
                                f"({', '.join(CONSONANT_GROUPS)})", where)
        if not 0.0 < params.contact_degree <= 1.0:
            raise DatabaseError("contact_degree must be above 0 and at most 1", where)
        if params.contact_min_frames not in (1, 2) or isinstance(params.contact_min_frames, bool):
            raise DatabaseError("contact_min_frames must be 1 (the frame nearest a contact's "
                                "centre) or 2 (the frames either side of it)", where)
        if not 0.0 <= params.contact_edge_fraction < 0.5:
            raise DatabaseError("contact_edge_fraction must be from 0 to below 0.5 (the plateau "
                                "keeps the middle of the consonant)", where)
        return params


_KEYS = ("vowel_target_at", "diphthong_targets_at", "consonant_single_at", "consonant_pair_at",
         "pause_ramp_s", "neutral_vowel_group", "contact_groups", "contact_degree",
         "contact_edge_fraction", "contact_edge_max_s", "closure_approach_s",
         "contact_min_frames")


@lru_cache(maxsize=1)
def default_parameters() -> Parameters:
    return Parameters.from_dict(bundled("generator.json", "diviseme.GeneratorParameters"))


def load_parameters(path: str) -> Parameters:
    return Parameters.from_dict(load_json(path, "diviseme.GeneratorParameters"), str(path))


def landmarks(utterance: Utterance, db: Database, table: VisemeTable,
              params: Parameters | None = None, fps: Fraction | None = None,
              scale: np.ndarray | None = None, dynamics=None) -> LandmarkSet:
    """All landmarks of an utterance, sorted by time; with ``fps`` every contact also
    covers the frame nearest its centre; ``scale`` (one factor a phone, reduction.py)
    multiplies the vowel-target degrees; ``dynamics`` (methods/dynamics.py) anticipates
    rounding and keeps contacts clear of their vowels' frames. Vectorised over phones."""
    params = params or default_parameters()
    phones = utterance.phones
    n = len(phones)
    code = _codes(table, db)
    info = [code.symbols[p.symbol] for p in phones]
    part = np.fromiter((code.partial.get(p.symbol, 1.0) for p in phones), np.float64, count=n)
    gcode = np.fromiter((g for g, _, _ in info), dtype=np.int64, count=n)
    first_v = np.fromiter((f for _, f, _ in info), dtype=np.int64, count=n)
    last_v = np.fromiter((v for _, _, v in info), dtype=np.int64, count=n)
    start = np.fromiter((p.start for p in phones), dtype=np.float64, count=n)
    end = np.fromiter((p.end for p in phones), dtype=np.float64, count=n)
    dur = end - start
    is_pause = gcode == PAUSE_CODE
    is_target = first_v >= 0
    idx = np.arange(n)
    parts = _Parts()
    parts.add([0.0], [-1], [0.0], [REST], [-1])

    # Step 1 (the paper: vowels first): every vowel-capable segment is a target; a
    # diphthong (two vowel groups) gives one at each of diphthong_targets_at.
    single = is_target & ~code.two_part[np.maximum(gcode, 0)]
    double = is_target & ~single
    i1, i2 = idx[single], idx[double]
    d1, d2 = params.diphthong_targets_at
    t = np.concatenate([start[i1] + params.vowel_target_at * dur[i1],
                        start[i2] + d1 * dur[i2], start[i2] + d2 * dur[i2]])
    g = np.concatenate([first_v[i1], first_v[i2], last_v[i2]])
    ph = np.concatenate([i1, i2, i2])
    order = np.lexsort((t, ph))
    scale = np.ones(n) if scale is None else np.asarray(scale, dtype=np.float64)
    parts.add(t[order], code.vowel_au[g[order]], code.vowel_degree[g[order]] * scale[ph[order]],
              np.full(len(t), VOWEL), ph[order])

    # Step 2: consonants get the di-viseme of their transitions with the vowels around them,
    # the nearest targets within their phrase (a pause ends a phrase).
    marker = np.where(is_target | is_pause, idx, -1)
    left = np.concatenate([[-1], np.maximum.accumulate(marker)[:-1]])
    left = np.where((left >= 0) & ~is_pause[np.maximum(left, 0)], left, -1)
    marker = np.where(is_target | is_pause, idx, n)
    right = np.concatenate([np.minimum.accumulate(marker[::-1])[::-1][1:], [n]])
    right = np.where((right < n) & ~is_pause[np.minimum(right, n - 1)], right, n)
    vl = np.where(left >= 0, last_v[np.maximum(left, 0)], -1)
    vr = np.where(right < n, first_v[np.minimum(right, n - 1)], -1)

    # k g N h keep the mouth shape of their vowel context (the next vowel, else the last).
    ctx = idx[(gcode == CONTEXT_CODE) & ((vr >= 0) | (vl >= 0))]
    ctx_v = np.where(vr[ctx] >= 0, vr[ctx], vl[ctx])
    ctx_from = np.where(vr[ctx] >= 0, right[ctx], left[ctx])  # the vowel it takes after
    parts.add(start[ctx] + params.consonant_single_at * dur[ctx], code.vowel_au[ctx_v],
              code.vowel_degree[ctx_v] * scale[np.minimum(ctx_from, n - 1)],
              np.where(vr[ctx] >= 0, CV, VC), ctx)

    cons = (gcode >= 0) & (gcode < len(CONSONANT_GROUPS)) & ~is_target
    prev_target = np.concatenate([[False], is_target[:-1]])
    # VC from the previous vowel: for the consonant right after it, or for every consonant
    # of a cluster with no following vowel (the paper's /ns/ -> /@s/). CV into the next
    # vowel: direct, or borrowed by a cluster (/fl/ -> /fu/); else CV with the neutral vowel.
    has_vc = cons & (vl >= 0) & (prev_target | (vr < 0))
    has_cv = cons & (vr >= 0)
    if dynamics is not None and dynamics.rounding_anticipation_s > 0:
        # rounding anticipated: shortly before a rounded vowel, no transition out of an
        # unrounded one (data/dynamics.json)
        rounded = np.array([g in dynamics.rounded_groups for g in code.vg] + [False])
        soon = start[np.minimum(right, n - 1)] - start <= dynamics.rounding_anticipation_s
        has_vc &= ~(has_cv & rounded[vr] & ~rounded[vl] & soon)
    neutral = cons & ~has_vc & ~has_cv
    cv_v = np.where(has_cv, vr, code.neutral(params.neutral_vowel_group))
    cg = np.maximum(gcode, 0) % len(CONSONANT_GROUPS)
    vc_au, vc_deg = code.trans_au[0][cg, np.maximum(vl, 0)], code.trans_degree[0][cg, np.maximum(vl, 0)]
    cv_au, cv_deg = code.trans_au[1][cg, np.maximum(cv_v, 0)], code.trans_degree[1][cg, np.maximum(cv_v, 0)]
    pair = has_vc & has_cv
    with_cv = has_cv | neutral
    # a partial gesture (data/visemes.json 'degree') is never a held contact
    contact = cons & _contact_mask(params.contact_groups)[cg] & (part == 1.0)
    vc_deg, cv_deg = vc_deg * part, cv_deg * part

    plain = ~contact
    at_vc = np.where(pair, params.consonant_pair_at[0], params.consonant_single_at)
    at_cv = np.where(pair, params.consonant_pair_at[1], params.consonant_single_at)
    ivc, icv = idx[has_vc & plain], idx[with_cv & plain]
    t = np.concatenate([start[ivc] + at_vc[ivc] * dur[ivc], start[icv] + at_cv[icv] * dur[icv]])
    ph = np.concatenate([ivc, icv])
    order = np.lexsort((np.concatenate([np.zeros(len(ivc)), np.ones(len(icv))]), ph))
    parts.add(t[order], np.concatenate([vc_au[ivc], cv_au[icv]])[order],
              np.concatenate([vc_deg[ivc], cv_deg[icv]])[order],
              np.concatenate([np.full(len(ivc), VC), np.full(len(icv), CV)])[order], ph[order])

    # Pauses (leading, inner, trailing) go to rest; before a contact consonant the mouth
    # leaves rest closure_approach_s before it, to be closed by its onset.
    ip = idx[is_pause]
    ramp = np.minimum(params.pause_ramp_s, 0.5 * dur[ip])
    nxt = np.minimum(ip + 1, n - 1)
    to_contact = (ip + 1 < n) & contact[nxt]
    lead = np.minimum(np.where(to_contact, params.closure_approach_s, params.pause_ramp_s),
                      dur[ip] - ramp)
    two = end[ip] - lead > start[ip] + ramp
    t = np.concatenate([start[ip] + ramp, (end[ip] - lead)[two]])
    ph = np.concatenate([ip, ip[two]])
    order = np.lexsort((t, ph))
    parts.add(t[order], np.full(len(t), -1), np.zeros(len(t)), np.full(len(t), REST), ph[order])
    parts.add([utterance.end], [-1], [0.0], [REST], [-1])

    # Contacts: the VC's AU (else the CV's) at the plateau start, the CV's (else the VC's)
    # at its end, each at contact_degree.
    ic = idx[contact]
    held = ContactMarks(ic, np.where(has_vc[ic], vc_au[ic], cv_au[ic]),
                        np.where(with_cv[ic], cv_au[ic], vc_au[ic]),
                        np.where(has_vc[ic], VC, CV), np.where(with_cv[ic], CV, VC))
    clear = is_target if dynamics is not None and dynamics.vowel_clear_of_contacts else None
    marks = hold_contacts(parts.arrays(), held, start, end, is_pause, params, utterance.end, fps,
                          clear)
    return LandmarkSet(*marks, db.au_names)


@lru_cache(maxsize=8)
def _contact_mask(groups: tuple[str, ...]) -> np.ndarray:
    """True for the consonant groups (by index) that hold a contact."""
    mask = np.zeros(len(CONSONANT_GROUPS), dtype=bool)
    mask[[CONSONANT_GROUPS.index(g) for g in groups]] = True
    return mask


PAUSE_CODE, CONTEXT_CODE, OTHER_CODE = -1, 100, 101
VOWEL, CV, VC, REST = (LANDMARK_KINDS.index(k) for k in ("vowel", "CV", "VC", "rest"))


class _Parts:
    """Landmark arrays gathered step by step, concatenated once."""

    def __init__(self):
        self.chunks = []

    def add(self, times, au, degree, kind, phone):
        self.chunks.append((np.asarray(times, np.float64), np.asarray(au, np.int64),
                            np.asarray(degree, np.float64), np.asarray(kind, np.int8),
                            np.asarray(phone, np.int64)))

    def arrays(self):
        return tuple(np.concatenate(c) for c in zip(*self.chunks))


class _Codes:
    """Integer codes of a viseme table and database for the vectorised landmark rules."""

    def __init__(self, table: VisemeTable, db: Database):
        au = {name: i for i, name in enumerate(db.au_names)}
        vg = list(VOWEL_GROUPS)
        self.vowel_au = np.array([au[db.vowel_centres[g].action_unit] for g in vg], np.int64)
        self.vowel_degree = np.array([db.vowel_centres[g].degree for g in vg], np.float64)
        self.trans_au = np.zeros((2, len(CONSONANT_GROUPS), len(vg)), np.int64)
        self.trans_degree = np.zeros((2, len(CONSONANT_GROUPS), len(vg)), np.float64)
        for k, kind in enumerate(("VC", "CV")):
            for c, cg in enumerate(CONSONANT_GROUPS):
                for v, g in enumerate(vg):
                    e = db.transition(kind, cg, g)
                    self.trans_au[k, c, v], self.trans_degree[k, c, v] = au[e.action_unit], e.degree
        self.symbols = {}
        self.partial = dict(table.partial)
        two = []
        for symbol in table.phonemes.symbols:
            group = table.group_of(symbol)
            if symbol == PAUSE:
                self.symbols[symbol] = (PAUSE_CODE, -1, -1)
            elif table.is_target(symbol):
                parts = table.target_groups(symbol)
                gc = len(two)
                two.append(len(parts) > 1)
                self.symbols[symbol] = (gc + len(CONSONANT_GROUPS) + 200, vg.index(parts[0]),
                                        vg.index(parts[-1]))
            elif group in CONSONANT_GROUPS:
                self.symbols[symbol] = (CONSONANT_GROUPS.index(group), -1, -1)
            elif group == CONTEXT:
                self.symbols[symbol] = (CONTEXT_CODE, -1, -1)
            else:  # pragma: no cover - the table places every phoneme
                raise DatabaseError(f"phoneme {symbol!r} has no consonant group")
        # codes of targets start at 206; index two_part by code - 206, padded below
        offset = len(CONSONANT_GROUPS) + 200
        self.two_part = np.zeros(offset + len(two) + 1, dtype=bool)
        self.two_part[offset:offset + len(two)] = two
        self.vg = vg

    def neutral(self, group: str) -> int:
        return self.vg.index(group)


_CODE_CACHE: dict[tuple[int, int], _Codes] = {}


def _codes(table: VisemeTable, db: Database) -> _Codes:
    key = (id(table), id(db))
    found = _CODE_CACHE.get(key)
    if found is None or found.table is not table or found.db is not db:
        found = _Codes(table, db)
        found.table, found.db = table, db
        _CODE_CACHE.clear()
        _CODE_CACHE[key] = found
    return found
