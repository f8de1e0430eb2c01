"""The committed sample shots are what `diviseme samples sample_stages` makes today."""

from __future__ import annotations

import shutil

import pytest
from pxr import Usd
from usd_test_heads import au_head

from diviseme.console import main as diviseme
from diviseme.console.samples import find_samples

REQUIRED = {"affluence", "table2-syllables", "all-visemes", "affluence-cohen-massaro"}


@pytest.fixture(scope="module")
def samples_root(repo_root):
    return repo_root / "sample_stages"


def test_the_samples_named_by_the_issue_are_there(samples_root):
    samples = {s.name: s for s in find_samples(samples_root)}
    assert REQUIRED <= set(samples)
    assert samples["affluence"].method == "diviseme"
    assert samples["affluence-cohen-massaro"].method == "cohen-massaro"
    for sample in samples.values():
        assert sample.input.is_file(), sample.input


def _copy_inputs(samples_root, out):
    for sample in find_samples(samples_root):
        target = out / "shots" / sample.name
        target.mkdir(parents=True)
        for name in ("sample.json", sample.input.name):
            shutil.copy(sample.folder / name, target / name)


def test_when_regenerated_onto_any_head_then_every_shot_composes(tmp_path, samples_root):
    pytest.importorskip("diviseme.methods.cohen_massaro")
    _copy_inputs(samples_root, tmp_path)
    (tmp_path / "head").mkdir()
    au_head(tmp_path / "head" / "head.usdc")
    assert diviseme(["samples", str(tmp_path), "-q"]) == 0
    for name in REQUIRED:
        stage = Usd.Stage.Open(str(tmp_path / "shots" / name / "shot.usda"))
        anim = stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")
        assert anim.GetAttribute("blendShapeWeights").GetNumTimeSamples() > 20
        assert stage.GetStartTimeCode() == 1001


def test_when_regenerated_then_the_committed_shots_are_byte_identical(tmp_path, samples_root):
    head = samples_root / "head"
    if not (head / "head.usdc").is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    (tmp_path / "head").symlink_to(head, target_is_directory=True)  # same relative place
    assert diviseme(["samples", str(samples_root), "--out", str(tmp_path), "-q"]) == 0
    stale = []
    for sample in find_samples(samples_root):
        for name in ("shot.usda", "shot.anim.usdc"):
            fresh = tmp_path / "shots" / sample.name / name
            committed = sample.folder / name
            if not committed.is_file() or committed.read_bytes() != fresh.read_bytes():
                stale.append(f"{sample.name}/{name}")
    assert stale == [], "regenerate with `diviseme samples sample_stages` (make samples)"


def test_when_a_sample_is_unknown_then_the_known_ones_are_listed(samples_root, capsys):
    assert diviseme(["samples", str(samples_root), "--only", "nope"]) == 1
    err = capsys.readouterr().err
    assert "no sample named nope" in err and "affluence" in err
