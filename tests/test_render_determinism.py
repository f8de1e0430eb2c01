"""The same frame renders to the same picture: beside another render, after other frames.

Geometry layers (depth, N, albedo) and coverage are bit-identical across runs; the beauty is
either bit-identical or, now and then, the renderer's second noise pattern of the same
picture (docs/render-review.md), which ``assert_same_render`` tells from a real change."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import OpenEXR
import pytest
from render_fixtures import assert_same_layers, assert_same_render, build_head_stage

from diviseme.render import exr
from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.variants import choose

pytestmark = pytest.mark.slow

# one render thread: the second noise pattern came far less often with one (render-review.md)
ARGS = ["--frames", "1002", "--resolution", "96x72", "--spp", "1", "--threads", "1", "--quiet"]


@pytest.fixture(autouse=True)
def fixed_date(monkeypatch):
    """Frames carry the render's date (capDate); a fixed SOURCE_DATE_EPOCH makes it repeat."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1765800000")


def _pixels(path) -> dict[str, np.ndarray]:
    with OpenEXR.File(str(path)) as f:
        return {k: np.asarray(v.pixels) for k, v in f.channels().items()}


def _render(stage, out) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "diviseme", "render", str(stage), "-o",
                             str(out), *ARGS], stderr=subprocess.PIPE, text=True)


def test_two_renders_at_once_write_the_same_pixels_as_one_alone(tmp_path):
    stage = build_head_stage(tmp_path / "ball.usda")
    alone = _render(stage, tmp_path / "alone")
    assert alone.wait(timeout=300) == 0, alone.stderr.read()
    for trial in range(2):
        pair = [_render(stage, tmp_path / f"pair{trial}-{i}") for i in range(2)]
        for proc in pair:
            assert proc.wait(timeout=300) == 0, proc.stderr.read()
    want = _pixels(tmp_path / "alone" / "ball.1002.exr")
    assert set(want) >= {"RGBA", "depth.Z", "N.X", "albedo"}
    for trial in range(2):
        for i in range(2):
            got = _pixels(tmp_path / f"pair{trial}-{i}" / "ball.1002.exr")
            assert_same_layers(got, want)
            assert exr.read_header(tmp_path / f"pair{trial}-{i}" / "ball.1002.exr")[
                "capDate"] == "2025:12:15 12:00:00"


def test_a_frame_renders_the_same_after_other_frames_and_in_a_fresh_renderer(tmp_path):
    stage = build_head_stage(tmp_path / "ball.usda")
    r = FrameRenderer(stage, Settings(96, 72, 1, threads=1), choose())
    first, _ = r.render(1002)
    r.render(1001)
    r.render(1003)
    again, _ = r.render(1002)
    fresh, _ = FrameRenderer(stage, Settings(96, 72, 1, threads=1), choose()).render(1002)
    for other in (again, fresh):
        assert set(other) == set(first)
        for name in first:
            if name == "RGBA":
                assert_same_render(other[name], first[name])
            else:
                assert np.array_equal(other[name], first[name]), name


def test_a_render_with_one_thread_gives_the_threads_back_after_the_frame(tmp_path):
    import drjit as dr

    choice = choose()
    if choice.variant.startswith("scalar"):
        pytest.skip(f"{choice.variant} renders without Dr.Jit's thread pool")
    stage = build_head_stage(tmp_path / "ball.usda")
    r = FrameRenderer(stage, Settings(24, 16, 1, threads=1), choice)
    before = dr.thread_count()
    r.render(1002)
    assert dr.thread_count() == before


def test_a_thread_count_below_one_is_refused_before_anything_is_written(tmp_path):
    stage = build_head_stage(tmp_path / "ball.usda")
    proc = subprocess.run([sys.executable, "-m", "diviseme", "render", str(stage), "-o",
                           str(tmp_path / "out"), "--frames", "1002", "--threads", "0"],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "--threads must be 1 or more, not 0" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


def _beauty_free(record: bytes) -> dict:
    """A row record without the sizes of the files made from the beauty (frames, proxies,
    contact sheet, movie), which follow its noise pattern."""
    data = json.loads(record)
    data["outputs"] = {k: v for k, v in data["outputs"].items()
                       if not k.startswith(("renders/", "review/"))}
    return data


def test_batch_records_of_two_render_runs_agree_and_hold_no_timings(tmp_path):
    from batch_fixtures import phoneme_manifest, tiny_head

    from diviseme.batch.manifest import read_manifest
    from diviseme.batch.row import Options
    from diviseme.batch.runner import run_batch

    head = tiny_head(tmp_path / "head.usda")
    manifest = read_manifest(phoneme_manifest(tmp_path / "in", 1, head=head))
    options = Options(render=True, frames="1001-1003", resolution="24x16", spp=2, threads=1)
    records = []
    for run in ("a", "b"):
        report = run_batch(manifest, tmp_path / run, options, jobs=1)
        assert report.failed == 0
        records.append((tmp_path / run / "line_0000" / "row.json").read_bytes())
    assert _beauty_free(records[0]) == _beauty_free(records[1])
    assert set(json.loads(records[0])["outputs"]) == set(json.loads(records[1])["outputs"])
    assert len(_beauty_free(records[0])["outputs"]) >= 2  # the shot and its animation layer
    for frame in (1001, 1002, 1003):
        name = f"line_0000/renders/line_0000.{frame}.exr"
        assert_same_layers(_pixels(tmp_path / "b" / name), _pixels(tmp_path / "a" / name))
    text = records[0].decode()
    assert "renders/line_0000.1001.exr" in text
    assert "seconds" not in text and "Seconds" not in text
    with OpenEXR.File(str(tmp_path / "a" / "line_0000" / "renders" / "line_0000.1001.exr")) as f:
        assert f.header()["diviseme/threads"] == 1


def test_two_different_frames_are_not_taken_for_one_picture(tmp_path):
    stage = build_head_stage(tmp_path / "ball.usda")
    r = FrameRenderer(stage, Settings(96, 72, 1, threads=1), choose())
    shut, _ = r.render(1001)
    opened, _ = r.render(1002)
    with pytest.raises(AssertionError):
        assert_same_render(opened["RGBA"], shut["RGBA"])
    # the same coverage with another colour is no second noise pattern either
    tinted = shut["RGBA"].copy()
    tinted[..., :3] *= 1.2
    with pytest.raises(AssertionError):
        assert_same_render(tinted, shut["RGBA"])
