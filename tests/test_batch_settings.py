"""A manifest row as shot settings: every column onto its field, checked before anything runs."""

from __future__ import annotations

from fractions import Fraction

import pytest
from batch_fixtures import tiny_head

from diviseme.batch.manifest import read_manifest
from diviseme.errors import ManifestError
from diviseme.render.quality import resolve


@pytest.fixture
def line(repo_root):
    return repo_root / "sample_stages" / "batch" / "lines" / "hello.json"


def _manifest(tmp_path, header: str, row: str):
    path = tmp_path / "manifest.csv"
    path.write_text(f"{header}\n{row}\n")
    return path


def test_when_a_row_sets_living_head_columns_then_its_settings_hold_them(tmp_path, line):
    head = tiny_head(tmp_path / "head.usda")
    path = _manifest(tmp_path, "id,phonemes,head,fps,seed,blinks,brows,expressiveness,camera",
                     f"a,{line},{head},23.976,5,no,off,0.5,false")
    settings = read_manifest(path).rows[0].settings()
    h = settings.living_head
    assert (h.seed, h.blinks, h.brows, h.expressiveness) == (5, False, False, 0.5)
    assert settings.fps == Fraction(24000, 1001) and settings.camera is False
    assert settings.source.kind == "phonemes" and settings.source.path == str(line)
    assert settings.head == str(head.resolve())


def test_when_a_text_row_is_read_then_its_wav_keeps_the_native_rate_unless_asked(tmp_path):
    path = _manifest(tmp_path, "id,text,voice,audio_rate", "a,Hello there.,en-gb,\n"
                     "b,Hello again.,en,48000")
    rows = read_manifest(path).rows
    assert rows[0].settings().source.audio_rate == "native"
    assert rows[0].settings().source.voice == "en-gb"
    assert rows[1].settings().source.audio_rate == "48000"


@pytest.mark.parametrize("header, cells, problem", [
    ("seed", "x", "seed 'x' is not a whole number"),
    ("blinks", "maybe", "blinks 'maybe' is not one of true, false"),
    ("expressiveness", "lots", "expressiveness 'lots' is not a number"),
    ("seed", "-3", "seed -3: must be 0 or more"),
    ("min_confidence", "0.5", "min_confidence is only used with audio rows"),
])
def test_when_a_setting_column_is_bad_then_the_manifest_names_the_row_and_the_column(
        tmp_path, line, header, cells, problem):
    path = _manifest(tmp_path, f"id,phonemes,{header}", f"a,{line},{cells}")
    with pytest.raises(ManifestError) as caught:
        read_manifest(path)
    assert any(p.startswith("row 1 (line 2) id 'a': ") and problem in p
               for p in caught.value.problems), caught.value.problems


def test_when_a_text_rows_audio_rate_is_bad_then_the_manifest_refuses_it_before_speaking(
        tmp_path):
    path = _manifest(tmp_path, "id,text,audio_rate", "a,Hello.,7")
    with pytest.raises(ManifestError) as caught:
        read_manifest(path)
    assert caught.value.problems == [
        "row 1 (line 2) id 'a': audio_rate '7': give a rate from 8000 to 192000 Hz or 'native'"]


def test_when_a_batch_renders_at_a_quality_then_the_preset_gives_samples_and_denoising():
    from diviseme.batch.row import Options
    from diviseme.render.quality import render_settings

    def resolved(options):  # what the library renders these settings with
        rs = options.render_settings()
        return render_settings(rs.quality, rs.spp, rs.denoise)

    draft = Options(render=True, quality="draft")
    assert draft.render_args() == ["--quality", "draft"]
    assert (resolved(draft)["spp"], resolved(draft)["denoise"]) == (4, True)
    more = Options(render=True, quality="review", spp=64)  # --spp overrides the samples only
    assert more.render_args() == ["--quality", "review", "--spp", "64"]
    review = resolve("review")
    assert resolved(more) == {"spp": 64, "denoise": True, "aov_spp": review.aov_spp,
                              "denoiser_quality": review.denoiser_quality}
    plain = Options(render=True)  # nothing asked for: the review preset, as render does
    assert resolved(plain) == {"spp": review.spp, "denoise": True, "aov_spp": review.aov_spp,
                               "denoiser_quality": review.denoiser_quality}
    assert (plain.render_settings().width, plain.render_settings().height) == (None, None)


def test_when_quality_is_given_without_render_then_batch_refuses_it(tmp_path, line, capsys):
    from diviseme.console import main

    path = _manifest(tmp_path, "id,phonemes", f"a,{line}")
    assert main(["batch", str(path), "-o", str(tmp_path / "out"), "--quality", "draft"]) == 1
    assert "--resolution, --spp, --quality and --threads need --render" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_when_threads_are_given_the_rows_render_with_that_many(tmp_path, line):
    from diviseme.batch.row import Options

    options = Options(render=True, resolution="24x16", spp=1, threads=1)
    assert options.render_args()[-2:] == ["--threads", "1"]
    assert options.render_settings().threads == 1
    assert "--threads" not in Options(render=True).render_args()


def test_when_threads_are_below_one_then_batch_refuses_them(tmp_path, line, capsys):
    from diviseme.console import main

    path = _manifest(tmp_path, "id,phonemes", f"a,{line}")
    assert main(["batch", str(path), "-o", str(tmp_path / "out"), "--render", "--threads",
                 "0"]) == 1
    assert "--threads must be 1 or more, not 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
