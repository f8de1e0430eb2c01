"""A recording as alignment needs it (16 kHz PCM, 10 ms levels, RMS), read a block at a time.

Reading a 10-minute 48 kHz take whole and resampling it took over 700 MiB (float32 samples,
their float64 copies and squares). Read block by block, the same numbers come out bit for
bit: each value is computed from the same samples in the same order (the RMS over the same
blocks of ``audio.BLOCK``, each level over its own 10 ms, each resampled sample from the
same filter window), while memory holds one block and the 16-bit PCM (2 bytes a sample at
16 kHz, 19 MiB for 10 minutes).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import InputError
from .audio import BLOCK, Audio, checked_source

#: Resampled samples computed at a time (16 s at 16 kHz).
_PIECE = 1 << 18

__all__ = ["Take", "read_take", "resample_pieces"]


class Take:
    """What the aligner reads of a recording: its length, level, 16 kHz PCM and 10 ms levels."""

    def __init__(self, frames: int, rate: int, source: str = "", *, rms: float | None = None,
                 pcm: bytes | None = None, levels: np.ndarray | None = None,
                 audio: Audio | None = None):
        self.frames, self.rate, self.source = int(frames), int(rate), source
        self._audio = audio
        if rms is not None:
            self.__dict__["level"] = rms
        if pcm is not None:
            self.__dict__["pcm"] = pcm
        if levels is not None:
            self.__dict__["levels"] = levels

    @classmethod
    def of(cls, audio: Audio) -> Take:
        """A take of samples already in memory; its figures are computed when first asked for."""
        return cls(audio.frames, audio.rate, audio.source, audio=audio)

    def light(self) -> Take:
        """Its length, rate and level only: what is kept once the alignment is done."""
        return Take(self.frames, self.rate, self.source, rms=self.level)

    @property
    def duration(self) -> float:
        return self.frames / self.rate

    @cached_property
    def level(self) -> float:
        """Root mean square of the mono mix."""
        return self._audio.rms()

    def rms(self) -> float:
        return self.level

    @cached_property
    def pcm(self) -> bytes:
        """Mono 16-bit PCM at the decoder's 16 kHz."""
        return self._audio.mono().resampled(DECODER_RATE).int16()

    @cached_property
    def levels(self) -> np.ndarray:
        """Level in dB of each 10 ms frame at the recording's own rate (speech/closures.py)."""
        from .closures import frame_levels

        return frame_levels(self._audio)


DECODER_RATE = 16000


def _mono(block: np.ndarray) -> np.ndarray:
    """Audio.mono of one block of samples as read (float32, NaN and infinities cleaned)."""
    block = np.nan_to_num(block, copy=False, nan=0.0, posinf=1.0, neginf=-1.0)
    if block.ndim == 1:
        return block
    return block.mean(axis=1, dtype=np.float64).astype(np.float32)


def _int16(x: np.ndarray) -> bytes:
    """Audio.int16 of mono samples."""
    return (np.round(np.clip(x, -1.0, 1.0) * 32767.0)).astype("<i2").tobytes()


def _upfirdn_length(len_h: int, len_x: int, up: int, down: int) -> int:
    """The length of scipy's upfirdn output for these sizes."""
    padded = len_x + (len_h + (-len_h % up)) // up - 1
    return -(-(padded * up) // down)


def resample_pieces(read, n_in: int, rate_in: int, rate_out: int):
    """scipy's resample_poly of the ``n_in`` samples ``read(a, b)`` returns, in pieces.

    The filter, padding and kept span are resample_poly's own; each piece is upfirdn over
    the input the piece's filter windows cover, starting at a multiple of ``down`` so the
    polyphase phases line up, which gives every output the same products summed in the
    same order as one call over the whole signal.
    """
    from scipy.signal import firwin, upfirdn

    ratio = Fraction(int(rate_out), int(rate_in))
    up, down = ratio.numerator, ratio.denominator
    n_out = -(-(n_in * up) // down)
    max_rate = max(up, down)
    half_len = 10 * max_rate
    h = firwin(2 * half_len + 1, 1.0 / max_rate, window=("kaiser", 5.0)).astype(np.float64)
    h *= up
    n_pre_pad = down - half_len % down
    n_post_pad = 0
    n_pre_remove = (half_len + n_pre_pad) // down
    while _upfirdn_length(len(h) + n_pre_pad + n_post_pad, n_in, up, down) < n_out + n_pre_remove:
        n_post_pad += 1
    h = np.concatenate((np.zeros(n_pre_pad), h, np.zeros(n_post_pad)))
    for k0 in range(n_pre_remove, n_pre_remove + n_out, _PIECE):
        k1 = min(k0 + _PIECE, n_pre_remove + n_out)
        low = -(-(k0 * down - (len(h) - 1)) // up)
        a = max(0, low) // down * down
        b = min(n_in, (k1 - 1) * down // up + 1)
        c = a * up // down
        y = upfirdn(h, read(a, b).astype(np.float64), up, down)
        piece = y[k0 - c:k1 - c]
        if len(piece) != k1 - k0:  # pragma: no cover - the spans above always cover the piece
            raise AssertionError("resampled piece is short")
        yield piece.astype(np.float32)


def read_take(path, max_seconds: float | None = None) -> Take:
    """The recording at ``path`` as a Take, read a block at a time where libsndfile reads it.

    The same checks and messages as ``read_audio``; formats only ffmpeg decodes are read
    whole through it.
    """
    from .audio import MAX_TAKE_SECONDS

    path = Path(path)
    info, kind = checked_source(path, MAX_TAKE_SECONDS if max_seconds is None else max_seconds)
    if info is None:
        from .audio import read_audio

        return Take.of(read_audio(path, max_seconds=None))
    import soundfile

    try:
        with soundfile.SoundFile(str(path)) as f:
            return _stream(f, path)
    except (soundfile.LibsndfileError, RuntimeError) as exc:
        why = str(getattr(exc, "error_string", "") or exc).strip().rstrip(".")
        raise InputError(f"corrupt {kind}: {why}", str(path)) from None


def _stream(f, path: Path) -> Take:
    from .closures import FRAME_S

    rate, frames = int(f.samplerate), int(f.frames)
    size = max(int(round(FRAME_S * rate)), 1)
    total, levels, carry, pcm = 0.0, [], np.zeros(0, np.float32), []
    read_frames = 0
    while True:  # one pass: RMS, 10 ms levels and, at 16 kHz already, the PCM
        block = f.read(BLOCK, dtype="float32", always_2d=False)
        if len(block) == 0:
            break
        x = _mono(block)
        read_frames += len(x)
        total += float(np.sum(np.square(x, dtype=np.float64)))
        if rate == DECODER_RATE:
            pcm.append(_int16(x))
        joined = np.concatenate((carry, x)) if len(carry) else x
        count = len(joined) // size
        if count:
            rows = np.asarray(joined[:count * size], dtype=np.float64).reshape(count, size)
            levels.append(10.0 * np.log10(np.mean(rows**2, axis=1) + 1e-12))
        carry = joined[count * size:].copy()
    frames = read_frames  # what was there to read, whatever the header said
    level = math.sqrt(total / frames) if frames else 0.0
    if rate != DECODER_RATE and frames:
        def read(a: int, b: int) -> np.ndarray:
            f.seek(a)
            return _mono(f.read(b - a, dtype="float32", always_2d=False))

        pcm = [_int16(piece) for piece in resample_pieces(read, frames, rate, DECODER_RATE)]
    levels_all = np.concatenate(levels) if levels else np.zeros(0, np.float64)
    return Take(frames, rate, str(path), rms=level, pcm=b"".join(pcm), levels=levels_all)
