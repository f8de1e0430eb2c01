"""The articulation evaluation (make eval): real and synthetic speech, synced, posed, judged.

For every shared recording with a reference alignment (../shared/data: CMU ARCTIC a0009 with
its HTS labels, Harvard list 30 with Gentle's alignment; the MFA TextGrids have no audio and
are listed as skipped) this runs what ``diviseme sync`` runs: PocketSphinx alignment of the
audio with its transcript, the generator at 24 fps, the shot on the sample head. It compares
the aligned phone boundaries with the reference (share within 20 and 50 ms), poses the face
through UsdSkel at the frame nearest each reference phone's centre and judges it against the
articulation table (data/articulation.json): bilabials closed, f/v on the teeth, rounding,
open vowels and the rest. The same judgement runs on synthetic speech (eSpeak NG, as
``diviseme say``) of the Harvard sentences and of sentences dense in consonant clusters, at 24
and 30 fps, at eSpeak's own phone centres. Last come the real lips (eval/real_lips.py): our
lip aperture against speakers' lip sensors (../shared/data/ema), one picture each beside the
JSON.

Each row has a target (eval/targets.json); the table is printed, written as JSON, and the
exit status is 1 when a row misses its target.

usage: python eval/articulation.py [--json OUT.json] [--head HEAD.usda]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import real_lips  # eval/real_lips.py, beside this script

REPO = Path(__file__).resolve().parent.parent
DATA = REPO.parent / "shared" / "data"
HERE = Path(__file__).resolve().parent

RECORDINGS = [
    {"name": "arctic_a0009", "audio": "audio/arctic_a0009.wav",
     "reference": "alignments/hts/arctic_a0009_phone.lab", "aligner": "HTS labels",
     "text": "He turned sharply, and faced Gregson across the table."},
    {"name": "harvard-list30", "audio": "audio/harvard-sentences-list30.16k.wav",
     "reference": "alignments/gentle/forced-harvard-sentences-list30.json", "aligner": "Gentle",
     "text_file": "audio/harvard-sentences-list30.txt"},
]
NO_AUDIO = ["alignments/mfa/acoustic_corpus.TextGrid", "alignments/mfa/mfa_michael.TextGrid"]
CLUSTERS = ("The platform appointment was complete. Stop the camp bus from improving. "
            "Examples of hamburgers tempt me. Five frogs sat on the van, and the lamp blew out.")
FPS_REAL = (24,)
FPS_SYNTHETIC = (24, 30)


def _reference_phones(path: Path, aligned):
    """The reference phones to judge: those whose centre falls in an aligned phone of the
    same symbol (with that phone's stress; the references have none). Where the two differ
    (another pronunciation, "was" as /wO:z/ against /wVz/, or another boundary) the shot
    cannot be asked to show the reference's phoneme; those are counted, not judged."""
    from diviseme.measure.check import Phone
    from diviseme.phonemes import PAUSE
    from diviseme.readers import read_utterance

    reference = read_utterance(path)
    ours = aligned.phones
    starts = [q.start for q in ours]
    import bisect

    out, differ = [], 0
    for p in reference.phones:
        if p.symbol == PAUSE:
            continue
        k = bisect.bisect_right(starts, p.mid) - 1
        q = ours[k] if 0 <= k < len(ours) and p.mid < ours[k].end else None
        if q is None or q.symbol != p.symbol:
            differ += 1
            continue
        out.append(Phone(p.symbol, p.start, p.end, p.stress if p.stress is not None else q.stress))
    return reference, out, differ


def _boundaries(reference, result) -> dict:
    from diviseme.phonemes import PAUSE
    from diviseme.speech.scoring import boundary_agreement

    ref = [(p.symbol, p.start, p.end) for p in reference.phones if p.symbol != PAUSE]
    hyp = [(p.symbol, p.start, p.end) for p in result.utterance.phones if p.symbol != PAUSE]
    out = {}
    for ms in (20, 50):
        a = boundary_agreement(ref, hyp, ms / 1000)
        out[f"within_{ms}ms"] = {"hits": a.hits, "boundaries": a.boundaries,
                                 "share": round(a.share, 4)}
    out["median_error_ms"] = round(1000 * a.median_error, 1)
    return out


def _segmentation(reference, result) -> dict:
    """Reference boundaries with any recognised boundary within 50 ms, whatever the labels:
    the boundary share pairs phones by label, so a wrong label loses boundaries that were
    found. A diagnostic beside the boundary share, not judged."""
    from diviseme.phonemes import PAUSE

    ours = sorted({t for p in result.utterance.phones if p.symbol != PAUSE
                   for t in (p.start, p.end)})
    theirs = sorted({round(t, 4) for p in reference.phones if p.symbol != PAUSE
                     for t in (p.start, p.end)})
    import bisect

    def near(t):
        k = bisect.bisect_left(ours, t)
        return min((abs(ours[i] - t) for i in (k - 1, k) if 0 <= i < len(ours)),
                   default=float("inf")) <= 0.05 + 1e-9

    hits = sum(near(t) for t in theirs)
    return {"hits": hits, "boundaries": len(theirs),
            "share": round(hits / max(len(theirs), 1), 4)}


def _judge(tracks, phones, head: Path, folder: Path):
    from diviseme.measure.check import judge
    from diviseme.measure.mouth import measure_stage
    from diviseme.usd.shot import write_shot

    shot = write_shot(tracks, folder / "shot.usda", head=head).shot
    fps = float(tracks.fps)
    frames = sorted({tracks.start_frame + math.floor(0.5 * (p.start + p.end) * fps + 0.5)
                     for p in phones} | {tracks.start_frame})
    frames = [f for f in frames if f <= tracks.end_frame]
    m = measure_stage(shot, frames=frames)
    return judge(m, phones=phones, table=None)


def _closed_at(tracks, phones, head: Path, folder: Path) -> dict:
    """How many of ``phones`` show the mouth closed (the bilabial aperture range) at the
    frame nearest their centre: every phone is judged as if it were /p/."""
    from diviseme.measure.check import Phone

    as_p = [Phone("p", p.start, p.end, 1) for p in phones]
    judged = [j for j in _judge(tracks, as_p, head, folder)
              if j.class_name == "bilabial" and j.rule == "range"]
    return {"judged": len(judged), "closed": sum(j.ok for j in judged)}


def _other_consonants(reference):
    """The reference's consonants made away from the lips: not /p b m/, nor the
    labiodentals /f v/, whose lower lip rightly nears the teeth."""
    from diviseme.phonemes import default_phoneme_set

    kinds = default_phoneme_set()
    return [p for p in reference.phones if p.symbol in kinds
            and kinds.kind(p.symbol) == "consonant" and p.symbol not in ("p", "b", "m", "f", "v")]


def _rows(source: str, fps, judged) -> list[dict]:
    groups = defaultdict(list)
    for j in judged:  # a relation with the neighbours is a row of its own
        groups[(j.class_name, j.quantity if j.rule == "range" else f"{j.quantity} {j.rule}")
               ].append(j)
    rows = []
    for (cls, quantity), items in sorted(groups.items()):
        misses = [j for j in items if not j.ok]
        rows.append({"source": source, "fps": fps, "class": cls, "quantity": quantity,
                     "range": items[0].range.describe() if items[0].rule == "range"
                     else items[0].rule, "judged": len(items),
                     "met": len(items) - len(misses),
                     "misses": [j.to_dict() for j in misses]})
    return rows


def evaluate(head: Path, work: Path) -> dict:
    from diviseme.generator import generate
    from diviseme.measure.check import Phone, weak_stress
    from diviseme.phonemes import PAUSE
    from diviseme.speech.alignment import align
    from diviseme.speech.audio import read_audio
    from diviseme.speech.synthesis import speak

    report = {"recordings": [], "rows": [], "skipped": []}
    for rec in RECORDINGS:
        audio_path, ref_path = DATA / rec["audio"], DATA / rec["reference"]
        if not audio_path.is_file() or not ref_path.is_file():
            report["skipped"].append({"name": rec["name"], "why": "not in ../shared/data"})
            continue
        text = rec.get("text") or (DATA / rec["text_file"]).read_text(encoding="utf-8")
        t0 = time.perf_counter()
        result = align(read_audio(audio_path), text, source=str(audio_path))
        reference, phones, differ = _reference_phones(ref_path, result.utterance)
        entry = {"name": rec["name"], "reference": rec["aligner"],
                 "boundaries": _boundaries(reference, result),
                 "confidence": round(result.confidence, 3),
                 "phones_judged": len(phones), "phones_differing": differ,
                 "false_closures": {}}
        for fps in FPS_REAL:
            tracks = generate(result.utterance, fps=fps)
            folder = work / f"{rec['name']}-{fps}"
            report["rows"] += _rows(rec["name"], fps, _judge(tracks, phones, head, folder))
            entry["false_closures"][str(fps)] = _closed_at(
                tracks, _other_consonants(reference), head, work / f"{rec['name']}-false-{fps}")
        entry["seconds"] = round(time.perf_counter() - t0, 2)
        report["recordings"].append(entry)
    for path in NO_AUDIO:
        report["skipped"].append({"name": Path(path).name, "why": "no audio to sync"})
    report["audio_only"] = [audio_only(rec, head, work) for rec in RECORDINGS
                            if (DATA / rec["audio"]).is_file() and (DATA / rec["reference"]).is_file()]
    harvard_text = DATA / "audio" / "harvard-sentences-list30.txt"
    texts = {"say-clusters": CLUSTERS}
    if harvard_text.is_file():
        texts["say-harvard-list30"] = harvard_text.read_text(encoding="utf-8")
    for name, text in texts.items():
        utterance = speak(" ".join(text.split())).utterance
        words = utterance.words
        phones = [Phone(p.symbol, p.start, p.end,
                        weak_stress(p.stress, words[p.word] if p.word is not None else None))
                  for p in utterance.phones if p.symbol != PAUSE]
        for fps in FPS_SYNTHETIC:
            tracks = generate(utterance, fps=fps)
            report["rows"] += _rows(name, fps, _judge(tracks, phones, head, work / f"{name}-{fps}"))
    return report


def audio_only(rec: dict, head: Path, work: Path) -> dict:
    """``sync`` without the transcript: the recognised phones' boundaries against the
    reference, and the mouth at the frame nearest every reference bilabial's centre (all of
    them, whatever the recogniser heard there) judged closed or not."""
    from diviseme.generator import generate
    from diviseme.measure.check import Phone
    from diviseme.readers import read_utterance
    from diviseme.speech.audio import read_audio
    from diviseme.speech.recognition import recognise

    t0 = time.perf_counter()
    result = recognise(read_audio(DATA / rec["audio"]), source=str(DATA / rec["audio"]))
    reference = read_utterance(DATA / rec["reference"])
    bilabials = [Phone(p.symbol, p.start, p.end, 1) for p in reference.phones
                 if p.symbol in ("p", "b", "m")]
    entry = {"name": rec["name"], "reference": rec["aligner"],
             "boundaries": _boundaries(reference, result),
             "segmentation_within_50ms": _segmentation(reference, result),
             "confidence": round(result.confidence, 3), "bilabials": {},
             "false_closures": {}}
    for fps in FPS_REAL:
        tracks = generate(result.utterance, fps=fps)
        judged = [j for j in _judge(tracks, bilabials, head, work / f"{rec['name']}-audio-{fps}")
                  if j.class_name == "bilabial" and j.rule == "range"]
        entry["bilabials"][str(fps)] = {"judged": len(judged),
                                        "closed": sum(j.ok for j in judged)}
        entry["false_closures"][str(fps)] = _closed_at(
            tracks, _other_consonants(reference), head, work / f"{rec['name']}-audio-false-{fps}")
    entry["seconds"] = round(time.perf_counter() - t0, 2)
    return entry


def _targets() -> dict:
    return json.loads((HERE / "targets.json").read_text(encoding="utf-8"))


def apply_targets(report: dict) -> bool:
    targets = _targets()
    recorded = {r["name"] for r in report["recordings"]}
    ok = True
    for row in report["rows"]:
        kind = targets["recorded" if row["source"] in recorded else "synthetic"]
        target = kind.get(row["class"], kind["default"])
        row["share"] = round(row["met"] / row["judged"], 4) if row["judged"] else 1.0
        row["target"] = target
        row["ok"] = row["share"] >= target
        ok &= row["ok"]
    aim = targets["audio_only"]
    for entry in report.get("audio_only", []):
        if entry["name"] not in aim["recordings"]:
            continue
        closed = [b["closed"] / b["judged"] for b in entry["bilabials"].values() if b["judged"]]
        entry["ok"] = (min(closed, default=0.0) >= aim["bilabial_closed"] and
                       entry["boundaries"]["within_50ms"]["share"] >= aim["within_50ms"])
        ok &= entry["ok"]
    return ok


def _count(c: dict) -> str:
    if not c:
        return "-"
    return f"{c['closed']}/{c['judged']} ({100 * c['closed'] / max(c['judged'], 1):.0f} %)"


def print_table(report: dict, out=sys.stdout) -> None:
    print("boundaries against the reference (phones, silences left out):", file=out)
    for rec in report["recordings"]:
        b = rec["boundaries"]
        print(f"  {rec['name']:<16} vs {rec['reference']:<11} within 20 ms "
              f"{b['within_20ms']['hits']:>3}/{b['within_20ms']['boundaries']:<3} "
              f"({100 * b['within_20ms']['share']:.1f} %), within 50 ms "
              f"{b['within_50ms']['hits']:>3}/{b['within_50ms']['boundaries']:<3} "
              f"({100 * b['within_50ms']['share']:.1f} %), median {b['median_error_ms']:.0f} ms",
              file=out)
        print(f"  {'':<16} {rec['phones_judged']} reference phones judged, "
              f"{rec['phones_differing']} not (the aligned phone at their centre is another)",
              file=out)
    for s in report["skipped"]:
        print(f"  {s['name']:<16} skipped: {s['why']}", file=out)
    transcript = {r["name"]: r for r in report["recordings"]}
    aim = _targets()["audio_only"]
    print("\nwithout the transcript (sync AUDIO alone: phones recognised) beside the "
          "transcript; bilabials: mouth closed at the reference's bilabial centres, all of them:",
          file=out)
    for entry in report.get("audio_only", []):
        for fps, b in entry["bilabials"].items():
            with_text = [r for r in report["rows"] if r["source"] == entry["name"]
                         and str(r["fps"]) == fps and r["class"] == "bilabial"
                         and " " not in r["quantity"]]
            text = (f"{with_text[0]['met']}/{with_text[0]['judged']}" if with_text else "-")
            w50 = entry["boundaries"]["within_50ms"]
            t50 = transcript.get(entry["name"], {}).get("boundaries", {}).get("within_50ms", {})
            judged = entry["name"] in aim["recordings"]
            fa = entry.get("false_closures", {}).get(fps, {})
            ft = transcript.get(entry["name"], {}).get("false_closures", {}).get(fps, {})
            print(f"  {entry['name']:<16} {fps} fps  audio only: bilabials closed "
                  f"{b['closed']}/{b['judged']} ({100 * b['closed'] / max(b['judged'], 1):.0f} %), "
                  f"false closures {_count(fa)}, "
                  f"boundaries within 50 ms {w50['hits']}/{w50['boundaries']} "
                  f"({100 * w50['hits'] / max(w50['boundaries'], 1):.1f} %), confidence {entry['confidence']:.2f}"
                  + (f"  |  target {100 * aim['bilabial_closed']:.0f} % / "
                     f"{100 * aim['within_50ms']:.0f} % {'' if entry.get('ok') else 'MISSED'}"
                     if judged else ""), file=out)
            print(f"  {'':<16} {'':>6}  with the transcript: bilabials {text}, false closures "
                  f"{_count(ft)}, boundaries {100 * t50.get('share', float('nan')):.1f} %",
                  file=out)
    for entry in report.get("audio_only", []):
        seg = entry.get("segmentation_within_50ms")
        if seg:
            print(f"  {entry['name']:<16} audio only, whatever the labels: {seg['hits']}/"
                  f"{seg['boundaries']} ({100 * seg['share']:.1f} %) of the reference's "
                  "boundaries have a recognised boundary within 50 ms (diagnostic)", file=out)
    print("  false closures: the mouth closed (aperture within the bilabial range) at the centre "
          "of a reference consonant other than p b m f v", file=out)
    print(f"  tuned on: {aim['tuned_on']}", file=out)
    print(f"  Rhubarb Lip Sync (published, comparable speech): {aim['rhubarb']}", file=out)
    print("\narticulation at the frame nearest each phone centre (reference phones for "
          "recordings, eSpeak NG's for say):", file=out)
    print(f"  {'source':<20} {'fps':>3} {'class':<15} {'quantity':<14} {'range':<9} "
          f"{'met':>9} {'share':>7} {'target':>6}", file=out)
    for r in report["rows"]:
        print(f"  {r['source']:<20} {r['fps']:>3} {r['class']:<15} {r['quantity']:<14} "
              f"{r['range']:<9} {r['met']:>4}/{r['judged']:<4} {100 * r['share']:>6.1f}% "
              f"{100 * r['target']:>5.0f}% {'' if r['ok'] else 'MISSED'}", file=out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="eval/articulation.py", description=__doc__.split("\n")[0])
    parser.add_argument("--json", default=str(REPO / "out" / "eval" / "eval.json"), metavar="OUT")
    parser.add_argument("--head", default=str(REPO / "sample_stages" / "head" / "head.usdc"))
    args = parser.parse_args(argv)
    import diviseme  # noqa: F401  (registers the schema)
    from diviseme.atomic import write_text

    head = Path(args.head)
    if not head.is_file():
        print(f"eval: no head at {head}; build it with diviseme head -o {head}", file=sys.stderr)
        return 1
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="diviseme-eval-") as work:
        report = evaluate(head, Path(work))
        lips = real_lips.evaluate(head, Path(work) / "real-lips", plots=Path(args.json).parent)
    ok = apply_targets(report)
    ok &= real_lips.apply_targets(lips)
    report["real_lips"] = lips
    report["seconds"] = round(time.perf_counter() - started, 1)
    report["met"] = ok
    print_table(report)
    print()
    real_lips.print_tables(lips)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    write_text(args.json, json.dumps(report, indent=1) + "\n")
    print(f"\n{'every row met its target' if ok else 'some rows MISSED their target'}; "
          f"{report['seconds']:.0f} s; wrote {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
