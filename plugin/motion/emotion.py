"""Emotion sets (groups of non-speech AUs), timed emotion marks and their weight tracks."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..bounds import strict_float
from ..datafiles import bundled, load_json
from ..errors import DatabaseError, InputError

SCHEMA = "diviseme.EmotionSet.1"
SCHEMA_PREFIX = "diviseme.EmotionSet"
GROUPS = ("emotion", "brows", "eyes", "head")
MARK_TIER = "emotion"

__all__ = ["EmotionSet", "EmotionMark", "default_emotion_set", "load_emotion_set",
           "parse_emotion", "read_emotion_marks", "envelope", "emotion_weights"]


@dataclass(frozen=True)
class EmotionSet:
    """Non-speech AUs (group, the speech AUs they yield to) and emotions as AU degrees."""

    shapes: dict[str, tuple[str, tuple[str, ...]]]  # AU -> (group, yields_to)
    emotions: dict[str, dict[str, float]]  # emotion -> {AU: degree at full emotion}
    where: str = "emotions.json"
    yield_full_at: float = 0.5  # speech AU weight at which a yielding AU is fully gone

    @property
    def shape_names(self) -> list[str]:
        return list(self.shapes)

    def degrees(self, emotion: str) -> dict[str, float]:
        try:
            return self.emotions[emotion]
        except KeyError:
            raise InputError(f"unknown emotion {emotion!r}; known: {', '.join(self.emotions)}",
                             self.where) from None


def _number_in(value, low: float, high: float) -> bool:
    return (not isinstance(value, bool) and isinstance(value, (int, float))
            and math.isfinite(value) and low <= value <= high)


def _parse_set(data: dict, where: str) -> EmotionSet:
    problems: list[str] = []
    raw_shapes = data.get("action_units")
    raw_emotions = data.get("emotions")
    if not isinstance(raw_shapes, dict) or not raw_shapes:
        raise DatabaseError("'action_units' must be an object: AU name -> {group, yields_to}",
                            where)
    if not isinstance(raw_emotions, dict) or not raw_emotions:
        raise DatabaseError("'emotions' must be an object: name -> {action_units: {AU: degree}}",
                            where)
    shapes: dict[str, tuple[str, tuple[str, ...]]] = {}
    for name, entry in raw_shapes.items():
        label = f"action_units.{name}"
        group = entry.get("group") if isinstance(entry, dict) else None
        yields = entry.get("yields_to", []) if isinstance(entry, dict) else None
        if group not in GROUPS:
            problems.append(f"{label}.group: {group!r}; use one of {', '.join(GROUPS)}")
        elif not isinstance(yields, list) or not all(isinstance(y, str) and y for y in yields):
            problems.append(f"{label}.yields_to: must be a list of speech AU names")
        else:
            shapes[name] = (group, tuple(yields))
    emotions: dict[str, dict[str, float]] = {}
    for name, entry in raw_emotions.items():
        label = f"emotions.{name}"
        aus = entry.get("action_units") if isinstance(entry, dict) else None
        if not isinstance(aus, dict):
            problems.append(f"{label}: needs \"action_units\": {{AU: degree}}")
            continue
        for au, degree in aus.items():
            if au not in raw_shapes:
                problems.append(f"{label}.{au}: not one of action_units ({', '.join(raw_shapes)})")
            elif not _number_in(degree, 0.0, 1.0):
                problems.append(f"{label}.{au}: degree {degree!r} must be a number in [0, 1]")
        emotions[name] = {au: float(d) for au, d in aus.items()}
    full_at = data.get("yield_full_at", 0.5)
    if not _number_in(full_at, 0.01, 1.0):
        problems.append(f"yield_full_at: {full_at!r}; expected a number in [0.01, 1]")
    if "neutral" not in emotions:
        problems.append("emotions: 'neutral' is missing (an emotion with no action units)")
    if problems:
        raise DatabaseError(f"{len(problems)} problem(s) in the emotion set:\n  "
                            + "\n  ".join(problems), where)
    return EmotionSet(shapes, emotions, where, float(full_at))


def load_emotion_set(path: str | Path) -> EmotionSet:
    """An emotion set from a ``diviseme.EmotionSet.<N>`` JSON file, checked entry by entry."""
    return _parse_set(load_json(path, SCHEMA_PREFIX), str(path))


def default_emotion_set() -> EmotionSet:
    return _parse_set(bundled("emotions.json", SCHEMA_PREFIX), "diviseme/data/emotions.json")


def parse_emotion(spec: str, emotions: EmotionSet | None = None,
                  where: str = "--emotion") -> tuple[str, float]:
    """``happy:0.6`` -> ("happy", 0.6); a bare name means degree 1."""
    emotions = emotions or default_emotion_set()
    name, sep, degree_text = spec.strip().partition(":")
    name = name.strip()
    emotions.degrees(name)  # raises for an unknown name
    if not sep:
        return name, 1.0
    try:
        degree = strict_float(degree_text, "emotion degree")  # no '0_5', no full-width digits
    except InputError:
        degree = float("nan")
    if not _number_in(degree, 0.0, 1.0):
        raise InputError(f"emotion degree {degree_text!r} must be a number in [0, 1] "
                         f"(e.g. {name}:0.6)", where)
    return name, degree


@dataclass(frozen=True)
class EmotionMark:
    """An emotion at a degree from ``start`` to ``end`` (seconds), ramping in and out."""

    start: float
    end: float
    emotion: str
    degree: float = 1.0


def _check_mark(mark: EmotionMark, emotions: EmotionSet, where: str) -> EmotionMark:
    emotions.degrees(mark.emotion)
    if not (math.isfinite(mark.start) and math.isfinite(mark.end) and 0 <= mark.start < mark.end):
        raise InputError(f"mark {mark.start}..{mark.end}: need 0 <= start < end", where)
    if not _number_in(mark.degree, 0.0, 1.0):
        raise InputError(f"degree {mark.degree!r} must be a number in [0, 1]", where)
    return mark


def _marks_from_json(text: str, source: str, emotions: EmotionSet) -> list[EmotionMark]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", f"{source}:{exc.lineno}") from None
    if isinstance(data, dict):
        data = data.get("marks")
    if not isinstance(data, list):
        raise InputError("expected a JSON list of {start, end, emotion, degree} "
                         "(or an object with 'marks')", source)
    marks = []
    for n, item in enumerate(data):
        where = f"{source} mark {n}"
        try:
            mark = EmotionMark(float(item["start"]), float(item["end"]), str(item["emotion"]),
                               float(item.get("degree", 1.0)))
        except (KeyError, TypeError, ValueError, AttributeError):
            raise InputError("each mark needs start, end (seconds), emotion and optionally "
                             "degree (0..1)", where) from None
        marks.append(_check_mark(mark, emotions, where))
    return marks


def _marks_from_textgrid(text: str, source: str, emotions: EmotionSet) -> list[EmotionMark]:
    from ..readers import textgrid

    tiers = textgrid.parse(text, source)
    tier = next((t for t in tiers if t.name.strip().lower() == MARK_TIER
                 and t.kind == "IntervalTier"), None)
    if tier is None:
        names = ", ".join(repr(t.name) for t in tiers) or "none"
        raise InputError(f"no interval tier named '{MARK_TIER}' (tiers: {names})", source)
    marks = []
    for start, end, label, line in tier.items:
        if not label.strip():
            continue
        where = f"{source}:{line}"
        name, degree = parse_emotion(label, emotions, where)
        marks.append(_check_mark(EmotionMark(start, end, name, degree), emotions, where))
    return marks


def read_emotion_marks(path: str | Path, emotions: EmotionSet | None = None) -> list[EmotionMark]:
    """Timed marks from a JSON list or a TextGrid's ``emotion`` tier (labels ``happy:0.6``)."""
    from ..readers.textfile import read_text

    emotions = emotions or default_emotion_set()
    text = read_text(path)
    source = str(path)
    if text.lstrip().startswith(("[", "{")):
        return _marks_from_json(text, source, emotions)
    return _marks_from_textgrid(text, source, emotions)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def envelope(times: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """0 outside [start, end], 1 inside, smoothstep ramps of ``ramp`` s just inside the ends."""
    r = max(min(ramp, 0.5 * (end - start)), 1e-9)
    return _smoothstep((times - start) / r) * _smoothstep((end - times) / r)


def emotion_weights(times: np.ndarray, emotions: EmotionSet, base: tuple[str, float] | None,
                    marks: list[EmotionMark], ramp: float) -> np.ndarray:
    """(frames x emotion-set AUs) weights of the line's emotion overlaid by timed marks.

    A mark cross-fades from the line's emotion to its own by its envelope; where marks
    overlap their envelopes share the frame (normalised when they sum above 1).
    """
    names = emotions.shape_names
    column = {n: i for i, n in enumerate(names)}

    def vector(emotion: str, degree: float) -> np.ndarray:
        v = np.zeros(len(names))
        for au, d in emotions.degrees(emotion).items():
            v[column[au]] = d * degree
        return v

    n = len(times)
    base_v = vector(*base) if base else np.zeros(len(names))
    if not marks:
        return np.clip(np.tile(base_v, (n, 1)), 0.0, 1.0)
    envs = np.array([envelope(times, m.start, m.end, ramp) for m in marks])  # (M, N)
    vecs = np.array([vector(m.emotion, m.degree) for m in marks])  # (M, S)
    total = envs.sum(axis=0)
    scale = 1.0 / np.maximum(total, 1.0)
    out = np.clip(1.0 - total, 0.0, 1.0)[:, None] * base_v[None, :]
    for env, vec in zip(envs * scale, vecs):  # a loop, not BLAS: same bits on every machine
        out += env[:, None] * vec[None, :]
    return np.clip(out, 0.0, 1.0)
