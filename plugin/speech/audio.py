"""Audio in and out through soundfile (libsndfile): WAV, AIFF, FLAC in, mixdown, polyphase
resampling, 24-bit WAV out; other formats through ffmpeg."""

from __future__ import annotations

import math
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from ..input_files import refuse_special

#: RMS below this (about -70 dBFS) counts as silence: no speech to align.
SILENCE_RMS = 10 ** (-70 / 20)
#: samples summed at a time, so a long take needs no full-length temporaries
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
    """Polyphase resampling (scipy's Kaiser-windowed FIR), exact for any integer rate ratio.

    scipy.signal.resample_poly's numbers, computed by speech/polyphase.py without importing
    scipy.signal (a second of start-up and 79 MiB for a line of `say`), channel by channel.
    """
    if rate_in == rate_out or len(samples) == 0:
        return samples.astype(np.float32, copy=False)
    from .polyphase import resample_pieces

    def one(x: np.ndarray) -> np.ndarray:
        return np.concatenate(list(resample_pieces(lambda a, b: x[a:b], len(x), rate_in,
                                                   rate_out)))

    if samples.ndim == 1:
        return one(samples)
    return np.stack([one(samples[:, c]) for c in range(samples.shape[1])], axis=1)


def read_audio(path: str | os.PathLike, max_seconds: float | None = MAX_TAKE_SECONDS) -> Audio:
    """Read WAV, AIFF, FLAC (and what else libsndfile reads) through soundfile, or any other
    format ffmpeg reads (AAC, M4A, ...) through imageio-ffmpeg.

    A take whose header says it is longer than ``max_seconds`` (None: no limit) is refused
    before its samples are read.
    """
    path = Path(path)
    info, kind = checked_source(path, max_seconds)
    if info is None and kind != "WAV":
        return _read_with_ffmpeg(path)  # a format libsndfile does not read
    return read_wav(path) if kind == "WAV" else _read_soundfile(path, "audio")


def checked_source(path: Path, max_seconds: float | None) -> tuple[object | None, str]:
    """What read_audio checks before it reads: (libsndfile's header information or None,
    "WAV" or "audio"); a folder, a missing file or a take too long is refused here."""
    refuse_special(path)
    if path.is_dir():
        raise InputError("is a folder, not an audio file", str(path))
    if not path.is_file():
        raise InputError("audio file not found", str(path))
    with open(path, "rb") as f:
        head = f.read(12)
    is_wav = head[:4] in (b"RIFF", b"RIFX") or path.suffix.lower() == ".wav"
    info = _info(path)
    kind = "WAV" if is_wav else "audio"
    if info is None:
        return None, kind
    seconds = info.frames / info.samplerate if info.samplerate else None
    if max_seconds is not None and seconds is not None and seconds > max_seconds:
        raise InputError(f"the take is {seconds / 60:.1f} minutes long; at most "
                         f"{max_seconds / 60:g} minutes are aligned at once (split it at a "
                         "pause and sync the parts)", str(path))
    if is_wav:
        _check_wav_header(path)
    return info, kind


def _info(path: Path):
    """soundfile's header information, or None where libsndfile cannot read the file."""
    import soundfile

    try:
        return soundfile.info(str(path))
    except (soundfile.LibsndfileError, RuntimeError, TypeError):
        return None


def wav_seconds(path: Path) -> float | None:
    """A WAV's duration from its header alone (None when the header cannot tell)."""
    info = _info(Path(path))
    if info is None or not info.samplerate or not str(info.format).startswith(("WAV", "RF64")):
        return None
    return info.frames / info.samplerate


def read_wav(path: str | os.PathLike) -> Audio:
    """Read a PCM (8 to 32-bit) or float (32, 64-bit) WAV, plain or WAVE_FORMAT_EXTENSIBLE."""
    path = Path(path)
    refuse_special(path)
    _check_wav_header(path)
    return _read_soundfile(path, "WAV")


def _check_wav_header(path: Path) -> None:
    try:
        with open(path, "rb") as f:
            head = f.read(12)
    except OSError as exc:
        raise InputError(f"cannot read audio: {exc.strerror}", str(path)) from None
    if len(head) < 12 or head[:4] not in (b"RIFF", b"RIFX", b"RF64") or head[8:12] != b"WAVE":
        raise InputError("not a WAV file: no RIFF/WAVE header (expected a PCM or float WAV)",
                         str(path))


def _read_soundfile(path: Path, kind: str) -> Audio:
    """The samples as float32 through libsndfile; a file it refuses is named as corrupt."""
    import soundfile

    try:
        samples, rate = soundfile.read(str(path), dtype="float32", always_2d=False)
    except (soundfile.LibsndfileError, RuntimeError) as exc:
        why = str(getattr(exc, "error_string", "") or exc).strip().rstrip(".")
        raise InputError(f"corrupt {kind}: {why}", str(path)) from None
    # float files may hold NaN or infinities; a WAV of them must not poison the alignment
    samples = np.nan_to_num(samples, copy=False, nan=0.0, posinf=1.0, neginf=-1.0)
    return Audio(samples, int(rate), str(path))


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
    import soundfile

    if bits not in (16, 24):
        raise InputError(f"WAV bit depth {bits} is not supported; use 16 or 24")
    # libsndfile wraps, not clips, samples beyond full scale when it converts to integers
    x = np.clip(np.asarray(samples, dtype=np.float64), -1.0, 1.0)
    with atomic_path(path) as tmp:
        soundfile.write(str(tmp), x, int(rate), subtype=f"PCM_{bits}", format="WAV")
    return Path(path)
