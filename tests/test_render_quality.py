"""Quality presets: the data file, the documented table, the command's flags, the measure."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from diviseme.errors import DatabaseError, InputError
from diviseme.render.quality import (
    PRESETS_PATH,
    face_ssim,
    presets,
    resolve,
    sample_settings,
    ssim_map,
)

DOC = Path(__file__).resolve().parent.parent / "docs" / "render-review.md"


def test_presets_resolve_to_the_settings_the_guide_documents():
    rows = re.findall(r"^\| `(\w+)` \| (\d+) \| (on|off) \|", DOC.read_text(encoding="utf-8"),
                      re.MULTILINE)
    documented = {name: (int(spp), flag == "on") for name, spp, flag in rows}
    assert set(documented) == {"draft", "review", "final"}
    for name, (spp, denoise) in documented.items():
        preset = resolve(name)
        assert (preset.spp, preset.denoise) == (spp, denoise), name
    assert resolve("review").min_ssim == 0.98 and resolve("final").min_ssim == 0.995
    assert resolve("draft").spp < resolve("review").spp < resolve("final").spp


def test_the_flags_given_override_the_preset_and_nothing_asked_for_is_the_review_preset():
    review = resolve("review")
    assert sample_settings("review", None, None) == (review.spp, review.denoise)
    assert sample_settings("review", 8, None) == (8, review.denoise)
    assert sample_settings("review", None, False) == (review.spp, False)
    assert sample_settings(None, None, None) == (review.spp, True)
    assert sample_settings("none", None, None) == (64, False)
    assert sample_settings(None, 16, True) == (16, True)
    assert sample_settings(None, 32, None) == (32, False)
    assert sample_settings(None, None, False) == (64, False)


def test_render_settings_carry_the_preset_s_layer_samples_and_denoiser_only_with_the_preset():
    from diviseme.render.quality import render_settings

    review = resolve("review")
    own = {"aov_spp": review.aov_spp, "denoiser_quality": review.denoiser_quality}
    assert review.aov_spp is not None and review.aov_spp < review.spp
    assert render_settings(None, None, None) == {"spp": review.spp, "denoise": True, **own}
    assert render_settings("review", 64, None) == {"spp": 64, "denoise": True, **own}
    alone = {"aov_spp": None, "denoiser_quality": None}
    assert render_settings("review", None, False) == {"spp": review.spp, "denoise": False,
                                                      **alone}
    assert render_settings(None, 16, True) == {"spp": 16, "denoise": True, **alone}
    assert render_settings("none", None, None) == {"spp": 64, "denoise": False, **alone}
    final = resolve("final")
    assert render_settings("final", None, None) == {
        "spp": final.spp, "denoise": True, "aov_spp": final.aov_spp,
        "denoiser_quality": final.denoiser_quality}


def test_the_library_s_render_settings_left_alone_are_the_command_s_review_preset():
    from diviseme.pipeline import RenderSettings
    from diviseme.render.frames import Settings

    review = resolve("review")
    s = Settings()
    assert (s.spp, s.denoise, s.aov_spp, s.denoiser_quality) == (
        review.spp, True, review.aov_spp, review.denoiser_quality)
    assert s.layer_spp == review.aov_spp
    given = Settings(96, 72, 8)  # samples given alone: undenoised, every layer at them
    assert (given.spp, given.denoise, given.layer_spp, given.denoiser_quality) == (
        8, False, 8, None)
    assert Settings(96, 72, 8, aov_spp=32).layer_spp == 8  # never more than the beauty's
    assert Settings(96, 72, 8, aov_spp=2).layer_spp == 2
    lib = RenderSettings()
    assert (lib.spp, lib.denoise, lib.quality) == (None, None, None)  # resolved by render()


def test_the_denoiser_entry_is_read_and_a_wrong_one_is_refused_naming_it(tmp_path):
    from diviseme.render.quality import denoiser_settings

    committed = denoiser_settings()
    assert committed["quality"] in ("high", "balanced", "fast")
    assert committed["guides"] in ("noisy", "clean", "prefiltered")
    data = json.loads(PRESETS_PATH.read_text(encoding="utf-8"))
    assert committed == data["denoiser"]
    data["denoiser"] = {"quality": "high", "guides": "blurred"}
    path = tmp_path / "quality.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(DatabaseError, match="guides must be one of noisy, clean, prefiltered, "
                                            "not 'blurred'") as err:
        denoiser_settings(path)
    assert err.value.where == f"{path}: denoiser"
    del data["denoiser"]  # an older file: OIDN's one pass, high quality, as before
    path.write_text(json.dumps(data), encoding="utf-8")
    assert denoiser_settings(path) == {"quality": "high", "guides": "noisy"}


def test_an_unknown_preset_names_the_valid_ones():
    with pytest.raises(InputError, match="choose one of draft, review, final"):
        resolve("cinema")


@pytest.mark.parametrize("entry, message", [
    ({"spp": "16", "denoise": True}, "spp must be an integer"),
    ({"spp": 16, "denoise": "yes"}, "denoise must be true or false"),
    ({"spp": 16, "denoise": True, "min_ssim": 2}, "min_ssim must be a number"),
    ({"spp": 16, "denoise": True, "aov_spp": 32}, r"aov_spp must be null or an integer in "
                                                   r"1\.\.spp \(16\), not 32"),
    ({"spp": 16, "denoise": True, "denoiser_quality": "best"},
     "denoiser_quality must be null or one of high, balanced, fast, not 'best'"),
])
def test_a_broken_preset_file_is_refused_naming_the_preset(tmp_path, entry, message):
    data = json.loads(PRESETS_PATH.read_text(encoding="utf-8"))
    data["presets"]["review"] = entry
    path = tmp_path / "quality.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(DatabaseError, match=message) as info:
        presets(path)
    assert "presets.review" in str(info.value)


def test_ssim_is_one_for_the_same_image_and_falls_as_noise_grows():
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:48, 0:64]
    img = np.zeros((48, 64, 4))
    img[..., :3] = (0.3 + 0.2 * np.sin(x / 5.0) * np.cos(y / 7.0))[..., None]
    img[..., 3] = 1.0
    assert face_ssim(img, img) == pytest.approx(1.0, abs=1e-9)
    scores = []
    for sigma in (0.005, 0.02, 0.08):
        noisy = img.copy()
        noisy[..., :3] += rng.normal(0, sigma, img[..., :3].shape)
        scores.append(face_ssim(noisy, img))
    assert 1.0 > scores[0] > scores[1] > scores[2] > 0.0
    assert ssim_map(img[..., 0], img[..., 0]).shape == (48, 64)


def test_when_the_reference_shows_no_head_the_measure_says_so():
    empty = np.zeros((8, 8, 4))
    with pytest.raises(InputError, match="no head"):
        face_ssim(empty, empty)


def test_the_denoiser_is_a_plain_dependency_so_presets_work_after_pip_install():
    import tomllib

    project = tomllib.loads((Path(__file__).resolve().parent.parent / "pyproject.toml")
                            .read_text(encoding="utf-8"))["project"]
    names = [re.match(r"[A-Za-z0-9_.-]+", d)[0].lower() for d in project["dependencies"]]
    assert "pyoidn" in names
    assert project["optional-dependencies"]["denoise"] == ["pyoidn>=2.5"]  # the old extra
    assert not any("pyoidn" in d for d in project["optional-dependencies"]["dev"])
