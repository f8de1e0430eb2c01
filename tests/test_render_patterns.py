"""-o as a folder or a frame pattern (say.####.exr, say.%04d.exr, say.@@@@.exr), and what is
refused before anything is written."""

from __future__ import annotations

import pytest
from render_fixtures import build_head_stage

from diviseme.console import main
from diviseme.errors import UsageError
from diviseme.render.patterns import output_pattern

SMALL = ["--resolution", "32x24", "--spp", "1", "--quiet"]


@pytest.mark.parametrize("output, first, second", [
    ("renders", "renders/ball.1001.exr", "renders/ball.12345.exr"),
    ("renders/say.####.exr", "renders/say.1001.exr", "renders/say.12345.exr"),
    ("renders/say.%04d.exr", "renders/say.1001.exr", "renders/say.12345.exr"),
    ("renders/say.@@@@.exr", "renders/say.1001.exr", "renders/say.12345.exr"),
    ("renders/say.######.exr", "renders/say.001001.exr", "renders/say.012345.exr"),
    ("renders/say_%06d_beauty.exr", "renders/say_001001_beauty.exr",
     "renders/say_012345_beauty.exr"),
    ("say.#.exr", "say.1001.exr", "say.12345.exr"),
])
def test_a_folder_or_a_pattern_names_each_frame_as_nuke_would(output, first, second):
    pattern = output_pattern(output, "ball")
    assert pattern.path(1001).as_posix() == first
    assert pattern.path(12345).as_posix() == second  # more digits than the padding: all kept


@pytest.mark.parametrize("output, message", [
    ("renders/say.exr", "a file name needs a frame token"),
    ("renders/say.1001-1010#.exr", "the pattern names frames (1001-1010)"),
    ("renders/say.####.png", "end the pattern with .exr"),
])
def test_when_a_pattern_cannot_name_frames_then_it_is_refused_saying_what_would_do(output,
                                                                                   message):
    with pytest.raises(UsageError) as err:
        output_pattern(output, "ball")
    assert message in err.value.message and f"-o {output}" in err.value.message
    assert "name.####.exr" in err.value.message or "say.####.exr" in err.value.message


@pytest.mark.slow
@pytest.mark.parametrize("pattern, names", [
    ("say.####.exr", ["say.1001.exr", "say.1003.exr"]),
    ("say.%04d.exr", ["say.1001.exr", "say.1003.exr"]),
    ("say_@@@@@_beauty.exr", ["say_01001_beauty.exr", "say_01003_beauty.exr"]),
])
def test_render_writes_the_pattern_and_preview_finds_it(tmp_path, pattern, names):
    from diviseme.render.movie import probe

    stage = build_head_stage(tmp_path / "ball.usda")
    out = tmp_path / "renders"
    assert main(["render", str(stage), "-o", str(out / pattern), "-f", "1001-1003x2", *SMALL,
                 "--preview"]) == 0
    assert sorted(p.name for p in out.glob("*.exr")) == names
    review = out / "review"
    assert sorted(p.name for p in review.glob("say.*.png")) == [
        "say.1001.png", "say.1003.png", "say.contact.png"]
    assert probe(review / "say.mp4").frames == 4  # 1001-1003x2: each held for two
    # --resume reads the same names back
    assert main(["render", str(stage), "-o", str(out / pattern), "-f", "1001-1003x2",
                 "--resume", *SMALL]) == 0


@pytest.mark.slow
@pytest.mark.parametrize("output, frames, message", [
    ("renders/say.exr", "1001", "-o {out}/say.exr: a file name needs a frame token"),
    ("renders/say.####.exr", "990-1002",
     "--frames 990-1002: frame 990 is outside the shot, which runs 1001-1004 (11 of 13 frames "
     "are); pass --frames within 1001-1004"),
])
def test_when_the_output_or_range_is_bad_then_one_line_and_nothing_written(
        tmp_path, capsys, output, frames, message):
    stage = build_head_stage(tmp_path / "ball.usda")
    assert main(["render", str(stage), "-o", str(tmp_path / output), "-f", frames, *SMALL]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message.format(out=tmp_path / "renders") in err[0]
    assert not (tmp_path / "renders").exists()
