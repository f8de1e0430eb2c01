"""The shot settings: one typed, serialisable description of a shot, shared by every entry point.

A command line, a sample.json and a batch manifest row all map onto :class:`ShotSettings`
field by field: the flags are named after the fields (``--start-frame`` is
``start_frame``, ``--no-blinks`` is ``living_head.blinks = False``), a manifest column is a
field's flat name, and sample.json holds the settings' own JSON form. Adding a generator
option is one field here (listed in ``GENERATOR_FIELDS``) plus one flag.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass, field, fields, replace
from fractions import Fraction
from functools import cache

from ..errors import InputError
from ..framerate import parse_fps
from ..usd.layer_format import LAYER_FORMATS

SCHEMA = "diviseme.ShotSettings"
VERSION = 1
SOURCE_KINDS = ("phonemes", "text", "audio")
METHODS = ("diviseme", "cohen-massaro")
UNKNOWN = ("error", "rest")

__all__ = ["Source", "LivingHead", "ShotSettings", "SCHEMA", "VERSION", "SOURCE_KINDS",
           "GENERATOR_FIELDS", "flat_fields", "flat_type", "build_section", "parse_bool"]


@dataclass(frozen=True)
class Source:
    """Where the timed phonemes come from: a phoneme file, a line to speak, or a recording.

    ``kind`` is ``phonemes`` (``path`` is the phoneme file), ``text`` (``text`` is spoken
    with eSpeak NG; ``path``, if given, names the file it was read from in messages) or
    ``audio`` (``path`` is the recording, ``text`` its transcript; without one the phones are
    recognised from the audio).
    """

    kind: str = "phonemes"
    path: str | None = None
    text: str | None = None
    format: str | None = None  # phoneme file format; None: from the name and content
    alphabet: str = "auto"
    tier: str | None = None  # TextGrid tier holding the phones
    unknown: str = "error"  # unknown phoneme symbols fail, or become rest
    voice: str = "en"  # eSpeak NG voice (text)
    rate: int | None = None  # speaking rate in words a minute (text)
    audio_rate: str = "48000"  # sample rate of the spoken WAV, or "native" (text)
    bits: int = 24  # WAV bit depth (text)
    min_confidence: float | None = None  # alignment floor, 0-1 (audio)
    #: the take's eSpeak NG language (audio): None or English, PocketSphinx; any other,
    #: DTW against eSpeak NG's reading of the transcript (speech/dtw_alignment.py)
    language: str | None = None


@dataclass(frozen=True)
class LivingHead:
    """Emotion, blinks, brow raises and head motion added over the paper's mouth."""

    enabled: bool = True
    emotion: str | None = None  # NAME[:DEGREE] for the whole line
    emotion_marks: str | None = None  # JSON or TextGrid file of timed emotions
    blinks: bool = True
    brows: bool = True
    head_motion: bool = True
    expressiveness: float = 1.0
    seed: int = 0
    emotion_set: str | None = None  # diviseme.EmotionSet file
    motion_parameters: str | None = None  # diviseme.MotionParameters file

    def is_default(self) -> bool:
        """True when nothing but ``enabled`` differs from the defaults."""
        return replace(self, enabled=True) == LivingHead()


@dataclass(frozen=True)
class ShotSettings:
    """Everything that decides a shot's layers: source, method, timing, head and living head."""

    source: Source = field(default_factory=Source)
    method: str = "diviseme"
    fps: Fraction = Fraction(24)
    start_frame: int = 1001
    database: str | None = None  # JSON data file or USD file with a DivisemeDatabase prim
    reduction: bool = True  # stress and function-word reduction of vowels (data/reduction.json)
    dynamics: bool = True  # anticipated rounding, smoothed lips (data/dynamics.json); False: the paper's
    head: str | None = None  # None: the bundled sample head
    mapping: str | None = None  # JSON mapping file or a bundled name (arkit)
    skel_root: str | None = None  # the head's SkelRoot prim path when it has several
    prim_path: str | None = None  # where the head is placed; None: /World/<head's name>
    copy_head: bool = False  # copy the head's folder beside the shot and reference the copy
    keys: str = "frames"  # blendShapeWeights a sample a frame, or keys at the landmark times
    layer_format: str = LAYER_FORMATS[0]  # the default animation layer's: crate, or usda text to read
    camera: bool = True
    audio: str | None = None  # sound file the shot plays; default: the source's own
    text: str = ""  # text stored with the speech; default: the source's own
    living_head: LivingHead = field(default_factory=LivingHead)

    def __post_init__(self):
        object.__setattr__(self, "fps", parse_fps(self.fps))
        self.check()

    def check(self) -> None:
        """Raise InputError naming the first setting that cannot be used."""
        s, h = self.source, self.living_head
        _choice("source.kind", s.kind, SOURCE_KINDS)
        _choice("method", self.method, METHODS)
        _choice("keys", self.keys, ("frames", "landmarks"))
        _choice("layer_format", self.layer_format, LAYER_FORMATS)
        if self.keys == "landmarks" and self.dynamics and self.method == "diviseme":
            raise InputError("keys at the landmarks stand for the paper's linear cross-fade, "
                             "which the dynamics smooth between them: add --no-dynamics "
                             "(dynamics: false) to key the shot at its landmarks")
        _choice("source.unknown", s.unknown, UNKNOWN)
        if s.kind in ("phonemes", "audio") and not s.path:
            raise InputError(f"a {s.kind} source needs a path (the "
                             f"{'phoneme file' if s.kind == 'phonemes' else 'recording'})")
        if str(s.audio_rate).strip().lower() != "native" and not (
                str(s.audio_rate).strip().isdigit() and 8000 <= int(s.audio_rate) <= 192000):
            raise InputError(f"audio_rate {s.audio_rate!r}: give a rate from 8000 to 192000 Hz "
                             "or 'native'")
        if s.bits not in (16, 24):
            raise InputError(f"source.bits {s.bits}: use 16 or 24")
        if s.min_confidence is not None and not 0.0 <= s.min_confidence <= 1.0:
            raise InputError(f"min_confidence {s.min_confidence} must be between 0 and 1")
        if h.seed < 0:
            raise InputError(f"seed {h.seed}: must be 0 or more")

    def to_dict(self, defaults: bool = True) -> dict:
        """The JSON form: ``schema``, then every field (fps as "N/D" text, exact);
        ``defaults=False`` leaves out the fields that hold their default."""
        doc = {"schema": f"{SCHEMA}.{VERSION}"}
        for f in fields(self):
            value = getattr(self, f.name)
            if dataclasses.is_dataclass(value):
                base = type(value)()
                value = {g.name: getattr(value, g.name) for g in fields(value)
                         if defaults or getattr(value, g.name) != getattr(base, g.name)}
                if not value and not defaults:
                    continue
            elif not defaults and value == getattr(ShotSettings, f.name, None):
                continue
            if isinstance(value, Fraction):
                value = f"{value.numerator}/{value.denominator}"
            doc[f.name] = value
        return doc

    def to_json(self) -> str:
        """The JSON form as indented text, every field written."""
        return json.dumps(self.to_dict(), indent=1, sort_keys=False) + "\n"

    @classmethod
    def from_dict(cls, doc: dict, where: str | None = None) -> ShotSettings:
        """Settings from the JSON form; unknown keys, bad types and other versions are refused."""
        doc = dict(doc)
        tag = str(doc.pop("schema", f"{SCHEMA}.{VERSION}"))
        if tag != f"{SCHEMA}.{VERSION}":
            raise InputError(f"schema is {tag!r}; this version reads {SCHEMA}.{VERSION}", where)
        try:
            values = _typed(cls, doc, "")
            for name, section in (("source", Source), ("living_head", LivingHead)):
                given = doc.get(name) or {}
                values[name] = given if isinstance(given, section) else section(
                    **_typed(section, given, f"{name}."))
            return cls(**values)
        except InputError as exc:
            raise InputError(exc.message, where or exc.where) from None

    @classmethod
    def from_flat(cls, values: dict[str, object], where: str | None = None) -> ShotSettings:
        """Settings from flat names (manifest columns): ``seed`` for ``living_head.seed``.

        ``source`` or ``living_head`` may instead be given whole, as a Source or LivingHead.
        """
        doc: dict = {"source": {}, "living_head": {}}
        for name, value in values.items():
            if name in ("source", "living_head"):  # a whole section, already built
                doc[name] = value
                continue
            section = _flat_fields().get(name)
            if section is None:
                raise InputError(f"unknown setting {name!r}; known: "
                                 f"{', '.join(sorted(_flat_fields()))}", where)
            holder = doc[section] if section else doc
            if not isinstance(holder, dict):
                raise InputError(f"{name} is given both on its own and in a whole {section}",
                                 where)
            holder[_field_name(name)] = value
        return cls.from_dict(doc, where)

    def flat(self) -> dict[str, object]:
        """The settings under their flat names (the inverse of :meth:`from_flat`)."""
        out: dict[str, object] = {}
        for name, section in _flat_fields().items():
            holder = getattr(self, section) if section else self
            out[name] = getattr(holder, _field_name(name))
        return out

    def generator_options(self) -> dict:
        """Keyword arguments of diviseme.generator.generate (the database still a path)."""
        return {name: getattr(self, name) for name in GENERATOR_FIELDS}


#: the ShotSettings fields that are keyword arguments of diviseme.generator.generate
GENERATOR_FIELDS = ("method", "fps", "start_frame", "reduction", "dynamics")

#: flat names that differ from the field's own, so no two sections collide
_FLAT_ALIASES = {"source.kind": "kind", "source.path": "path", "source.text": "source_text",
                 "living_head.enabled": "motion", "source.format": "format",
                 "source.rate": "rate"}


def flat_fields() -> dict[str, str]:
    """Flat name -> section ('' for ShotSettings itself, 'source' or 'living_head')."""
    return dict(_flat_fields())


@cache
def _flat_fields() -> dict[str, str]:
    out = {}
    for f in fields(ShotSettings):
        if f.name in ("source", "living_head"):
            sub = Source if f.name == "source" else LivingHead
            for g in fields(sub):
                out[_FLAT_ALIASES.get(f"{f.name}.{g.name}", g.name)] = f.name
        else:
            out[f.name] = ""
    return out


def flat_type(flat_name: str) -> type:
    """The value type of the setting with this flat name (bool, int, float, str, Fraction)."""
    section = _flat_fields()[flat_name]
    cls = {"": ShotSettings, "source": Source, "living_head": LivingHead}[section]
    hint = _hints(cls)[_field_name(flat_name)]
    return next((a for a in typing.get_args(hint) if a is not type(None)), hint)


def _field_name(flat_name: str) -> str:
    for dotted, alias in _FLAT_ALIASES.items():
        if alias == flat_name:
            return dotted.split(".", 1)[1]
    return flat_name


def build_section(cls, values: dict, where: str | None = None):
    """A Source or LivingHead from field values given as JSON values or text, checked."""
    prefix = "source." if cls is Source else "living_head."
    try:
        return cls(**_typed(cls, values, prefix))
    except InputError as exc:
        raise InputError(exc.message, where or exc.where) from None


def parse_bool(value: object, name: str = "value") -> bool:
    """true/false, yes/no, on/off, 1/0 (any case) or a bool."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("true", "yes", "on", "1"):
        return True
    if text in ("false", "no", "off", "0"):
        return False
    raise InputError(f"{name} {value!r}: use true or false")


@cache
def _hints(cls) -> dict:
    """Field name -> type of a settings dataclass, in field order."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in fields(cls)}


def _typed(cls, doc: dict, prefix: str) -> dict:
    """``doc``'s values checked and converted to the field types of dataclass ``cls``."""
    if not isinstance(doc, dict):
        raise InputError(f"{prefix.rstrip('.') or 'settings'} must be a JSON object")
    hints = _hints(cls)
    known = hints.keys()
    extra = sorted(set(doc) - known)
    if extra:
        raise InputError(f"unknown setting{'s' if len(extra) > 1 else ''} "
                         f"{', '.join(prefix + e for e in extra)}; known: "
                         f"{', '.join(prefix + k for k in sorted(known))}")
    out = {}
    for name, value in doc.items():
        if name in ("source", "living_head") and not prefix:
            continue
        out[name] = _convert(value, hints[name], prefix + name)
    return out


def _convert(value, hint, name: str):
    args = set(typing.get_args(hint))
    optional = type(None) in args
    base = next((a for a in args if a is not type(None)), hint)
    if value is None or (optional and isinstance(value, str) and value == ""):
        if optional:
            return None
        raise InputError(f"{name} must be given")
    try:
        if base is bool:
            return parse_bool(value, name)
        if base is int:
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise ValueError
            return int(str(value).strip()) if isinstance(value, str) else int(value)
        if base is float:
            if isinstance(value, bool):
                raise ValueError
            return float(value)
        if base is Fraction:
            return parse_fps(value)
        if base is str:
            if not isinstance(value, str):
                raise ValueError
            return value
    except (ValueError, TypeError):
        what = {int: "a whole number", float: "a number", str: "text"}.get(base, base.__name__)
        raise InputError(f"{name} {value!r} is not {what}") from None
    return value


def _choice(name: str, value: str, allowed) -> None:
    if value not in allowed:
        raise InputError(f"{name} {value!r}: use one of {', '.join(allowed)}")
