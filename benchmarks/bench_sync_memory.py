"""`diviseme sync` peak memory on long takes: the Harvard recording repeated to 1 and 10 minutes."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared" / "data" / "audio"
#: a child that runs one command and prints its own peak resident set in KiB
_PEAK = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True); "
         "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def long_take(folder: Path, minutes: float) -> tuple[Path, Path, float]:
    """The Harvard take repeated to about ``minutes``, as dialogue is delivered: 48 kHz, 24-bit."""
    from diviseme.speech.audio import read_audio, resample, write_wav

    take = read_audio(SHARED / "harvard-sentences-list30.16k.wav")
    text = (SHARED / "harvard-sentences-list30.txt").read_text().strip()
    repeats = max(1, round(minutes * 60 / take.duration))
    samples = resample(np.tile(take.samples, repeats), take.rate, 48000)
    wav = write_wav(folder / f"take-{minutes:g}min.wav", samples, 48000, bits=24)
    transcript = folder / f"take-{minutes:g}min.txt"
    transcript.write_text(" ".join([text] * repeats) + "\n")
    return wav, transcript, len(samples) / 48000


def peak_sync(wav: Path, transcript: Path, out: Path) -> tuple[float, float]:
    """(peak RSS in GB, wall seconds) of one `diviseme sync` process, start to written shot."""
    exe = Path(sys.executable).with_name("diviseme")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _PEAK, str(exe), "sync", str(wav),
                           "--transcript-file", str(transcript), "-o", str(out), "-q"],
                          capture_output=True, text=True, check=True)
    seconds = time.perf_counter() - start
    return int(done.stdout.strip().splitlines()[-1]) / 1024**2, seconds


def main() -> dict:
    figures: dict[str, float] = {}
    if not (SHARED / "harvard-sentences-list30.16k.wav").is_file():
        print("sync memory: skipped (../shared/data/audio/harvard-sentences-list30.16k.wav absent)")
        return figures
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for minutes in (1, 10):
            wav, transcript, seconds = long_take(folder, minutes)
            gb, wall = peak_sync(wav, transcript, folder / f"shot-{minutes}" / "shot.usda")
            figures[f"sync_{minutes}min_peak_gb"] = gb
            figures[f"sync_{minutes}min_audio_s"] = seconds
            figures[f"sync_{minutes}min_s"] = wall
            print(f"sync, {seconds:.0f} s take (48 kHz 24-bit): peak RSS {gb:.2f} GB, "
                  f"{wall:.1f} s (target < 1 GB for 10 minutes)")
    return figures


if __name__ == "__main__":
    main()
