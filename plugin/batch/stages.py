"""The pipeline steps a batch row runs, each a call into the module that owns it."""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from pathlib import Path

from ..errors import DivisemeError, InputError, RenderError, StageError
from ..generator import generate
from .manifest import Row


def warm_up() -> None:
    """Import what every row needs, once a worker (a process pool's initializer calls it)."""
    from pxr import Sdf, Usd  # noqa: F401

    from ..database import default_database

    default_database()
    from .. import readers  # noqa: F401
    from ..usd import shot  # noqa: F401


def utterance_for(row: Row, folder: Path | None, keep_audio: bool = True):
    """The row's timed phonemes and the audio file for its shot (placed in ``folder``)."""
    unknown = row.get("unknown", "error")
    if row.kind == "phonemes":
        utterance = read_phonemes(row.paths["phonemes"], row)
        audio = row.paths.get("audio")
    elif row.kind == "text":
        from ..speech.synthesis import speak

        speech = speak(row.get("text"), voice=row.get("voice", "en"), unknown=unknown,
                       source=row.where)
        utterance, audio = speech.utterance, None
        if keep_audio and folder is not None:
            from ..speech.audio import write_wav

            audio = write_wav(folder / "audio.wav", speech.audio.samples, speech.audio.rate)
        return utterance, audio
    else:
        utterance = align(row)
        audio = row.paths["audio"]
    if audio is not None and keep_audio and folder is not None:
        # The shot carries its own copy so a row folder can be published as it stands.
        copy = folder / f"audio{audio.suffix.lower()}"
        shutil.copyfile(audio, copy)
        audio = copy
    return utterance, audio


def read_phonemes(path: Path, row: Row):
    from ..readers import read_utterance

    return read_utterance(path, format=row.get("format"), alphabet=row.get("alphabet", "auto"),
                          tier=row.get("tier"), unknown=row.get("unknown", "error"))


def align(row: Row):
    from ..speech.alignment import align as aligner
    from ..speech.audio import read_audio

    transcript = row.paths["transcript"].read_text(encoding="utf-8")
    found = aligner(read_audio(row.paths["audio"]), transcript,
                    unknown=row.get("unknown", "error"), source=row.where)
    return found.utterance


def tracks_for(row: Row, utterance):
    database = None
    if "database" in row.paths:
        from ..database import load_database

        database = load_database(row.paths["database"])
    tracks = generate(utterance, method=row.get("method", "diviseme"), fps=row.fps,
                      start_frame=row.start_frame, database=database)
    # The living head, as `diviseme generate` adds it by default; the row may set an emotion.
    from ..motion.combine import animate
    from ..motion.emotion import default_emotion_set, parse_emotion

    emotion = row.get("emotion")
    try:
        parsed = parse_emotion(emotion, default_emotion_set()) if emotion else None
    except DivisemeError as exc:
        raise InputError(exc.message, row.where) from None
    return animate(tracks, emotion=parsed)


#: head layers a worker keeps loaded: path -> (layer, (mtime_ns, size))
_HELD: dict[str, tuple] = {}


def hold_head(path: Path) -> None:
    """Keep the head's layer loaded for the worker's life.

    The shot writer and the validator each open the head for every row; with its layer
    held, USD finds it in the layer registry instead of parsing it again (about half
    the cost of a row with the sample head). Reloaded if the file changes.
    """
    from pxr import Sdf

    key = str(path)
    stat = os.stat(key)
    stamp = (stat.st_mtime_ns, stat.st_size)
    held = _HELD.get(key)
    if held is not None and held[1] == stamp:
        return
    layer = Sdf.Layer.FindOrOpen(key)
    if held is not None and layer is not None:
        layer.Reload(True)
    if layer is not None:
        _HELD[key] = (layer, stamp)


def write_shot(row: Row, tracks, shot: Path, layer: Path, audio: Path | None, text: str) -> None:
    from ..usd.shot import default_head
    from ..usd.shot import write_shot as writer

    hold_head(row.paths.get("head") or default_head())

    kwargs = {"head": row.paths.get("head"), "layer": layer, "audio": audio, "text": text,
              "mapping": row.paths.get("mapping") or row.get("mapping")}
    writer(tracks, shot, **kwargs)


def validate_shot(shot: Path) -> None:
    """Fail the row when diviseme's validators or USD's own find an error in its shot stage."""
    from ..usd.validate.rules import validate_file

    errors = [f for f in validate_file(shot) if f.is_error]
    if errors:
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise StageError(f"validation: {errors[0].line()}{more}", str(shot))


def _command(argv: list[str], error) -> None:
    """Run a diviseme command in this process (heavy imports stay loaded), keeping its message."""
    from ..console import main as cli

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli(argv)
    if code != 0:
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        raise error(lines[-1] if lines else f"diviseme {argv[0]} exited with {code}")


def render_shot(shot: Path, out: Path, frames: str, extra: list[str]) -> None:
    _command(["render", str(shot), "-o", str(out), "--frames", frames, "--quiet", *extra],
             RenderError)


def review_movie(renders: Path, out: Path) -> None:
    _command(["preview", str(renders), "-o", str(out), "--quiet"], RenderError)

