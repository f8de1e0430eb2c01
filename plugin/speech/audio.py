"""Audio in and out: WAV of any common rate and width, mixdown, polyphase resampling, 24-bit WAV."""

from __future__ import annotations

import math
import os
import struct
import subprocess
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError

_PCM, _FLOAT, _EXTENSIBLE = 1, 3, 0xFFFE
#: RMS below this (about -70 dBFS) counts as silence: no speech to align.
SILENCE_RMS = 10 ** (-70 / 20)
#: samples decoded or summed at a time, so a long take needs no full-length temporaries
BLOCK = 1 << 20
#: The longest take read for alignment (sync's peak memory grows about 0.4 GB each 10 minutes
#: from 0.35 GB; see docs/speech.md)
MAX_TAKE_SECONDS = 15 * 60.0


@dataclass(frozen=True)
class Audio:
    """Samples as float32 in [-1, 1], shape (frames,) for mono or (frames, channels)."""

    samples: np.ndarray
    rate: int
    source: str = ""

    @property
    def frames(self) -> int:
        return int(self.samples.shape[0])

    @property
    def channels(self) -> int:
        return 1 if self.samples.ndim == 1 else int(self.samples.shape[1])

    @property
    def duration(self) -> float:
        return self.frames / self.rate

    def mono(self) -> Audio:
        """Channels averaged into one."""
        if self.samples.ndim == 1:
            return self
        return Audio(self.samples.mean(axis=1, dtype=np.float64).astype(np.float32), self.rate,
                     self.source)

    def resampled(self, rate: int) -> Audio:
        return Audio(resample(self.samples, self.rate, rate), int(rate), self.source)

    def rms(self) -> float:
        """Root mean square of the mono mix, summed a block at a time."""
        x = self.mono().samples
        total = 0.0
        for first in range(0, len(x), BLOCK):
            total += float(np.sum(np.square(x[first:first + BLOCK], dtype=np.float64)))
        return math.sqrt(total / len(x)) if len(x) else 0.0

    def int16(self) -> bytes:
        """Mono little-endian 16-bit PCM bytes (what PocketSphinx takes)."""
        x = np.clip(self.mono().samples, -1.0, 1.0)
        return (np.round(x * 32767.0)).astype("<i2").tobytes()


def resample(samples: np.ndarray, rate_in: int, rate_out: int) -> np.ndarray:
    """Polyphase resampling (scipy's Kaiser-windowed FIR), exact for any integer rate ratio."""
    if rate_in == rate_out or len(samples) == 0:
        return samples.astype(np.float32, copy=False)
    from scipy.signal import resample_poly

    ratio = Fraction(int(rate_out), int(rate_in))
    out = resample_poly(samples.astype(np.float64), ratio.numerator, ratio.denominator, axis=0)
    return out.astype(np.float32)


def read_audio(path: str | os.PathLike, max_seconds: float | None = MAX_TAKE_SECONDS) -> Audio:
    """Read a WAV file, or any format ffmpeg reads (MP3, FLAC, ...) through imageio-ffmpeg.

    A WAV whose header says it is longer than ``max_seconds`` (None: no limit) is refused
    before its samples are read.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder, not an audio file", str(path))
    if not path.is_file():
        raise InputError("audio file not found", str(path))
    with open(path, "rb") as f:
        head = f.read(12)
    if head[:4] in (b"RIFF", b"RIFX") or path.suffix.lower() == ".wav":
        seconds = wav_seconds(path)
        if max_seconds is not None and seconds is not None and seconds > max_seconds:
            raise InputError(f"the take is {seconds / 60:.1f} minutes long; at most "
                             f"{max_seconds / 60:g} minutes are aligned at once (split it at a "
                             "pause and sync the parts)", str(path))
        return read_wav(path)
    return _read_with_ffmpeg(path)


def wav_seconds(path: Path) -> float | None:
    """A WAV's duration from its header alone (None when the header cannot tell)."""
    try:
        with open(path, "rb") as f:
            if f.read(12)[8:12] != b"WAVE":
                return None
            block = rate = None
            while True:
                head = f.read(8)
                if len(head) < 8:
                    return None
                chunk, size = struct.unpack("<4sI", head)
                if chunk == b"fmt ":
                    fmt = f.read(size + (size & 1))
                    if len(fmt) < 16:
                        return None
                    _, _, rate, _, block, _ = struct.unpack_from("<HHIIHH", fmt, 0)
                elif chunk == b"data":
                    return size / block / rate if block and rate else None
                else:
                    f.seek(size + (size & 1), os.SEEK_CUR)
    except OSError:
        return None


def read_wav(path: str | os.PathLike) -> Audio:
    """Read PCM (8, 16, 24, 32-bit) or float (32, 64-bit) WAV, plain or WAVE_FORMAT_EXTENSIBLE."""
    path = Path(path)
    where = str(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read audio: {exc.strerror}", where) from None
    if len(data) < 12 or data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise InputError("not a WAV file: no RIFF/WAVE header (expected a PCM or float WAV)", where)
    fmt = None
    payload = None
    view = memoryview(data)
    offset = 12
    while offset + 8 <= len(data):
        chunk, size = struct.unpack_from("<4sI", data, offset)
        body = view[offset + 8: offset + 8 + size]  # views: a long take is not copied
        if chunk == b"fmt ":
            fmt = body
        elif chunk == b"data":
            payload = body
            break
        offset += 8 + size + (size & 1)
    if fmt is None or len(fmt) < 16:
        raise InputError("corrupt WAV: the 'fmt ' chunk is missing or short", where)
    if payload is None:
        raise InputError("corrupt WAV: no 'data' chunk", where)
    tag, channels, rate, _, block, bits = struct.unpack_from("<HHIIHH", fmt, 0)
    if tag == _EXTENSIBLE and len(fmt) >= 26:
        tag = struct.unpack_from("<H", fmt, 24)[0]
    if channels < 1 or rate < 1 or bits < 8:
        raise InputError(f"corrupt WAV header: {channels} channels, {rate} Hz, {bits} bits", where)
    width = bits // 8 if bits % 8 == 0 else block // channels
    frames = len(payload) // (width * channels)
    payload = payload[: frames * width * channels]
    samples = _decode_blocks(payload, tag, width, where)
    return Audio(samples.reshape(frames, channels) if channels > 1 else samples, rate, where)


def _decode_blocks(payload, tag: int, width: int, where: str) -> np.ndarray:
    """Decode a block of samples at a time into one float32 array (temporaries stay small)."""
    count = len(payload) // width
    out = np.empty(count, np.float32)
    for first in range(0, max(count, 1), BLOCK):
        last = min(first + BLOCK, count)
        out[first:last] = _decode(payload[first * width:last * width], tag, width, where)
    return out


def _decode(payload: bytes, tag: int, width: int, where: str) -> np.ndarray:
    if tag == _PCM and width == 1:
        return (np.frombuffer(payload, np.uint8).astype(np.float32) - 128.0) / 128.0
    if tag == _PCM and width == 2:
        return np.frombuffer(payload, "<i2").astype(np.float32) / 32768.0
    if tag == _PCM and width == 3:
        raw = np.frombuffer(payload, np.uint8).reshape(-1, 3).astype(np.int32)
        value = raw[:, 0] | (raw[:, 1] << 8) | (raw[:, 2] << 16)
        value = np.where(value >= 1 << 23, value - (1 << 24), value)
        return value.astype(np.float32) / float(1 << 23)
    if tag == _PCM and width == 4:
        return (np.frombuffer(payload, "<i4").astype(np.float64) / 2.0**31).astype(np.float32)
    if tag == _FLOAT and width in (4, 8):
        x = np.frombuffer(payload, "<f4" if width == 4 else "<f8").astype(np.float32)
        return np.nan_to_num(x, nan=0.0, posinf=1.0, neginf=-1.0)
    raise InputError(
        f"unsupported WAV encoding (format tag {tag}, {width * 8}-bit); "
        "use PCM 8/16/24/32-bit or float 32/64-bit", where)


def _read_with_ffmpeg(path: Path) -> Audio:
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        raise InputError("not a WAV file, and ffmpeg (imageio-ffmpeg) is not available to "
                         "decode it", str(path)) from None
    rate = 48000
    result = subprocess.run(
        [exe, "-v", "error", "-nostdin", "-i", str(path), "-f", "s16le", "-acodec", "pcm_s16le",
         "-ac", "1", "-ar", str(rate), "-"], capture_output=True, check=False)
    if result.returncode != 0:
        why = result.stderr.decode("utf-8", "replace").strip().splitlines()
        raise InputError(f"cannot decode audio: {why[-1] if why else 'ffmpeg failed'}", str(path))
    x = np.frombuffer(result.stdout, "<i2").astype(np.float32) / 32768.0
    return Audio(x, rate, str(path))


def write_wav(path: str | os.PathLike, samples: np.ndarray, rate: int, bits: int = 24) -> Path:
    """Write mono or multichannel float samples as PCM WAV (16 or 24-bit), atomically."""
    if bits not in (16, 24):
        raise InputError(f"WAV bit depth {bits} is not supported; use 16 or 24")
    x = np.asarray(samples, dtype=np.float64)
    channels = 1 if x.ndim == 1 else x.shape[1]
    scale = float((1 << (bits - 1)) - 1)
    ints = np.round(np.clip(x, -1.0, 1.0) * scale).astype("<i4").reshape(-1)
    if bits == 16:
        payload = ints.astype("<i2").tobytes()
    else:
        payload = ints.view(np.uint8).reshape(-1, 4)[:, :3].tobytes()
    width = bits // 8
    pad = b"\0" if len(payload) & 1 else b""
    header = b"RIFF" + struct.pack("<I", 36 + len(payload) + len(pad)) + b"WAVE"
    header += b"fmt " + struct.pack("<IHHIIHH", 16, _PCM, channels, int(rate),
                                    int(rate) * channels * width, channels * width, bits)
    header += b"data" + struct.pack("<I", len(payload))
    with atomic_path(path) as tmp:
        tmp.write_bytes(header + payload + pad)
    return Path(path)

