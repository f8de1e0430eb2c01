"""Both generation methods on an hour of synthetic speech at 24 fps: time, cost a frame, memory.

The speech is drawn from a seeded RNG: syllables of 0-2 onset consonants, a vowel or
diphthong and 0-2 coda consonants over the whole SAMPA inventory, log-normal durations
(medians: consonants 52 ms, vowels 78 ms, diphthongs 125 ms) and a pause of 150-700 ms
after about one word in eight: about 45,000 phonemes an hour. Peak memory is traced (tracemalloc) at 10 and at 60 minutes
to show that it grows linearly with the number of frames.
"""

from __future__ import annotations

import gc
import time
import tracemalloc

import numpy as np

from diviseme.generator import generate
from diviseme.phonemes import PAUSE, default_phoneme_set
from diviseme.utterance import Utterance

METHODS = ("diviseme", "cohen-massaro")
FPS = 24


def synthetic_utterance(minutes: float, seed: int = 1993) -> Utterance:
    """About 12.5 phonemes a second of plausible syllables and pauses, ``minutes`` long."""
    rng = np.random.default_rng(seed)
    inventory = default_phoneme_set()
    by_kind: dict[str, list[str]] = {"consonant": [], "vowel": [], "diphthong": []}
    for symbol in inventory.symbols:
        kind = inventory.kind(symbol)
        if kind in by_kind:
            by_kind[kind].append(symbol)
    median = {"consonant": 0.052, "vowel": 0.078, "diphthong": 0.125}
    total = 60.0 * minutes
    items: list[tuple[str, float]] = [(PAUSE, 0.4)]
    clock = 0.4
    syllables_in_word = 0
    while clock < total:
        nucleus = "diphthong" if rng.random() < 0.15 else "vowel"
        kinds = (["consonant"] * int(rng.choice(3, p=[0.25, 0.55, 0.2])) + [nucleus]
                 + ["consonant"] * int(rng.choice(3, p=[0.45, 0.4, 0.15])))
        for kind in kinds:
            symbol = by_kind[kind][int(rng.integers(len(by_kind[kind])))]
            duration = float(np.clip(rng.lognormal(np.log(median[kind]), 0.35), 0.025, 0.4))
            items.append((symbol, duration))
            clock += duration
        syllables_in_word += 1
        if syllables_in_word >= rng.integers(1, 4):
            syllables_in_word = 0
            if rng.random() < 0.12:
                pause = float(rng.uniform(0.15, 0.7))
                items.append((PAUSE, pause))
                clock += pause
    items.append((PAUSE, 0.4))
    return Utterance.from_items(items, source=f"synthetic {minutes:g} min, seed {seed}")


def _measure(utterance: Utterance, method: str, repeats: int) -> tuple[float, int, int]:
    """Best wall time of ``repeats`` runs, peak traced bytes of one run, frames."""
    best = float("inf")
    frames = 0
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        tracks = generate(utterance, method=method, fps=FPS)
        best = min(best, time.perf_counter() - t0)
        frames = len(tracks.times)
        del tracks
    gc.collect()
    tracemalloc.start()
    tracks = generate(utterance, method=method, fps=FPS)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del tracks
    return best, peak, frames


def main(repeats: int = 3) -> dict:
    hour = synthetic_utterance(60)
    tenth = synthetic_utterance(10)
    speech = sum(1 for p in hour.phones if p.symbol != PAUSE)
    print(f"synthetic speech: 60 min = {len(hour.phones)} phones ({speech} phonemes, "
          f"{len(hour.phones) - speech} pauses), {hour.end:.0f} s; 10 min = {len(tenth.phones)} phones")
    results: dict = {"phonemes_60min": speech, "fps": FPS}
    for method in METHODS:
        seconds, peak60, frames60 = _measure(hour, method, repeats)
        _, peak10, frames10 = _measure(tenth, method, 1)
        per_frame = {m: p / f for m, p, f in ((10, peak10, frames10), (60, peak60, frames60))}
        key = method.replace("-", "_")
        results[key] = {
            "seconds_60min": round(seconds, 4),
            "us_per_frame": round(1e6 * seconds / frames60, 3),
            "us_per_phoneme": round(1e6 * seconds / speech, 3),
            "frames_60min": frames60,
            "peak_mib_10min": round(peak10 / 2**20, 2),
            "peak_mib_60min": round(peak60 / 2**20, 2),
            "peak_bytes_per_frame_10min": round(per_frame[10], 1),
            "peak_bytes_per_frame_60min": round(per_frame[60], 1),
            "memory_ratio_60_to_10": round(peak60 / peak10, 3),
            "extra_bytes_per_extra_frame": round((peak60 - peak10) / (frames60 - frames10), 1),
            "frame_ratio_60_to_10": round(frames60 / frames10, 3),
        }
        r = results[key]
        print(f"{method:<14} 60 min at {FPS} fps: {r['seconds_60min']:.3f} s (best of {repeats}), "
              f"{r['us_per_frame']:.2f} us/frame, {r['us_per_phoneme']:.2f} us/phoneme")
        print(f"{'':<14} peak traced memory {r['peak_mib_10min']:.1f} MiB at 10 min, "
              f"{r['peak_mib_60min']:.1f} MiB at 60 min: x{r['memory_ratio_60_to_10']:.2f} for "
              f"x{r['frame_ratio_60_to_10']:.2f} the frames "
              f"({r['extra_bytes_per_extra_frame']:.0f} bytes for each added frame)")
    target = results["diviseme"]["seconds_60min"]
    print(f"target: di-viseme method under 0.25 s for an hour on one core: "
          f"{'met' if target <= 0.25 else 'NOT met'} ({target:.3f} s)")
    return results


if __name__ == "__main__":
    main()
