"""One manifest row end to end: its content hash, its outputs built in a hidden folder, then published."""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import stat
import time
from dataclasses import dataclass, replace
from pathlib import Path

from .. import __version__
from ..atomic import is_link, refuse_links, regular_files, remove_tree, write_text
from ..errors import DivisemeError, SystemFailure
from ..usd.diagnostics import held_diagnostics
from . import stages
from .manifest import Row

RECORD = "row.json"
RECORD_SCHEMA = "diviseme.BatchRow.1"
SHOT = "shot.usda"
RENDERS = "renders"
REVIEW = "review"


@dataclass(frozen=True)
class Options:
    """Batch-wide settings that change what a row produces."""

    render: bool = False
    frames: str | None = None  # None: every frame of the shot
    validate: bool = False
    resolution: str | None = None  # None: diviseme render's own default
    spp: int | None = None  # None: the preset's (64 without one)
    quality: str | None = None  # draft, review or final (render/quality.json); None: none
    threads: int | None = None  # render threads a row; None: every core

    def render_args(self) -> list[str]:
        """What ``diviseme render`` is given beyond the stage, output and frames."""
        out = []
        if self.resolution:
            out += ["--resolution", self.resolution]
        if self.quality:
            out += ["--quality", self.quality]
        if self.spp:
            out += ["--spp", str(self.spp)]
        if self.threads:
            out += ["--threads", str(self.threads)]
        return out

    def render_settings(self):
        """The pipeline.RenderSettings these options give (the renderer's defaults otherwise)."""
        from ..pipeline import RenderSettings, parse_resolution

        # no size: the stage's UsdRenderSettings, else the renderer's 640x480
        size = parse_resolution(self.resolution) if self.resolution else (None, None)
        # spp as given: the library resolves the preset with its layer samples and denoiser
        return RenderSettings(*size, spp=self.spp, threads=self.threads, quality=self.quality)


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def generate_hash(row: Row, outdir: Path) -> str:
    """Hash of everything the row's layers and audio depend on, package version included.

    Input files count by content; only the head counts by place as well, since the shot
    refers to it by a path relative to the row's folder.
    """
    settings = {k: v for k, v in sorted(row.values.items()) if k not in row.paths}
    files = {k: file_digest(p) for k, p in sorted(row.paths.items())}
    doc = {"schema": RECORD_SCHEMA, "version": __version__, "kind": row.kind,
           "settings": settings, "files": files}
    if "head" in row.paths:
        doc["head_at"] = os.path.relpath(row.paths["head"], outdir / row.id).replace(os.sep, "/")
    return _digest(doc)


def render_hash(gen_hash: str, options: Options) -> str | None:
    if not options.render:
        return None
    return _digest({"generate": gen_hash, "frames": options.frames or "all",
                    "args": options.render_args()})


def _digest(doc: dict) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode("utf-8")).hexdigest()


def read_record(folder: Path) -> dict | None:
    if is_link(folder) or is_link(folder / RECORD):
        return None
    try:
        data = json.loads((folder / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("schema") == RECORD_SCHEMA else None


def why_stale(folder: Path, gen_hash: str, options: Options) -> str | None:
    """None when the row's outputs are current; otherwise the reason to build it."""
    record = read_record(folder)
    if record is None:
        return "new" if not folder.exists() else "no record of a finished run"
    if record.get("hash") != gen_hash:
        return "inputs or settings changed"
    if options.validate and not record.get("validated"):
        return "not validated yet"
    wanted = render_hash(gen_hash, options)
    if wanted is not None and record.get("render") != wanted:
        return "not rendered with these settings"
    for name, size in (record.get("outputs") or {}).items():
        try:
            info = os.lstat(folder / name)
            if not stat.S_ISREG(info.st_mode) or info.st_size != size:
                return f"output {name} changed"
        except OSError:
            return f"output {name} missing"
    return None


def build_row(row: Row, outdir: Path, options: Options, gen_hash: str, force: bool = False) -> dict:
    """Build what the row lacks (layers, then renders), or all of it when forced, each part
    swapped in whole; never raises."""
    started = time.perf_counter()
    result = {"id": row.id, "row": row.number, "kind": row.kind, "status": "ok", "error": None,
              "worker": os.getpid(), "frames": None}
    final = outdir / row.id
    with held_diagnostics():  # USD's own lines would swamp the log; the row's error says why
        _build(row, outdir, final, options, gen_hash, result, force)
    result["seconds"] = round(time.perf_counter() - started, 4)
    return result


def _build(row: Row, outdir: Path, final: Path, options: Options, gen_hash: str,
           result: dict, force: bool = False) -> None:
    try:
        _check_row_folder(outdir, final)
        _clear_leftovers(outdir, row.id)
        record = read_record(final)
        if force or why_stale(final, gen_hash, replace(options, render=False)) is not None:
            record = _generate(row, outdir, final, options, gen_hash)
        wanted = render_hash(gen_hash, options)
        if wanted is not None and (force or record.get("render") != wanted):
            record = _render(final, options, record, wanted)
        result["frames"] = record["frames"]
    except Exception as exc:  # one failing row never stops the others
        result["status"] = "failed"
        # a file of the hidden staging folder is named by the place it was being built for
        staging = re.escape(str(outdir / f".{row.id}+tmp")) + r"[0-9a-f]+"
        result["error"] = re.sub(staging, lambda _: str(final), _message(exc))


def _check_row_folder(outdir: Path, final: Path) -> None:
    """A row folder is a real folder of OUTDIR or absent; a link or a user's file is refused."""
    refuse_links(outdir, final, "the row folder")
    if final.exists() and not final.is_dir():
        raise DivisemeError("a file stands where the row folder goes; move it away, diviseme "
                            "only replaces folders it made", str(final))
    for name in (RENDERS, REVIEW):
        refuse_links(outdir, final / name, f"the row's {name} folder")


def _message(exc: Exception) -> str:
    if isinstance(exc, DivisemeError):
        return str(exc)
    if isinstance(exc, OSError):
        return str(SystemFailure.from_os_error(exc))
    if exc.__class__.__name__ == "ErrorException":  # pxr.Tf.ErrorException
        from ..usd.open_stage import tf_reason

        return f"USD: {tf_reason(exc)}"
    return f"{exc.__class__.__name__}: {exc}"


def _generate(row: Row, outdir: Path, final: Path, options: Options, gen_hash: str) -> dict:
    """Layers and audio, built in a hidden sibling folder (relative paths stay right), swapped in."""
    staging = outdir / f".{row.id}+tmp{secrets.token_hex(4)}"
    staging.mkdir(parents=True)
    try:
        shot = staging / SHOT
        tracks = stages.make_shot(row, staging, shot).tracks
        if options.validate:
            stages.validate_shot(shot)
        record = {"schema": RECORD_SCHEMA, "id": row.id, "hash": gen_hash, "version": __version__,
                  "kind": row.kind, "frames": [tracks.start_frame, tracks.end_frame],
                  "validated": options.validate, "render": None}
        _write_record(staging, record)
        _publish(staging, final, outdir / f".{row.id}+old{secrets.token_hex(4)}")
    except BaseException:
        remove_tree(staging)
        raise
    return record


def _render(final: Path, options: Options, record: dict, wanted: str) -> dict:
    """Frames and review movie of the published shot (their headers name its real path)."""
    token = secrets.token_hex(4)
    renders, review = final / f".{RENDERS}+tmp{token}", final / f".{REVIEW}+tmp{token}"
    try:
        first, last = record["frames"]
        stages.render_shot(final / SHOT, renders, options.frames or f"{first}-{last}",
                           options.render_settings())
        stages.review_movie(renders, review)
        for part, name in ((renders, RENDERS), (review, REVIEW)):
            _publish(part, final / name, final / f".{name}+old{token}")
    except BaseException:
        for part in (renders, review):
            remove_tree(part)
        raise
    record = dict(record, render=wanted)
    _write_record(final, record)
    return record


def _write_record(folder: Path, record: dict) -> None:
    """The record goes last: a folder whose record lists its outputs is complete."""
    mode = _file_mode()
    outputs = {}
    for path in regular_files(folder):  # links are neither chmodded nor listed
        rel = path.relative_to(folder)
        if rel.as_posix() != RECORD and not rel.parts[0].startswith("."):
            os.chmod(path, mode)  # atomic writes start as private temp files
            outputs[rel.as_posix()] = os.lstat(path).st_size
    record["outputs"] = outputs
    write_text(folder / RECORD, json.dumps(record, indent=1, sort_keys=True) + "\n")
    os.chmod(folder / RECORD, mode)


def _file_mode() -> int:
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def _publish(staging: Path, final: Path, old: Path) -> None:
    """Swap a finished folder in; a kill between the two renames only costs a rebuild."""
    moved = False
    if final.exists():
        os.rename(final, old)
        moved = True
    os.rename(staging, final)
    if moved:
        remove_tree(old)


def _clear_leftovers(outdir: Path, row_id: str) -> None:
    """Remove what a killed run of this row left; '+' never occurs in an id, so no other row's.

    Only looks inside the row folder when it is a real folder, and removes links, never
    what they point to."""
    patterns = [f".{row_id}+tmp*", f".{row_id}+old*"]
    if not is_link(outdir / row_id):
        patterns += [f"{row_id}/.*+tmp*", f"{row_id}/.*+old*"]
    for pattern in patterns:
        for stale in outdir.glob(pattern):
            remove_tree(stale)


def frame_range(row: Row) -> tuple[int, int]:
    """First and last frame of the row's shot, without writing anything (for farm templates)."""
    from ..pipeline import frame_range as shot_frames

    return shot_frames(row.settings(), where=row.where)


__all__ = ["Options", "build_row", "frame_range", "generate_hash", "why_stale"]
