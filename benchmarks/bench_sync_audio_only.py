"""`diviseme sync` without a transcript: the Harvard recording on one core, time and peak memory."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
AUDIO = REPO.parent / "shared" / "data" / "audio" / "harvard-sentences-list30.16k.wav"
TARGET_REALTIME = 0.15
TARGET_PEAK_MB = 300.0


def _one_core() -> None:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def run_once(out: Path) -> tuple[float, float, float]:
    """(wall seconds, CPU seconds, peak RSS in MB) of one process, start to written shot,
    pinned to one core."""
    exe = Path(sys.executable).with_name("diviseme")
    start = time.perf_counter()
    child = subprocess.Popen([str(exe), "sync", str(AUDIO), "-o", str(out), "-q"],
                             preexec_fn=_one_core)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise RuntimeError(f"diviseme sync exited {child.returncode}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main() -> dict:
    if not AUDIO.is_file():
        print(f"sync audio-only: skipped ({AUDIO} absent)")
        return {}
    from diviseme.speech.audio import read_audio

    seconds = read_audio(AUDIO).duration
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(3):
            runs.append(run_once(Path(tmp) / f"shot-{n}" / "shot.usda"))
    wall, cpu, peak = (sorted(r[i] for r in runs)[1] for i in range(3))
    load = os.getloadavg()[0]
    print(f"sync without a transcript, Harvard list 30 ({seconds:.1f} s), one core: "
          f"{wall:.2f} s wall = {wall / seconds:.3f} x real time, {cpu:.2f} s CPU = "
          f"{cpu / seconds:.3f} x (target <= {TARGET_REALTIME} x); peak RSS {peak:.0f} MB "
          f"(target <= {TARGET_PEAK_MB:.0f} MB); load average {load:.1f}")
    return {"audio_s": seconds, "wall_s": wall, "cpu_s": cpu, "realtime_ratio": wall / seconds,
            "cpu_realtime_ratio": cpu / seconds, "peak_mb": peak, "load_average": load}


if __name__ == "__main__":
    main()
