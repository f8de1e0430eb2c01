"""The built review player (three.js, bundled by vite from web/): found in the package, or built from the source."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

from ..errors import SystemFailure

__all__ = ["PLAYER", "SOURCE", "player_folder", "build_player"]

#: where `make web` (vite) puts the built page; shipped as package data in a wheel
PLAYER = Path(__file__).resolve().parent / "player"
#: the page's source in a checkout (absent in an installed wheel)
SOURCE = Path(__file__).resolve().parents[2] / "web"


def _built() -> bool:
    return (PLAYER / "index.html").is_file() and any((PLAYER / "assets").glob("*.js"))


def build_player(log: Callable[[str], None] = lambda _m: None) -> Path:
    """Build the page with npm (npm ci from the lock file, then vite build); the built folder."""
    npm = shutil.which("npm")
    if not (SOURCE / "package-lock.json").is_file():
        raise SystemFailure("the review player is not built and its source (web/) is not here; "
                            "install a diviseme built with `make web`", str(PLAYER))
    if npm is None:
        raise SystemFailure("the review player is not built and npm is not installed; install "
                            "Node.js 20 or newer and run `make web`", str(SOURCE))
    steps = ([] if (SOURCE / "node_modules" / ".package-lock.json").is_file()
             else [[npm, "ci", "--no-audit", "--no-fund"]]) + [[npm, "run", "build"]]
    for step in steps:
        log(f"building the review player: npm {' '.join(step[1:])}")
        done = subprocess.run(step, cwd=SOURCE, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
            raise SystemFailure(f"building the review player failed ({' '.join(step[1:])}): "
                                f"{' | '.join(tail)}", str(SOURCE))
    if not _built():
        raise SystemFailure("vite ran but wrote no page", str(PLAYER))
    return PLAYER


def player_folder(log: Callable[[str], None] = lambda _m: None) -> Path:
    """The built page: the packaged one, else built now from web/."""
    return PLAYER if _built() else build_player(log)
