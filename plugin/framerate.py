"""Frame rates as exact rationals (23.976 is 24000/1001) and frame-range syntax."""

from __future__ import annotations

import re
from fractions import Fraction

from .bounds import MAX_FRAME, MAX_FRAMES, MIN_FRAME, check_fps
from .errors import InputError

_INT = re.compile(r"[+-]?[0-9]{1,20}")
_RATE = re.compile(r"[+-]?[0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?(?:/[0-9]+)?|\.[0-9]+")

# NTSC-family rates are written as decimals but mean n*1000/1001.
_NTSC = {
    "23.976": Fraction(24000, 1001),
    "23.98": Fraction(24000, 1001),
    "29.97": Fraction(30000, 1001),
    "47.952": Fraction(48000, 1001),
    "59.94": Fraction(60000, 1001),
    "119.88": Fraction(120000, 1001),
}


def parse_fps(value: str | float | int | Fraction) -> Fraction:
    """Parse 24, '25', '23.976', '30000/1001' into an exact Fraction."""
    if isinstance(value, Fraction):
        fps = value
    elif isinstance(value, int):
        fps = Fraction(value)
    else:
        text = str(value).strip()
        if text in _NTSC:
            fps = _NTSC[text]
        else:
            try:
                if not _RATE.fullmatch(text):
                    raise ValueError(text)
                fps = Fraction(text)
            except (ValueError, ZeroDivisionError):
                raise InputError(
                    f"frame rate {text!r} is not a number; use e.g. 24, 25, 23.976 or 30000/1001"
                ) from None
            if isinstance(value, float) or "." in text:
                # A decimal close to an NTSC rate means that rate.
                for ntsc in _NTSC.values():
                    if abs(float(fps) - float(ntsc)) < 5e-4:
                        fps = ntsc
                        break
    return check_fps(fps, repr(value) if isinstance(value, str) else value)


def format_fps(fps: Fraction) -> str:
    """Write a rate the way editorial says it: 24, 25, 23.976, 29.97, 12.5; a rate no short
    decimal holds exactly as its ratio, 50/3."""
    if fps.denominator == 1:
        return str(fps.numerator)
    if fps.denominator == 1001:
        return f"{float(fps):.3f}".rstrip("0").rstrip(".")
    decimal = f"{float(fps):g}"
    return decimal if Fraction(decimal) == fps else f"{fps.numerator}/{fps.denominator}"


def _frame(text: str) -> int:
    if not _INT.fullmatch(text.strip()):
        raise ValueError(text)
    return int(text)


def parse_frame_range(text: str) -> list[int]:
    """Parse farm syntax: '1001-1072', '1001-1072x2', '1001,1010,1020-1030', '1001', and
    the 'first:last' form of usdrecord and Nuke ('1001:1072', '1001:1072x2')."""
    parts: list[str] = []
    count = 0
    if not str(text).strip():
        raise InputError("empty frame range; use e.g. 1001-1072, 1001-1072x2 or 1001,1010")
    for part in str(text).split(","):
        part = part.strip()
        step = 1
        body = part
        if "x" in part[1:]:
            body, _, step_text = part.partition("x")
            step = int(step_text) if _INT.fullmatch(step_text.strip()) else 0
            if step <= 0:
                raise InputError(f"bad step in frame range part {part!r}; use e.g. 1001-1072x2")
        try:
            if ":" in body:
                first_text, _, last_text = body.partition(":")
                first, last = int(first_text), int(last_text)
            elif "-" in body[1:]:
                idx = body.index("-", 1)
                first, last = _frame(body[:idx]), _frame(body[idx + 1 :])
            else:
                first = last = _frame(body)
        except ValueError:
            raise InputError(
                f"cannot read frame range part {part!r}; use e.g. 1001-1072, 1001-1072x2, "
                "1001:1072 or 1001,1010"
            ) from None
        if last < first:
            raise InputError(f"frame range part {part!r} ends before it starts")
        if not (MIN_FRAME <= first and last <= MAX_FRAME):
            raise InputError(f"frame range part {part!r} lies outside USD's int range "
                             f"[{MIN_FRAME}, {MAX_FRAME}]")
        count += (last - first) // step + 1
        if count > MAX_FRAMES:
            raise InputError(f"frame range {text!r} names more than {MAX_FRAMES} frames")
        parts.append(f"{first}-{last}x{step}")
    import fileseq

    # The grammar is checked above because fileseq's differs: it reads '1010-1001' as a
    # descending range and '1001-1010:2' as a chunk; the expansion is fileseq's.
    return sorted(int(f) for f in fileseq.FrameSet(",".join(parts)))
