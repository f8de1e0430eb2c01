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
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..memory import trim_heap
from .audio import BLOCK, Audio, checked_source
from .polyphase import resample_pieces

__all__ = ["Take", "read_take"]


class Take:
    """What the aligner reads of a recording: its length, level, 16 kHz PCM and 10 ms levels."""

    def __init__(self, frames: int, rate: int, source: str = "", *, rms: float | None = None,
                 pcm: bytes | bytearray | None = None, levels: np.ndarray | None = None,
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
    def pcm(self) -> bytes | bytearray:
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
            take = _stream(f, path)
        trim_heap()  # the resampler's temporaries
        return take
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

        out = bytearray()  # grown piece by piece: no list of pieces and joined copy at once
        for piece in resample_pieces(read, frames, rate, DECODER_RATE):
            out += _int16(piece)
        pcm = out
    else:
        pcm = b"".join(pcm)
    levels_all = np.concatenate(levels) if levels else np.zeros(0, np.float64)
    return Take(frames, rate, str(path), rms=level, pcm=pcm, levels=levels_all)
