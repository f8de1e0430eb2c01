"""The audio-only rows of make eval: false closures' consonants and the label-free boundary share."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "eval"))

import articulation  # noqa: E402

from diviseme.utterance import Phone, build  # noqa: E402


def _utterance(timed):
    return build([Phone(s, a, b) for s, a, b in timed])


REFERENCE = _utterance([("_", 0.0, 0.1), ("m", 0.1, 0.2), ("{", 0.2, 0.35), ("n", 0.35, 0.45),
                        ("f", 0.45, 0.55), ("t", 0.55, 0.62), ("s", 0.62, 0.75), ("_", 0.75, 0.9)])


def test_false_closures_are_judged_at_consonants_away_from_the_lips():
    assert [p.symbol for p in articulation._other_consonants(REFERENCE)] == ["n", "t", "s"]


def test_the_label_free_share_counts_boundaries_found_under_other_labels():
    # every label wrong, every boundary within 30 ms: the label-paired share would lose them
    heard = _utterance([("_", 0.0, 0.12), ("n", 0.12, 0.22), ("e", 0.22, 0.33), ("m", 0.33, 0.47),
                        ("v", 0.47, 0.53), ("k", 0.53, 0.6), ("z", 0.6, 0.78), ("_", 0.78, 0.9)])
    share = articulation._segmentation(REFERENCE, SimpleNamespace(utterance=heard))
    assert share == {"hits": 7, "boundaries": 7, "share": 1.0}
    late = _utterance([("_", 0.0, 0.26), ("m", 0.26, 0.9)])  # one long phone, 60 ms and more off
    share = articulation._segmentation(REFERENCE, SimpleNamespace(utterance=late))
    assert share == {"hits": 0, "boundaries": 7, "share": 0.0}
