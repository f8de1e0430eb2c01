"""diviseme render / preview from the command line: outputs, resume, and one-line errors."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from render_fixtures import build_head_stage

from diviseme.console import main
from diviseme.render import exr
from diviseme.render.movie import probe as movie_info

pytestmark = pytest.mark.slow

SMALL = ["--resolution", "32x24", "--spp", "2", "--quiet"]


@pytest.fixture()
def shot(tmp_path, shared_data):
    from pxr import Sdf, Usd, UsdMedia

    path = build_head_stage(tmp_path / "ball.usda")
    stage = Usd.Stage.Open(str(path))
    audio = UsdMedia.SpatialAudio.Define(stage, "/Audio")
    audio.CreateFilePathAttr(Sdf.AssetPath(str(shared_data / "audio" / "arctic_a0009.wav")))
    audio.CreateStartTimeAttr(1001.0)
    audio.CreateAuralModeAttr("nonSpatial")
    stage.GetRootLayer().Save()
    return path


def test_render_writes_one_exr_a_frame_and_resume_keeps_them(shot, tmp_path, capsys):
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001-1004x2", *SMALL]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["ball.1001.exr", "ball.1003.exr"]
    first = (out / "ball.1001.exr").stat().st_mtime_ns
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001-1003", "--resume",
                 "--resolution", "32x24", "--spp", "2"]) == 0
    err = capsys.readouterr().err
    assert "2 complete frame(s) kept, 1 to render" in err
    assert (out / "ball.1001.exr").stat().st_mtime_ns == first
    assert exr.is_complete(out / "ball.1002.exr")


def test_render_without_flags_renders_the_review_preset_as_quality_json_defines_it(shot, tmp_path):
    from diviseme.render.quality import resolve

    review = resolve("review")
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", "1001",
                 "--resolution", "32x24", "--quiet"]) == 0
    header = exr.read_header(out / "ball.1001.exr")
    assert (header["spp"], header["aovSpp"], header["denoised"]) == (
        review.spp, review.aov_spp, 1)
    assert f"{review.denoiser_quality} quality" in header["denoiser"]
    assert main(["render", str(shot), "-o", str(tmp_path / "given"), "--frames", "1001",
                 "--resolution", "32x24", "--spp", "8", "--denoise", "--quiet"]) == 0
    header = exr.read_header(tmp_path / "given" / "ball.1001.exr")
    assert (header["spp"], header["aovSpp"]) == (8, 8)  # no preset: the layers at the spp


@pytest.mark.parametrize("frames, message", [
    ("990-1002", "frame 990 is outside the shot, which runs 1001-1004"),
    ("1001-1o", "cannot read frame range part"),
    ("1003-1001", "ends before it starts"),
])
def test_when_the_frame_range_is_bad_then_one_line_and_no_exr(shot, tmp_path, capsys, frames,
                                                               message):
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", frames, *SMALL]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("diviseme render: error:")
    assert not out.exists() or not list(out.glob("*.exr"))


def test_when_the_output_is_not_writable_then_one_line(shot, tmp_path, capsys):
    # root writes through mode bits, but nobody can make a folder in /proc
    if getattr(os, "geteuid", lambda: 1)() == 0:
        target = Path("/proc/diviseme-renders")
        if not Path("/proc/self").exists():
            pytest.skip("running as root without /proc: no unwritable folder to try")
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        target = locked / "r"
    assert main(["render", str(shot), "-o", str(target), *SMALL]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("diviseme render: error:") and "cannot" in err[0]
    assert not target.exists()


def test_when_the_output_is_a_file_then_one_line(shot, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["render", str(shot), "-o", str(blocker / "r"), *SMALL]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot" in err[0]


def test_when_cuda_is_asked_without_gpu_then_one_line(shot, tmp_path, capsys):
    from diviseme.render.variants import gpu_present

    if gpu_present():
        pytest.skip("a GPU is present here")
    assert main(["render", str(shot), "-o", str(tmp_path / "r"), "--variant", "cuda_ad_rgb",
                 *SMALL]) == 1
    assert "needs an NVIDIA GPU" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_preview_makes_proxies_a_contact_sheet_and_a_movie_with_sound(shot, tmp_path):
    import imageio_ffmpeg

    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), *SMALL, "--preview"]) == 0
    review = out / "review"
    assert sorted(p.name for p in review.glob("ball.*.png")) == [
        "ball.1001.png", "ball.1002.png", "ball.1003.png", "ball.1004.png", "ball.contact.png"]
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(review / "ball.mp4")],
                           capture_output=True, text=True)
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr
    movie = movie_info(review / "ball.mp4")
    assert movie.frames == len(list(out.glob("ball.*.exr"))) == 4
    assert movie.timecode == "00:00:41:17" and movie.audio_seconds == pytest.approx(4 / 24,
                                                                                    abs=1e-3)
    assert not [p for p in review.iterdir() if p.name.startswith(".")]


def test_contact_sheet_labels_come_from_the_speech_of_the_stage(shot):
    from fractions import Fraction

    from diviseme.render.review import read_speech

    speech = read_speech(str(shot), Fraction(24))
    assert [speech.phoneme_at(f) for f in (1001, 1002, 1003, 1004)] == ["p", "A:", "m", "m"]
    assert speech.audio is not None and speech.audio.name == "arctic_a0009.wav"


def test_preview_of_an_empty_folder_is_one_line(tmp_path, capsys):
    assert main(["preview", str(tmp_path), "-o", str(tmp_path / "review")]) == 1
    assert "no frames named" in capsys.readouterr().err
