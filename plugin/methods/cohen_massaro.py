"""Cohen & Massaro (1993) dominance blending: the method the paper compares itself with.

Every segment has a target T and a dominance D(tau) = alpha * exp(-theta * |tau|**c) per
action unit, tau being the time from the segment's centre, with theta_anticipatory before
the centre and theta_carryover after it. D is zero where it would fall below
``negligible * alpha`` (the rest dominance of pauses too), so a frame depends only on the
segments within that reach: the bounded look-ahead of diviseme.stream. Each AU of each frame is sum(D*T) / sum(D) over the
segments near it. Pauses are zero-target segments with their own dominance; inside a pause,
beyond ``pause.ramp_s`` from speech, the speech dominances fade out so the mouth rests
exactly (our addition, so both methods share "pauses go to rest"). All numbers come from
data/cohen_massaro.json; see docs/database.md for what is published and what is ours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..database import Database
from ..datafiles import bundled, load_json
from ..errors import DatabaseError
from ..phonemes import PAUSE
from ..utterance import Utterance
from ..visemes import CONSONANT_GROUPS, CONTEXT, VOWEL_GROUPS, VisemeTable

SCHEMA = "diviseme.CohenMassaroParameters"
CLASSES = (*CONSONANT_GROUPS, *VOWEL_GROUPS, CONTEXT)
_DOMINANCE_KEYS = ("alpha", "theta_anticipatory", "theta_carryover", "c")
_CLASS_KEYS = {"note", "like", "targets", "dominance", "dominance_by_au"}
#: segment-frame pairs evaluated at once; bounds the working memory (3.4 MB a buffer at 13 AUs)
CHUNK_PAIRS = 1 << 15


@dataclass(frozen=True)
class Dominance:
    alpha: float
    theta_anticipatory: float  # 1/s**c, before the segment centre
    theta_carryover: float  # 1/s**c, after it
    c: float

    def reach(self, negligible: float) -> tuple[float, float]:
        """Seconds before and after the centre where D falls to ``negligible * alpha``."""
        x = math.log(1.0 / negligible)
        return (x / self.theta_anticipatory) ** (1 / self.c), (x / self.theta_carryover) ** (1 / self.c)


@dataclass(frozen=True)
class SegmentClass:
    """Targets (AU name -> degree; others 0) and dominance (default, per-AU overrides)."""

    targets: dict[str, float]
    dominance: Dominance
    by_au: dict[str, Dominance]

    def dominance_of(self, au: str) -> Dominance:
        return self.by_au.get(au, self.dominance)


@dataclass(frozen=True)
class Parameters:
    classes: dict[str, SegmentClass]  # C1..C6, V1..V3, Both, context
    phonemes: dict[str, SegmentClass]  # per-phoneme overrides, keyed by SAMPA
    pause: Dominance
    pause_ramp_s: float
    negligible: float
    diphthong_centres_at: tuple[float, float]
    where: str = "cohen_massaro.json"

    @classmethod
    def from_dict(cls, data: dict, where: str = "cohen_massaro.json") -> Parameters:
        problems: list[str] = []
        classes_raw = data.get("classes")
        if not isinstance(classes_raw, dict):
            raise DatabaseError("'classes' must be an object keyed by viseme group", where)
        classes: dict[str, SegmentClass] = {}
        for name in CLASSES:
            if name not in classes_raw:
                problems.append(f"classes: no entry for group {name!r}")
                continue
            found = _segment_class(classes_raw[name], f"classes.{name}", None, problems)
            if found:
                classes[name] = found
        for name in classes_raw:
            if name not in CLASSES:
                problems.append(f"classes.{name}: not a group; use one of {', '.join(CLASSES)}")
        phonemes: dict[str, SegmentClass] = {}
        for symbol, raw in (data.get("phonemes") or {}).items():
            label = f"phonemes.{symbol}"
            like = raw.get("like") if isinstance(raw, dict) else None
            if like not in classes:
                problems.append(f"{label}: 'like' must name a group ({', '.join(CLASSES)})")
                continue
            found = _segment_class(raw, label, classes[like], problems)
            if found:
                phonemes[symbol] = found
        pause_raw = data.get("pause") if isinstance(data.get("pause"), dict) else {}
        pause = _dominance(pause_raw, "pause", None, problems, extra=("ramp_s",))
        ramp = _number(pause_raw.get("ramp_s"), "pause.ramp_s", problems, low=0.0)
        negligible = _number(data.get("negligible"), "negligible", problems, low=0.0, high=1.0,
                             open_low=True, open_high=True)
        centres = data.get("diphthong_centres_at")
        if (not isinstance(centres, list) or len(centres) != 2
                or not all(_is_number(x) and 0.0 < x < 1.0 for x in centres)):
            problems.append(f"diphthong_centres_at: {centres!r} must be two fractions strictly "
                            "between 0 and 1")
            centres = (0.3, 0.7)
        if problems:
            raise DatabaseError(f"{len(problems)} problem(s) in the Cohen & Massaro parameters:\n  "
                                + "\n  ".join(problems), where)
        return cls(classes, phonemes, pause, ramp, negligible,
                   (float(centres[0]), float(centres[1])), where)

    def check_action_units(self, au_names: list[str]) -> None:
        """Every AU the parameters name must be one of the database's."""
        known = set(au_names)
        bad = []
        for group, entries in (("classes", self.classes), ("phonemes", self.phonemes)):
            for key, sc in entries.items():
                bad += [f"{group}.{key}.targets.{au}" for au in sc.targets if au not in known]
                bad += [f"{group}.{key}.dominance_by_au.{au}" for au in sc.by_au if au not in known]
        if bad:
            raise DatabaseError(f"action units not in the database: {', '.join(bad)}; "
                                f"known: {', '.join(au_names)}", self.where)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _number(x, label, problems, *, low=None, high=None, open_low=False, open_high=False):
    if not _is_number(x):
        problems.append(f"{label}: {x!r} is not a finite number")
        return 0.0
    if low is not None and (x < low or (open_low and x == low)):
        problems.append(f"{label}: {x!r} must be {'>' if open_low else '>='} {low:g}")
    if high is not None and (x > high or (open_high and x == high)):
        problems.append(f"{label}: {x!r} must be {'<' if open_high else '<='} {high:g}")
    return float(x)


def _dominance(raw, label, base: Dominance | None, problems, extra=()) -> Dominance:
    if not isinstance(raw, dict):
        problems.append(f"{label}: expected an object with {', '.join(_DOMINANCE_KEYS)}")
        return base or Dominance(1.0, 1.0, 1.0, 1.0)
    unknown = sorted(set(raw) - set(_DOMINANCE_KEYS) - set(extra))
    if unknown:
        problems.append(f"{label}: unknown keys {unknown}; use {', '.join(_DOMINANCE_KEYS)}")
    values = {}
    for key in _DOMINANCE_KEYS:
        if key not in raw and base is not None:
            values[key] = getattr(base, key)
        else:
            values[key] = _number(raw.get(key), f"{label}.{key}", problems, low=0.0, open_low=True)
    return Dominance(**values)


def _segment_class(raw, label, like: SegmentClass | None, problems) -> SegmentClass | None:
    if not isinstance(raw, dict):
        problems.append(f"{label}: expected an object")
        return None
    unknown = sorted(set(raw) - _CLASS_KEYS)
    if unknown:
        problems.append(f"{label}: unknown keys {unknown}; use {', '.join(sorted(_CLASS_KEYS))}")
    targets = dict(like.targets) if like else {}
    raw_targets = raw.get("targets", {} if like else None)
    if not isinstance(raw_targets, dict):
        problems.append(f"{label}.targets: expected an object of action unit -> degree")
        raw_targets = {}
    for au, degree in raw_targets.items():
        targets[au] = _number(degree, f"{label}.targets.{au}", problems, low=0.0, high=1.0)
    base = like.dominance if like else None
    dominance = _dominance(raw.get("dominance", {} if like else None), f"{label}.dominance",
                           base, problems)
    by_au = dict(like.by_au) if like else {}
    raw_by_au = raw.get("dominance_by_au", {})
    if not isinstance(raw_by_au, dict):
        problems.append(f"{label}.dominance_by_au: expected an object of action unit -> dominance")
        raw_by_au = {}
    for au, d in raw_by_au.items():
        by_au[au] = _dominance(d, f"{label}.dominance_by_au.{au}", by_au.get(au, dominance),
                               problems)
    return SegmentClass(targets, dominance, by_au)


@lru_cache(maxsize=1)
def default_parameters() -> Parameters:
    return Parameters.from_dict(bundled("cohen_massaro.json", SCHEMA))


def load_parameters(path: str | Path) -> Parameters:
    """Parameters from a user's JSON file (same form as data/cohen_massaro.json)."""
    return Parameters.from_dict(load_json(path, SCHEMA), str(path))


class _Compiled:
    """Per-class arrays (K, A) of alpha, thetas, c and targets, plus the symbol lookup."""

    def __init__(self, params: Parameters, au_names: list[str], table: VisemeTable):
        params.check_action_units(au_names)
        keys = list(params.classes) + [f"/{s}/" for s in params.phonemes]
        entries = list(params.classes.values()) + list(params.phonemes.values())
        shape = (len(keys), len(au_names))
        self.alpha, self.theta_a, self.theta_c, self.c, self.target = (
            np.empty(shape) for _ in range(5))
        self.reach = np.empty((len(keys), 2))
        for k, sc in enumerate(entries):
            for a, au in enumerate(au_names):
                d = sc.dominance_of(au)
                self.alpha[k, a], self.theta_a[k, a] = d.alpha, d.theta_anticipatory
                self.theta_c[k, a], self.c[k, a] = d.theta_carryover, d.c
                self.target[k, a] = sc.targets.get(au, 0.0)
            self.reach[k] = np.max([sc.dominance_of(au).reach(params.negligible)
                                    for au in au_names], axis=0)
        self.linear = bool(np.all(self.c == 1.0))
        index = {key: k for k, key in enumerate(keys)}

        def key_of(symbol: str) -> int:
            if symbol in params.phonemes:
                return index[f"/{symbol}/"]
            return index[table.group_of(symbol)]

        # symbol -> up to two (class, centre fraction) parts; diphthongs pass through two vowels
        self.parts: dict[str, list[tuple[int, float]]] = {}
        for symbol in table.phonemes.symbols:
            group = table.group_of(symbol)
            if symbol == PAUSE or group == "rest":
                continue
            if group == "parts":
                members = table.phonemes.info(symbol).parts
                self.parts[symbol] = [(key_of(p), f) for p, f in
                                      zip(members, params.diphthong_centres_at)]
            else:
                self.parts[symbol] = [(key_of(symbol), 0.5)]


_compiled_cache: dict[tuple, _Compiled] = {}


def _compiled(params: Parameters, au_names: list[str], table: VisemeTable) -> _Compiled:
    key = (id(params), tuple(au_names), id(table))
    found = _compiled_cache.get(key)
    if found is None:
        if len(_compiled_cache) > 8:
            _compiled_cache.clear()
        found = _compiled_cache[key] = _Compiled(params, au_names, table)
    return found


def weights(utterance: Utterance, db: Database, table: VisemeTable, times: np.ndarray,
            parameters: Parameters | None = None) -> np.ndarray:
    """AU weights (frames x AUs, float32, in [0, 1]) by dominance blending."""
    params = parameters or default_parameters()
    model = _compiled(params, db.au_names, table)
    times = np.asarray(times, dtype=np.float64)
    n_frames, n_aus = len(times), len(db.au_names)
    if n_frames == 0:
        return np.zeros((0, n_aus), dtype=np.float32)
    phones = utterance.phones
    starts = np.fromiter((p.start for p in phones), np.float64, len(phones))
    ends = np.fromiter((p.end for p in phones), np.float64, len(phones))
    is_pause = np.fromiter((p.symbol == PAUSE for p in phones), bool, len(phones))

    rest_d, core_lo, core_hi = _rest(starts, ends, is_pause, times, params)
    taper = _taper(times, core_lo, core_hi, params.pause_ramp_s)

    # Speech segments: one per phone, two per diphthong (one per vowel it passes through).
    seg_cls, seg_centre, seg_start, seg_end = [], [], [], []
    for i in np.flatnonzero(~is_pause):
        s, e = starts[i], ends[i]
        for k, frac in model.parts[phones[i].symbol]:
            seg_cls.append(k)
            seg_centre.append(s + frac * (e - s))
            seg_start.append(s)
            seg_end.append(e)
    cls = np.asarray(seg_cls, dtype=np.int64)
    centre = np.asarray(seg_centre)
    # Window: where the dominance is above `negligible`, always the segment's own interval,
    # never into a pause's core (the taper is zero there).
    lo = np.minimum(centre - model.reach[cls, 0], np.asarray(seg_start))
    hi = np.maximum(centre + model.reach[cls, 1], np.asarray(seg_end))
    j = np.searchsorted(core_lo, centre, side="right") - 1  # the core before each centre
    lo = np.maximum(lo, core_hi[j])
    hi = np.minimum(hi, core_lo[j + 1])
    f0 = np.searchsorted(times, lo, side="left")
    f1 = np.searchsorted(times, hi, side="right")
    counts = np.maximum(f1 - f0, 0)

    num = np.zeros((n_frames, n_aus))
    den = np.repeat(rest_d[:, None], n_aus, axis=1)
    cum = np.cumsum(counts)
    inner = np.searchsorted(cum, np.arange(CHUNK_PAIRS, cum[-1] if len(cum) else 0, CHUNK_PAIRS),
                            side="right")
    cuts = np.unique(np.concatenate(([0], inner, [len(counts)])))
    for a, b in zip(cuts[:-1].tolist(), cuts[1:].tolist()):
        _accumulate(model, cls[a:b], centre[a:b], f0[a:b], counts[a:b], times, taper, num, den)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    np.clip(out, 0.0, 1.0, out=out)
    return out.astype(np.float32)


def _accumulate(model: _Compiled, cls, centre, f0, counts, times, taper, num, den) -> None:
    """Add the dominances of a run of segments to the per-frame sums (no per-frame loop)."""
    total = int(counts.sum())
    if total == 0:
        return
    seg = np.repeat(np.arange(len(cls)), counts)
    offsets = np.concatenate(([0], np.cumsum(counts)[:-1]))
    frame = f0[seg] + (np.arange(total) - offsets[seg])
    tau = times[frame] - centre[seg]
    k = cls[seg]
    d = np.where((tau < 0)[:, None], model.theta_a[k], model.theta_c[k])
    dist = np.abs(tau)[:, None]
    if model.linear:
        d *= dist
    else:
        d *= dist ** model.c[k]
    np.negative(d, out=d)
    np.exp(d, out=d)
    d *= model.alpha[k]
    d *= taper[frame][:, None]
    # added one segment after another in segment order (np.add.at is unbuffered), so a
    # frame's sums do not depend on which other frames or segments are computed with it
    np.add.at(den, frame, d)
    d *= model.target[k]
    np.add.at(num, frame, d)


def _rest(starts, ends, is_pause, times, params: Parameters):
    """Rest dominance per frame, and the pause cores where speech is faded out.

    The time before the first and after the last phone counts as pause, so the first and
    last frames rest whatever the input starts or ends with.
    """
    p_lo = starts[is_pause]
    p_hi = ends[is_pause]
    p_lo = np.concatenate(([-np.inf], p_lo, [ends[-1]]))
    p_hi = np.concatenate(([starts[0]], p_hi, [np.inf]))
    ramp = np.minimum(params.pause_ramp_s, 0.5 * (p_hi - p_lo))
    ramp[[0, -1]] = 0.0  # outside the utterance: rest right up to its first and last instant
    # A pause that touches the utterance's edge has no speech on that side to ramp from.
    edge_lo = p_lo <= starts[0]
    edge_hi = p_hi >= ends[-1]
    core_lo = np.where(edge_lo, -np.inf, p_lo + ramp)
    core_hi = np.where(edge_hi, np.inf, p_hi - ramp)
    # Rest dominance: alpha inside the pause, decaying with distance outside it.
    nxt = np.searchsorted(p_lo, times, side="left")  # first pause starting at/after t
    prv = nxt - 1  # last pause starting before t
    inside = times <= p_hi[prv]
    d = params.pause
    before = np.clip(p_lo[np.minimum(nxt, len(p_lo) - 1)] - times, 0.0, None)
    after = np.clip(times - p_hi[prv], 0.0, None)
    reach_before, reach_after = d.reach(params.negligible)
    with np.errstate(over="ignore"):
        rest = d.alpha * np.maximum(
            np.where(before <= reach_before, np.exp(-d.theta_anticipatory * before ** d.c), 0.0),
            np.where(after <= reach_after, np.exp(-d.theta_carryover * after ** d.c), 0.0))
    rest[inside] = d.alpha
    return rest, core_lo, core_hi


def _taper(times, core_lo, core_hi, ramp: float) -> np.ndarray:
    """0 inside a pause core, rising smoothly to 1 at ``ramp`` seconds from it."""
    nxt = np.searchsorted(core_lo, times, side="right")  # first core starting after t
    prv = nxt - 1
    dist = np.minimum(np.clip(times - core_hi[prv], 0.0, None),
                      np.clip(core_lo[np.minimum(nxt, len(core_lo) - 1)] - times, 0.0, None))
    if ramp <= 0:
        return (dist > 0).astype(np.float64)
    u = np.clip(dist / ramp, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)
