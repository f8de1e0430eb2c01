"""NVIDIA's Omniverse Asset Validator finds nothing wrong with the bundled head and a shot."""

from __future__ import annotations

import csv
import os
import subprocess
from pathlib import Path

import pytest

from diviseme.console import main as cli
from diviseme.usd.placement import SAMPLE_HEAD_FILE, SEARCH_VARIABLE

REPO = Path(__file__).resolve().parent.parent
VALIDATOR = REPO / ".venv-oav" / "bin" / "omni_asset_validate"
LINE = REPO / "sample_stages" / "shots" / "affluence" / "input.json"


@pytest.fixture(scope="module")
def findings(tmp_path_factory, sample_head) -> list[dict]:
    """The validator's default rules over a folder holding the bundled head (linked, so its
    textures resolve) and a shot written with the default layer formats: every CSV row."""
    if not VALIDATOR.is_file():
        pytest.skip(f"the Omniverse Asset Validator is not installed at {VALIDATOR} "
                    "(make asset-validator; it needs PyPI)")
    folder = tmp_path_factory.mktemp("oav")
    (folder / "head").symlink_to(sample_head.parent, target_is_directory=True)
    shot = folder / "shot" / "shot.usda"
    assert cli(["generate", str(LINE), "-o", str(shot), "-q"]) == 0
    report = folder.parent / f"{folder.name}.csv"
    # its own usd-core finds the bundled head by the search path, as `diviseme env` sets it
    env = {**os.environ, SEARCH_VARIABLE: str(sample_head.parent)}
    done = subprocess.run([str(VALIDATOR), str(folder), "--csv-output", str(report)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert report.is_file(), done.stderr[-2000:]
    with open(report, newline="") as f:
        return list(csv.DictReader(f))


def _problems(rows: list[dict]) -> list[str]:
    return [f"{r['Rule']}: {r['Message']} ({r['Location']}, {r['Asset']})" for r in rows
            if r["Severity"] in ("Failure", "Error")]


def test_when_the_bundled_head_and_a_shot_are_validated_then_no_rule_fails(findings):
    assert _problems(findings) == []


def test_when_validated_then_every_layer_of_head_and_shot_was_read(findings):
    assets = {Path(r["Asset"]).name for r in findings}
    # the head's eight meshes each draw one advisory (a primvar that could be indexed): the
    # validator did open the crate head, through the shot and on its own
    assert {SAMPLE_HEAD_FILE, "shot.usda"} <= assets
    assert sum(r["Rule"] == "IndexedPrimvarChecker" for r in findings) >= 8


def test_when_written_by_default_then_the_head_and_animation_are_crates_the_root_text(
        findings):
    from pxr import Sdf

    shot = next(Path(r["Asset"]) for r in findings if Path(r["Asset"]).name == "shot.usda")
    assert list(Sdf.Layer.FindOrOpen(str(shot)).subLayerPaths) == ["./shot.anim.usdc"]
    assert shot.read_bytes().startswith(b"#usda 1.0")
    assert (shot.parent / "shot.anim.usdc").read_bytes().startswith(b"PXR-USDC")
    assert (REPO / "sample_stages" / "head" / SAMPLE_HEAD_FILE).read_bytes() \
        .startswith(b"PXR-USDC")
