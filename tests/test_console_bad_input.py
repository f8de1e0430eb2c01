"""Bad input across commands: one 'diviseme CMD: error:' line, exit 1, nothing written."""

from __future__ import annotations

import pytest
from render_fixtures import build_head_stage

from diviseme.console import main
from diviseme.render import exr

# Nobody, root included, can make a folder in /proc.
UNWRITABLE = "/proc/diviseme-review-test"


def _one_error(capsys, command: str, *needles: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"diviseme {command}: error: "), err[0]
    for needle in needles:
        assert needle in err[0], err[0]
    assert "Traceback" not in err[0] and "pxrInternal" not in err[0]
    return err[0]


@pytest.fixture
def not_usd(tmp_path):
    path = tmp_path / "broken.usda"
    path.write_text("this is not a USD layer\n")
    return path


def test_when_render_gets_a_stage_that_fails_to_open_then_usd_internals_stay_out(
        not_usd, tmp_path, capsys):
    assert main(["render", str(not_usd), "-o", str(tmp_path / "r")]) == 1
    _one_error(capsys, "render", str(not_usd), "cannot open as a USD stage")
    assert not (tmp_path / "r").exists()


def test_when_render_gets_a_folder_then_it_says_so(tmp_path, capsys):
    assert main(["render", str(tmp_path), "-o", str(tmp_path / "r")]) == 1
    _one_error(capsys, "render", "is a folder")


def test_when_preview_meets_a_corrupt_exr_then_one_line_names_it(tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    bad = frames / "shot.1001.exr"
    bad.write_bytes(b"\x76\x2f\x31\x01" + bytes(200))
    assert main(["preview", str(frames), "-o", str(tmp_path / "review")]) == 1
    _one_error(capsys, "preview", str(bad), "cannot read as an OpenEXR file")
    assert not (tmp_path / "review").exists()


@pytest.mark.parametrize("columns", ["0", "-3"])
def test_when_preview_gets_no_columns_then_it_refuses(tmp_path, capsys, columns):
    assert main(["preview", str(tmp_path), "-o", str(tmp_path / "review"),
                 "--columns", columns]) == 1
    _one_error(capsys, "preview", "--columns must be 1 or more")


def test_when_say_is_told_to_write_wav_audio_as_mp3_then_nothing_is_spoken(tmp_path, capsys):
    shot = tmp_path / "shot.usda"
    assert main(["say", "hello", "--wav", str(tmp_path / "line.mp3"), "-o", str(shot)]) == 1
    _one_error(capsys, "say", "must end in .wav")
    assert list(tmp_path.iterdir()) == []


def test_when_sync_gets_a_folder_for_audio_then_it_says_so(tmp_path, capsys):
    assert main(["sync", str(tmp_path), "--transcript", "hello", "-o",
                 str(tmp_path / "s.usda")]) == 1
    _one_error(capsys, "sync", "is a folder, not an audio file")


@pytest.fixture
def manifest(tmp_path):
    line = tmp_path / "line.json"
    line.write_text('{"schema": "diviseme.Utterance.1", "phonemes": '
                    '[{"symbol": "p", "duration": 0.1}, {"symbol": "A:", "duration": 0.2}]}')
    path = tmp_path / "manifest.csv"
    path.write_text("id,phonemes\nline,line.json\n")
    return path


@pytest.mark.parametrize(("command", "extra"), [
    ("batch", ["-o", "OUT"]), ("farm", ["-o", "OUT/job.yaml"])])
@pytest.mark.parametrize(("option", "message"), [
    (["--spp", "0"], "--spp must be 1 or more"),
    (["--resolution", "wide"], "is not WIDTHxHEIGHT"),
])
def test_when_batch_or_farm_get_bad_render_options_then_nothing_runs(
        tmp_path, capsys, manifest, command, extra, option, message):
    out = tmp_path / "out"
    args = [a.replace("OUT", str(out)) for a in extra]
    engine = ["openjd"] if command == "farm" else []
    assert main([command, *engine, str(manifest), *args, "--render", *option]) == 1
    _one_error(capsys, command, message)
    assert not out.exists()


def test_when_the_batch_output_folder_cannot_be_made_then_one_line(capsys, manifest):
    assert main(["batch", str(manifest), "-o", UNWRITABLE]) == 1
    _one_error(capsys, "batch", UNWRITABLE, "cannot create the output folder")


def test_when_demo_gets_bad_render_options_then_no_step_runs(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "-o", str(out), "--spp", "0", "-q"]) == 1
    _one_error(capsys, "demo", "--spp must be 1 or more")
    assert not out.exists()


def test_when_measure_is_asked_for_frames_outside_the_shot_then_it_refuses(repo_root, capsys):
    shot = repo_root / "sample_stages" / "shots" / "affluence" / "shot.usda"
    if not (repo_root / "sample_stages" / "head" / "head.usdc").is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    assert main(["measure", str(shot), "--frames", "1-5"]) == 1
    _one_error(capsys, "measure", "frame 1 is outside the shot", "1001-")
    assert capsys.readouterr().out == ""


def test_a_rendered_frame_cut_short_is_rendered_again_on_resume(tmp_path):
    stage = build_head_stage(tmp_path / "ball.usda")
    out = tmp_path / "r"
    small = ["--resolution", "16x12", "--spp", "1", "--quiet", "--variant", "scalar_rgb"]
    assert main(["render", str(stage), "-o", str(out), "--frames", "1002", *small]) == 0
    frame = out / "ball.1002.exr"
    cut = frame.read_bytes()[:-10]
    frame.write_bytes(cut)
    assert not exr.is_complete(frame)
    assert main(["render", str(stage), "-o", str(out), "--frames", "1002", "--resume",
                 *small]) == 0
    assert exr.is_complete(frame) and frame.read_bytes() != cut
