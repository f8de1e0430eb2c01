"""Shots with sound for the review-site tests: a real recording when ../shared/data has it, else eSpeak NG."""

from __future__ import annotations

from pathlib import Path

import pytest

from diviseme.console import generate, say
from diviseme.errors import SystemFailure

ARCTIC_LAB = Path("alignments") / "hts" / "arctic_a0009_phone.lab"
ARCTIC_WAV = Path("audio") / "arctic_a0009.wav"


def shot_with_sound(folder: Path, shared: Path | None, *motion: str) -> Path:
    """CMU ARCTIC a0009 (a recorded take and its phone alignment) on the sample head, or a
    line spoken by eSpeak NG where the data is absent; ``motion`` adds generator options."""
    shot = folder / "shot.usda"
    if shared is not None and (shared / ARCTIC_LAB).is_file() and (shared / ARCTIC_WAV).is_file():
        code = generate.main([str(shared / ARCTIC_LAB), "--audio", str(shared / ARCTIC_WAV),
                              "-o", str(shot), "-q", *motion])
    else:
        code = say.main(["Bob bought a big apple.", "-o", str(shot), "-q", *motion])
    assert code == 0
    return shot


def built_player() -> Path:
    """The review page built by vite (``make web``, or now with npm), or a skip saying why not."""
    from diviseme.web.player import player_folder

    try:
        return player_folder()
    except SystemFailure as exc:
        pytest.skip(f"the review page cannot be built here: {exc}")
