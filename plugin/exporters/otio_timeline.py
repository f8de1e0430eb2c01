"""An OpenTimelineIO timeline of the line: its audio clip with word and phoneme markers.

For editorial and RV: one audio track holding a clip as long as the shot's frames, at the
shot's exact rate, starting at its first frame, referencing the shot's sound file when it
has one; a marker a word (GREEN) and a marker a phoneme (CYAN, with its viseme) on the clip.
"""

from __future__ import annotations

from pathlib import Path

NAME = "otio"


def timeline(tracks):
    """The opentimelineio.schema.Timeline of ``tracks``."""
    import opentimelineio as otio

    rate = float(tracks.fps)
    utterance = tracks.utterance
    meta = utterance.meta if utterance is not None else {}
    name = str(meta.get("name") or (utterance.text if utterance is not None else "") or "line")

    def span(start: float, end: float):
        return otio.opentime.TimeRange(otio.opentime.RationalTime(start * rate, rate),
                                       otio.opentime.RationalTime((end - start) * rate, rate))

    audio = meta.get("audio")
    reference = otio.schema.ExternalReference(target_url=Path(audio).as_posix()) if audio \
        else otio.schema.MissingReference()
    frames = len(tracks.times)
    clip = otio.schema.Clip(name=name, media_reference=reference, source_range=otio.opentime.TimeRange(
        otio.opentime.RationalTime(0, rate), otio.opentime.RationalTime(frames, rate)))
    words: dict[int, list] = {}
    for i, phone in enumerate(utterance.phones if utterance is not None else ()):
        viseme = tracks.viseme_of[i] if i < len(tracks.viseme_of) else None
        if phone.symbol != "_":
            clip.markers.append(otio.schema.Marker(
                name=phone.symbol, marked_range=span(phone.start, phone.end),
                color=otio.schema.MarkerColor.CYAN,
                metadata={"diviseme": {"kind": "phoneme", "viseme": viseme}}))
        if phone.word is not None:
            words.setdefault(phone.word, []).append(phone)
    for index, phones in sorted(words.items()):
        text = utterance.words[index] if index < len(utterance.words) else str(index)
        clip.markers.append(otio.schema.Marker(
            name=text, marked_range=span(phones[0].start, phones[-1].end),
            color=otio.schema.MarkerColor.GREEN, metadata={"diviseme": {"kind": "word"}}))
    track = otio.schema.Track(name="dialogue", kind=otio.schema.TrackKind.Audio)
    track.append(clip)
    line = otio.schema.Timeline(name=name, global_start_time=otio.opentime.RationalTime(
        tracks.start_frame, rate))
    line.tracks.append(track)
    line.metadata["diviseme"] = {"fps": [tracks.fps.numerator, tracks.fps.denominator],
                                 "method": tracks.method}
    return line


def to_text(tracks) -> str:
    import opentimelineio as otio

    return otio.adapters.write_to_string(timeline(tracks), "otio_json") + "\n"
