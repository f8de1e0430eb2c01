"""The real-lips evaluation: our lip aperture against a speaker's lip sensors (EMA), beside baselines.

For every recording under ../shared/data/ema (eval/ema_data.py finds and reads them) this
runs what ``diviseme sync`` runs: PocketSphinx alignment of the audio with its transcript,
the generator at 100 fps, the shot on the head; the shot is posed through UsdSkel and the
lip aperture (inner lip centres apart, as ``diviseme measure``) taken at every frame. Over
the speech (first to last labelled phone that is not a pause) it is compared with the
distance between the speaker's two lip coils on the same 100 fps grid: Pearson r at zero
lag, the lag within +-100 ms (10 ms steps) of the largest r, and for each bilabial of the
labels the time of our closure (our minimum within the phone +-50 ms) against the
speaker's minimum there. The same numbers are given for Cohen-Massaro posed the same way
and for the audio's loudness envelope alone (amplitude-driven jaw animation). It also
gives the speaker's lip-coil distance above her closed-lip reading at each labelled phone,
by class of the articulation table, and draws one picture per recording.

usage: python eval/real_lips.py [--out FOLDER] [--json OUT.json] [--head HEAD.usda] [--data FOLDER]
(`make eval` runs it as part of eval/articulation.py)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling modules, run from anywhere

import lip_curves as curves  # noqa: E402
from ema_data import PAUSE, Recording, Skip, find_recordings  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
DATA = REPO.parent / "shared" / "data" / "ema"
HERE = Path(__file__).resolve().parent
FPS = 100
MAX_LAG_MS = 100
CLOSURE_WINDOW_S = 0.05
BILABIALS = ("p", "b", "m")
METHODS = ("diviseme", "cohen-massaro")
CURVES = (*METHODS, "loudness")

__all__ = ["evaluate", "apply_targets", "print_tables", "compare"]


def _aperture(tracks, head: Path, shot: Path, size: int) -> np.ndarray:
    """Our lip aperture (mm) at each frame of the grid, posed through UsdSkel."""
    from diviseme.measure.mouth import measure_stage
    from diviseme.usd.shot import write_shot

    paths = write_shot(tracks, shot, head=head)
    m = measure_stage(paths.shot)
    out = np.full(size, np.nan)
    for f in m.frames:
        k = int(round(f.time * FPS))
        if 0 <= k < size:
            out[k] = f.aperture_mm
    if np.isnan(out).any():  # frames past the shot's end hold its last pose
        good = np.flatnonzero(~np.isnan(out))
        out = np.interp(np.arange(size), good, out[good])
    return out


def compare(curve: np.ndarray, speaker: np.ndarray, grid: np.ndarray, rec: Recording,
            tolerance: float = curves.MINIMUM_TOLERANCE_MM) -> dict:
    """r at zero lag and at the best lag, and each bilabial's closure against the speaker's."""
    first, last = curves.speech_frames(*rec.speech, FPS)
    rs = curves.lagged_r(curve, speaker, first, last, MAX_LAG_MS * FPS // 1000)
    lag, r_best = curves.best_lag(rs)
    closures = []
    for p in rec.phones:
        if p.symbol not in BILABIALS:
            continue
        lo, hi = p.start - CLOSURE_WINDOW_S, p.end + CLOSURE_WINDOW_S
        ours = curves.minimum_time(curve, grid, lo, hi, tolerance)
        theirs = curves.minimum_time(speaker, grid, lo, hi)
        closures.append({"label": p.label, "start": p.start, "end": p.end,
                         "ours_s": ours, "speaker_s": theirs,
                         "diff_ms": None if ours is None or theirs is None
                         else round(1000 * (ours - theirs), 1)})
    return {"r": round(rs[0], 4), "lag_ms": lag * 1000 // FPS, "r_at_lag": round(r_best, 4),
            "r_by_lag_ms": {str(k * 1000 // FPS): round(v, 4) for k, v in rs.items()},
            "closures": closures}


def _classes(rec: Recording, speaker: np.ndarray, ours: np.ndarray, grid: np.ndarray,
             closed: float) -> list[dict]:
    """The speaker's lip-coil distance above her closed reading at each labelled phone, by
    class of the articulation table (stress is not labelled, so every class is taken
    whatever its 'when'); phones of no class are grouped by phoneme."""
    from diviseme.articulation import default_articulation

    table = default_articulation()
    groups: dict[tuple[str, tuple], dict] = {}
    for p in rec.phones:
        if p.symbol == PAUSE:
            continue
        owners = [c for c in table.classes if p.symbol in c.phonemes] or [None]
        for c in owners:
            at = p.start + (c.at if c is not None else 0.5) * (p.end - p.start)
            key = (c.name, c.phonemes) if c is not None else (f"({p.symbol})", (p.symbol,))
            g = groups.setdefault(key, {"speaker": [], "ours": [], "labels": set(),
                                        "range": c.ranges.get("aperture_mm") if c else None})
            g["speaker"].append(float(np.interp(at, grid, speaker)) - closed)
            g["ours"].append(float(np.interp(at, grid, ours)))
            g["labels"].add(p.label)
    rows = []
    for (name, phonemes), g in groups.items():
        s = np.array(g["speaker"])
        rows.append({"class": name, "phonemes": list(phonemes), "labels": sorted(g["labels"]),
                     "phones": len(s), "min_mm": round(float(s.min()), 2),
                     "median_mm": round(float(np.median(s)), 2),
                     "max_mm": round(float(s.max()), 2),
                     "ours_median_mm": round(float(np.median(g["ours"])), 2),
                     "table_aperture": g["range"].describe() if g["range"] else None})
    return sorted(rows, key=lambda r: (r["class"].startswith("("), r["class"]))


def _one(rec: Recording, head: Path, work: Path, plots: Path | None) -> dict:
    from diviseme.errors import DivisemeError
    from diviseme.generator import generate
    from diviseme.speech.alignment import align
    from diviseme.speech.audio import read_audio

    try:
        audio = read_audio(rec.audio)
        result = align(audio, rec.transcript, source=str(rec.audio))
    except DivisemeError as exc:  # unreadable audio, or audio that will not align: bad input
        raise Skip(str(exc).splitlines()[0]) from None
    grid = curves.frame_grid(audio.duration, FPS)
    speaker = curves.resample(rec.times, rec.lip_mm, grid, FPS)
    covered = (grid >= rec.times[0]) & (grid <= rec.times[-1])
    closed = float(speaker[covered].min())
    found = {}
    for method in METHODS:
        tracks = generate(result.utterance, fps=FPS, method=method)
        found[method] = _aperture(tracks, head, work / f"{rec.name}-{method}.usda", len(grid))
    found["loudness"] = curves.loudness_db(audio.mono().samples, audio.rate, grid)
    entry = {"name": rec.name, "corpus": rec.corpus, "ema": str(rec.ema),
             "transcript": rec.transcript,
             "speech_s": list(rec.speech), "fps": FPS, "closed_mm": round(closed, 2),
             "alignment_confidence": round(result.confidence, 3),
             "bilabials": sum(p.symbol in BILABIALS for p in rec.phones),
             "curves": {}, "loudness_unit": "dBFS"}
    for name in CURVES:
        tolerance = curves.MINIMUM_TOLERANCE_MM if name in METHODS else 0.1  # dB for loudness
        entry["curves"][name] = compare(found[name], speaker, grid, rec, tolerance)
    entry["classes"] = _classes(rec, speaker, found["diviseme"], grid, closed)
    first, last = curves.speech_frames(*rec.speech, FPS)
    span = slice(max(first - MAX_LAG_MS * FPS // 1000, 0), last + MAX_LAG_MS * FPS // 1000 + 1)
    entry["series"] = {"time_s": [round(float(t), 3) for t in grid[span]],
                       "speaker_mm": [round(float(v), 3) for v in speaker[span]],
                       **{f"{k}": [round(float(v), 3) for v in found[k][span]] for k in CURVES}}
    if plots is not None:
        from real_lips_plot import draw

        entry["plot"] = str(draw(entry, rec, plots / f"real-lips-{rec.name}.png"))
    return entry


def evaluate(head_path: str | Path, work_dir: str | Path, *, data: str | Path | None = None,
             plots: str | Path | None = None) -> dict:
    """Every recording under ``data`` evaluated on the head at ``head_path``: a dict with
    'recordings' (per recording: 'curves' -> method -> r, lag_ms, r_at_lag, closures;
    'classes'; 'series'; 'plot' when ``plots`` names a folder) and 'skipped' (name, why).
    ``data`` defaults to ../shared/data/ema. A recording whose audio will not align is
    skipped; any later failure (the head, the generator) is raised. Shots are written in ``work_dir``; targets are applied by :func:`apply_targets`."""
    import diviseme  # noqa: F401  (registers the schema)

    work, data = Path(work_dir), Path(data if data is not None else DATA)
    work.mkdir(parents=True, exist_ok=True)
    recordings, skipped = find_recordings(data)
    report = {"data": str(data), "fps": FPS, "max_lag_ms": MAX_LAG_MS,
              "recordings": [], "skipped": skipped}
    for rec in recordings:
        try:
            report["recordings"].append(
                _one(rec, Path(head_path), work, Path(plots) if plots is not None else None))
        except Skip as why:  # a failure past the alignment is the evaluation's own: raised
            report["skipped"].append({"name": rec.key, "why": str(why)})
    return report


def _targets() -> dict:
    return json.loads((HERE / "targets.json").read_text(encoding="utf-8"))["real_lips"]


def apply_targets(report: dict) -> bool:
    """Judge the di-viseme row of each recording; the baselines are shown, not judged."""
    t = _targets()
    ok = True
    for entry in report["recordings"]:
        row = entry["curves"][t["method"]]
        r = row["r"] if t["r_at"] == "zero lag" else row["r_at_lag"]
        missed = []
        if not r >= t["r_min"]:
            missed.append(f"r {r:.2f} < {t['r_min']}")
        if abs(row["lag_ms"]) > t["lag_max_ms"]:
            missed.append(f"lag {row['lag_ms']:+d} ms outside +-{t['lag_max_ms']} ms")
        late = [c for c in row["closures"]
                if c["diff_ms"] is None or abs(c["diff_ms"]) > t["closure_max_ms"]]
        if late:
            missed.append(f"{len(late)} of {len(row['closures'])} closures more than "
                          f"{t['closure_max_ms']} ms from the speaker's")
        entry["target"] = {k: t[k] for k in ("method", "r_at", "r_min", "lag_max_ms",
                                             "closure_max_ms")}
        entry["missed"] = missed
        entry["ok"] = not missed
        ok &= entry["ok"]
    report["met"] = ok
    return ok


def _closures(row: dict) -> str:
    if not row["closures"]:
        return "no bilabial"
    return " ".join("?" if c["diff_ms"] is None else f"{c['diff_ms']:+.0f}" for c in row["closures"])


def _verdict(entry: dict) -> str:
    t = entry["target"]
    met = "MISSED: " + "; ".join(entry["missed"]) if entry["missed"] else "met"
    return f"{met} (r >= {t['r_min']} at {t['r_at']}, lag within +-{t['lag_max_ms']} ms)"


def print_tables(report: dict, out=None) -> None:
    out = out or sys.stdout
    print(f"real lips: lip opening against the speaker's lip sensors over the speech at "
          f"{report['fps']} fps: r at zero lag, the lag of the largest r within "
          f"+-{report['max_lag_ms']} ms and r there, each bilabial's closure minus the "
          "speaker's (ms); di-viseme is judged, the others are shown beside it:", file=out)
    print(f"  {'recording':<22} {'curve':<14} {'r':>6} {'lag ms':>7} {'r there':>8}  "
          f"{'closures':<12} target", file=out)
    outside = False
    for e in report["recordings"]:
        t = e.get("target", {})
        for name, row in e["curves"].items():
            flag = "*" if abs(row["lag_ms"]) > t.get("lag_max_ms", 30) else " "
            outside |= flag == "*"
            verdict = _verdict(e) if t and name == t["method"] else ""
            print(f"  {e['corpus'] + '/' + e['name']:<22} {name:<14} {row['r']:>6.2f} "
                  f"{row['lag_ms']:>+6d}{flag} {row['r_at_lag']:>8.2f}  {_closures(row):<12} "
                  f"{verdict}", file=out)
    if outside:
        print("  * the best lag is outside +-30 ms", file=out)
    for s in report["skipped"]:
        print(f"  {s['name']:<22} skipped: {s['why']}", file=out)
    for e in report["recordings"]:
        print(f"\nthe speaker's lip-coil distance above her closed reading ({e['closed_mm']:.1f} "
              f"mm) at each labelled phone of {e['corpus']}/{e['name']}, by articulation class "
              "(mm), and our aperture there:", file=out)
        print(f"  {'class':<16} {'labels':<14} {'n':>3} {'min':>6} {'median':>7} {'max':>6}  "
              f"{'ours':>6}  table aperture", file=out)
        for c in e["classes"]:
            print(f"  {c['class']:<16} {' '.join(c['labels']):<14} {c['phones']:>3} "
                  f"{c['min_mm']:>6.1f} {c['median_mm']:>7.1f} {c['max_mm']:>6.1f}  "
                  f"{c['ours_median_mm']:>6.1f}  {c['table_aperture'] or ''}", file=out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="eval/real_lips.py", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(REPO / "out" / "eval"), metavar="FOLDER",
                        help="where the pictures go (default out/eval)")
    parser.add_argument("--json", default=None, metavar="OUT.json")
    parser.add_argument("--head", default=str(REPO / "sample_stages" / "head" / "head.usdc"))
    parser.add_argument("--data", default=str(DATA), metavar="FOLDER",
                        help="the folder of corpora (default ../shared/data/ema)")
    args = parser.parse_args(argv)
    from diviseme.atomic import write_text

    with tempfile.TemporaryDirectory(prefix="diviseme-real-lips-") as work:
        report = evaluate(args.head, work, data=args.data, plots=args.out)
    ok = apply_targets(report)
    print_tables(report)
    if args.json:
        write_text(args.json, json.dumps(report, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
