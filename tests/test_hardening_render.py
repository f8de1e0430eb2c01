"""Render and preview leftovers: resume with other settings, stale temporaries, empty folders, cut frames."""

from __future__ import annotations

import pytest
from render_fixtures import build_head_stage

from diviseme.console import main
from diviseme.errors import RenderError
from diviseme.render import exr

pytestmark = pytest.mark.slow

SMALL = ["--resolution", "32x24", "--quiet"]


@pytest.fixture()
def shot(tmp_path):
    return build_head_stage(tmp_path / "ball.usda")


def test_when_resume_meets_a_frame_of_other_samples_then_it_is_rendered_again(shot, tmp_path):
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001", "--spp", "2", *SMALL]) == 0
    assert exr.read_header(out / "ball.1001.exr")["spp"] == 2
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001", "--spp", "1", "--resume",
                 *SMALL]) == 0
    assert exr.read_header(out / "ball.1001.exr")["spp"] == 1


def test_when_a_killed_render_left_a_temporary_frame_then_resume_removes_it(shot, tmp_path):
    out = tmp_path / "renders"
    out.mkdir()
    stale = out / ".ball.1001.k1ll3d.tmp.exr"
    stale.write_bytes(b"\x76\x2f\x31\x01 cut short")
    other = out / ".ball.1002.k1ll3d.tmp.exr"  # a frame this run does not render: not its business
    other.write_bytes(b"x")
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001", "--spp", "1", "--resume",
                 *SMALL]) == 0
    assert not stale.exists() and other.exists()
    assert exr.is_complete(out / "ball.1001.exr")


def test_when_a_render_fails_then_no_empty_output_folder_is_left(shot, tmp_path, capsys, monkeypatch):
    import diviseme.render.frames as frames

    def fail(*_, **__):
        raise RenderError("the scene cannot be built", str(shot))

    monkeypatch.setattr(frames, "FrameRenderer", fail)
    out = tmp_path / "renders" / "take1"
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001", "--spp", "1", *SMALL]) == 1
    assert capsys.readouterr().err.strip() == f"diviseme render: error: {shot}: the scene cannot be built"
    assert not out.exists()


def test_when_a_frame_is_truncated_then_preview_refuses_it_before_making_anything(shot, tmp_path,
                                                                                capsys):
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001-1002", "--spp", "1",
                 *SMALL]) == 0
    cut = out / "ball.1002.exr"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    review = tmp_path / "review"
    assert main(["preview", str(out), "-o", str(review), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"diviseme preview: error: {cut}: the frame is truncated or lacks channels (a "
                   "render that was stopped?); render it again, e.g. with diviseme render --resume"]
    assert not review.exists()
