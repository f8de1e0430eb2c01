"""Judges a measured shot against the articulation table, phone by phone, at the frames shown.

Each phone of the speech whose phoneme has a class in the table is judged at the frame
nearest the moment its class names (its centre unless the class says otherwise): the frame
a viewer sees for it. The values judged are the measured aperture, protrusion and lip-teeth
distance in mm and the width as a ratio of the rest width.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..articulation import ArticulationTable, Range, default_articulation
from .mouth import FrameMeasure, Measurement

__all__ = ["Judgement", "Phone", "frame_values", "judge", "speech_phones"]


@dataclass(frozen=True)
class Phone:
    symbol: str
    start: float
    end: float
    stress: int | None = None  # 0 unstressed, 1 or 2 stressed, None unknown


@dataclass(frozen=True)
class Judgement:
    """One range of one class judged on one phone at one frame."""

    phone: int
    phoneme: str
    frame: int
    time: float
    class_name: str
    quantity: str
    value: float
    range: Range

    @property
    def ok(self) -> bool:
        return self.range.contains(self.value)

    def to_dict(self) -> dict:
        return {"phone": self.phone, "phoneme": self.phoneme, "frame": self.frame,
                "time": round(self.time, 6), "class": self.class_name, "quantity": self.quantity,
                "value": round(self.value, 4),
                "range": self.range.describe(), "ok": self.ok}

    def describe(self) -> str:
        return (f"frame {self.frame} /{self.phoneme}/ ({self.class_name}): {self.quantity} "
                f"{self.value:.2f}, expected {self.range.describe()}")


def speech_phones(m: Measurement) -> list[Phone]:
    """The phones of the shot's DivisemeSpeechAPI with their stress."""
    speech = m.speech
    if speech is None:
        return []
    stress = list(speech.stress) + [-1] * (len(speech.phonemes) - len(speech.stress))
    return [Phone(s, a, b, None if st < 0 else st)
            for s, a, b, st in zip(speech.phonemes, speech.starts, speech.ends, stress)]


def frame_values(m: Measurement, f: FrameMeasure) -> dict[str, float | None]:
    """The table's quantities at one measured frame."""
    rest_width = m.rest.get("width_mm") or float("nan")
    return {"aperture_mm": f.aperture_mm, "width_ratio": f.width_mm / rest_width,
            "protrusion_mm": f.protrusion_mm, "lip_teeth_mm": f.lip_teeth_mm}


def judge(m: Measurement, table: ArticulationTable | None = None,
          phones: Sequence[Phone] | None = None) -> list[Judgement]:
    """Every range of the table judged on every phone it concerns (``phones`` defaults to
    the shot's speech), at the frame nearest the class's moment in the phone. A quantity the
    shot cannot measure (lip_teeth_mm on a head without upperIncisorEdge) is not judged."""
    table = table or default_articulation()
    phones = speech_phones(m) if phones is None else list(phones)
    speech = m.speech
    fps = speech.fps if speech is not None else m.fps
    first = speech.start_frame if speech is not None else m.start_frame
    by_frame = {f.frame: f for f in m.frames}
    out = []
    for i, phone in enumerate(phones):
        stressed = None if phone.stress is None else phone.stress > 0
        for cls in table.classes_of(phone.symbol, stressed):
            t = phone.start + cls.at * (phone.end - phone.start)
            frame = first + int(math.floor(t * fps + 0.5))
            measured = by_frame.get(frame)
            if measured is None:
                continue
            values = frame_values(m, measured)
            for quantity, rng in cls.ranges.items():
                if values.get(quantity) is None:
                    continue  # not measurable on this head (no upperIncisorEdge): not judged
                out.append(Judgement(i, phone.symbol, frame, (frame - first) / fps, cls.name,
                                     quantity, values.get(quantity), rng))
    return out
