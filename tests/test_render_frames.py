"""Rendering a small UsdSkel stage: goldens, mouth motion, rest pose, kernel reuse, bad input."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from render_fixtures import assert_matches_golden, assert_same_render, build_head_stage

from diviseme.errors import StageError
from diviseme.render import exr
from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.variants import Choice, choose

pytestmark = pytest.mark.slow

W, H, SPP = 96, 72, 8
GOLDEN = Path(__file__).resolve().parent / "golden"
#: where the fixture's jawOpen shape projects on the 96x72 frame (rows, columns), and the brow
MOUTH = (slice(30, 60), slice(24, 72))
TOP = (slice(0, 22), slice(0, W))


@pytest.fixture(scope="module")
def choice() -> Choice:
    return choose()


@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    folder = tmp_path_factory.mktemp("stages")
    return {"shot": build_head_stage(folder / "ball.usda"),
            "still": build_head_stage(folder / "still.usda", animated=False)}


@pytest.fixture(scope="module")
def renderer(stages, choice):
    return FrameRenderer(stages["shot"], Settings(W, H, SPP, threads=1), choice)


def _oiio_buf(rgba: np.ndarray):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(oiio.ImageSpec(rgba.shape[1], rgba.shape[0], rgba.shape[2], oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(rgba, np.float32))
    return buf


def _compare(a: np.ndarray, b: np.ndarray, fail: float = 0.25):
    import OpenImageIO as oiio

    return oiio.ImageBufAlgo.compare(_oiio_buf(a), _oiio_buf(b), fail, fail / 2)


def test_when_the_same_frame_is_rendered_again_then_the_image_is_the_same(renderer):
    a, _ = renderer.render(1002)
    again, _ = renderer.render(1002)
    renderer.render(1001)
    b, _ = renderer.render(1002)
    # Same seed, same samples; the film's parallel accumulation and the BVH rebuild may
    # round the last bit of a float differently, far below what a half-float EXR keeps.
    assert np.abs(a["RGBA"] - again["RGBA"]).max() < 1e-5
    assert np.abs(a["RGBA"] - b["RGBA"]).max() < 1e-5


def test_the_beauty_and_the_layers_rendered_apart_equal_one_render_of_both(renderer):
    import mitsuba as mi

    from diviseme.render.scene import AOVS

    layers, _ = renderer.render(1003)
    shot = renderer.shot
    both = mi.load_dict({"type": "aov", "aovs": AOVS, "image": shot.scene_dict["integrator"]})
    img = np.array(mi.render(shot.scene, integrator=both, seed=0, spp=SPP))
    assert img.shape == (H, W, 11)
    np.testing.assert_allclose(layers["RGBA"], img[..., :4], rtol=0, atol=1e-6)
    np.testing.assert_allclose(layers["normal"], img[..., 5:8], rtol=0, atol=1e-6)
    np.testing.assert_allclose(layers["albedo"], img[..., 8:11], rtol=0, atol=1e-6)
    assert (layers["normal"] != 0).any() and layers["RGBA"][..., 3].max() == 1.0


def test_fewer_layer_samples_leave_the_beauty_and_change_only_the_layers(stages, choice):
    full = FrameRenderer(stages["shot"], Settings(W, H, SPP, threads=1), choice)
    few = FrameRenderer(stages["shot"], Settings(W, H, SPP, threads=1, aov_spp=2), choice)
    a, stats = full.render(1002)
    b, _ = few.render(1002)
    assert np.array_equal(a["RGBA"], b["RGBA"])
    diff = np.abs(a["normal"] - b["normal"]).max(axis=-1)
    head = a["RGBA"][..., 3] == 1  # every sample hit the head: only the aliasing differs
    far = ~(a["RGBA"][..., 3] > 0)
    assert head.any() and far.any()
    assert 0.0 < float(np.median(diff[head])) < 0.05
    assert np.mean(diff[far] == 0) > 0.95  # off the head both see nothing, bar a few rims
    assert few.metadata(1002, stats, 0.0)["aovSpp"] == 2
    assert full.metadata(1002, stats, 0.0)["aovSpp"] == SPP


def test_frames_after_the_first_reuse_the_compiled_kernels(renderer, choice):
    if choice.variant.startswith("scalar"):
        pytest.skip("scalar_rgb compiles no kernels")
    renderer.render(1001)
    _, stats = renderer.render(1003)
    assert stats.launched > 0
    assert stats.compiled == 0
    assert stats.reused + stats.from_disk == stats.launched


def test_when_the_jaw_opens_then_only_the_mouth_region_changes(renderer):
    closed, _ = renderer.render(1001)
    opened, _ = renderer.render(1002)
    diff = np.abs(opened["RGBA"][..., :3] - closed["RGBA"][..., :3]).mean(axis=2)
    assert diff[MOUTH].mean() > 0.02
    assert diff[TOP].mean() < 0.1 * diff[MOUTH].mean()
    result = _compare(opened["RGBA"], closed["RGBA"], fail=0.05)
    assert result.nfail > 100


def test_a_rest_frame_matches_the_unanimated_head(renderer, stages, choice):
    rest, _ = renderer.render(1001)  # jaw weight 0 at 1001
    still = FrameRenderer(stages["still"], Settings(W, H, SPP, threads=1), choice)
    head, _ = still.render(1001)
    # the same samples give the same pixels; the renderer's second noise pattern
    # (docs/render-review.md) gives the same coverage and a second estimate of the colour
    assert_same_render(rest["RGBA"], head["RGBA"], rounding=0.02)


def test_the_render_matches_the_golden_image(renderer):
    import OpenImageIO as oiio

    opened, _ = renderer.render(1002)
    golden = GOLDEN / "ball.1002.exr"
    if os.environ.get("DIVISEME_UPDATE_GOLDEN"):
        with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION},
                          {"RGBA": opened["RGBA"].astype(np.float16)}) as f:
            f.write(str(golden))
    ref = oiio.ImageBuf(str(golden)).get_pixels(oiio.FLOAT)
    # made with llvm_ad_rgb at 8 spp; compared within another seed's sampling noise
    assert_matches_golden(opened["RGBA"], ref)
    # a head a fifth darker is not the golden's
    with pytest.raises(AssertionError, match="colour differs"):
        assert_matches_golden(opened["RGBA"] * np.float32([0.8, 0.8, 0.8, 1.0]), ref)


def test_every_frame_has_depth_normals_and_albedo_where_the_head_is(renderer):
    layers, _ = renderer.render(1001)
    covered = layers["RGBA"][..., 3] > 0.99
    assert covered.sum() > 500
    depth = layers["depth"][covered]
    assert 0.3 < depth.min() < depth.max() < 0.5  # camera 45 cm from a 10 cm ball, in metres
    lengths = np.linalg.norm(layers["normal"][covered], axis=1)
    assert np.median(lengths) == pytest.approx(1.0, abs=0.05)
    assert np.allclose(np.median(layers["albedo"][covered], axis=0), [0.8, 0.55, 0.45], atol=0.05)


def test_a_stage_without_camera_or_lights_gets_the_framing_camera_and_rig(tmp_path, choice):
    stage = build_head_stage(tmp_path / "bare.usda", camera=False, lights=False)
    r = FrameRenderer(stage, Settings(48, 36, 4), choice)
    assert r.shot.view.source == "framing camera"
    assert r.shot.light_source == "default three-point rig"
    layers, _ = r.render(1001)
    assert layers["RGBA"][..., :3].mean() > 0.02


def test_when_the_texture_is_unreadable_then_it_warns_and_uses_the_fallback(tmp_path, choice):
    bad = tmp_path / "skin.png"
    bad.write_bytes(b"not a png")
    stage = build_head_stage(tmp_path / "tex.usda", texture=str(bad))
    warnings: list[str] = []
    r = FrameRenderer(stage, Settings(32, 24, 2), choice, warn=warnings.append)
    assert any(str(bad) in w and "flat colour" in w for w in warnings)
    assert r.render(1001)[0]["RGBA"].shape == (24, 32, 4)


def test_a_readable_texture_is_used(tmp_path, choice):
    import OpenImageIO as oiio

    tex = tmp_path / "skin.png"
    buf = oiio.ImageBuf(oiio.ImageSpec(8, 8, 3, oiio.UINT8))
    oiio.ImageBufAlgo.fill(buf, (0.1, 0.9, 0.1))
    buf.write(str(tex))
    stage = build_head_stage(tmp_path / "tex.usda", texture=str(tex))
    r = FrameRenderer(stage, Settings(32, 24, 2), choice, warn=pytest.fail)
    layers, _ = r.render(1001)
    covered = layers["RGBA"][..., 3] > 0.99
    albedo = np.median(layers["albedo"][covered], axis=0)
    assert albedo[1] > 0.6 and albedo[0] < 0.1  # green, decoded from sRGB to linear


def test_when_the_stage_has_no_mesh_then_the_error_says_so(tmp_path, choice):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    UsdGeom.Xform.Define(stage, "/World")
    stage.GetRootLayer().Save()
    with pytest.raises(StageError, match="no renderable mesh"):
        FrameRenderer(tmp_path / "empty.usda", Settings(16, 16, 1), choice)


def test_frames_written_by_the_loop_carry_the_au_weights(tmp_path, stages, choice):
    from diviseme.render.frames import render_frames

    result = render_frames(stages["shot"], tmp_path, [1002, 1003], Settings(32, 24, 2), choice)
    assert [p.name for p in result.written] == ["ball.1002.exr", "ball.1003.exr"]
    header = exr.read_header(result.written[1])
    assert header["au/jawOpen"] == pytest.approx(0.5)
    assert header["variant"] == choice.variant and header["spp"] == 2
    assert header["timeCode"] == 1003.0
    shutil.rmtree(tmp_path)


def test_scalar_render_matches_the_golden_within_sampling_noise(stages):
    import OpenImageIO as oiio

    r = FrameRenderer(stages["shot"], Settings(W, H, SPP), choose("scalar_rgb"))
    opened, _ = r.render(1002)
    assert_matches_golden(opened["RGBA"], oiio.ImageBuf(str(GOLDEN / "ball.1002.exr"))
                          .get_pixels(oiio.FLOAT))


def test_a_held_pose_sends_nothing_to_mitsuba_and_a_new_one_does(stages, choice, monkeypatch):
    r = FrameRenderer(stages["shot"], Settings(32, 24, 1), choice)
    calls = []
    update = r.shot.params.update
    monkeypatch.setattr(r.shot.params, "update", lambda *a: calls.append(1) or update(*a))
    r.shot.pose(1001)  # jaw weight 0: the rest shape the scene was built with
    r.shot.pose(1004)  # 0 again
    assert calls == []
    r.shot.pose(1002)
    assert calls == [1]
    moved, _ = r.render(1002)
    rest, _ = r.render(1004)
    assert np.abs(moved["RGBA"] - rest["RGBA"]).max() > 0.05
