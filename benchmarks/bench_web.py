"""diviseme web on ten minutes of synthetic speech with the living head: seconds, file sizes, memory.

The generator benchmark's seeded speech, animated (emotion, blinks, brows, head motion) and
written as a shot over the bundled sample head, then a review site written for it with
``--silent`` (no sound): the GLB (the head and 14,400 frames of animation) and frames.json.
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the generator benchmark's speech

from bench_generator import synthetic_utterance  # noqa: E402

from diviseme.generator import generate  # noqa: E402
from diviseme.motion.combine import animate  # noqa: E402
from diviseme.usd.shot import write_shot  # noqa: E402
from diviseme.web.site import write_site  # noqa: E402

MINUTES = 10.0


def main() -> dict:
    tracks = animate(generate(synthetic_utterance(MINUTES)), emotion="happy:0.5", seed=0)
    with tempfile.TemporaryDirectory(prefix="bench-web-") as folder:
        shot = write_shot(tracks, Path(folder) / "shot" / "shot.usda").shot
        t0 = time.perf_counter()
        result = write_site(shot, Path(folder) / "site", silent=True)
        seconds = time.perf_counter() - t0
        frames_json = (Path(folder) / "site" / "frames.json").stat().st_size
    out = {
        "frames": result.frames,
        "site_seconds": round(seconds, 2),
        "site_ms_per_1000_frames": round(seconds / result.frames * 1e6, 1),
        "glb_mb": round(result.glb_bytes / 1e6, 2),
        "frames_json_mb": round(frames_json / 1e6, 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
    }
    for key, value in out.items():
        print(f"{key}: {value}")
    return out


if __name__ == "__main__":
    main()
