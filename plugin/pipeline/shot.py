"""A shot from its settings: read or speak or align the source, generate, add the living head, write."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..errors import UsageError
from .settings import LivingHead, ShotSettings

__all__ = ["Log", "Spoken", "ShotResult", "read_source", "make_tracks", "make_shot",
           "living_head_options", "frame_range"]

#: where the library sends its status lines; a caller prints them, logs them or drops them
Log = Callable[[str], None]


def _quiet(_message: str) -> None:
    pass


@dataclass(frozen=True)
class Spoken:
    """The source turned into timed phonemes, with what produced them."""

    utterance: object  # diviseme.utterance.Utterance
    speech: object | None = None  # diviseme.speech.synthesis.Speech (text sources)
    alignment: object | None = None  # diviseme.speech.alignment.Alignment (audio sources)
    audio: object | None = None  # the recording as diviseme.speech.take.Take (audio sources)


@dataclass(frozen=True)
class ShotResult:
    """What make_shot wrote: the shot's paths, its tracks and its source."""

    paths: object  # diviseme.usd.shot.ShotPaths
    tracks: object  # diviseme.tracks.Tracks
    spoken: Spoken
    wav: Path | None = None  # the spoken line's WAV (text sources)
    wav_rate: int | None = None
    alignment_file: Path | None = None  # the saved TextGrid (audio sources)


def read_source(settings: ShotSettings, log: Log | None = None,
                where: str | None = None) -> Spoken:
    """The settings' source as an Utterance: a phoneme file read, a line spoken, or a take aligned.

    ``where`` names the source in messages (a manifest row, say) instead of its file.
    """
    log = log or _quiet
    s = settings.source
    if s.kind == "phonemes":
        from ..readers import read_utterance

        return Spoken(read_utterance(s.path, format=s.format, alphabet=s.alphabet, tier=s.tier,
                                     unknown=s.unknown))
    if s.kind == "text":
        from ..speech.synthesis import speak

        speech = speak(s.text or "", voice=s.voice, rate=s.rate, unknown=s.unknown,
                       source=where or s.path or "text argument")
        return Spoken(speech.utterance, speech=speech)
    from ..speech import alignment
    from ..speech.take import read_take

    if s.language is not None and not _is_english(s.language):
        from ..errors import InputError
        from ..speech import dtw_alignment
        from ..speech.audio import read_audio

        if s.text is None:
            raise InputError(f"--language {s.language} aligns a transcript: give --transcript "
                             "or --transcript-file (phones are recognised without one in "
                             "English only)", where or s.path)
        audio = read_audio(s.path)
        floor = dtw_alignment.MIN_CONFIDENCE if s.min_confidence is None else s.min_confidence
        result = dtw_alignment.align(audio, s.text or "", s.language, unknown=s.unknown,
                                     source=where or s.path, min_confidence=floor)
        return Spoken(result.utterance, alignment=result, audio=audio)
    if s.text is None:  # no transcript: the phones are recognised from the audio
        from ..speech.audio import read_audio
        from ..speech.recognition import recognise

        audio = read_audio(s.path)
        started = None if audio.duration < 5.0 else (
            lambda: log(f"recognising the phones of {audio.duration:.2f} s of audio with "
                        "PocketSphinx (no transcript)"))
        result = recognise(audio, unknown=s.unknown, source=where or s.path,
                           min_confidence=s.min_confidence, on_start=started)
        return Spoken(result.utterance, alignment=result, audio=audio)
    audio = read_take(s.path)  # a block at a time: a long take's samples are never all held
    floor = alignment.MIN_CONFIDENCE if s.min_confidence is None else s.min_confidence
    # a take worth waiting for says so as decoding starts; a short one stays quiet, so a
    # refusal of its transcript is one line
    started = None if audio.duration < 5.0 else (
        lambda: log(f"aligning {audio.duration:.2f} s of audio to its transcript with "
                    "PocketSphinx"))
    result = alignment.align(audio, s.text or "", unknown=s.unknown, source=where or s.path,
                             min_confidence=floor, on_start=started)
    for word, phones in result.added_words.items():
        log(f"not in the dictionary: {word!r}, pronounced {' '.join(phones)} (from eSpeak NG)")
    for warning in result.warnings:
        log(f"warning: {warning}")
    audio = audio.light()  # the PCM and levels were the alignment's; the shot needs the length
    alignment.release()  # the decoder's tables go back before the shot is written
    return Spoken(result.utterance, alignment=result, audio=audio)


def _is_english(language: str) -> bool:
    """True for a language code eSpeak NG speaks with an English phoneme table (refusing,
    with the list command named, one it does not have)."""
    from ..phone_features import is_english, voice_table
    from ..speech import espeak

    return is_english(voice_table(espeak.find_voice(language, espeak.voices()).identifier))


def living_head_options(head: LivingHead) -> dict | None:
    """Keyword arguments of diviseme.motion.combine.animate; None when the living head is off."""
    if not head.enabled:
        return None
    from ..motion.emotion import (
        default_emotion_set,
        load_emotion_set,
        parse_emotion,
        read_emotion_marks,
    )
    from ..motion.parameters import load_motion_parameters

    emotions = load_emotion_set(head.emotion_set) if head.emotion_set else default_emotion_set()
    return {
        "emotion": parse_emotion(head.emotion, emotions) if head.emotion else None,
        "emotion_marks": (read_emotion_marks(head.emotion_marks, emotions)
                          if head.emotion_marks else None),
        "blinks": head.blinks,
        "brows": head.brows,
        "head_motion": head.head_motion,
        "expressiveness": head.expressiveness,
        "seed": head.seed,
        "emotions": emotions,
        "parameters": (load_motion_parameters(head.motion_parameters)
                       if head.motion_parameters else None),
    }


def make_tracks(settings: ShotSettings, utterance, *, living_head: bool = True):
    """The generator's tracks for ``utterance``, with the living head when the settings ask."""
    from ..generator import generate

    database = None
    if settings.database:
        from ..database_file import load_database

        database = load_database(settings.database)
    tracks = generate(utterance, database=database, **settings.generator_options())
    options = living_head_options(settings.living_head) if living_head else None
    if options is not None:
        from ..motion.combine import animate

        tracks = animate(tracks, **options)
    return tracks


def _check_outputs(settings: ShotSettings, wav: Path | None, alignment_file: Path | None) -> None:
    if wav is not None and wav.suffix.lower() != ".wav":
        raise UsageError(f"--wav {wav}: the audio is written as WAV; the name must end in .wav")
    if alignment_file is not None:
        if settings.source.kind != "audio":
            raise UsageError("an alignment is saved only for an audio source")
        if alignment_file.suffix.lower() != ".textgrid":
            raise UsageError(f"--save-alignment {alignment_file}: the file must end in .TextGrid")


def _wav_rate(value: str, native: int) -> int:
    """The WAV's sample rate: eSpeak NG's own for 'native', else the number (checked by
    ShotSettings)."""
    return native if str(value).strip().lower() == "native" else int(value)


def make_shot(settings: ShotSettings, output: str | os.PathLike, *,
              layer: str | os.PathLike | None = None, wav: str | os.PathLike | None = None,
              alignment_file: str | os.PathLike | None = None,
              log: Log | None = None, where: str | None = None,
              add_to: bool = False) -> ShotResult:
    """Write the shot stage ``output`` (``add_to``: add a character to that existing shot) and its animation layer (and WAV, TextGrid) from ``settings``.

    ``layer`` defaults to OUTPUT.anim.usdc (``settings.layer_format``); a text source's WAV to OUTPUT.wav beside the
    shot; ``alignment_file`` saves an audio source's alignment as a TextGrid. Every file is
    written atomically and nothing is left when any step fails. Status lines go to ``log``.
    """
    from ..atomic import provisional

    log = log or _quiet
    shot = Path(output)
    s = settings.source
    default_wav = shot.with_suffix(".wav")
    if add_to:  # the first character's WAV stays: this one's is named after its prim
        name = (settings.prim_path or "").rstrip("/").rsplit("/", 1)[-1] or "added"
        default_wav = shot.with_name(f"{shot.stem}.{name}.wav")
    wav_path = (Path(wav) if wav else default_wav) if s.kind == "text" else None
    grid = Path(alignment_file) if alignment_file else None
    _check_outputs(settings, wav_path, grid)
    spoken = read_source(settings, log, where)
    tracks = make_tracks(settings, spoken.utterance)
    text = settings.text
    if not text and s.kind == "audio":
        text = (s.text or "").strip()
    elif not text and s.kind == "text":
        text = spoken.utterance.text
    audio = settings.audio
    if audio is None and s.kind == "audio":
        audio = s.path

    def write(audio_file):
        from ..memory import trim_heap

        trim_heap()  # what reading and generating freed goes back before USD loads
        from ..usd.shot import write_shot  # USD loads after the alignment's peak, not with it

        return write_shot(tracks, shot, head=settings.head, layer=layer, audio=audio_file,
                          text=text, mapping=settings.mapping, camera=settings.camera,
                          skel_root=settings.skel_root, prim_path=settings.prim_path,
                          copy=settings.copy_head, add_to=add_to, keys=settings.keys,
                          layer_format=settings.layer_format,
                          provenance=provenance(settings, audio_file))

    rate = None
    if wav_path is not None:
        from ..speech.audio import write_wav

        native = spoken.speech.audio
        rate = _wav_rate(s.audio_rate, native.rate)
        with provisional(wav_path):
            write_wav(wav_path, native.resampled(rate).samples, rate, bits=s.bits)
            paths = write(audio if audio is not None else wav_path)
    elif grid is not None:
        from ..readers import write_textgrid

        with provisional(grid):
            write_textgrid(spoken.utterance, grid)
            paths = write(audio)
    else:
        paths = write(audio)
    for warning in paths.warnings:
        log(f"warning: {warning}")
    return ShotResult(paths, tracks, spoken, wav_path, rate, grid)


def provenance(settings: ShotSettings, audio: str | os.PathLike | None = None) -> dict:
    """What made a shot, for its layers' customLayerData: version, settings, input hashes.

    The settings are their JSON text (only what differs from the defaults). Input files
    are named by file name with their sha256: the hash says which file it was, and a shot
    made from the same inputs in another folder or on another machine is byte-identical
    (no machine's paths in the layers).
    """
    import json

    from .. import __version__
    from ..usd.placement import file_hash

    def named(path):
        return Path(path).name if path and Path(path).is_file() else path

    doc = settings.to_dict(defaults=False)
    for key in ("head", "database", "mapping", "audio"):
        if key in doc:
            doc[key] = named(doc[key])
    if "path" in doc.get("source", {}):
        doc["source"]["path"] = named(doc["source"]["path"])
    files = {"source": settings.source.path, "audio": audio, "head": settings.head,
             "database": settings.database, "mapping": settings.mapping}
    inputs = {role: {"path": named(path), "hash": file_hash(path)}
              for role, path in files.items() if path and Path(path).is_file()}
    return {"version": __version__, "settings": json.dumps(doc, sort_keys=True),
            "inputs": inputs}


def frame_range(settings: ShotSettings, log: Log | None = None,
                where: str | None = None) -> tuple[int, int]:
    """First and last frame of the shot the settings make, without running the generator."""
    from ..tracks import frame_times

    spoken = read_source(settings, log, where)
    count = len(frame_times(spoken.utterance.end, settings.fps))
    return settings.start_frame, settings.start_frame + count - 1
