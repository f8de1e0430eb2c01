"""Peak memory of `diviseme sync` at 3 s, 53.6 s and 10 minutes, and of `generate` on an hour.

The long takes are the Harvard recording repeated, as dialogue is delivered (48 kHz,
24-bit); the hour for `generate` is the generator benchmark's seeded speech written as a
phoneme file. Each figure is the peak resident set of the command's own process (median
of a few runs, with their spread and the load average), start to written shot.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from process_figures import diviseme, line, measure  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared" / "data" / "audio"
ARCTIC_TEXT = "He turned sharply, and faced Gregson across the table."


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


def hour_of_phonemes(folder: Path) -> Path:
    """The generator benchmark's hour of seeded speech as a diviseme.Utterance JSON file."""
    from bench_generator import synthetic_utterance

    hour = synthetic_utterance(60)
    doc = {"schema": "diviseme.Utterance.1", "alphabet": "sampa",
           "phonemes": [{"symbol": p.symbol, "start": p.start, "end": p.end}
                        for p in hour.phones]}
    path = folder / "hour.json"
    path.write_text(json.dumps(doc))
    return path


def main(runs: int = 3) -> dict:
    figures: dict[str, dict] = {}
    if not (SHARED / "harvard-sentences-list30.16k.wav").is_file():
        print("sync memory: skipped (../shared/data/audio/harvard-sentences-list30.16k.wav absent)")
        return figures
    exe = diviseme()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        takes = [("3s", SHARED / "arctic_a0009.wav", None, 3.095, runs)]
        for minutes, count in ((1, runs), (10, 2)):
            wav, transcript, seconds = long_take(folder, minutes)
            takes.append((f"{minutes}min", wav, transcript, seconds, count))
        for name, wav, transcript, seconds, count in takes:
            words = ["--transcript-file", str(transcript)] if transcript else \
                ["--transcript", ARCTIC_TEXT]
            f = measure([exe, "sync", str(wav), *words, "-o", str(folder / name / "shot.usda"),
                         "-q"], count, warm=0)
            f["audio_s"] = seconds
            figures[f"sync_{name}"] = f
            print(line(f"sync, {seconds:.1f} s take", f, "peak <= 200 MiB"))
        hour = hour_of_phonemes(folder)
        f = measure([exe, "generate", str(hour), "-o", str(folder / "hour" / "shot.usda"), "-q"],
                    runs, warm=0)
        figures["generate_1h"] = f
        print(line("generate, 1 h of phonemes (86,400 frames)", f, "peak <= 150 MiB"))
    return figures


if __name__ == "__main__":
    main()
