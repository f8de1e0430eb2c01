"""diviseme.stream: an hour of phonemes streamed against the offline generator, and how late
frames come.

1. Cost: the hour of synthetic speech of bench_generator (about 45,000 phonemes, 24 fps),
   mouth only, pushed in chunks of 1, 12 (about a second), 125 (ten seconds), 500 and 1250
   phones, against ``generate`` on the whole hour; the ratio is stream time / offline time (target:
   at most 2). The frames are checked equal to the offline ones.
2. Latency, on the 26.7 s MFA corpus alignment in the shared data (living head on), pushed
   phone by phone. A frame is given in the push whose phones satisfy its look-ahead, so the
   latency beyond the look-ahead is that push's cost, in frames of wall time (target: at
   most one frame). The look-ahead itself: the phones received beyond a frame when it came
   (seconds of the line). And how conservative the look-ahead is: against an oracle that
   knows the rest of the line (the first prefix whose offline tracks, the prefix taken as
   the whole line, give the frame its final value for good), how many frames of the line's
   time later the stream gave it.
"""

from __future__ import annotations

import gc
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_generator import FPS, synthetic_utterance  # noqa: E402

from diviseme.generator import generate  # noqa: E402
from diviseme.pipeline.settings import LivingHead, ShotSettings, Source  # noqa: E402
from diviseme.pipeline.shot import make_tracks  # noqa: E402
from diviseme.stream import Stream  # noqa: E402

CHUNKS = (1, 12, 125, 500, 1250)
CORPUS = Path(__file__).resolve().parents[2] / "shared" / "data" / "alignments" / "mfa" / \
    "acoustic_corpus.TextGrid"


def _settings(method: str, living: bool) -> ShotSettings:
    return ShotSettings(source=Source(kind="text"), method=method, fps=FPS,
                        living_head=LivingHead(enabled=living))


def _stream_time(utterance, method: str, size: int):
    stream = Stream(_settings(method, False))
    phones = list(utterance.phones)
    parts = []
    gc.collect()
    t0 = time.perf_counter()
    for i in range(0, len(phones), size):
        parts.append(stream.push_utterance_phones(phones[i:i + size], utterance.words).weights)
    parts.append(stream.end().weights)
    seconds = time.perf_counter() - t0
    return seconds, np.concatenate(parts)


def cost(minutes: float = 60) -> dict:
    hour = synthetic_utterance(minutes)
    print(f"synthetic speech: {minutes:g} min, {len(hour.phones)} phones, {FPS} fps")
    out = {}
    for method in ("diviseme", "cohen-massaro"):
        best = min(_timed(lambda m=method: generate(hour, method=m, fps=FPS)) for _ in range(3))
        offline = generate(hour, method=method, fps=FPS).weights
        key = method.replace("-", "_")
        out[key] = {"offline_s": round(best, 4)}
        for size in CHUNKS:
            seconds, weights = _stream_time(hour, method, size)
            assert weights.tobytes() == offline.tobytes(), "streamed frames differ from offline"
            ratio = seconds / best
            out[key][f"chunk_{size}"] = {"seconds": round(seconds, 3), "ratio": round(ratio, 2),
                                         "us_per_phone": round(1e6 * seconds / len(hour.phones), 1)}
            print(f"{method:<14} chunks of {size:>4} phones: {seconds:7.3f} s = x{ratio:6.2f} the "
                  f"offline {best:.3f} s ({1e6 * seconds / len(hour.phones):.0f} us a phone) "
                  f"{'meets' if ratio <= 2 else 'misses'} x2")
    return out


def _timed(fn) -> float:
    gc.collect()
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def latency() -> dict:
    from diviseme.readers import read_utterance

    if not CORPUS.is_file():
        print(f"latency: skipped, {CORPUS} not found")
        return {}
    u = read_utterance(CORPUS)
    phones = list(u.phones)
    step = 1.0 / FPS
    out = {}
    for method in ("diviseme", "cohen-massaro"):
        settings = _settings(method, True)
        final = make_tracks(settings, u).weights
        # determined[j]: the fewest phones whose offline tracks (as if the line ended there)
        # give frame j its final value, for that prefix and every longer one
        determined = np.ones(len(final), dtype=np.int64)
        for m in range(len(phones) - 1, 0, -1):
            prefix = make_tracks(settings, type(u)(tuple(phones[:m]), u.words)).weights
            n = min(len(prefix), len(final))
            bad = np.concatenate([~np.all(prefix[:n] == final[:n], axis=1),
                                  np.ones(len(final) - n, bool)])
            determined[bad] = np.maximum(determined[bad], m + 1)
        stream = Stream(settings)
        given = np.full(len(final), len(phones) + 1)  # len + 1: given by end()
        walls = []
        done = 0
        for k, p in enumerate(phones):
            t0 = time.perf_counter()
            got = stream.push_utterance_phones([p], u.words)
            walls.append(time.perf_counter() - t0)
            given[done:done + len(got)] = k + 1
            done += len(got)
        stream.end()
        known = np.array([0.0] + [p.end for p in phones] + [phones[-1].end])  # after m phones
        late = (known[given] - known[determined]) / step  # frames of the line's own time
        early = given <= len(phones)
        ahead = (known[given] - np.arange(len(final)) * step)[early]
        key = method.replace("-", "_")
        r = out[key] = {
            "beyond_lookahead_frames_p99": round(float(np.percentile(walls, 99)) / step, 4),
            "beyond_lookahead_frames_max": round(float(np.max(walls)) / step, 4),
            "push_ms_p99": round(1e3 * float(np.percentile(walls, 99)), 3),
            "frames": len(final),
            "frames_given_before_end": int(np.count_nonzero(early)),
            "lookahead_s_median": round(float(np.median(ahead)), 3),
            "lookahead_s_p95": round(float(np.percentile(ahead, 95)), 3),
            "lookahead_s_max": round(float(ahead.max()), 3),
            "later_than_oracle_frames_median": round(float(np.median(late)), 2),
            "later_than_oracle_frames_max": round(float(late.max()), 2),
        }
        print(f"{method:<14} beyond the look-ahead (a push's cost): p99 "
              f"{r['beyond_lookahead_frames_p99']:.3f} frames ({r['push_ms_p99']:.2f} ms), max "
              f"{r['beyond_lookahead_frames_max']:.3f} frames: "
              f"{'meets' if r['beyond_lookahead_frames_max'] <= 1 else 'misses'} <= 1 frame")
        print(f"{'':<14} look-ahead (phones received beyond a frame when it came): median "
              f"{r['lookahead_s_median']:.3f} s, p95 {r['lookahead_s_p95']:.3f} s, max "
              f"{r['lookahead_s_max']:.3f} s; {r['frames_given_before_end']} of {len(final)} "
              f"frames before the end")
        print(f"{'':<14} against an oracle that knows what comes next: median "
              f"{r['later_than_oracle_frames_median']:.1f}, max "
              f"{r['later_than_oracle_frames_max']:.1f} frames later")
    return out


def floor(minutes: float = 60) -> dict:
    """What a push costs before any frame is made, against the offline cost of a phone: the
    intake of the chunk's phones (the checks ``build`` makes offline, before ``generate``)
    and one di-viseme landmark pass over a short window (its numpy calls cost the same for
    2 phones as for 20). Their sum over the hour bounds the di-viseme ratio from below."""
    import timeit

    from diviseme.database import default_database
    from diviseme.methods import diviseme
    from diviseme.phonemes import PAUSE
    from diviseme.utterance import Utterance
    from diviseme.visemes import default_viseme_table

    hour = synthetic_utterance(minutes)
    phones, n = list(hour.phones), len(hour.phones)
    offline = min(_timed(lambda: generate(hour, method="diviseme", fps=FPS)) for _ in range(3))
    db, table = default_database(), default_viseme_table()
    window = Utterance(tuple(phones[100:120]))
    target = [p.symbol == PAUSE or table.is_target(p.symbol) for p in phones]
    pass_s = min(timeit.repeat(lambda: diviseme.landmarks(window, db, table, None, FPS),
                               number=200, repeat=3)) / 200
    out = {"offline_us_per_phone": round(1e6 * offline / n, 2),
           "landmark_pass_us": round(1e6 * pass_s, 1)}
    print(f"floor: offline {1e6 * offline / n:.2f} us a phone; one di-viseme landmark pass "
          f"over 20 phones {1e6 * pass_s:.0f} us")
    for size in CHUNKS:
        stream = Stream(_settings("diviseme", False))
        gc.collect()
        t0 = time.perf_counter()
        for i in range(0, n, size):
            stream._take_run(phones[i:i + size], hour.words)
        intake = time.perf_counter() - t0
        # a push makes a pass only when it brings a vowel or a pause (else no landmark
        # can have become final)
        pushes = sum(1 for i in range(0, n, size) if any(target[i:i + size]))
        bound = (intake + pushes * pass_s) / offline
        out[f"chunk_{size}"] = {"intake_us_per_phone": round(1e6 * intake / n, 2),
                                "ratio_at_least": round(bound, 1)}
        print(f"floor, chunks of {size:>4} phones: intake {1e6 * intake / n:.2f} us a phone, "
              f"+ {pushes} landmark passes: at least x{bound:.1f} the offline generator")
    return out


def main() -> dict:
    return {"cost": cost(), "floor": floor(), "latency": latency()}


if __name__ == "__main__":
    main()
