"""Cross-language alignment: a 10 s German take aligned by DTW against eSpeak NG's reading.

The take is eSpeak NG in voice variant m3, pitch 40, 150 words a minute (the aligner reads
with the default voice at 175); times are the median of five runs in one process, split
into the transcript's synthesis, the MFCC frames of both signals and the banded warp.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
LINE = ("Guten Morgen, der Pfeffer ist für Müller schön, und wir fahren morgen nach Berlin. "
        "Am Abend essen wir Brot mit Butter und trinken ein Glas Wasser.")


def main() -> dict:
    sys.path.insert(0, str(REPO / "tests"))
    from espeak_variant import boundary_errors, render

    from diviseme.speech import dtw_alignment
    from diviseme.speech.synthesis import speak

    take, truth = render(LINE, "de", "m3", 40, 150)
    dtw_alignment.align(take, LINE, "de")  # warm: the library and scipy loaded
    parts = {"synthesis_s": [], "features_s": [], "warp_s": [], "align_s": []}
    for _ in range(5):
        t0 = time.perf_counter()
        spoken = speak(LINE, voice="de")
        t1 = time.perf_counter()
        a = dtw_alignment.features(spoken.audio.samples, spoken.audio.rate)
        b = dtw_alignment.features(take.samples, take.rate)
        t2 = time.perf_counter()
        dtw_alignment.warp(a, b)
        t3 = time.perf_counter()
        result = dtw_alignment.align(take, LINE, "de")
        t4 = time.perf_counter()
        for key, value in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            parts[key].append(value)
    errors = boundary_errors(result.utterance.phones, truth)
    figures = {k: round(statistics.median(v), 4) for k, v in parts.items()}
    figures.update(take_s=round(take.duration, 2), phones=len(errors),
                   within_50ms=round(float((errors <= 0.05).mean()), 3),
                   median_error_ms=round(float(statistics.median(errors)) * 1000, 1))
    print(f"dtw: a {figures['take_s']} s German take aligned in {figures['align_s']} s "
          f"(synthesis {figures['synthesis_s']} s, MFCC {figures['features_s']} s, warp "
          f"{figures['warp_s']} s); {figures['within_50ms']:.1%} of {len(errors)} phone "
          f"starts within 50 ms, median error {figures['median_error_ms']} ms")
    return figures


if __name__ == "__main__":
    main()
