"""Denoised frames: closer to the reference than the raw beauty, raw layer kept, repeatable."""

from __future__ import annotations

import sys

import numpy as np
import OpenEXR
import pytest
from render_fixtures import assert_same_render, build_head_stage

from diviseme.console import main
from diviseme.errors import RenderError
from diviseme.render import exr
from diviseme.render.denoise import INSTALL_HINT, OidnDenoiser, check_available, denoise_layers
from diviseme.render.frames import FrameRenderer, Settings, render_frames
from diviseme.render.quality import face_ssim
from diviseme.render.variants import Choice, choose, gpu_present, probe

pytestmark = pytest.mark.slow
pytest.importorskip("pyoidn", reason="Open Image Denoise (pip install pyoidn) is not installed")

W, H = 64, 48


@pytest.fixture(scope="module")
def choice() -> Choice:
    return choose()


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    return build_head_stage(tmp_path_factory.mktemp("denoise") / "ball.usda")


@pytest.fixture(scope="module")
def reference(stage, choice):
    """256 samples, undenoised, another seed: the picture the cheap renders aim at."""
    return FrameRenderer(stage, Settings(W, H, 256, seed=1), choice).render(1002)[0]["RGBA"]


def _channels(path) -> dict[str, np.ndarray]:
    with OpenEXR.File(str(path)) as f:
        return {k: np.asarray(v.pixels, dtype=np.float32) for k, v in f.channels().items()}


def test_a_denoised_frame_is_closer_to_the_reference_than_its_raw_beauty(stage, choice,
                                                                           reference):
    layers, _ = FrameRenderer(stage, Settings(W, H, 4), choice).render(1002)
    clean = denoise_layers(layers, OidnDenoiser())
    covered = reference[..., 3] > 0.99
    raw_err = np.abs(layers["RGBA"][..., :3] - reference[..., :3])[covered].mean()
    clean_err = np.abs(clean["RGBA"][..., :3] - reference[..., :3])[covered].mean()
    assert clean_err < 0.6 * raw_err, (clean_err, raw_err)
    raw_ssim, clean_ssim = face_ssim(layers["RGBA"], reference), face_ssim(clean["RGBA"], reference)
    assert clean_ssim > raw_ssim + 0.1, (clean_ssim, raw_ssim)
    # Alpha is coverage, not noise: it is left as rendered.
    assert np.array_equal(clean["RGBA"][..., 3], layers["RGBA"][..., 3])
    assert np.array_equal(clean["raw"], layers["RGBA"])


def test_the_same_frame_denoised_twice_gives_the_same_pixels(stage, choice):
    a, _ = FrameRenderer(stage, Settings(W, H, 4, denoise=True, threads=1), choice).render(1002)
    b, _ = FrameRenderer(stage, Settings(W, H, 4, denoise=True, threads=1), choice).render(1002)
    if np.array_equal(a["raw"], b["raw"]):  # the same samples: the same denoised picture
        assert np.array_equal(a["RGBA"], b["RGBA"])
    else:  # the renderer's second noise pattern (docs/render-review.md)
        assert_same_render(a["raw"], b["raw"])
        assert_same_render(a["RGBA"], b["RGBA"])


def test_when_raw_is_kept_the_exr_holds_both_pictures_and_says_which_is_which(stage, choice,
                                                                                 tmp_path):
    plain = render_frames(stage, tmp_path / "plain", [1002], Settings(W, H, 4, threads=1), choice)
    kept = render_frames(stage, tmp_path / "kept", [1002],
                         Settings(W, H, 4, denoise=True, threads=1), choice)
    dropped = render_frames(stage, tmp_path / "dropped", [1002],
                            Settings(W, H, 4, denoise=True, keep_raw=False), choice)
    header = exr.read_header(kept.written[0])
    assert header["denoised"] == 1 and header["rawLayer"] == "raw"
    assert header["denoiser"].startswith("Open Image Denoise")
    assert exr.read_header(plain.written[0])["denoised"] == 0
    raw, undenoised = _channels(kept.written[0]), _channels(plain.written[0])
    # The raw layer is the render an undenoised run writes (bit for bit but for the
    # renderer's second noise pattern, docs/render-review.md).
    assert_same_render(raw["raw"], undenoised["RGBA"])  # OpenEXR groups raw.R/G/B/A
    assert not np.array_equal(raw["RGBA"], undenoised["RGBA"])
    names = set(_channels(dropped.written[0]))
    assert not any(n.startswith("raw") for n in names)
    assert exr.is_complete(dropped.written[0])


def test_when_the_denoiser_is_not_installed_the_command_says_how_to_get_it(stage, tmp_path,
                                                                           monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyoidn", None)  # import pyoidn now raises ImportError
    out = tmp_path / "r"
    args = ["render", str(stage), "-o", str(out), "--resolution", "32x24", "--quiet",
            "--variant", "llvm_ad_rgb" if choose().variant == "llvm_ad_rgb" else "scalar_rgb"]
    assert main([*args, "--quality", "review"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install pyoidn" in err[0] and "--no-denoise" in err[0]
    assert not out.exists()
    # Without the denoiser nothing falls back silently; only --no-denoise renders.
    assert main([*args, "--quality", "review", "--no-denoise"]) == 0
    assert exr.read_header(out / "ball.1001.exr")["denoised"] == 0
    with pytest.raises(RenderError, match="pip install pyoidn"):
        check_available("llvm_ad_rgb")
    assert INSTALL_HINT in str(RenderError(INSTALL_HINT))


@pytest.mark.gpu
def test_on_cuda_the_optix_denoiser_is_used_and_helps(stage, reference):
    if not gpu_present() or not probe("cuda_ad_rgb")[0]:
        pytest.skip("no CUDA GPU here: the OptiX denoiser path is not exercised")
    cuda = Choice("cuda_ad_rgb", "test")
    r = FrameRenderer(stage, Settings(W, H, 4, denoise=True), cuda)
    assert r.denoiser.name.startswith("OptiX")
    layers, _ = r.render(1002)
    assert face_ssim(layers["RGBA"], reference) > face_ssim(layers["raw"], reference)


@pytest.mark.parametrize("guides", [{"prefilter": True}, {"prefilter": False, "clean_aux": True}])
def test_guides_prefiltered_or_taken_as_clean_denoise_closer_and_repeat_exactly(stage, choice,
                                                                                reference,
                                                                                guides):
    layers, _ = FrameRenderer(stage, Settings(W, H, 4), choice).render(1002)
    denoiser = OidnDenoiser(**guides)
    clean = denoise_layers(layers, denoiser, keep_raw=False)["RGBA"]
    assert face_ssim(clean, reference) > face_ssim(layers["RGBA"], reference) + 0.1
    again = denoise_layers(layers, denoiser, keep_raw=False)["RGBA"]  # the filters reused
    assert np.array_equal(again, clean)
    fresh = denoise_layers(layers, OidnDenoiser(**guides), keep_raw=False)["RGBA"]
    assert np.array_equal(fresh, clean)
    half = {k: v[::2, ::2] for k, v in layers.items()}  # another size: the filters remade
    assert denoise_layers(half, denoiser, keep_raw=False)["RGBA"].shape == (H // 2, W // 2, 4)


def test_the_render_denoiser_is_the_one_quality_json_describes(choice):
    from diviseme.render.denoise import for_render
    from diviseme.render.quality import denoiser_settings

    if choice.variant.startswith("cuda"):
        pytest.skip("CUDA variants use OptiX")
    settings = denoiser_settings()
    denoiser = for_render(choice.variant, W, H)
    assert denoiser.quality == settings["quality"]
    assert denoiser.prefilter == (settings["guides"] == "prefiltered")
    assert denoiser.clean_aux == (settings["guides"] != "noisy")
    assert f"{settings['quality']} quality" in denoiser.name
