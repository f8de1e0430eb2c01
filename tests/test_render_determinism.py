"""The same frame renders to the same pixels: beside another render, after other frames."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import OpenEXR
import pytest
from render_fixtures import build_head_stage

from diviseme.render import exr
from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.variants import choose

pytestmark = pytest.mark.slow

# one render thread: with two, under CPU contention a run now and then draws a second noise
# pattern (render-review.md gives the counts); one thread gave the same pixels every time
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
            for name, pixels in want.items():
                assert np.array_equal(got[name], pixels), (trial, i, name)
            assert exr.read_header(tmp_path / f"pair{trial}-{i}" / "ball.1002.exr")[
                "capDate"] == "2025:12:15 12:00:00"


def test_a_frame_renders_bit_for_bit_the_same_after_other_frames(tmp_path):
    stage = build_head_stage(tmp_path / "ball.usda")
    r = FrameRenderer(stage, Settings(96, 72, 1, threads=1), choose())
    first, _ = r.render(1002)
    r.render(1001)
    r.render(1003)
    again, _ = r.render(1002)
    fresh, _ = FrameRenderer(stage, Settings(96, 72, 1, threads=1), choose()).render(1002)
    for name in first:
        assert np.array_equal(first[name], again[name]), name
        assert np.array_equal(first[name], fresh[name]), name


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


def test_batch_records_of_two_render_runs_are_byte_identical(tmp_path):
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
    assert records[0] == records[1]
    text = records[0].decode()
    assert "renders/line_0000.1001.exr" in text
    assert "seconds" not in text and "Seconds" not in text
    with OpenEXR.File(str(tmp_path / "a" / "line_0000" / "renders" / "line_0000.1001.exr")) as f:
        assert f.header()["diviseme/threads"] == 1
