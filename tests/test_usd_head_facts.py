"""A head's checks and camera framing kept between commands: same shots, changed heads checked again."""

from __future__ import annotations

import pytest
from pxr import Sdf
from usd_test_heads import au_head

from diviseme.errors import StageError
from diviseme.generator import generate
from diviseme.usd import head_facts
from diviseme.usd.framing import camera_frame
from diviseme.usd.open_stage import open_stage
from diviseme.usd.shot import write_shot
from diviseme.utterance import Utterance

AFFLUENCE = [("_", 0.15), ("{", 0.13), ("f", 0.10), ("l", 0.07), ("u:", 0.14), ("@", 0.06),
             ("n", 0.07), ("s", 0.13), ("_", 0.15)]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(folder))
    monkeypatch.delenv("DIVISEME_HEAD_CACHE", raising=False)
    return folder / "diviseme" / "head-facts"


@pytest.fixture(scope="module")
def tracks():
    return generate(Utterance.from_items(AFFLUENCE, text="affluence"))


@pytest.fixture
def head(tmp_path):
    (tmp_path / "assets").mkdir()
    return au_head(tmp_path / "assets" / "head.usda")


def _shot_bytes(paths) -> tuple[bytes, bytes]:
    return paths.shot.read_bytes(), paths.anim.read_bytes()


def test_when_the_same_head_is_shot_again_then_its_facts_are_read_back_and_the_bytes_equal(
        tmp_path, cache, head, tracks, monkeypatch):
    first = _shot_bytes(write_shot(tracks, tmp_path / "a" / "shot.usda", head=head))
    kept = sorted(p.name for p in cache.glob("*.json"))
    assert len(kept) == 2  # the head passed its checks; its camera was framed
    again = _shot_bytes(write_shot(tracks, tmp_path / "b" / "shot.usda", head=head))
    assert again == first
    monkeypatch.setenv("DIVISEME_HEAD_CACHE", "0")
    fresh = _shot_bytes(write_shot(tracks, tmp_path / "c" / "shot.usda", head=head))
    assert fresh == first
    assert sorted(p.name for p in cache.glob("*.json")) == kept


def test_when_the_camera_is_read_back_then_it_is_the_framed_camera_exactly(cache, head):
    stage = open_stage(head)
    computed = camera_frame(stage, "/Head", "Y")
    assert computed is not None
    assert head_facts.framed_camera(stage, "/Head", "Y") == computed  # framed and kept
    assert head_facts.recall(head_facts.stage_key(stage, "camera", "/Head", "Y")) is not None
    assert head_facts.framed_camera(stage, "/Head", "Y") == computed  # read back


def test_when_a_head_that_passed_is_broken_afterwards_then_it_is_refused(
        tmp_path, cache, head, tracks):
    write_shot(tracks, tmp_path / "a" / "shot.usda", head=head)
    layer = Sdf.Layer.FindOrOpen(str(head))
    layer.subLayerPaths.append("./missing.usda")
    layer.Save()
    with pytest.raises(StageError, match="does not compose: cannot open"):
        write_shot(tracks, tmp_path / "b" / "shot.usda", head=head)
    assert not (tmp_path / "b" / "shot.usda").exists()


def test_when_a_layer_has_unsaved_edits_then_the_head_has_no_key(cache, head):
    stage = open_stage(head)
    assert head_facts.stage_key(stage, "usable") is not None
    stage.GetRootLayer().comment = "edited in memory"
    assert head_facts.stage_key(stage, "usable") is None
    stage.GetSessionLayer().comment = "a session opinion"
    stage.GetRootLayer().Reload(True)
    assert head_facts.stage_key(stage, "usable") is None


def test_when_a_kept_fact_is_unreadable_then_the_head_is_checked_again(tmp_path, cache, head,
                                                                       tracks):
    first = _shot_bytes(write_shot(tracks, tmp_path / "a" / "shot.usda", head=head))
    for kept in cache.glob("*.json"):
        kept.write_text("{not json")
    again = _shot_bytes(write_shot(tracks, tmp_path / "b" / "shot.usda", head=head))
    assert again == first
    assert all(p.read_text() != "{not json" for p in cache.glob("*.json"))  # written anew


def test_when_the_cache_is_off_then_nothing_is_kept(tmp_path, cache, head, tracks, monkeypatch):
    monkeypatch.setenv("DIVISEME_HEAD_CACHE", "off")
    write_shot(tracks, tmp_path / "a" / "shot.usda", head=head)
    assert not cache.exists() or not any(cache.iterdir())
