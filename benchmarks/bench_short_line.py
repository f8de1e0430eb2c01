"""A short line from process start to written shot: `sync` of 3 s, `say` of one sentence, `--help`,
and the cost a line of `diviseme batch` syncing 100 such lines (the way thousands are run).

The lines a game or a dubbing team has by the thousand are a few seconds long, so what
counts is the whole process: start-up, imports, the decoder, the head and the USD writing.
Each figure is the median of several runs of its own process after one warm-up run, with
wall time (what a user waits; it grows with the machine's load), CPU time (user + system,
much less sensitive to load) and peak resident memory.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from process_figures import diviseme, line, measure  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
AUDIO = REPO.parent / "shared" / "data" / "audio"
#: CMU ARCTIC a0009 (3.1 s, 16 kHz) and its words
ARCTIC_TEXT = "He turned sharply, and faced Gregson across the table."
SENTENCE = "The gold ring fits only a pierced ear."
RUNS = 7
BATCH_LINES = 100
BATCH_RUNS = 3


def merged(figures: list[dict]) -> dict:
    """One measurement of several single runs: medians, spreads and the load around them."""
    out = {"runs": len(figures)}
    for name in ("wall", "cpu"):
        values = [f[f"{name}_s"] for f in figures]
        out.update({f"{name}_s": statistics.median(values), f"{name}_min_s": min(values),
                    f"{name}_max_s": max(values)})
    peaks = [f["peak_mib"] for f in figures]
    out.update({"peak_mib": statistics.median(peaks), "peak_min_mib": min(peaks),
                "peak_max_mib": max(peaks), "load_min": min(f["load_min"] for f in figures),
                "load_max": max(f["load_max"] for f in figures)})
    return out


def sync_manifest(folder: Path, wav: Path, lines: int = BATCH_LINES) -> Path:
    """A batch manifest of ``lines`` rows, each the 3 s ARCTIC line and its transcript."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "line.txt").write_text(ARCTIC_TEXT + "\n")
    rows = ["id,audio,transcript"] + [f"line_{n:03d},{wav},line.txt" for n in range(lines)]
    manifest = folder / "manifest.csv"
    manifest.write_text("\n".join(rows) + "\n")
    return manifest


def main(runs: int = RUNS) -> dict:
    figures: dict[str, dict] = {}
    exe = diviseme()
    figures["help"] = measure([exe, "--help"], runs)
    print(line("diviseme --help", figures["help"]))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        figures["say"] = measure([exe, "say", SENTENCE, "-o", str(folder / "say" / "shot.usda"),
                                  "-q"], runs)
        print(line(f"say {SENTENCE!r}", figures["say"]))
        wav = AUDIO / "arctic_a0009.wav"
        if not wav.is_file():
            print(f"sync of a 3 s line: skipped ({wav} absent)")
            return figures
        figures["sync_3s"] = measure([exe, "sync", str(wav), "--transcript", ARCTIC_TEXT, "-o",
                                      str(folder / "sync" / "shot.usda"), "-q"], runs)
        print(line("sync of arctic_a0009 (3.1 s)", figures["sync_3s"], "<= 0.45 s wall"))
        manifest = sync_manifest(folder / "batch", wav)
        for jobs in (1, 2):
            # each run into a folder of its own: a batch skips the rows it built before
            f = merged([measure([exe, "batch", str(manifest), "-o",
                                 str(folder / "batch" / f"out-{jobs}-{n}"), "--jobs", str(jobs),
                                 "-q"], 1, warm=0) for n in range(BATCH_RUNS)])
            for key in ("wall_s", "wall_min_s", "wall_max_s", "cpu_s"):
                f[f"{key[:-2]}_per_line_s"] = f[key] / BATCH_LINES
            figures[f"batch_{BATCH_LINES}_jobs{jobs}"] = f
            print(line(f"batch sync of {BATCH_LINES} such lines, --jobs {jobs}", f)
                  + f"; a line: wall {f['wall_per_line_s']:.3f} s "
                    f"({f['wall_min_per_line_s']:.3f}-{f['wall_max_per_line_s']:.3f}), "
                    f"CPU {f['cpu_per_line_s']:.3f} s")
    return figures


if __name__ == "__main__":
    main()
