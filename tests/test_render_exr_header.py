"""OpenEXR's standard attributes on rendered frames: colour space (and ACEScg), the camera's
matrices, software and capture date, the N layer, framing at any aspect, UsdRenderSettings."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from render_fixtures import assert_same_render, build_head_stage

from diviseme import __version__
from diviseme.console import main
from diviseme.render.colorspace import resolve
from diviseme.render.exr_header import cap_date, to_ndc

pytestmark = pytest.mark.slow

SMALL = ["--spp", "1", "--quiet", "--threads", "1"]  # one thread: renders compared across runs match
SHOTS = Path(__file__).resolve().parents[1] / "sample_stages" / "shots"


@pytest.fixture()
def ball(tmp_path):
    return build_head_stage(tmp_path / "ball.usda")


def _frame(path: Path) -> tuple[dict, dict]:
    with OpenEXR.File(str(path)) as f:
        return dict(f.header()), {name: ch.pixels for name, ch in f.channels().items()}


def test_a_frame_declares_rec709_its_software_and_its_date_by_openexr_names(ball, tmp_path,
                                                                             monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1765800000")
    out = tmp_path / "r"
    assert main(["render", str(ball), "-o", str(out), "-f", "1002", "--resolution", "32x24",
                 *SMALL]) == 0
    header, channels = _frame(out / "ball.1002.exr")
    assert header["chromaticities"] == pytest.approx(
        OpenEXR.colorInteropIDToChromaticities("lin_rec709_scene"), abs=1e-6)
    assert header["colorInteropID"] == "lin_rec709_scene"
    assert OpenEXR.checkColorMetadata(header) == OpenEXR.ColorMetadataWarning.OK
    assert header["software"] == f"diviseme {__version__}"
    assert header["capDate"] == "2025:12:15 12:00:00" and header["utcOffset"] == 0.0
    assert {"N.X", "N.Y", "N.Z"} <= set(channels) and not any(c.startswith("normal.")
                                                               for c in channels)
    import OpenImageIO as oiio

    spec = oiio.ImageInput.open(str(out / "ball.1002.exr")).spec()
    assert spec.getattribute("oiio:ColorSpace") == "lin_rec709_scene"  # what OIIO tools read


def test_without_source_date_epoch_the_date_is_now_in_openexr_form(monkeypatch):
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    date, offset = cap_date()
    assert re.fullmatch(r"\d{4}:\d\d:\d\d \d\d:\d\d:\d\d", date) and offset == 0.0
    assert cap_date(0) == ("1970:01:01 00:00:00", 0.0)


def test_when_source_date_epoch_is_not_a_number_then_one_line_and_no_frame(ball, tmp_path,
                                                                           monkeypatch, capsys):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    out = tmp_path / "r"
    assert main(["render", str(ball), "-o", str(out), "-f", "1002", "--resolution", "32x24",
                 *SMALL]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "SOURCE_DATE_EPOCH='yesterday' is not a whole number" in err[0]
    assert not out.exists() or not list(out.glob("*.exr"))


def test_acescg_frames_are_the_rec709_render_through_the_ap1_matrix_and_say_so(ball, tmp_path):
    for space in ("lin_rec709", "acescg"):
        assert main(["render", str(ball), "-o", str(tmp_path / space), "-f", "1002",
                     "--resolution", "32x24", "--colorspace", space, *SMALL]) == 0
    _, rec709 = _frame(tmp_path / "lin_rec709" / "ball.1002.exr")
    header, ap1 = _frame(tmp_path / "acescg" / "ball.1002.exr")
    matrix = resolve("acescg").from_lin_rec709
    # back through the inverse matrix, the ACEScg frame is the Rec.709 render (to half-float
    # rounding, or within the noise of the renderer's second pattern, docs/render-review.md)
    back = ap1["RGBA"].astype(np.float64)
    back[..., :3] = back[..., :3] @ np.linalg.inv(matrix).T
    assert_same_render(back, rec709["RGBA"], rounding=2e-3)
    assert np.array_equal(ap1["RGBA"][..., 3], rec709["RGBA"][..., 3])  # alpha is not colour
    assert np.array_equal(ap1["N.X"], rec709["N.X"])  # nor are normals
    assert header["colorInteropID"] == "lin_ap1_scene"
    assert header["chromaticities"] == pytest.approx(
        OpenEXR.colorInteropIDToChromaticities("lin_ap1_scene"), abs=1e-6)
    assert header["diviseme/colorSpace"].startswith("ACEScg")
    # the proxies of either frame show the same picture
    import OpenImageIO as oiio

    from diviseme.render.review import to_display
    a = to_display(tmp_path / "lin_rec709" / "ball.1002.exr").get_pixels(oiio.FLOAT)
    b = to_display(tmp_path / "acescg" / "ball.1002.exr").get_pixels(oiio.FLOAT)
    assert np.abs(a - b).max() < 0.01


def test_the_acescg_matrix_is_the_one_opencolorio_uses():
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(oiio.ImageSpec(3, 1, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), np.eye(3, dtype=np.float32)[None])
    ocio = oiio.ImageBufAlgo.colorconvert(buf, "lin_rec709", "ACEScg").get_pixels(oiio.FLOAT)
    assert np.abs(ocio[0].T - resolve("acescg").from_lin_rec709).max() < 1e-6


def test_when_the_colorspace_is_unknown_then_argparse_names_the_choices(ball, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["render", str(ball), "-o", str(tmp_path / "r"), "--colorspace", "srgb"])
    err = capsys.readouterr().err
    assert "invalid choice: 'srgb'" in err and "acescg" in err and "lin_rec709" in err


def test_world_to_camera_and_ndc_agree_with_the_usd_camera(ball, tmp_path):
    """Points of the stage through the header's matrices land where USD's own view and
    projection matrices of the camera put them."""
    from pxr import Gf, Usd, UsdGeom

    out = tmp_path / "r"
    assert main(["render", str(ball), "-o", str(out), "-f", "1002", "--resolution", "64x48",
                 *SMALL]) == 0
    header, _ = _frame(out / "ball.1002.exr")
    stage = Usd.Stage.Open(str(ball))
    camera = UsdGeom.Camera(stage.GetPrimAtPath("/Camera")).GetCamera(Usd.TimeCode(1002))
    camera.verticalAperture = camera.horizontalAperture * 48 / 64  # the image's aspect
    frustum = camera.frustum
    view = np.array(frustum.ComputeViewMatrix())
    proj = np.array(frustum.ComputeProjectionMatrix())
    rng = np.random.default_rng(4)
    points = rng.uniform(-8, 8, (20, 3))
    clip = np.c_[points, np.ones(20)] @ view @ proj
    usd_ndc = clip[:, :2] / clip[:, 3:4]
    expected = np.c_[(usd_ndc[:, 0] + 1) / 2, (1 - usd_ndc[:, 1]) / 2]  # y down, 0..1
    assert np.abs(to_ndc(header["worldToNDC"], points) - expected).max() < 1e-5
    # camera space: USD's view space with z turned to face forward
    flip = np.diag([1.0, 1.0, -1.0, 1.0])
    assert np.abs(header["worldToCamera"] - view @ flip).max() < 1e-5
    assert Gf.Matrix4d(*header["worldToCamera"].astype(float).ravel()).GetDeterminant() < 0


def test_the_ball_centre_projects_to_the_middle_of_its_picture(tmp_path):
    """With the framing camera (no camera in the stage): the header's worldToNDC puts the
    ball's centre at the centroid of its silhouette, and worldToCamera's z of the nearest
    point is the depth the frame holds there."""
    stage = build_head_stage(tmp_path / "bare.usda", camera=False)
    out = tmp_path / "r"
    assert main(["render", str(stage), "-o", str(out), "-f", "1001", "--resolution", "96x72",
                 "--spp", "4", "--quiet"]) == 0
    header, channels = _frame(out / "bare.1001.exr")
    from pxr import Usd

    from diviseme.measure.skinning import SkelPoser

    opened = Usd.Stage.Open(str(stage))  # the face as UsdSkel poses it at that frame
    points = SkelPoser(opened).world_points("/Head/Geom/Face", Usd.TimeCode(1001))
    centre = 0.5 * (points.min(0) + points.max(0))
    ndc = to_ndc(header["worldToNDC"], centre)[0]
    alpha = channels["RGBA"][..., 3].astype(np.float64)
    rows, cols = np.indices(alpha.shape)
    centroid = np.array([(cols + 0.5).ravel() @ alpha.ravel() / 96,
                         (rows + 0.5).ravel() @ alpha.ravel() / 72]) / alpha.sum()
    assert np.abs(ndc - centroid).max() < 1.0 / 72  # within a pixel (perspective moves it less)
    cam = np.c_[points, np.ones(len(points))] @ header["worldToCamera"]
    nearest = points[np.argmin(cam[:, 2])]
    px = to_ndc(header["worldToNDC"], nearest)[0] * (96, 72)
    depth = channels["depth.Z"][int(px[1]), int(px[0])]
    metres = 0.01  # the fixture's stage is in centimetres
    assert depth == pytest.approx(cam[:, 2].min() * metres, rel=3e-3)


@pytest.fixture(scope="module")
def ict_shot(tmp_path_factory):
    from ict_heads import SINGLE, ict_path

    from diviseme.pipeline import LivingHead, ShotSettings, Source, make_shot

    shared = Path(__file__).resolve().parents[2] / "shared" / "data"
    head = ict_path(shared, SINGLE)
    settings = ShotSettings(Source("phonemes", str(SHOTS / "all-visemes" / "input.json")),
                            head=str(head), mapping="arkit", living_head=LivingHead(enabled=False))
    folder = tmp_path_factory.mktemp("ict")
    return make_shot(settings, folder / "shot.usda").paths.shot


@pytest.mark.parametrize("size", ["128x72", "72x72", "72x128"])
def test_the_whole_real_head_is_in_frame_at_any_aspect(ict_shot, tmp_path, size):
    """The shot's 4:3 camera on 16:9, 1:1 and 9:16 pictures: the gate is expanded, never
    cropped, so the ICT-FaceKit head's projected points and its picture stay inside."""
    from pxr import Usd, UsdGeom

    out = tmp_path / "r"
    stage = Usd.Stage.Open(str(ict_shot))
    first = int(stage.GetStartTimeCode())
    assert main(["render", str(ict_shot), "-o", str(out), "-f", str(first), "--resolution",
                 size, *SMALL]) == 0
    header, channels = _frame(next(out.glob("*.exr")))
    cache = UsdGeom.XformCache(Usd.TimeCode(first))
    ndc = []
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh) and UsdGeom.Imageable(prim).ComputeVisibility() != "invisible":
            pts = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(first), dtype=np.float64)
            m = np.array(cache.GetLocalToWorldTransform(prim))
            ndc.append(to_ndc(header["worldToNDC"], pts @ m[:3, :3] + m[3, :3]))
    ndc = np.concatenate(ndc)
    assert ndc.min() > 0.0 and ndc.max() < 1.0
    alpha = channels["RGBA"][..., 3]
    edges = np.concatenate([alpha[0], alpha[-1], alpha[:, 0], alpha[:, -1]])
    assert edges.max() == 0 and alpha.sum() > 0.03 * alpha.size  # in frame and not lost


@pytest.fixture(scope="module")
def face_shot(tmp_path_factory):
    """A shot of the bundled head, whose landmarks frame the face from brows to chin."""
    from diviseme.pipeline import LivingHead, ShotSettings, Source, make_shot

    settings = ShotSettings(Source("phonemes", str(SHOTS / "all-visemes" / "input.json")),
                            living_head=LivingHead(enabled=False))
    return make_shot(settings, tmp_path_factory.mktemp("face") / "shot.usda").paths.shot


def _face_points_in_ndc(shot: Path, width: int, height: int) -> np.ndarray:
    from pxr import Usd

    from diviseme.render.colorspace import resolve as space
    from diviseme.render.exr_header import standard_attributes
    from diviseme.render.scene import ShotScene
    from diviseme.render.variants import activate, choose

    activate(choose())
    scene = ShotScene(shot, width, height, 1)
    header = standard_attributes(scene.view, scene.to_render, width, height, space(None),
                                 "", ("", 0.0))
    first = Usd.TimeCode(scene.start)
    points = np.concatenate([scene.poser.world_points(item.mesh.path, first)
                             for item in scene.items])
    return to_ndc(header["worldToNDC"], points)


@pytest.mark.parametrize("size", [(160, 90), (90, 90), (90, 160)])
def test_what_the_4_3_face_framing_shows_stays_in_frame_at_any_aspect(face_shot, size):
    """The shot's 36 x 27 mm gate on 16:9, 1:1 and 9:16 pictures is expanded (USD's
    expandAperture), never cropped: every point of the head inside the 4:3 picture is
    inside these too, and the picture shows more around it, not less."""
    four_three = _face_points_in_ndc(face_shot, 120, 90)
    shown = np.all((four_three > 0) & (four_three < 1), axis=1)
    assert 0.2 < shown.mean() < 1.0  # a face framing: part of the head is outside
    other = _face_points_in_ndc(face_shot, *size)
    inside = np.all((other > 0) & (other < 1), axis=1)
    assert inside[shown].all()
    assert inside.sum() >= shown.sum()


def _with_render_settings(path: Path, camera: str | None = "/Cams/Side",
                          resolution=(48, 36)) -> Path:
    from pxr import Gf, Usd, UsdGeom, UsdRender

    stage = Usd.Stage.Open(str(path))
    side = UsdGeom.Camera.Define(stage, "/Cams/Side")
    UsdGeom.Xformable(side).AddTranslateOp().Set(Gf.Vec3d(45, 0, 0))
    UsdGeom.Xformable(side).AddRotateYOp().Set(90.0)
    side.CreateFocalLengthAttr(50.0)
    side.CreateHorizontalApertureAttr(36.0)
    side.CreateVerticalApertureAttr(27.0)
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    if resolution:
        settings.CreateResolutionAttr(Gf.Vec2i(*resolution))
    if camera:
        settings.CreateCameraRel().SetTargets([camera])
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")
    stage.GetRootLayer().Save()
    return path


def test_the_stages_render_settings_give_size_and_camera_and_flags_override_them(ball, tmp_path):
    _with_render_settings(ball)
    assert main(["render", str(ball), "-o", str(tmp_path / "a"), "-f", "1002", *SMALL]) == 0
    header, channels = _frame(tmp_path / "a" / "ball.1002.exr")
    assert channels["RGBA"].shape == (36, 48, 4)
    assert header["diviseme/camera"] == "/Cams/Side"
    assert main(["render", str(ball), "-o", str(tmp_path / "b"), "-f", "1002", "--resolution",
                 "32x24", "--camera", "/Camera", *SMALL]) == 0
    header, channels = _frame(tmp_path / "b" / "ball.1002.exr")
    assert channels["RGBA"].shape == (24, 32, 4) and header["diviseme/camera"] == "/Camera"


def test_when_the_render_settings_camera_is_no_camera_then_one_line_naming_the_prim(
        ball, tmp_path, capsys):
    _with_render_settings(ball, camera="/Head")
    out = tmp_path / "r"
    assert main(["render", str(ball), "-o", str(out), "-f", "1002", *SMALL]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/Render/Settings" in err[0] and "/Head is not a UsdGeom.Camera" in err[0]
    assert not out.exists()
