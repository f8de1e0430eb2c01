"""The mouth's box on a frame: projected landmarks to pixels, the mask, and its SSIM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from diviseme.errors import InputError
from diviseme.render.mouth import box_mask, pixel_box, region_settings
from diviseme.render.quality import region_ssim

SHOT = Path(__file__).resolve().parent.parent / "sample_stages" / "shots" / "all-visemes" / "shot.usda"


def test_the_box_is_the_landmarks_bounds_grown_by_the_margin_in_whole_pixels():
    corners = np.array([[40.2, 50.5], [60.7, 50.1], [50.0, 45.3], [50.0, 55.9]])
    # width 20.5: grown 0.25 * 20.5 = 5.125 on each side, floored and ceiled to pixels
    assert pixel_box(corners, 100, 80, 0.25) == (35, 40, 31, 22)
    assert pixel_box(corners, 100, 80, 0.0) == (40, 45, 21, 11)


def test_the_box_is_clipped_to_the_frame_and_none_off_it():
    assert pixel_box(np.array([[-5.0, 10.0], [8.0, 12.0]]), 64, 48, 0.0) == (0, 10, 8, 2)
    assert pixel_box(np.array([[60.0, 40.0], [70.0, 50.0]]), 64, 48, 0.0) == (60, 40, 4, 8)
    assert pixel_box(np.array([[70.0, 10.0], [90.0, 20.0]]), 64, 48, 0.0) is None
    with pytest.raises(InputError, match="do not project"):
        pixel_box(np.array([[np.nan, 1.0]]), 64, 48, 0.0)
    with pytest.raises(InputError, match="do not project"):
        pixel_box(np.zeros((0, 2)), 64, 48, 0.0)


def test_the_mask_covers_exactly_the_box():
    mask = box_mask((3, 2, 4, 5), 10, 8)
    assert mask.shape == (8, 10) and mask.sum() == 20
    assert mask[2:7, 3:7].all() and not mask[:2].any() and not mask[:, :3].any()
    assert not box_mask(None, 10, 8).any()


def test_the_region_ssim_scores_only_the_masked_pixels():
    rng = np.random.default_rng(3)
    ref = np.zeros((40, 50, 4))
    ref[..., :3] = 0.4 + 0.1 * np.sin(np.arange(50) / 4.0)[None, :, None]
    ref[..., 3] = 1.0
    noisy = ref.copy()
    noisy[:, 25:, :3] += rng.normal(0, 0.05, noisy[:, 25:, :3].shape)  # the right half only
    left, right = np.zeros((40, 50), bool), np.zeros((40, 50), bool)
    left[:, :15], right[:, 35:] = True, True
    assert region_ssim(noisy, ref, left) == pytest.approx(1.0, abs=1e-9)
    assert region_ssim(noisy, ref, right) < 0.9
    with pytest.raises(InputError, match="empty"):
        region_ssim(noisy, ref, np.zeros((40, 50), bool))


def test_the_committed_region_names_the_lip_landmarks():
    settings = region_settings()
    assert {"upperLipCenter", "lowerLipCenter"} <= set(settings["landmarks"])
    assert 0.0 <= settings["margin"] < 1.0


@pytest.mark.slow
def test_the_sample_head_s_mouth_box_sits_between_nose_and_chin_and_opens_with_the_jaw():
    if not SHOT.is_file():
        pytest.skip("no sample shot (make samples)")
    from diviseme.render.frames import FrameRenderer, Settings
    from diviseme.render.mouth import mouth_box
    from diviseme.render.variants import choose

    r = FrameRenderer(SHOT, Settings(240, 180, 1), choose())
    rest, open_ = mouth_box(r.shot, 1001, 240, 180), mouth_box(r.shot, 1017, 240, 180)
    for x, y, w, h in (rest, open_):
        assert 80 < x + w / 2 < 160 and 80 < y + h / 2 < 130  # the lower middle of the face
        assert 30 < w < 90 and 5 < h < 40
    assert open_[3] > rest[3]  # /A:/ opens the mouth: a taller box than the rest frame's
