"""Contacts on the sample head, posed by UsdSkel at 24 fps: bilabials closed in every context."""

from __future__ import annotations

import math

import pytest

from diviseme.articulation import load_articulation
from diviseme.generator import generate
from diviseme.measure.mouth import measure_stage
from diviseme.usd.shot import write_shot
from diviseme.utterance import Phone, build

FPS = 24
# words of (SAMPA, seconds); "_" alone is a pause. Short /b/ is placed between two frames.
WORDS = [
    [("_", 0.30)],
    [("p", 0.07), ("A:", 0.14), ("s", 0.09)],            # "pass": p after a pause
    [("t", 0.05), ("Q", 0.10), ("p", 0.08)],             # "top": p before a pause
    [("_", 0.25)],
    [("f", 0.08), ("A:", 0.14), ("r", 0.05), ("m", 0.07)],  # "farm": r m
    [("m", 0.06), ("O:", 0.14)],                          # "more": geminate m m across words
    [("{", 0.08), ("t", 0.05), ("m", 0.07), ("@", 0.06), ("s", 0.08)],  # "atmos": t m
    [("@", 0.05), ("p", 0.07), ("OI", 0.14), ("n", 0.05), ("t", 0.04), ("m", 0.06),
     ("@", 0.06), ("n", 0.05), ("t", 0.05)],              # "appointment": n t m
    [("I", 0.06), ("g", 0.05), ("z", 0.06), ("A:", 0.12), ("m", 0.06), ("p", 0.07),
     ("@", 0.06), ("l", 0.06)],                           # "example": m p
    [("@", 0.07)], [("b", 0.035), ("i:", 0.14)],          # "a bee": a 35 ms /b/
    [("_", 0.30)],
]
CONTEXTS = {  # name -> (word, phone in word)
    "p after a pause": (1, 0), "p before a pause": (2, 2), "r m": (4, 3),
    "geminate m m across a word boundary (first)": (4, 3),
    "geminate m m across a word boundary (second)": (5, 0), "t m": (6, 2), "n t m": (7, 5),
    "m p (m)": (8, 4), "m p (p)": (8, 5), "35 ms b between two frames": (10, 0),
}
BILABIAL_MAX = next(c for c in load_articulation().classes if c.name == "bilabial").ranges[
    "aperture_mm"].high


def _utterance():
    phones, where, t = [], {}, 0.0
    for w, word in enumerate(WORDS):
        for j, (symbol, seconds) in enumerate(word):
            if symbol == "b" and seconds < 0.04:
                start = math.ceil(t * FPS) / FPS + 0.006  # strictly between two frames
                prev = phones[-1]
                phones[-1] = Phone(prev.symbol, prev.start, start, word=prev.word)
                t = start
            where[(w, j)] = len(phones)
            phones.append(Phone(symbol, t, t + seconds, word=None if symbol == "_" else w))
            t += seconds
    words = ["".join(s for s, _ in word) for word in WORDS]
    return build(phones, words=words), where


@pytest.fixture(scope="module")
def posed(tmp_path_factory, repo_root):
    head = repo_root / "sample_stages" / "head" / "head.usdc"
    if not head.is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    utterance, where = _utterance()
    tracks = generate(utterance, fps=FPS)
    shot = write_shot(tracks, tmp_path_factory.mktemp("contacts") / "shot.usda", head=head).shot
    return utterance, where, tracks, measure_stage(shot)


@pytest.mark.parametrize("context", CONTEXTS)
def test_in_every_context_the_bilabial_is_closed_on_the_head(posed, context):
    utterance, where, tracks, m = posed
    i = where[CONTEXTS[context]]
    phone = utterance.phones[i]
    assert phone.symbol in "pbm"
    by_frame = {f.frame: f for f in m.frames}
    nearest = tracks.start_frame + math.floor(phone.mid * FPS + 0.5)
    assert by_frame[nearest].aperture_mm <= BILABIAL_MAX, (context, nearest)
    held = [lm.time for lm in tracks.landmarks if lm.phone == i]
    frames = [tracks.start_frame + k for k, t in enumerate(tracks.times)
              if min(held) <= t <= max(held)]
    assert frames and all(by_frame[f].aperture_mm <= BILABIAL_MAX for f in frames), context


def test_the_short_b_lies_between_frames_and_still_closes(posed):
    utterance, where, tracks, m = posed
    b = utterance.phones[where[CONTEXTS["35 ms b between two frames"]]]
    assert b.duration == pytest.approx(0.035)
    assert math.floor(b.start * FPS) == math.floor(b.end * FPS)  # no frame inside it


def test_the_vowels_between_the_contacts_open_again(posed):
    utterance, where, tracks, m = posed
    by_frame = {f.frame: f for f in m.frames}
    for key in ((1, 1), (4, 1), (5, 1), (10, 1)):  # A: of pass, A: of farm, O: of more, i: of bee
        phone = utterance.phones[where[key]]
        frame = tracks.start_frame + math.floor(phone.mid * FPS + 0.5)
        assert by_frame[frame].aperture_mm > 3.0, phone.symbol
