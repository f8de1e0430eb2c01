"""Every committed sample stage validates clean with diviseme's and USD's validators."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
STAGES = sorted(p for p in (REPO / "sample_stages").rglob("*.usd*") if p.suffix in (".usda", ".usdc"))


def test_the_sample_stages_are_there():
    names = {p.relative_to(REPO / "sample_stages").as_posix() for p in STAGES}
    assert "database.usda" in names
    assert {"shots/affluence/shot.usda", "shots/table2-syllables/shot.usda",
            "shots/all-visemes/shot.usda", "shots/affluence-cohen-massaro/shot.usda"} <= names


@pytest.mark.skipif(not (REPO / "sample_stages" / "head" / "head.usdc").is_file(),
                    reason="the sample head is not built yet")
def test_when_every_sample_stage_is_validated_then_there_are_no_errors():
    run = subprocess.run([sys.executable, "-m", "diviseme.console", "validate", "--json",
                          *map(str, STAGES)], capture_output=True, text=True, timeout=300)
    report = json.loads(run.stdout)
    errors = [f for f in report["findings"] if f.get("severity", "").lower() == "error"]
    assert errors == [] and run.returncode == 0, run.stdout[-3000:]
    assert report["ok"] is True
