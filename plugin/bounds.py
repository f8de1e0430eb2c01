"""What numbers diviseme accepts: strict decimal parsing and the documented bounds of every input."""

from __future__ import annotations

import math
import re
from fractions import Fraction

from .errors import InputError

#: frame rates, frames a second (1/1000: a frame every 16 min 40 s; 1000: a millisecond a frame)
MIN_FPS = Fraction(1, 1000)
MAX_FPS = Fraction(1000)
#: the longest utterance: every time and duration of a phoneme file lies within 24 hours
MAX_UTTERANCE_SECONDS = 24 * 3600.0
#: USD's int range, which the first and last frame numbers must fit
MIN_FRAME = -(2**31)
MAX_FRAME = 2**31 - 1
#: the most frames one shot may have (24 hours at 120 fps); each is a time sample of every AU
MAX_FRAMES = 24 * 3600 * 120

_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INTEGER = re.compile(r"[+-]?[0-9]+")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def strict_float(text: str, what: str, where: str | None = None) -> float:
    """A finite float from ASCII decimal text: no '8_0', no full-width digits, no 'nan'."""
    body = text.strip()
    if _NON_FINITE.fullmatch(body):
        raise InputError(f"{what} {text!r} is not a finite number", where)
    if not _DECIMAL.fullmatch(body):
        raise InputError(f"{what} {text!r} is not a number (ASCII digits, e.g. 0.08 or 8e-2)",
                         where)
    value = float(body)
    if not math.isfinite(value):
        raise InputError(f"{what} {text!r} is too large to be a number", where)
    return value


def strict_int(text: str, what: str, where: str | None = None) -> int:
    """A whole number from ASCII digits (an optional sign); '8_0' and '８' are refused."""
    body = text.strip()
    if not _INTEGER.fullmatch(body) or len(body) > 30:
        raise InputError(f"{what} {text!r} is not a whole number (ASCII digits, e.g. 1001)", where)
    return int(body)


def check_time(value: float, what: str, where: str | None = None) -> float:
    """A time or duration within [-MAX, MAX] seconds (signs are checked where they matter)."""
    if not math.isfinite(value):
        raise InputError(f"{what} {value!r} is not a finite number", where)
    if abs(value) > MAX_UTTERANCE_SECONDS:
        raise InputError(f"{what} {value:g} s, beyond the longest utterance diviseme takes "
                         f"({MAX_UTTERANCE_SECONDS:g} s, 24 hours)", where)
    return value


def check_fps(fps: Fraction, shown) -> Fraction:
    if not MIN_FPS <= fps <= MAX_FPS:
        raise InputError(f"frame rate {shown} is outside [{MIN_FPS}, {MAX_FPS}] frames a second")
    return fps


def check_frames(start_frame: int, count: int) -> None:
    """The shot's first and last frames fit USD's int range and it has at most MAX_FRAMES."""
    if count > MAX_FRAMES:
        raise InputError(f"the shot would have {count} frames; at most {MAX_FRAMES} are allowed "
                         "(24 hours at 120 fps): lower the frame rate or split the utterance")
    last = start_frame + max(count, 1) - 1
    if not (MIN_FRAME <= start_frame <= MAX_FRAME and last <= MAX_FRAME):
        raise InputError(f"start frame {start_frame} puts the shot's frames {start_frame}..{last} "
                         f"outside USD's int range [{MIN_FRAME}, {MAX_FRAME}]")


def int_arg(text: str) -> int:
    """argparse's ``type=int``, strictly: ASCII digits only ('1_0' and '１０' are refused)."""
    import argparse

    try:
        return strict_int(text, "value")
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None


def float_arg(text: str) -> float:
    """argparse's ``type=float``, strictly: ASCII decimal and finite."""
    import argparse

    try:
        return strict_float(text, "value")
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None


def start_frame_arg(text: str) -> int:
    """argparse type for --start-frame: strict digits within USD's int range."""
    import argparse

    try:
        value = strict_int(text, "start frame")
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None
    if not MIN_FRAME <= value <= MAX_FRAME:
        raise argparse.ArgumentTypeError(f"start frame {value} is outside USD's int range "
                                         f"[{MIN_FRAME}, {MAX_FRAME}]")
    return value


__all__ = ["MAX_UTTERANCE_SECONDS", "MIN_FPS", "MAX_FPS", "MIN_FRAME", "MAX_FRAME", "MAX_FRAMES",
           "strict_float", "strict_int", "check_time", "check_fps", "check_frames",
           "start_frame_arg", "int_arg", "float_arg"]
