"""Batch manifests (CSV or JSON): one line of dialogue a row, checked whole before anything runs."""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..alphabets import ALPHABETS
from ..errors import DivisemeError, InputError, ManifestError
from ..framerate import parse_fps
from ..generator import METHODS
from ..input_files import refuse_special
from ..readers import FORMATS

SCHEMA = "diviseme.BatchManifest"

#: column -> what it holds; "path" columns are resolved against the manifest's folder
COLUMNS = {
    "id": "name",
    "text": "text",
    "audio": "path",
    "transcript": "path",
    "phonemes": "path",
    "head": "path",
    "method": "choice",
    "fps": "fps",
    "start_frame": "int",
    "emotion": "emotion",
    "voice": "name",
    "database": "path",
    "mapping": "mapping",
    "format": "choice",
    "alphabet": "choice",
    "unknown": "choice",
    "tier": "text",
    # every other setting of diviseme.pipeline.ShotSettings under its flat name, so a row
    # can set what a command line can
    "rate": "int",
    "audio_rate": "text",
    "bits": "choice",
    "min_confidence": "float",
    "motion": "bool",
    "emotion_marks": "path",
    "blinks": "bool",
    "brows": "bool",
    "head_motion": "bool",
    "expressiveness": "float",
    "seed": "int",
    "emotion_set": "path",
    "motion_parameters": "path",
}


def _setting_columns() -> dict[str, str]:
    """A column for every other top-level shot setting, typed from its field: a new
    ShotSettings field is a manifest column with no change here."""
    from fractions import Fraction

    from ..pipeline.settings import flat_fields, flat_type

    kinds = {bool: "bool", int: "int", float: "float", str: "text", Fraction: "fps"}
    return {name: kinds[flat_type(name)] for name, section in flat_fields().items()
            if section == "" and name not in COLUMNS}


COLUMNS.update(_setting_columns())
CHOICES = {
    "method": METHODS,
    "alphabet": ("auto", *ALPHABETS),
    "format": tuple(FORMATS),
    "unknown": ("error", "rest"),
    "bits": ("16", "24"),
}
#: manifest columns that name the row's input, not a ShotSettings field of the same name
SOURCE_COLUMNS = {"voice": "voice", "format": "format", "alphabet": "alphabet", "tier": "tier",
                  "unknown": "unknown", "rate": "rate", "audio_rate": "audio_rate",
                  "bits": "bits", "min_confidence": "min_confidence"}
#: settings a row may leave out: taken from the manifest's defaults, then from these
BUILTIN_DEFAULTS = {"method": "diviseme", "fps": "24", "start_frame": "1001",
                    "alphabet": "auto", "unknown": "error"}
INPUT_COLUMNS = ("text", "audio", "phonemes")
ONLY_FOR = {"voice": "text", "transcript": "audio", "format": "phonemes",
            "alphabet": "phonemes", "tier": "phonemes", "rate": "text", "audio_rate": "text",
            "bits": "text", "min_confidence": "audio"}
#: names written in OUTDIR beside the row folders
RESERVED_IDS = {"report.json"}
#: the reports of sharded runs share OUTDIR with the row folders
RESERVED_ID_PATTERN = re.compile(r"report\.shard-\d+-of-\d+\.json", re.IGNORECASE)
ID_PATTERN = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}")
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")


@dataclass(frozen=True)
class Row:
    """One checked manifest row: the input kind, resolved paths and every setting."""

    number: int  # 1-based data row
    where: str  # "row 3 (line 4)" for messages
    id: str
    kind: str  # text, audio or phonemes
    values: dict = field(compare=False)  # column -> str, defaults applied
    paths: dict = field(compare=False)  # path column -> absolute Path

    def get(self, name: str, default=None):
        return self.values.get(name, default)

    @property
    def fps(self):
        return parse_fps(self.values["fps"])

    @property
    def start_frame(self) -> int:
        return int(self.values["start_frame"])

    def settings(self):
        """The row as diviseme.pipeline.ShotSettings: every column onto its field, paths resolved.

        A spoken row's WAV keeps eSpeak NG's own rate unless ``audio_rate`` says otherwise.
        """
        from ..pipeline import ShotSettings, Source
        from ..pipeline.settings import build_section

        v = {k: (str(self.paths[k]) if k in self.paths else value)
             for k, value in self.values.items()}
        source = {name: v[column] for column, name in SOURCE_COLUMNS.items() if column in v}
        if self.kind == "text":
            source = {"audio_rate": "native", **source, "kind": "text", "text": v["text"]}
        elif self.kind == "audio":
            source.update(kind="audio", path=v["audio"])
            if "transcript" in self.paths:  # without one the phones are recognised
                source["text"] = self.paths["transcript"].read_text(encoding="utf-8")
        else:
            source.update(kind="phonemes", path=v["phonemes"])
        flat = {k: value for k, value in v.items()
                if k not in SOURCE_COLUMNS and k not in ("id", "text", "transcript", "phonemes")
                and not (k == "audio" and self.kind == "audio")}
        flat["source"] = build_section(Source, source, self.where)
        return ShotSettings.from_flat(flat, self.where)


@dataclass(frozen=True)
class Manifest:
    """A whole manifest whose every row passed its checks."""

    path: Path
    rows: tuple[Row, ...]

    @property
    def folder(self) -> Path:
        return self.path.parent

    def row(self, row_id: str) -> Row:
        for r in self.rows:
            if r.id == row_id:
                return r
        raise InputError(f"no row with id {row_id!r}", str(self.path))


def read_manifest(path: str | Path, defaults: dict | None = None) -> Manifest:
    """Read and check a CSV or JSON manifest; raise ManifestError listing every problem.

    ``defaults`` (from the command line) fill settings a row leaves empty, ahead of the
    manifest's own ``defaults`` (JSON form) and the built-in ones.
    """
    path = Path(path).resolve()
    refuse_special(path, ManifestError)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ManifestError("manifest not found", str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ManifestError(f"cannot read the manifest as UTF-8 ({exc.__class__.__name__})",
                            str(path)) from None
    problems: list[str] = []
    if path.suffix.lower() == ".json":
        raw_rows, file_defaults = _json_rows(text, problems)
    else:
        raw_rows, file_defaults = _csv_rows(text, problems), {}
    merged = dict(BUILTIN_DEFAULTS)
    merged.update(_clean_defaults(file_defaults, "manifest defaults", problems))
    merged.update(_clean_defaults(defaults or {}, "command-line option", problems))
    rows = []
    seen: dict[str, str] = {}
    for number, where, raw in raw_rows:
        row = _check_row(number, where, raw, merged, path.parent, problems)
        if row is None:
            continue
        key = row.id.lower()  # ids differing only in case collide on macOS and Windows
        if key in seen:
            problems.append(f"{row.where}: this id is already used by {seen[key]}")
            continue
        seen[key] = where
        rows.append(row)
    if not raw_rows and not problems:
        problems.append("the manifest has no rows")
    if problems:
        count = len(problems)
        raise ManifestError(f"{count} problem{'s' if count > 1 else ''} in the manifest; nothing was run",
                            str(path), problems=problems)
    return Manifest(path, tuple(rows))


def _csv_rows(text: str, problems: list[str]) -> list[tuple[int, str, dict]]:
    """Rows of a CSV manifest; blank lines and lines starting with # are skipped."""
    reader = csv.reader(io.StringIO(text), skipinitialspace=True, strict=True)
    header: list[str] | None = None
    rows: list[tuple[int, str, dict]] = []
    try:
        for cells in reader:
            if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
                continue
            line = reader.line_num
            if header is None:
                header = [c.strip().lower() for c in cells]
                _check_header(header, f"line {line}", problems)
                continue
            where = f"row {len(rows) + 1} (line {line})"
            if len(cells) > len(header):
                problems.append(f"{where}: {len(cells)} cells but the header has {len(header)} columns")
            rows.append((len(rows) + 1, where,
                         {h: c.strip() for h, c in zip(header, cells) if h in COLUMNS}))
    except csv.Error as exc:
        problems.append(f"line {reader.line_num}: not valid CSV ({exc})")
    if header is None:
        problems.append("no header line; the first line names the columns, e.g. id,phonemes")
    return rows


def _check_header(header: list[str], where: str, problems: list[str]) -> None:
    for name in header:
        if name and name not in COLUMNS:
            problems.append(f"{where}: unknown column {name!r}; columns are {', '.join(COLUMNS)}")
    dup = sorted({h for h in header if h and header.count(h) > 1})
    if dup:
        problems.append(f"{where}: column {', '.join(map(repr, dup))} appears more than once")
    if "id" not in header:
        problems.append(f"{where}: missing column 'id' (every row needs an id)")
    if not any(c in header for c in INPUT_COLUMNS):
        problems.append(f"{where}: missing input column: one of text, audio (+ transcript), phonemes")


def _json_rows(text: str, problems: list[str]) -> tuple[list[tuple[int, str, dict]], dict]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        problems.append(f"line {exc.lineno}: not valid JSON ({exc.msg})")
        return [], {}
    except (ValueError, RecursionError) as exc:  # a huge integer, absurd nesting
        problems.append(f"not usable JSON ({exc.__class__.__name__}: nested too deeply or a "
                        "number too long)")
        return [], {}
    defaults: dict = {}
    if isinstance(data, dict):
        tag = str(data.get("schema", ""))
        name, _, version = tag.rpartition(".")
        if name != SCHEMA or version != "1":
            known = "newer than this diviseme reads" if name == SCHEMA and version.isascii() \
                and version.isdigit() else "not a batch manifest schema"
            problems.append(f"schema is {tag!r} ({known}); expected '{SCHEMA}.1'")
        defaults = data.get("defaults", {})
        if not isinstance(defaults, dict):
            problems.append("'defaults' must be an object of column: value")
            defaults = {}
        extra = sorted(set(data) - {"schema", "defaults", "rows"})
        if extra:
            problems.append(f"unknown key {', '.join(map(repr, extra))}; keys are schema, defaults, rows")
        data = data.get("rows")
    if not isinstance(data, list):
        problems.append("expected a list of rows (or an object with 'rows')")
        return [], defaults
    rows = []
    for n, item in enumerate(data, 1):
        where = f"row {n}"
        if not isinstance(item, dict):
            problems.append(f"{where}: expected an object of column: value")
            continue
        values = {}
        for key, value in item.items():
            if key not in COLUMNS:
                problems.append(f"{where}: unknown column {key!r}; columns are {', '.join(COLUMNS)}")
            elif (text_value := _scalar(value)) is None:
                problems.append(f"{where}: {key} must be a string or a finite number (valid Unicode "
                                f"text), not {type(value).__name__} {str(value)[:40]!r}")
            else:
                values[key] = text_value
        rows.append((n, where, values))
    return rows, defaults


def _scalar(value) -> str | None:
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, str) and not _encodable(value):
        return None
    return value.strip() if isinstance(value, str) else str(value)


def _encodable(text: str) -> bool:
    """False for a lone surrogate (JSON's \\ud800), which no file or USD string can hold."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _clean_defaults(values: dict, what: str, problems: list[str]) -> dict:
    out = {}
    for key, value in values.items():
        if value is None:
            continue
        if key not in COLUMNS or key == "id" or key in INPUT_COLUMNS or key == "transcript":
            problems.append(f"{what}: {key!r} cannot have a default")
        elif (text_value := _scalar(value)) is None:
            problems.append(f"{what}: {key} must be a string or a number")
        elif text_value:
            out[key] = text_value
    return out


def _check_row(number: int, where: str, raw: dict, defaults: dict, folder: Path,
               problems: list[str]) -> Row | None:
    before = len(problems)
    values = {k: v for k, v in raw.items() if v != ""}
    row_id = values.get("id", "")
    if not row_id:
        problems.append(f"{where}: missing id")
    elif (not ID_PATTERN.fullmatch(row_id) or row_id.lower() in RESERVED_IDS
          or RESERVED_ID_PATTERN.fullmatch(row_id)):
        problems.append(f"{where}: id {row_id!r} cannot name a folder in OUTDIR; use letters, digits, "
                        f"'.', '_' and '-' only, not starting with '.', at most 128 characters")
    else:
        where = f"{where} id {row_id!r}"
    kinds = [k for k in INPUT_COLUMNS if k in values]
    kind = kinds[0] if len(kinds) == 1 else None
    if "phonemes" in kinds and "audio" in kinds:
        kind = "phonemes"  # audio beside a phoneme file is only carried into the shot
    elif not kinds:
        problems.append(f"{where}: no input; give one of text, audio (a transcript beside it is optional), phonemes")
    elif kind is None:
        problems.append(f"{where}: more than one input ({', '.join(kinds)}); give one a row")
    for column, needs in ONLY_FOR.items():
        if column in values and kind is not None and kind != needs:
            problems.append(f"{where}: {column} is only used with {needs} rows")
    merged = dict(defaults)
    merged.update(values)
    paths = {}
    for column, value in merged.items():
        kind_of = COLUMNS[column]
        if "\x00" in value:
            problems.append(f"{where}: {column} holds a NUL character")
            continue
        if kind_of == "mapping" and _is_bundled_mapping(value):
            continue
        if kind_of in ("path", "mapping"):
            target = Path(value).expanduser()
            target = target if target.is_absolute() else folder / target
            if not target.is_file():
                problems.append(f"{where}: {column} file not found: {value} (looked for {target})")
            paths[column] = target.resolve()
        elif kind_of == "choice" and value not in CHOICES[column]:
            problems.append(f"{where}: {column} {value!r} is not one of {', '.join(CHOICES[column])}")
        elif kind_of == "int" and not re.fullmatch(r"[+-]?[0-9]{1,9}", value):
            problems.append(f"{where}: {column} {value!r} is not a whole number")
        elif kind_of == "float" and not _is_number(value):
            problems.append(f"{where}: {column} {value!r} is not a number")
        elif kind_of == "bool" and value.lower() not in BOOLEANS:
            problems.append(f"{where}: {column} {value!r} is not one of {', '.join(BOOLEANS)}")
        elif kind_of == "fps":
            try:
                parse_fps(value)
            except InputError as exc:
                problems.append(f"{where}: {exc.message}")
        elif kind_of == "emotion":
            from ..motion.emotion import default_emotion_set, parse_emotion

            try:
                parse_emotion(value, default_emotion_set())
            except DivisemeError as exc:
                problems.append(f"{where}: emotion {value!r}: {exc.message}")
        elif kind_of == "name" and column != "id" and not NAME_PATTERN.fullmatch(value):
            problems.append(f"{where}: {column} {value!r} is not a plain name "
                            f"(letters, digits, '.', '_', '+', '-')")
        elif column == "text" and len(value) > 10000:
            problems.append(f"{where}: text is longer than 10000 characters")
    if len(problems) > before:
        return None
    row = Row(number, where, row_id, kind, merged, paths)
    try:
        row.settings()  # the settings as a whole: what no single column shows
    except DivisemeError as exc:
        problems.append(f"{where}: {exc.message}")
        return None
    except (OSError, UnicodeDecodeError) as exc:
        problems.append(f"{where}: cannot read the transcript ({exc.__class__.__name__})")
        return None
    return row


BOOLEANS = ("true", "false", "yes", "no", "on", "off", "1", "0")


def _is_number(value: str) -> bool:
    try:
        return math.isfinite(float(value))
    except ValueError:
        return False


def _is_bundled_mapping(value: str) -> bool:
    """A plain name such as ``arkit`` names a mapping shipped with diviseme."""
    if "/" in value or "\\" in value or value.endswith(".json"):
        return False
    from ..usd.mapping import bundled_mappings

    return value in bundled_mappings()
