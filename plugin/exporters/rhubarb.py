"""Rhubarb Lip Sync's mouth cues (A-H, X): its TSV (``start<TAB>shape``) and its JSON.

The cues are the line's phonemes through data/exports/rhubarb.json, neighbours of one
shape merged, the last cue X at the end, as Rhubarb itself writes them, so the plug-ins
that read Rhubarb's output (Spine, Moho, After Effects, Godot, Unity) play diviseme lines.
"""

from __future__ import annotations

import csv
import io
import json

from .viseme_runs import runs, viseme_table

NAME = "rhubarb"


def cues(tracks) -> list[dict]:
    """Rhubarb's ``mouthCues``: start and end in seconds (two decimals, as Rhubarb) and value."""
    _, table = viseme_table("rhubarb")
    out = [{"start": round(a, 2), "end": round(b, 2), "value": s} for a, b, s in runs(tracks, table)]
    if out and out[0]["start"] > 0:
        out.insert(0, {"start": 0.0, "end": out[0]["start"], "value": "X"})
    return [c for c in out if c["end"] > c["start"]]


def to_text(tracks) -> str:
    """Rhubarb's TSV: one ``start<TAB>shape`` line a cue, then the end as an X cue."""
    found = cues(tracks)
    rows = [(f"{c['start']:.2f}", c["value"]) for c in found]
    if found and found[-1]["value"] != "X":
        rows.append((f"{found[-1]['end']:.2f}", "X"))
    buf = io.StringIO()
    csv.writer(buf, delimiter="\t", lineterminator="\n").writerows(rows)
    return buf.getvalue()


def to_json(tracks) -> str:
    """Rhubarb's JSON: ``metadata`` (soundFile, duration) and ``mouthCues``."""
    meta = tracks.utterance.meta if tracks.utterance is not None else {}
    found = cues(tracks)
    doc = {"metadata": {"soundFile": str(meta.get("audio", "")),
                        "duration": round(found[-1]["end"], 2) if found else 0.0},
           "mouthCues": found}
    return json.dumps(doc, indent=2) + "\n"
